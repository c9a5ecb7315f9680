#!/usr/bin/env python3
"""Traversal benchmark on the CPU: the wide BVH8 traversal (bvh/traverse.h, AVX slab tests) vs the
compressed wide BVH traversal (bvh/cwbvh_traverse.h, Ylitie et al. 2017; written for GPUs, scalar
on the CPU). Same tree (binned SAH), same rays, one thread, process CPU time, median of --repeats.

Rays: `random` (origins around the mesh box aimed inside it, a quarter in random directions:
incoherent, as tests/test_bvh.py), closest hit (Session.ray_intersect) and any hit over (0, inf)
(Session.ray_test); `shadow` are any-hit segments between two random points in the box.
Not a test; the numbers in docs/bvh.md come from here. The GPU comparison is scripts/gpu_check.sh.

Usage: python3 bench/bench_traversal.py [--repeats 5] [--rays 200000] [--meshes spot,soup100k,torus1m]
"""
import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
if any((HERE.parent / "src" / "hybridgi").glob("_core*")):  # a dev build linked into the source tree
    sys.path.insert(0, str(HERE.parent / "src"))

import hybridgi as hg  # noqa: E402

from bench_bvh import meshes  # noqa: E402
from conftest import mesh_scene  # noqa: E402
from test_bvh import random_rays  # noqa: E402


def cpu_time(fn, repeats):
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        ts.append(time.process_time() - t0)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rays", type=int, default=200_000)
    ap.add_argument("--meshes", default="spot,soup100k,torus1m")
    ap.add_argument("--shared", default=str(HERE.parent.parent / "shared" / "scenes"))
    a = ap.parse_args()
    rng = np.random.default_rng(1)
    print("| mesh | triangles | query | wide Mrays/s | cwbvh Mrays/s | cwbvh / wide |")
    print("|---|---|---|---|---|---|")
    for name, pos, idx in meshes(a.meshes.split(","), Path(a.shared)):
        o, d = random_rays(rng, a.rays, pos)
        lo, hi = pos.min(0), pos.max(0)
        p0 = rng.uniform(lo, hi, (a.rays, 3)).astype(np.float32)
        p1 = rng.uniform(lo, hi, (a.rays, 3)).astype(np.float32)
        sd = p1 - p0
        sl = np.linalg.norm(sd, axis=1)
        sd = (sd / sl[:, None]).astype(np.float32)
        sl = sl.astype(np.float32)
        rates = {}
        for tr in ("wide", "cwbvh"):
            s = hg.Session(mesh_scene(pos, idx), threads=1, bvh_builder="binned", bvh_traversal=tr)
            assert s.stats["bvh_traversal"] == tr
            rates[tr, "closest"] = a.rays / cpu_time(lambda: s.ray_intersect(o, d), a.repeats) / 1e6
            rates[tr, "any"] = a.rays / cpu_time(lambda: s.ray_test(o, d), a.repeats) / 1e6
            rates[tr, "shadow"] = a.rays / cpu_time(lambda: s.ray_test(p0, sd, sl), a.repeats) / 1e6
        for q, label in (("closest", "closest hit"), ("any", "any hit (0, inf)"), ("shadow", "any hit, segments")):
            w, c = rates["wide", q], rates["cwbvh", q]
            print(f"| {name} | {len(idx)} | {label} | {w:.2f} | {c:.2f} | {c / w:.2f} |", flush=True)


if __name__ == "__main__":
    main()
