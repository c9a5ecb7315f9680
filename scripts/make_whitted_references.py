#!/usr/bin/env python3
"""Render Mitsuba 3 references of the two Whitted test scenes for tests/test_integrators.py:

  whitted_mirror.npz  a perfect mirror (conductor, material 'none') at 45 degrees showing two
                      diffuse posters lit by a point light
  whitted_glass.npz   a glass sphere (dielectric int_ior 1.5, a 48 x 96 UV-sphere mesh) in front
                      of a two-colour diffuse backdrop lit by a point light

The scenes are the XML files tests/integrator_scenes.py writes (write_whitted_scene), rendered
here with mi.load_file and imported by the test with hybridgi.load_file. Mitsuba renders them
with its `path` integrator (max_depth 8): they are built so that no diffuse surface gets
indirect light and a point light has no caustics in a path tracer, so the path tracer's image
is Whitted's (direct light at diffuse surfaces, ideal reflection and refraction, nothing else).

Each reference is the mean of K independently seeded renders (64x64, box rfilter); the spread
of the K chunks gives the per-pixel standard error (storage: scripts/reference_io.py).
Run from a directory other than the repository root (Mitsuba 3.9.1 crashes when started in it):

    cd /tmp && DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 /work/main/scripts/make_whitted_references.py [--chunks K] [--only mirror|glass]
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
from integrator_scenes import WHITTED_MAX_DEPTH, WHITTED_RES, write_whitted_scene  # noqa: E402

import mitsuba as mi  # noqa: E402

SPP = {"mirror": 1024, "glass": 1024}
SEED_BASE = {"mirror": 40000, "glass": 41000}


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
        with tempfile.TemporaryDirectory() as tmp:
            xml = write_whitted_scene(name, tmp)
            scene = mi.load_file(str(xml))
            seeds = [SEED_BASE[name] + k for k in range(args.chunks)]
            t0 = time.time()
            chunks = np.stack([np.array(mi.render(scene, spp=SPP[name], seed=s), dtype=np.float64) for s in seeds])
            dt = time.time() - t0
        spp_total = SPP[name] * args.chunks
        meta = dict(mitsuba_version=mi.__version__, variant="llvm_ad_rgb", scene=f"integrator_scenes.{name}",
                    rfilter="box", width=WHITTED_RES, height=WHITTED_RES, integrator="path",
                    max_depth=WHITTED_MAX_DEPTH, chunks=args.chunks, spp_per_chunk=SPP[name],
                    spp_total=spp_total, seeds=seeds, render_seconds=round(dt, 1))
        path = out / f"whitted_{name}.npz"
        info = save_reference(path, chunks, meta)
        print(f"{path.name}: {args.chunks} x {SPP[name]} = {spp_total} spp in {dt:.1f}s, dtype {info['dtype']}, "
              f"{info['mb']:.2f} MB, median rel. stderr {info['median_rel_stderr']:.4f}, "
              f"channel means {np.round(info['channel_means'], 5).tolist()}", flush=True)


if __name__ == "__main__":
    main()
