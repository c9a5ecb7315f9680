#!/usr/bin/env python3
"""Bicubic Bezier patch benchmark scene (shapes/bezier.h) for bench/bench_shapes.py.

make_scene(): the Utah teapot's 32 patches (from ../shared/scenes/utah-teaset-bezier
when present, else the copy in tests/data/bezier) on a floor, framed by the camera.

Run directly for standalone numbers: closest-hit queries through
Renderer.intersect on camera rays (million rays/s, median of repeats; rays that
miss still traverse the BVH and count), for BVH subdivision levels 1..5 and for
tessellations of the same teapot (triangles, for comparison).
"""
import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from _rays import camera_rays  # bench/shapes/ is on sys.path (script dir, or bench_shapes.py)

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))
import hybridgi as hg  # noqa: E402
from hybridgi.scene.analytic.bezier import BezierKernel  # noqa: E402

SHARED = ROOT.parent / "shared" / "scenes" / "utah-teaset-bezier" / "teapot_32patch.txt"
BUNDLED = ROOT / "tests" / "data" / "bezier" / "teapot"


def teapot_kernel(subdivision=None) -> BezierKernel:
    return BezierKernel.from_file(SHARED if SHARED.is_file() else BUNDLED, subdivision)


def make_scene(width=256, height=192, subdivision=None, kernel=None):
    """The teapot (kernel: the Bezier kernel, or e.g. its tessellation) on a floor."""
    root = hg.Node("root")
    floor = hg.MeshKernel([[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]], [[0, 1, 2], [0, 2, 3]])
    root.add_child(hg.Node("floor", kernel=floor, material=hg.Material("grey", reflectance=0.5)))
    root.add_child(hg.Node("teapot", kernel=kernel or teapot_kernel(subdivision),
                           material=hg.Material("glaze", reflectance=[0.7, 0.5, 0.3])))
    lamp = np.eye(4)
    lamp[:3, 3] = [2, -6, 8]
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(300.0), transform=lamp))
    cam = hg.Camera.look_at([1.5, -7.5, 4.5], [0.2, 0, 1.3], [0, 0, 1], fov=38, width=width, height=height)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=4))


def throughput(scene, n=500_000, repeats=7, threads=None):
    """(million closest-hit rays per second, fraction of rays hitting anything)."""
    s = hg.Session(scene, threads=threads)
    o, d = camera_rays(scene, n, np.random.default_rng(0))
    tmax = np.full(n, np.inf, np.float32)
    t = s._core.intersect(o, d, tmax)[0]  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        s._core.intersect(o, d, tmax)
        times.append(time.perf_counter() - t0)
    return n / statistics.median(times) / 1e6, float(np.isfinite(t).mean())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rays", type=int, default=500_000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    print(f"teapot from {SHARED if SHARED.is_file() else BUNDLED}; {os.cpu_count()} CPUs")
    for level in (1, 2, 3, 4, 5):
        k = teapot_kernel(level)
        mr, hit = throughput(make_scene(kernel=k), args.rays, args.repeats)
        print(f"bezier  L={level} ({k.num_patches * 4 ** level:6d} sub-patches): {mr:6.2f} Mrays/s  (hit {hit:.2f})")
    for n in (8, 16, 32):
        m = teapot_kernel().tessellate(n)
        mr, hit = throughput(make_scene(kernel=m), args.rays, args.repeats)
        print(f"mesh  {n:2d}x{n:<2d}/patch ({len(m.indices):6d} triangles):    {mr:6.2f} Mrays/s  (hit {hit:.2f})")


if __name__ == "__main__":
    main()
