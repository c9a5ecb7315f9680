#!/usr/bin/env python3
"""Render the Mitsuba 3 reference of the material-preview stand-in for tests/test_matpreview.py:
tests/data/mitsuba/matpreview/matpreview.xml with its rfilter set to box, next to the stand-in
meshes and environment map that tests/matpreview_standin.py writes (the same files the test
loads with hybridgi.load_file), at 64x48 (the XML's width/height defaults overridden), path
max_depth -1 (the file's), the file's own material (plastic, int_ior 1.9).

  matpreview_plastic.npz   mean and standard error of K independently seeded renders

Storage rule and metadata as scripts/make_material_references.py. Run from a directory other
than the repository root (Mitsuba 3.9.1 crashes when started in it), e.g.

    cd /tmp && DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 /work/main/scripts/make_matpreview_reference.py [--chunks K]
"""
import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from reference_io import save_reference  # scripts/ is on sys.path when run as a script

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "src"))
from matpreview_standin import write_standin  # noqa: E402

import mitsuba as mi  # noqa: E402

WIDTH, HEIGHT = 64, 48
SPP = 1024
SEED_BASE = 40000


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=32)
    ap.add_argument("--spp", type=int, default=SPP, help="spp per chunk")
    ap.add_argument("--out", default=str(ROOT / "tests/data/references"))
    args = ap.parse_args()
    mi.set_variant("llvm_ad_rgb")  # needs DRJIT_LIBLLVM_PATH
    with tempfile.TemporaryDirectory() as d:
        xml = write_standin(d, box=True)
        scene = mi.load_file(str(xml), width=WIDTH, height=HEIGHT)
        seeds = [SEED_BASE + k for k in range(args.chunks)]
        t0 = time.time()
        chunks = np.stack([np.array(mi.render(scene, spp=args.spp, seed=s), dtype=np.float64) for s in seeds])
        dt = time.time() - t0
    meta = dict(mitsuba_version=mi.__version__, variant="llvm_ad_rgb", scene="tests/data/mitsuba/matpreview/"
                "matpreview.xml with rfilter box, stand-in meshes and envmap of tests/matpreview_standin.py",
                materials="the file's own: exterior plastic(diffuse_reflectance [0.940, 0.271, 0.361], int_ior 1.9)",
                rfilter="box", width=WIDTH, height=HEIGHT, integrator="path", max_depth=-1, chunks=args.chunks,
                spp_per_chunk=args.spp, spp_total=args.spp * args.chunks, seeds=seeds, render_seconds=round(dt, 1))
    path = Path(args.out) / "matpreview_plastic.npz"
    info = save_reference(path, chunks, meta)
    print(f"{path.name}: {args.chunks} x {args.spp} spp in {dt:.1f}s, dtype {info['dtype']}, {info['mb']:.2f} MB, "
          f"median rel. stderr {info['median_rel_stderr']:.4f}, channel means "
          f"{np.round(info['channel_means'], 5).tolist()}", flush=True)


if __name__ == "__main__":
    main()
