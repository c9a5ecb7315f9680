#!/usr/bin/env python3
"""Intersection throughput per shape kind on the CPU (issue #6 benchmark).

For each kind, a scene of instances of that kind (built here for the analytic kinds, or by
`make_scene()` in bench/shapes/<kind>.py for the others) is hit by N random rays aimed at
its bounding box; closest-hit queries go through the same BVH traversal the renderer uses
(Renderer.intersect, all threads). Reports million closest-hit queries per second (median of
--repeats runs) and the fraction of rays that hit. A triangle-mesh scene of similar extent is
the baseline.

    PYTHONPATH=src python3 bench/bench_shapes.py [--rays 1000000] [--repeats 5]
"""
import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

import hybridgi as hg
from hybridgi._core import testing
from hybridgi.scene.analytic.cylinder import CylinderKernel
from hybridgi.scene.analytic.disk import DiskKernel
from hybridgi.scene.analytic.rectangle import RectangleKernel
from hybridgi.scene.analytic.sphere import SphereKernel


def _grid_scene(make_kernel, n=10):
    """n^3 instances on a jittered grid in [-5, 5]^3, random orientation and size."""
    rng = np.random.default_rng(1)
    root = hg.Node("root")
    mat = hg.Material("m", reflectance=0.5)
    k = make_kernel()
    for i in range(n ** 3):
        c = (np.array(np.unravel_index(i, (n, n, n))) + 0.5) / n * 10 - 5 + rng.uniform(-0.2, 0.2, 3)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        m = np.eye(4)
        m[:3, :3] = q * rng.uniform(0.15, 0.35)
        m[:3, 3] = c
        root.add_child(hg.Node(f"s{i}", k, m, mat))
    return hg.Scene(root, hg.Camera(width=8, height=8))


def _mesh_sphere(res=24):
    th, ph = np.meshgrid(np.linspace(0, np.pi, res + 1), np.linspace(0, 2 * np.pi, 2 * res + 1), indexing="ij")
    p = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(-1, 3)
    w = 2 * res + 1
    idx = []
    for i in range(res):
        for j in range(2 * res):
            a, b, c, d = i * w + j, i * w + j + 1, (i + 1) * w + j, (i + 1) * w + j + 1
            idx += [[a, c, b], [b, c, d]]
    return hg.MeshKernel(p, idx)


BUILTIN = {
    "sphere": lambda: _grid_scene(SphereKernel),
    "disk": lambda: _grid_scene(DiskKernel),
    "rectangle": lambda: _grid_scene(RectangleKernel),
    "cylinder": lambda: _grid_scene(CylinderKernel),
    "triangles (sphere mesh, 2304 tris each)": lambda: _grid_scene(_mesh_sphere),
}


def plugin_scenes():
    out = {}
    here = Path(__file__).parent / "shapes"
    sys.path.insert(0, str(here))  # for their shared helpers (shapes/_rays.py)
    for f in sorted(here.glob("[!_]*.py")):
        spec = importlib.util.spec_from_file_location(f"bench_shapes_{f.stem}", f)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        out[f.stem] = mod.make_scene
    return out


def measure(scene, n_rays, repeats):
    s = hg.Session(scene)
    nodes, _ = testing.bvh_arrays(s._core)
    lo, hi = nodes[0, 0:3].astype(np.float64), nodes[0, 4:7].astype(np.float64)
    rng = np.random.default_rng(2)
    c, ext = (lo + hi) / 2, (hi - lo) / 2
    target = c + rng.uniform(-1, 1, (n_rays, 3)) * ext
    d = rng.normal(size=(n_rays, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = (target - d * 2 * np.linalg.norm(ext)).astype(np.float32)
    d = d.astype(np.float32)
    tmax = np.full(n_rays, np.inf, np.float32)
    times, hit = [], 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        t, prim, *_ = s._core.intersect(o, d, tmax)
        times.append(time.perf_counter() - t0)
        hit = float(np.isfinite(t).mean())
    return n_rays / np.median(times) / 1e6, hit, s.stats.get("bvh_build_ms", 0.0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rays", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", action="append")
    args = ap.parse_args()
    cases = {**BUILTIN, **plugin_scenes()}
    print(f"{'kind':42s} {'Mray/s':>8s} {'hit':>6s} {'BVH ms':>8s}")
    for name, make in cases.items():
        if args.only and not any(o in name for o in args.only):
            continue
        mrays, hit, build = measure(make(), args.rays, args.repeats)
        print(f"{name:42s} {mrays:8.2f} {hit:6.2f} {build:8.1f}", flush=True)


if __name__ == "__main__":
    main()
