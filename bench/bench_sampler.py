#!/usr/bin/env python3
"""independent (PCG32) vs sobol (Owen-scrambled Sobol) sample generators: noise per sample, cost per
sample, and efficiency = 1 / (variance x CPU time).

Randomised QMC error is not the per-sample variance, so each configuration renders --seeds
independent images (distinct seeds = independent scrambles) and the variance of a render is the
per-pixel variance across them, averaged over the image. Time is process CPU time on one thread
(OMP_NUM_THREADS=1), steady on a shared machine. Renders of the two samplers are interleaved.
Not a test.

    PYTHONPATH=src python3 bench/bench_sampler.py [--seeds 8] [--spp 4 16 64] [--out FILE.md]
"""
import argparse
import os
import sys
import time
import warnings

os.environ["OMP_NUM_THREADS"] = "1"  # before the core loads OpenMP
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

import hybridgi as hg

warnings.simplefilter("ignore", hg.SceneWarning)  # bunny_buddha's OBJ names a missing MTL

HERE = os.path.dirname(os.path.abspath(__file__))


def scene(name, sampler, depth, size):
    if name == "cbox":
        s = hg.cornell_box()
    else:
        s = hg.load_file(os.path.join(HERE, "scenes", "bunny_buddha.json"))
    s.camera.width, s.camera.height = size
    s.integrator.max_depth = depth
    s.integrator.absorption = False  # Mitsuba's termination: Russian roulette only
    s.integrator.sampler = sampler
    return s


def run(name, depth, spp, seeds, size):
    res = {k: {"imgs": [], "cpu": 0.0} for k in ("independent", "sobol")}
    for seed in range(seeds):
        for k in res:  # interleaved
            ses = hg.Session(scene(name, k, depth, size), seed=seed)
            ses.render_pass(1)  # BVH build and first-pass setup outside the clock
            ses.reset()
            t = time.process_time()
            ses.render_pass(spp)
            res[k]["cpu"] += time.process_time() - t
            res[k]["imgs"].append(ses.image().astype(np.float64))
    out = {}
    for k, r in res.items():
        a = np.array(r["imgs"])
        var = a.var(axis=0, ddof=1).mean()
        cpu = r["cpu"] / seeds
        out[k] = (var, cpu, 1.0 / (var * cpu))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--spp", type=int, nargs="+", default=[4, 16, 64])
    ap.add_argument("--scenes", nargs="+", default=["cbox", "bunny_buddha"])
    ap.add_argument("--depths", type=int, nargs="+", default=[2, 10])
    ap.add_argument("--size", type=int, nargs=2, default=[200, 150])
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    rows = ["| scene | max_depth | spp | variance ratio (sobol / independent) | CPU time ratio | efficiency ratio |",
            "|---|---|---|---|---|---|"]
    for name in a.scenes:
        for depth in a.depths:
            for spp in a.spp:
                r = run(name, depth, spp, a.seeds, tuple(a.size))
                vi, ti, ei = r["independent"]
                vs, ts, es = r["sobol"]
                rows.append(f"| {name} | {depth} | {spp} | {vs / vi:.3f} | {ts / ti:.3f} | **{es / ei:.2f}** |")
                print(rows[-1], flush=True)
    text = "\n".join(rows)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    sys.exit(main())
