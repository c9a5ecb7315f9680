#!/usr/bin/env python3
"""The smoke of the built-in `smoke-room` scene: a procedural, seeded density grid written as a Mitsuba
`.vol` file (src/hybridgi/scenes/smoke_room.vol, one float32 channel, 40^3 = 256 KB).

A plume rising from the floor: a column whose radius grows with height and whose axis drifts, carved by
fractal value noise (octaves of a seeded random lattice, tricubic-smoothed upsampling; Perlin 1985's
"turbulence" as a sum of |noise| octaves), fading at the top and clamped to [0, 1]. Deterministic for
a given seed, so rerunning the script rewrites the same bytes.

    /work/main/.venv/bin/python scripts/make_smoke_grid.py [--seed 17] [--res 40]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "src/hybridgi/scenes/smoke_room.vol"
# The grid's box in the Cornell box's world space (the file's bbox: it fills the room but for a margin
# inside the walls; smoke_room.json's null-bounded cube encloses it).
BOX = ((-0.95, -0.99, -0.95), (0.95, 0.91, 0.95))


def value_noise(rng, res, cells):
    """A random lattice of cells^3 values in [-1, 1], upsampled to res^3 by cubic splines (scipy's zoom,
    order 3, periodic lattice so no edge artefacts)."""
    from scipy.ndimage import map_coordinates
    lat = rng.uniform(-1.0, 1.0, (cells,) * 3)
    c = (np.arange(res) + 0.5) * cells / res - 0.5
    zz, yy, xx = np.meshgrid(c, c, c, indexing="ij")
    return map_coordinates(lat, [zz, yy, xx], order=3, mode="grid-wrap")


def smoke(seed: int = 17, res: int = 40) -> np.ndarray:
    """(z, y, x) density in [0, 1] over the smoke box (BOX), y up."""
    rng = np.random.default_rng(seed)
    c = (np.arange(res) + 0.5) / res
    z, y, x = np.meshgrid(c, c, c, indexing="ij")
    turb = sum(np.abs(value_noise(rng, res, 4 * 2 ** o)) / 2 ** o for o in range(4))  # in [0, ~1.9]
    # Plume axis: starts near the floor's middle, drifts with height; radius widens as the smoke rises.
    ax = 0.5 + 0.12 * np.sin(5.0 * y)
    az = 0.5 + 0.08 * np.cos(4.0 * y)
    radius = 0.10 + 0.28 * y
    r = np.sqrt((x - ax) ** 2 + (z - az) ** 2)
    column = np.clip(1.0 - r / radius, 0.0, 1.0)
    d = column * (0.35 + turb) * np.clip(1.6 - 1.5 * y, 0.0, 1.0)
    d = np.clip(1.6 * d - 0.25, 0.0, 1.0)
    return d.astype(np.float32)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--res", type=int, default=40)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    from hybridgi.codecs.mitsuba_vol import write_vol
    d = smoke(args.seed, args.res)
    write_vol(Path(args.out), d[..., None], bbox=BOX)
    print(f"{args.out}: {d.shape}, mean {d.mean():.3f}, max {d.max():.3f}, "
          f"non-zero {np.count_nonzero(d) / d.size:.1%}")


if __name__ == "__main__":
    main()
