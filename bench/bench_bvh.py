#!/usr/bin/env python3
"""BVH build benchmark (CPU backend): binned SAH vs PLOC (+ treelet passes), and refit.

For each mesh: median of --repeats builds (after one warm-up) per builder and thread count,
ms and ms per million triangles, and the SAH cost (binned builder's metric: traversal 1,
intersection 1 per block of 4 triangles, relative to the root). Refit: a Session on the mesh,
vertices displaced by a wave, median time of the refit path (bvh_build_ms of the refit).
Not a test; the numbers in docs/benchmarks.md and docs/bvh.md come from here.

Usage: python3 bench/bench_bvh.py [--repeats 5] [--threads 1,2] [--meshes spot,bunny,buddha,torus1m]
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
from hybridgi import _core  # noqa: E402
from hybridgi.io.obj import load_obj  # noqa: E402

from test_bvh import random_soup  # noqa: E402
from test_ploc import boxes_of, torus  # noqa: E402

SHARED = HERE.parent.parent / "shared" / "scenes"  # ../shared next to the repository (override: --shared)


def meshes(names, shared):
    for name in names:
        if name == "spot":
            k = load_obj(HERE.parent / "tests" / "data" / "meshes" / "spot.obj")
            yield name, k.positions, k.indices
        elif name in ("bunny", "buddha"):
            f = {"bunny": shared / "common-3d-test-models" / "data" / "stanford-bunny.obj",
                 "buddha": shared / "stanford-happy-buddha-100k" / "stanford-buddha.obj"}[name]
            if not f.exists():
                print(f"# {name}: {f} not found, skipped")
                continue
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                k = load_obj(f)
            yield name, k.positions, k.indices
        elif name == "soup100k":
            p, i = random_soup(np.random.default_rng(1), 100_000)
            yield name, p, i
        elif name == "torus1m":
            p, i = torus(1000, 500)
            yield name, p, i
        else:
            raise SystemExit(f"unknown mesh {name}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--meshes", default="spot,bunny,buddha,soup100k,torus1m")
    ap.add_argument("--passes", default="3", help="PLOC treelet passes to measure, e.g. 0,1,3")
    ap.add_argument("--shared", default=str(SHARED), help="folder of the shared scenes (bunny, buddha)")
    ap.add_argument("--rays", type=int, default=500_000, help="random rays per closest-hit timing (0: none)")
    a = ap.parse_args()
    threads = [int(t) for t in a.threads.split(",")]
    passes = [int(p) for p in a.passes.split(",")]
    # wall ms: the builder's own clock; CPU ms: process CPU time (all threads), which a busy shared
    # machine inflates less than the wall clock when threads = 1.
    print("| mesh | triangles | builder | threads | median wall ms | wall ms / Mtri | median CPU ms | SAH | SAH / binned |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, pos, idx in meshes(a.meshes.split(","), Path(a.shared)):
        b, c = boxes_of(pos, idx)
        mt = len(idx) / 1e6
        configs = [("binned", 0)] + [("ploc", p) for p in passes]
        binned_sah = None
        for builder, p in configs:
            for t in threads:
                _core.testing.build_bvh(b, c, builder, threads=t, passes=p)  # warm-up
                runs, cpu = [], []
                for _ in range(a.repeats):
                    c0 = time.process_time()
                    runs.append(_core.testing.build_bvh(b, c, builder, threads=t, passes=p))
                    cpu.append(1e3 * (time.process_time() - c0))
                ms = statistics.median(r["build_ms"] for r in runs)
                cpu_ms = statistics.median(cpu)
                sah = runs[0]["sah_cost"]
                if builder == "binned":
                    binned_sah = sah
                label = builder if builder == "binned" else f"ploc ({p} treelet passes)"
                print(f"| {name} | {len(idx)} | {label} | {t} | {ms:.1f} | {ms / mt:.0f} | {cpu_ms:.1f} | {sah:.2f} | "
                      f"{sah / binned_sah:.3f} |", flush=True)
        # Collapse of the binned tree into the wide tree: the host walk (collapse.h) against the
        # device-portable kernels on cpu::Backend (collapse_device.h), one thread, process CPU time
        # of the collapse alone (the "cpu" figure also copies the result out of the workspace).
        r = _core.testing.build_bvh(b, c, "binned")
        for mode in ("host", "cpu"):
            args = (r["nodes"], r["prim_index"], pos, idx)
            _core.testing.collapse_bvh(*args, mode=mode, threads=1)
            runs = [_core.testing.collapse_bvh(*args, mode=mode, threads=1) for _ in range(max(a.repeats, 5))]
            cpu_ms = statistics.median(x["cpu_ms"] for x in runs)
            wall = statistics.median(x["ms"] for x in runs)
            print(f"| {name} | {len(idx)} | collapse ({'host walk' if mode == 'host' else 'device code on the CPU'}) | 1 | "
                  f"{wall:.1f} | {wall / mt:.0f} | {cpu_ms:.1f} | | |", flush=True)
        scene = hg.Scene(hg.Node("root", children=[hg.Node("m", kernel=hg.MeshKernel(pos, idx))]),
                         camera=hg.Camera(width=8, height=8))
        # Tree quality where it counts: closest-hit rays per second through each builder's tree.
        if a.rays:
            from test_bvh import random_rays
            o, d = random_rays(np.random.default_rng(7), a.rays, pos)
            ses = {b: hg.Session(scene, bvh_builder=b, threads=threads[0]) for b in ("binned", "ploc")}
            ts = {b: [] for b in ses}
            for _ in range(a.repeats):  # interleaved, so load changes hit both alike
                for b, s in ses.items():
                    t = time.perf_counter()
                    s.ray_intersect(o, d)
                    ts[b].append(time.perf_counter() - t)
            for b in ses:
                m = statistics.median(ts[b])
                print(f"| {name} | {len(idx)} | closest hit through the {b} tree | {threads[0]} | "
                      f"{1e3 * m:.1f} | {a.rays / m / 1e6:.2f} MRays/s | | | |", flush=True)
        # Refit of a deformed copy, through a Session (the renderer's path).
        for t in threads:
            s = hg.Session(scene, bvh_update="refit", threads=t)
            times = []
            for r in range(a.repeats):
                p = pos.copy()
                p[:, 2] += 0.01 * np.sin(8 * p[:, 0] + r)
                scene.set_vertices("m", p)
                s.ray_test(np.zeros((1, 3)), [[0, 0, 1]])
                assert s.stats["bvh_update"] == "refit"
                times.append(s.stats["bvh_build_ms"])
            ms = statistics.median(times)
            print(f"| {name} | {len(idx)} | refit (BVH2 + wide + blocks) | {t} | {ms:.1f} | {ms / mt:.0f} | | "
                  f"{s.stats['sah_cost']:.2f} | |", flush=True)

if __name__ == "__main__":
    main()
