#!/usr/bin/env python3
"""Path tracing vs bidirectional path tracing at equal time: RMSE against a converged
reference over time, on the 'light facing up' room (the paper's Fig. 8: everything lit only
indirectly) and the glass-sphere caustic (tests/integrator_scenes.py).

For each scene a reference is rendered first (both integrators for --ref-budget CPU seconds
each, combined; cached in --cache); then each integrator renders progressive passes
(1, 2, 4, ... spp, at most 64 per pass) for --budget seconds of CPU time, and after each pass the RMSE of its image against the reference is
recorded. Time is the process CPU time spent in render passes (all threads), so that other
work on a shared machine does not count; wall time is recorded too. The reference's own
noise (its mean per-pixel variance) is subtracted from the squared error.

Writes the RMSE-over-time plot (--plot, default docs/images/integrators_rmse.png), prints a
Markdown table of the RMSE at equal times and the ratio of the times to equal RMSE (from the
final points, MSE ~ 1/t: (MSE t) of path / (MSE t) of bdpt; > 1: BDPT converges faster),
and saves all numbers as JSON (--json).

Usage: python3 bench/bench_integrators.py [--res 64] [--budget 30] [--ref-budget 240]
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



def fig8_up(width, height):
    """The paper's Fig. 8 room itself (hybridgi render fig8-up: analytic spheres, a quaternion
    Julia set, the Spot mesh; the light faces the ceiling), max_depth 6."""
    from hybridgi.scenes import fig8
    sc = fig8("up")
    sc.camera.width, sc.camera.height = width, height
    sc.integrator.max_depth = 6
    return sc


SCENES = {"light_up_room": light_up_room, "caustic": caustic_scene, "fig8_up": fig8_up}
INTEGRATORS = ("path", "bdpt")


def make(name, res, integrator):
    sc = SCENES[name](res, res)
    sc.integrator.type = integrator
    sc.integrator.sampler = "independent"  # i.i.d. samples: the errors use Session.variance()
    return sc


def _render_for(name, res, integrator, cpu_budget, threads, seed):
    s = hg.Session(make(name, res, integrator), seed=seed, threads=threads)
    cpu, n = 0.0, 16
    while cpu < cpu_budget:
        c0 = time.process_time()
        s.render_pass(n)
        cpu += time.process_time() - c0
        n = min(2 * n, 256)
    print(f"  reference {name} {integrator}: {s.spp} spp in {cpu:.0f} CPU s", flush=True)
    return s.image().astype(np.float64), s.variance().astype(np.float64), s.spp


def reference(name, res, cpu_budget, threads, cache: Path):
    """Both integrators for cpu_budget CPU seconds each (seeds unused by the measured runs),
    combined with one weight per integrator, inverse to its image-mean variance: unbiased
    because both estimators are (tests/test_integrators.py), and less noisy than either."""
    path = cache / f"ref_{name}_{res}_{int(cpu_budget)}.npz"
    if path.exists():
        z = np.load(path)
        return z["mean"], z["var"], json.loads(str(z["info"]))
    (pm, pv, pspp), (bm, bv, bspp) = (_render_for(name, res, t, cpu_budget, threads, 987650 + i)
                                       for i, t in enumerate(INTEGRATORS))
    wp = (1 / pv.mean()) / (1 / pv.mean() + 1 / bv.mean())
    mean, var = wp * pm + (1 - wp) * bm, wp ** 2 * pv + (1 - wp) ** 2 * bv
    info = {"path_spp": pspp, "bdpt_spp": bspp, "path_weight": float(wp), "cpu_s_each": cpu_budget,
            "path_vs_bdpt_rms_z": float(np.sqrt(np.mean((pm - bm) ** 2 / (pv + bv + 1e-20))))}
    cache.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, mean=mean, var=var, info=np.array(json.dumps(info)))
    return mean, var, info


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


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=64)
    ap.add_argument("--budget", type=float, default=30.0, help="CPU seconds per integrator and scene")
    ap.add_argument("--ref-budget", type=float, default=240.0, help="CPU seconds per integrator for the reference")
    ap.add_argument("--scenes", default="light_up_room,caustic", help=f"comma-separated, of {', '.join(SCENES)}")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--cache", default="/tmp/hybridgi_bench_cache")
    ap.add_argument("--plot", default=str(ROOT / "docs/images/integrators_rmse.png"))
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    results = {}
    for name in a.scenes.split(","):
        ref, ref_var, info = reference(name, a.res, a.ref_budget, a.threads, Path(a.cache))
        results[name] = {"ref_rmse_noise": float(np.sqrt(np.mean(ref_var))), "ref_mean": float(ref.mean()), "ref": info}
        print(f"  reference {name}: {info}, noise (RMS stderr) {results[name]['ref_rmse_noise']:.3g}", flush=True)
        for integ in INTEGRATORS:
            pts = run(name, a.res, integ, a.budget, ref, ref_var, a.threads, seed=1)
            results[name][integ] = pts
            last = pts[-1]
            print(f"  {name} {integ}: {last['spp']} spp in {last['cpu_s']:.1f} CPU s ({last['wall_s']:.1f} s wall), "
                  f"RMSE {last['rmse']:.4g}", flush=True)
    # ---- table
    rows = [f"{a.res}x{a.res}, CPU time of the render passes ({platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} threads); reference: path + bdpt, {a.ref_budget:.0f} CPU s each.", "",
            "| scene | integrator | spp in budget | RMSE at 2 s | RMSE at 10 s | RMSE at end |",
            "|---|---|---|---|---|---|"]
    for name in a.scenes.split(","):
        r = results[name]
        for integ in INTEGRATORS:
            pts = r[integ]
            rows.append(f"| {name} | {integ} | {pts[-1]['spp']} | {rmse_at(pts, 2):.4g} | {rmse_at(pts, 10):.4g} | "
                        f"{pts[-1]['rmse']:.4g} |")
        # time to equal error, from the final points (MSE falls as 1 / t): (MSE t)_path / (MSE t)_bdpt
        p, b = r["path"][-1], r["bdpt"][-1]
        r["rmse_ratio_at_end"] = p["rmse"] / b["rmse"]
        r["bdpt_speedup"] = (p["rmse"] ** 2 * p["cpu_s"]) / (b["rmse"] ** 2 * b["cpu_s"])
        rows.append(f"| {name} | path / bdpt: RMSE {r['rmse_ratio_at_end']:.2f}x, time to equal RMSE "
                    f"{r['bdpt_speedup']:.2f}x (reference noise {r['ref_rmse_noise']:.2g}) | | | | |")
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
