#!/usr/bin/env python3
"""The Cornell box with analytic rectangle walls vs the same walls as 2-triangle meshes.

Measures what the analytic-shape regression (docs/benchmarks.md) is about, on the CPU:
  * render: path tracing at --width x --height, --spp, max_depth 10, Russian roulette only
    (Mitsuba's termination), MRays/s as the renderer reports it;
  * closest: closest-hit queries from random points inside the box in uniform directions;
  * shadow: any-hit queries from random points inside the box to random points on the light
    (the next-event rays of the path tracer).
Variants are interleaved (A B A B ...) and the median of --repeats is printed, since the
machine is shared. --cpu-time: one thread (OMP_NUM_THREADS=1) and rates from the process's CPU
time instead of the wall clock, which is steadier when other jobs share the cores. Not a test.

    PYTHONPATH=src python3 bench/bench_cbox_walls.py [--repeats 5] [--spp 16] [--rays 1000000] [--cpu-time]
"""
import argparse
import os
import statistics
import sys
import time

if "--cpu-time" in sys.argv:  # before the core loads OpenMP
    os.environ["OMP_NUM_THREADS"] = "1"

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

import hybridgi as hg

QUAD = hg.MeshKernel(np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32),
                     np.array([[0, 1, 2], [0, 2, 3]], np.int32))


def scene(walls, width, height):
    s = hg.cornell_box()
    if walls == "mesh":
        for n in s.nodes():
            if getattr(n.kernel, "type_name", None) == "rectangle":
                n.kernel = QUAD
    s.camera.width, s.camera.height = width, height
    s.integrator.max_depth = 10
    s.integrator.absorption = False
    return s


def rays(n):
    rng = np.random.default_rng(3)
    o = rng.uniform(-0.98, 0.98, (n, 3))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # Shadow rays: to a point on the light (0.46 x 0.38 at y = 0.99), stopping just short of it.
    lp = np.stack([rng.uniform(-0.23, 0.23, n), np.full(n, 0.99), 0.01 + rng.uniform(-0.19, 0.19, n)], 1)
    sd = lp - o
    dist = np.linalg.norm(sd, axis=1)
    sd /= dist[:, None]
    f = np.float32
    return o.astype(f), d.astype(f), sd.astype(f), (dist * (1 - 1e-3)).astype(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--width", type=int, default=400)
    ap.add_argument("--height", type=int, default=300)
    ap.add_argument("--rays", type=int, default=1_000_000)
    ap.add_argument("--walls", default="analytic,mesh")
    ap.add_argument("--cpu-time", action="store_true")
    a = ap.parse_args()
    clock = time.process_time if a.cpu_time else time.perf_counter
    variants = a.walls.split(",")
    o, d, sd, sdist = rays(a.rays)
    inf = np.full(a.rays, np.inf, np.float32)
    res = {v: {"render": [], "closest": [], "shadow": []} for v in variants}
    sessions = {}
    for v in variants:
        s = hg.Session(scene(v, a.width, a.height), seed=0)
        s.render_pass(spp=1)  # warm-up
        sessions[v] = s
    for i in range(a.repeats):
        for v in variants:
            s = hg.Session(scene(v, a.width, a.height), seed=i + 1)
            t0 = clock()
            st = s.render_pass(spp=a.spp)
            dt = clock() - t0
            res[v]["render"].append(st["rays"] / dt / 1e6 if a.cpu_time else s.stats["mrays_per_s"])
            core = sessions[v]._core
            t0 = clock()
            core.intersect(o, d, inf)
            res[v]["closest"].append(a.rays / (clock() - t0) / 1e6)
            t0 = clock()
            core.occluded(o, sd, sdist)
            res[v]["shadow"].append(a.rays / (clock() - t0) / 1e6)
    how = "1 thread, CPU time" if a.cpu_time else f"{os.cpu_count()} threads, wall clock"
    print(f"cbox {a.width}x{a.height}, {a.spp} spp, rr only; {a.rays} query rays; median of {a.repeats}; {how}")
    print(f"{'walls':10s} {'render MRays/s':>15s} {'closest Mrays/s':>16s} {'shadow Mrays/s':>15s}")
    for v in variants:
        r = res[v]
        print(f"{v:10s} {statistics.median(r['render']):15.2f} {statistics.median(r['closest']):16.2f} "
              f"{statistics.median(r['shadow']):15.2f}   (render runs {[round(x, 2) for x in r['render']]})")


if __name__ == "__main__":
    main()
