#!/usr/bin/env python3
"""Benchmark scene for the `sdf` shape kind (issue #6 item 5): one SDF of 8 primitives combined by
smooth union, difference, intersection and rounding (the kinds of programs the core sphere traces).
`make_scene()` is used by bench/bench_shapes.py; run this file alone for the intersection
throughput of random rays towards the object (million rays per second, CPU, median of repeats)."""
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np  # noqa: E402

import hybridgi as hg  # noqa: E402
from hybridgi._core import testing  # noqa: E402
from hybridgi import sdf  # noqa: E402


def make_program() -> "sdf.Sdf":
    body = sdf.smooth_union(sdf.sphere(0.45), sdf.box([0.3, 0.3, 0.3]).rotate([1, 1, 0], 30).translate([0.5, 0, 0]),
                            sdf.capsule([-0.6, -0.3, 0], [-0.2, 0.5, 0.2], 0.15), k=0.2)
    holes = sdf.cylinder([0, 0, -1], [0, 0, 1], 0.18) | sdf.cylinder([-1, 0, 0], [1, 0, 0], 0.12)
    ring = sdf.torus(0.55, 0.06).rotate([1, 0, 0], 70)
    return ((body - holes) & sdf.round_box([0.9, 0.6, 0.6], 0.1)).round(0.02) | ring


def make_scene() -> hg.Scene:
    root = hg.Node("root")
    root.add_child(hg.Node("sdf", kernel=sdf.SdfKernel(make_program()), material=hg.Material("m", reflectance=0.6)))
    cam = hg.Camera.look_at([0, 0.5, 3.0], [0, 0, 0], [0, 1, 0], fov=40, width=256, height=256)
    return hg.Scene(root, camera=cam, name="bench-sdf")


def throughput(scene: hg.Scene, n: int = 200_000, repeats: int = 5, seed: int = 0) -> dict:
    """Closest-hit queries of n rays from a sphere of 3 bounding radii towards random points of
    the scene's box: million rays per second (median of `repeats`), and the hit fraction."""
    s = hg.Session(scene)
    nodes, _ = testing.bvh_arrays(s._core)
    lo, hi = nodes[0, 0:3].astype(float), nodes[0, 4:7].astype(float)
    c, r = 0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo)
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 3))
    o = (c + 3 * r * u / np.linalg.norm(u, axis=1, keepdims=True)).astype(np.float32)
    d = (lo + rng.random((n, 3)) * (hi - lo) - o).astype(np.float32)
    tmax = np.full(n, np.inf, np.float32)
    times = []
    for _ in range(repeats + 1):  # the first run warms up
        t0 = time.perf_counter()
        t = s._core.intersect(o, d, tmax)[0]
        times.append(time.perf_counter() - t0)
    dt = float(np.median(times[1:]))
    return {"mrays_per_s": n / dt / 1e6, "hit_fraction": float(np.isfinite(t).mean()), "rays": n,
            "seconds": dt}


if __name__ == "__main__":
    print(make_scene().name, throughput(make_scene(), n=int(sys.argv[1]) if len(sys.argv) > 1 else 200_000))
