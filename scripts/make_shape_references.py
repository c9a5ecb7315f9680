#!/usr/bin/env python3
"""Render Mitsuba 3 references of the analytic-shape scenes in tests/data/mitsuba/shapes/
for tests/test_shapes.py: the very XML files hybridgi imports with hybridgi.load_file,
rendered here with mi.load_file.

  shapes_shapes.npz   shapes.xml: rectangles, spheres, a cylinder and a disk as geometry,
                      a sphere (cone-sampled) and a disk (area-sampled) as area lights
  shapes_filter.npz   filter.xml: emitter edges through Mitsuba's default gaussian rfilter

Each reference is the mean of K independently seeded renders; the spread of the K chunk
images gives a per-pixel standard error (scripts/reference_io.py stores them).

Run from a directory other than the repository root (Mitsuba 3.9.1 crashes when started
in it), e.g.

    cd /tmp && DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 /work/main/scripts/make_shape_references.py [--chunks K] [--only NAME]
"""
import argparse
import time
from pathlib import Path

import numpy as np

from reference_io import save_reference, summary  # scripts/ is on sys.path when run as a script
import mitsuba as mi

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "tests/data/mitsuba/shapes"
SPP = {"shapes": 512, "filter": 256}  # per chunk
SEED_BASE = {"shapes": 50000, "filter": 51000}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=32)
    ap.add_argument("--only", action="append", choices=sorted(SPP))
    ap.add_argument("--out", default=str(ROOT / "tests/data/references"))
    args = ap.parse_args()
    mi.set_variant("llvm_ad_rgb")  # needs DRJIT_LIBLLVM_PATH
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.only or list(SPP):
        xml = SCENES / f"{name}.xml"
        scene = mi.load_file(str(xml))
        seeds = [SEED_BASE[name] + k for k in range(args.chunks)]
        t0 = time.time()
        chunks = np.stack([np.array(mi.render(scene, spp=SPP[name], seed=s), dtype=np.float64) for s in seeds])
        meta = dict(mitsuba_version=mi.__version__, variant="llvm_ad_rgb", scene=f"tests/data/mitsuba/shapes/{name}.xml",
                    spp_total=SPP[name] * args.chunks, chunks=args.chunks, seeds=seeds)
        info = save_reference(out / f"shapes_{name}.npz", chunks, meta)
        print(summary(out / f"shapes_{name}.npz", args.chunks, SPP[name], time.time() - t0, info), flush=True)


if __name__ == "__main__":
    main()
