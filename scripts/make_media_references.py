#!/usr/bin/env python3
"""Mitsuba 3 references for the volumetric path tracer (tests/test_volpath.py, tests/test_volpath_refs.py).

Renders tests/data/mitsuba/media/<name>.xml (the very files hybridgi imports with
hybridgi.load_file) with Mitsuba's volpath -> tests/data/references/media_<name>.npz: the mean of
K independently seeded renders and its per-pixel standard error (storage rule and metadata as
scripts/make_light_references.py, via reference_io.save_reference).

    cd /tmp && DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 /work/main/scripts/make_media_references.py [--chunks K] [--only NAME] [--grids] [--envmap]
"""
import argparse
import time
from pathlib import Path

import numpy as np

from reference_io import save_reference, summary  # scripts/ is on sys.path when run as a script
import mitsuba as mi

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "tests/data/mitsuba/media"
OUT = ROOT / "tests/data/references"
# per chunk; the scenes after grid_sphere are tests/test_volpath_refs.py's (issue #17's list of Mitsuba images)
SPP = {"hg_sphere": 2048, "fog_glass": 1024, "grid_sphere": 1024,
       "spot_absorb": 256, "mitsuba_grid": 256, "glass_box_env": 256, "nested": 256, "nullbox_room": 512}
CHUNKS = {"hg_sphere": 32, "fog_glass": 16, "grid_sphere": 16,  # those of the stored files (--chunks overrides)
          "spot_absorb": 16, "mitsuba_grid": 32, "glass_box_env": 32, "nested": 16, "nullbox_room": 16}
SEED_BASE = {name: 70000 + 1000 * i for i, name in enumerate(SPP)}


def write_grids():
    """The 8^3 grids of grid_sphere.xml: a noisy ball of sigma_t (peak about 5) and an RGB albedo ramp."""
    import sys
    sys.path.insert(0, str(ROOT / "src"))
    from hybridgi.codecs.mitsuba_vol import write_vol
    rng = np.random.default_rng(7)
    z, y, x = np.meshgrid(*(np.linspace(-1, 1, 8),) * 3, indexing="ij")
    d = np.clip(1.2 - np.sqrt(x ** 2 + y ** 2 + z ** 2), 0, None) * rng.uniform(0.5, 1.5, x.shape)
    box = ((-0.6, 0.0, -0.6), (0.6, 1.2, 0.6))  # not used by Mitsuba's default (use_grid_bbox false)
    write_vol(SCENES / "smoke8.vol", (3.0 * d)[..., None].astype(np.float32), bbox=box)
    a = np.stack([0.9 - 0.3 * (x + 1) / 2, 0.6 + 0.0 * x, 0.3 + 0.5 * (y + 1) / 2], -1)
    write_vol(SCENES / "albedo8.vol", a.astype(np.float32), bbox=box)


def write_envmap():
    """env_soft.exr of glass_box_env.xml: a 32x64 lat-long sky (Mitsuba's envmap layout, +y up), a blue-white
    gradient with a broad warm lobe (peak about 4, no sharp sun: light reaches the dielectric box's medium only
    by phase sampling, so a small bright source would only add fireflies) and a dark ground."""
    import sys
    sys.path.insert(0, str(ROOT / "src"))
    from hybridgi.codecs.image import write_image
    h, w = 32, 64
    theta = (np.arange(h) + 0.5) / h * np.pi  # from +y
    phi = (np.arange(w) + 0.5) / w * 2 * np.pi
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(th) * np.sin(ph), np.cos(th), -np.sin(th) * np.cos(ph)], -1)
    up = np.clip(d[..., 1], 0, None)[..., None]
    sky = (1 - up) * np.array([0.9, 0.95, 1.0]) + up * np.array([0.35, 0.5, 0.9])
    lobe_dir = np.array([0.5, 0.6, 0.62]) / np.linalg.norm([0.5, 0.6, 0.62])
    lobe = np.exp(6.0 * (d @ lobe_dir - 1.0))[..., None] * np.array([4.0, 3.2, 2.2])
    ground = np.array([0.25, 0.22, 0.2])
    env = np.where(d[..., 1:2] >= 0, sky + lobe, ground)
    write_image(SCENES / "env_soft.exr", env.astype(np.float32))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=None, help="chunks per scene (default: CHUNKS)")
    ap.add_argument("--only", default=None)
    ap.add_argument("--grids", action="store_true", help="write grid_sphere.xml's .vol files first")
    ap.add_argument("--envmap", action="store_true", help="write glass_box_env.xml's env_soft.exr first")
    args = ap.parse_args()
    if args.grids:
        write_grids()
    if args.envmap:
        write_envmap()
    mi.set_variant("llvm_ad_rgb")  # needs DRJIT_LIBLLVM_PATH
    for name, spp in SPP.items():
        if args.only and name != args.only:
            continue
        xml = SCENES / f"{name}.xml"
        scene = mi.load_file(str(xml))
        chunks_n = args.chunks or CHUNKS[name]
        seeds = [SEED_BASE[name] + k for k in range(chunks_n)]
        t0 = time.time()
        chunks = np.stack([np.array(mi.render(scene, spp=spp, seed=s), dtype=np.float64) for s in seeds])
        dt = time.time() - t0
        meta = dict(mitsuba_version=mi.__version__, variant="llvm_ad_rgb", scene=str(xml.relative_to(ROOT)),
                    integrator="volpath", chunks=chunks_n, spp_per_chunk=spp, spp_total=spp * chunks_n,
                    seeds=seeds, render_seconds=round(dt, 1))
        out = OUT / f"media_{name}.npz"
        info = save_reference(out, chunks, meta)
        print(summary(out, chunks_n, spp, dt, info), flush=True)


if __name__ == "__main__":
    main()
