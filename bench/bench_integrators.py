#!/usr/bin/env python3
"""Path tracing vs bidirectional path tracing at equal time: RMSE against a converged
reference over time, on the 'light facing up' room (the paper's Fig. 8: everything lit only
indirectly) and the glass-sphere caustic (tests/integrator_scenes.py).

For each scene a reference is rendered first (BDPT, --ref-spp samples per pixel, cached in
--cache); then each integrator renders progressive passes (1, 1, 2, 4, ... spp) for --budget
seconds of CPU time, and after each pass the RMSE of its image against the reference is
recorded. Time is the process CPU time spent in render passes (all threads), so that other
work on a shared machine does not count; wall time is recorded too. The reference's own
noise (its mean per-pixel variance) is subtracted from the squared error.

Writes the RMSE-over-time plot (--plot, default docs/images/integrators_rmse.png), prints a
Markdown table of the RMSE at equal times and of the time each integrator needs to reach
the same RMSE, and saves all numbers as JSON (--json).

Usage: python3 bench/bench_integrators.py [--res 128] [--budget 60] [--ref-spp 4096]
       [--scenes light_up_room,caustic] [--threads N]
Needs matplotlib (pip install "hybridgi[bench]").
"""
import argparse
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
import sys  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))
import hybridgi as hg  # noqa: E402
from integrator_scenes import caustic_scene, light_up_room  # noqa: E402

SCENES = {"light_up_room": light_up_room, "caustic": caustic_scene}
INTEGRATORS = ("path", "bdpt")


def make(name, res, integrator):
    sc = SCENES[name](res, res)
    sc.integrator.type = integrator
    return sc


def reference(name, res, spp, threads, cache: Path):
    path = cache / f"ref_{name}_{res}_{spp}.npz"
    if path.exists():
        z = np.load(path)
        return z["mean"], z["var"]
    s = hg.Session(make(name, res, "bdpt"), seed=987654, threads=threads)
    t0 = time.perf_counter()
    done = 0
    while done < spp:
        n = min(64, spp - done)
        s.render_pass(n)
        done += n
        print(f"  reference {name}: {done}/{spp} spp, {time.perf_counter() - t0:.0f} s", end="\r", flush=True)
    print()
    mean, var = s.image().astype(np.float64), s.variance().astype(np.float64)
    cache.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, mean=mean, var=var)
    return mean, var


def run(name, res, integrator, budget, ref, ref_var, threads, seed):
    s = hg.Session(make(name, res, integrator), seed=seed, threads=threads)
    s.render_pass(1)
    s.reset()  # warm-up outside the clock
    cpu = wall = 0.0
    pts, n, spp = [], 1, 0
    while cpu < budget:
        c0, w0 = time.process_time(), time.perf_counter()
        s.render_pass(n)
        cpu += time.process_time() - c0
        wall += time.perf_counter() - w0
        spp += n
        err2 = float(np.mean((s.image() - ref) ** 2) - np.mean(ref_var))
        pts.append({"spp": spp, "cpu_s": cpu, "wall_s": wall, "rmse": float(np.sqrt(max(err2, 0.0)))})
        n = min(2 * n, 64)
    return pts


def rmse_at(pts, t):
    """RMSE at CPU time t, interpolated in log-log between passes."""
    ts = np.array([p["cpu_s"] for p in pts])
    es = np.array([p["rmse"] for p in pts])
    if t < ts[0] or t > ts[-1]:
        return float("nan")
    return float(np.exp(np.interp(np.log(t), np.log(ts), np.log(es))))


def time_to(pts, e):
    """CPU time at which the RMSE first falls to e (log-log interpolation)."""
    ts = np.array([p["cpu_s"] for p in pts])
    es = np.array([p["rmse"] for p in pts])
    i = np.nonzero(es <= e)[0]
    if len(i) == 0:
        return float("nan")
    i = i[0]
    if i == 0:
        return float(ts[0])
    f = (np.log(e) - np.log(es[i - 1])) / (np.log(es[i]) - np.log(es[i - 1]))
    return float(np.exp(np.log(ts[i - 1]) + f * (np.log(ts[i]) - np.log(ts[i - 1]))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--budget", type=float, default=60.0, help="CPU seconds per integrator and scene")
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--cache", default="/tmp/hybridgi_bench_cache")
    ap.add_argument("--plot", default=str(ROOT / "docs/images/integrators_rmse.png"))
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    results = {}
    for name in a.scenes.split(","):
        ref, ref_var = reference(name, a.res, a.ref_spp, a.threads, Path(a.cache))
        results[name] = {"ref_rmse_noise": float(np.sqrt(np.mean(ref_var))), "ref_mean": float(ref.mean())}
        for integ in INTEGRATORS:
            pts = run(name, a.res, integ, a.budget, ref, ref_var, a.threads, seed=1)
            results[name][integ] = pts
            last = pts[-1]
            print(f"  {name} {integ}: {last['spp']} spp in {last['cpu_s']:.1f} CPU s ({last['wall_s']:.1f} s wall), "
                  f"RMSE {last['rmse']:.4g}", flush=True)
    # ---- table
    rows = [f"{a.res}x{a.res}, CPU time of the render passes ({platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} threads); reference: BDPT {a.ref_spp} spp.", "",
            "| scene | integrator | spp in budget | RMSE at 5 s | RMSE at 20 s | RMSE at end | "
            "CPU s to reach path's final RMSE |", "|---|---|---|---|---|---|---|"]
    for name in a.scenes.split(","):
        r = results[name]
        target = r["path"][-1]["rmse"]
        for integ in INTEGRATORS:
            pts = r[integ]
            rows.append(f"| {name} | {integ} | {pts[-1]['spp']} | {rmse_at(pts, 5):.4g} | {rmse_at(pts, 20):.4g} | "
                        f"{pts[-1]['rmse']:.4g} | {time_to(pts, target):.1f} |")
        r["speedup_to_path_final_rmse"] = r["path"][-1]["cpu_s"] / time_to(r["bdpt"], target)
        rows.append(f"| {name} | BDPT time advantage at path's final RMSE | | | | | "
                    f"{r['speedup_to_path_final_rmse']:.1f}x |")
    print("\n" + "\n".join(rows))
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=1))
    # ---- plot
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = a.scenes.split(",")
    fig, axes = plt.subplots(1, len(names), figsize=(5.2 * len(names), 4.0), squeeze=False)
    for ax, name in zip(axes[0], names):
        for integ, style in zip(INTEGRATORS, ("o-", "s-")):
            pts = results[name][integ]
            ax.loglog([p["cpu_s"] for p in pts], [p["rmse"] for p in pts], style, ms=3,
                      label="path tracing" if integ == "path" else "bidirectional")
        t = np.array([results[name]["path"][0]["cpu_s"], a.budget])
        e0 = results[name]["path"][0]["rmse"] * np.sqrt(results[name]["path"][0]["cpu_s"])
        ax.loglog(t, e0 / np.sqrt(t), ":", color="grey", lw=1, label=r"$\propto t^{-1/2}$")
        ax.set_title(name.replace("_", " "))
        ax.set_xlabel("CPU time of the render passes [s]")
        ax.set_ylabel("RMSE vs reference")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    Path(a.plot).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.plot, dpi=110)
    print(f"plot: {a.plot}")


if __name__ == "__main__":
    main()
