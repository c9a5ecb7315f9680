"""DVR frame rate (issue #17, "DVR of the stent and the CT head ... at 512x512: FPS on the CPU"): the `dvr`
integrator (emission-absorption ray marching, integrators/dvr.h) at 1 spp per pass on the shared volumes

  ../shared/scenes/volumes-threejs-examples/stent.nrrd          128 x 128 x 256 float32 (NRRD, pynrrd)
  ../shared/scenes/volumes-threejs-examples/head256x256x109.zip  256 x 256 x 109 uint8, raw, x fastest

in the scene `hybridgi render volume --tf PRESET` builds (scenes/volume.py). Reports passes/s (= FPS of a
progressive viewer at 1 spp) after one warm-up pass, best of --repeat runs of --passes passes each, and the
same with lit DVR (volpath, 1 spp) for comparison. Numbers go into docs/media.md.

    python bench/bench_dvr.py [--size 512] [--passes 5] [--threads N] [--step 0.5]
"""
from __future__ import annotations

import argparse
import time
import zipfile
from pathlib import Path

import numpy as np

import hybridgi as hg
from hybridgi.scenes.volume import volume_scene

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "scenes" / "volumes-threejs-examples"


def head_volume() -> np.ndarray:
    with zipfile.ZipFile(SHARED / "head256x256x109.zip") as z:
        raw = z.read("head256x256x109")
    return np.frombuffer(raw, np.uint8).reshape(109, 256, 256)  # (z, y, x): x fastest in the file


def run(scene, passes: int, repeat: int, threads, device: str) -> float:
    best = 0.0
    for _ in range(repeat):
        s = hg.Session(scene, seed=1, threads=threads, device=device)
        s.render_pass(1)  # warm-up: upload, BVH
        t0 = time.perf_counter()
        for _ in range(passes):
            s.render_pass(1)
        best = max(best, passes / (time.perf_counter() - t0))
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--no-volpath", action="store_true")
    a = ap.parse_args(argv)
    cases = [("stent", SHARED / "stent.nrrd", "bone"), ("CT head", head_volume(), "skin")]
    print(f"{'volume':10s} {'integrator':10s} {'res':>9s} {'passes/s':>9s}")
    for name, vol, tf in cases:
        for integ in ("dvr",) + (() if a.no_volpath else ("volpath",)):
            sc = volume_scene(vol, tf, integrator=integ, width=a.size, height=a.size)
            sc.integrator.step = a.step
            fps = run(sc, a.passes, a.repeat, a.threads, a.device)
            print(f"{name:10s} {integ:10s} {a.size:>4d}x{a.size:<4d} {fps:9.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
