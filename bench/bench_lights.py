#!/usr/bin/env python3
"""Direct-lighting modes on a scene with many lights (paper §3.1.4): RMSE against a
converged reference at equal render time for `one` with uniform light selection (the
paper's), `one` with power-proportional selection, and `all` (one shadow ray per light).

Scene: a closed 4 x 2.5 x 4 room (white diffuse walls, two boxes) lit by --area small
square area lights on the ceiling and the upper walls and --point point lights, both with
powers spread log-uniformly over two decades (seeded), 96x72 pixels, path max_depth 3.

Method: time is process CPU time (all threads; time.process_time), so that other work on a
shared machine does not change how much rendering a run gets; --seconds is per thread. The
reference is `one` with power selection at --ref-seconds (the mode does not matter for the
expectation; its own noise is subtracted from every MSE: MSE = mean((x - ref)^2) -
mean(var(ref))). Each mode renders 1-spp passes until the budget is spent, and its MSE is
scaled by (CPU time used / budget), exact for Monte Carlo noise, to the same time for all.
R = --repeats runs per mode with distinct seeds, interleaved (one of each mode per round);
the median is reported. Efficiency = 1 / (MSE x time), relative to `one` uniform.

Usage: python3 bench/bench_lights.py [--seconds 4] [--repeats 5] [--ref-seconds 240] [--out FILE]
"""
import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy: no spinning BLAS threads

import numpy as np

import hybridgi as hg
from hybridgi.scene import shapes

MODES = [("one", "uniform"), ("one", "power"), ("all", "uniform")]


def _quad(center, normal_axis, sign, half, name, material=None, emitter=None):
    """A rectangle of half-size `half` at `center`, facing sign * axis."""
    m = np.eye(4)
    n = np.zeros(3)
    n[normal_axis] = sign
    # rectangle(): normal +z. Build a frame with z = n.
    z = n
    x = np.array([1.0, 0, 0]) if normal_axis != 0 else np.array([0, 0, 1.0])
    y = np.cross(z, x)
    m[:3, 0], m[:3, 1], m[:3, 2] = x * half[0], y * half[1], z
    m[:3, 3] = center
    return hg.Node(name, kernel=shapes.rectangle(), transform=m, material=material, emitter=emitter)


def many_lights_scene(n_area, n_point, seed=7, width=96, height=72):
    rng = np.random.default_rng(seed)
    W, H, D = 2.0, 2.5, 2.0  # half-width x, height y, half-depth z
    white = hg.Material("white", reflectance=0.7)
    root = hg.Node("room")
    root.add_child(_quad([0, 0, 0], 1, 1, (W, D), "floor", white))
    root.add_child(_quad([0, H, 0], 1, -1, (W, D), "ceiling", white))
    root.add_child(_quad([-W, H / 2, 0], 0, 1, (D, H / 2), "left", hg.Material("red", reflectance=(0.6, 0.2, 0.2))))
    root.add_child(_quad([W, H / 2, 0], 0, -1, (D, H / 2), "right", hg.Material("green", reflectance=(0.2, 0.6, 0.2))))
    root.add_child(_quad([0, H / 2, -D], 2, 1, (W, H / 2), "back", white))
    root.add_child(_quad([0, H / 2, D], 2, -1, (W, H / 2), "front", white))
    for i, (c, s) in enumerate([([-0.6, 0.5, -0.5], 0.5), ([0.8, 0.35, 0.4], 0.35)]):
        m = np.diag([s, s, s, 1.0])
        m[:3, 3] = c
        root.add_child(hg.Node(f"box{i}", kernel=shapes.cube(), transform=m, material=hg.Material(f"b{i}", reflectance=0.5)))
    # Lights: powers log-uniform over two decades; area lights are small squares just inside
    # the ceiling or the upper walls, facing into the room.
    for i in range(n_area):
        L = 10 ** rng.uniform(0.5, 2.5)  # radiance
        col = rng.uniform(0.6, 1.0, 3)
        half = (0.04, 0.04)
        where = rng.integers(0, 3)  # ceiling, left wall, back wall
        if where == 0:
            p, axis, sign = [rng.uniform(-W + 0.2, W - 0.2), H - 1e-3, rng.uniform(-D + 0.2, D - 0.2)], 1, -1
        elif where == 1:
            p, axis, sign = [-W + 1e-3, rng.uniform(1.6, H - 0.2), rng.uniform(-1.6, 1.6)], 0, 1
        else:
            p, axis, sign = [rng.uniform(-1.6, 1.6), rng.uniform(1.6, H - 0.2), -D + 1e-3], 2, 1
        node = _quad(p, axis, sign, half, f"a{i}", emitter=hg.AreaEmitter(radiance=tuple(L * col)))
        node.material = hg.Material("lamp", reflectance=0.0)
        root.add_child(node)
    for i in range(n_point):
        I = 10 ** rng.uniform(-1.5, 0.5)
        p = np.eye(4)
        p[:3, 3] = [rng.uniform(-W + 0.3, W - 0.3), rng.uniform(1.2, H - 0.3), rng.uniform(-D + 0.3, D - 0.3)]
        root.add_child(hg.Node(f"p{i}", kernel=hg.PointLightKernel(tuple(I * rng.uniform(0.6, 1.0, 3))), transform=p))
    cam = hg.Camera.look_at([0, 1.4, D - 0.05], [0, 1.0, -D], [0, 1, 0], fov=70, width=width, height=height)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=3))


def run(scene, direct, selection, seed, cpu_seconds):
    """1-spp passes until `cpu_seconds` of process CPU time (all threads) are spent."""
    scene.integrator.direct = direct
    s = hg.Session(scene, seed=seed, light_selection=selection)
    s.render_pass(1)  # warm-up pass (also builds the BVH); not counted
    s.reset()
    c0 = time.process_time()
    while time.process_time() - c0 < cpu_seconds or s.spp < 2:
        st = s.render_pass(1)
    return s.image(), st, time.process_time() - c0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--area", type=int, default=96)
    ap.add_argument("--point", type=int, default=64)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ref-seconds", type=float, default=240.0)
    ap.add_argument("--out")
    args = ap.parse_args()
    scene = many_lights_scene(args.area, args.point)
    n_lights = args.area + args.point

    t0 = time.time()
    from hybridgi import _core
    threads = _core.default_threads()
    scene.integrator.direct = "one"
    scene.integrator.sampler = "independent"  # i.i.d. samples: the noise is Session.variance()
    ref = hg.Session(scene, seed=99991, light_selection="power")
    c0 = time.process_time()
    while time.process_time() - c0 < args.ref_seconds * threads:
        ref.render_pass(16)
    ref_img, ref_var = ref.image().astype(np.float64), ref.variance().astype(np.float64)
    ref_noise = float(ref_var.mean())
    print(f"reference: {ref.spp} spp in {time.process_time() - c0:.0f} CPU s, mean {ref_img.mean():.4f}, "
          f"noise (mean per-pixel variance) {ref_noise:.3g}", flush=True)

    budget = args.seconds * threads  # CPU seconds: load on the shared machine does not change the work done
    res = {m: [] for m in MODES}
    for r in range(args.repeats):
        for direct, sel in MODES:
            img, st, cpu = run(scene, direct, sel, seed=1000 * r + MODES.index((direct, sel)), cpu_seconds=budget)
            # MSE of a Monte Carlo estimate falls as 1/time: scale to exactly the budget.
            mse = (float(((img - ref_img) ** 2).mean()) - ref_noise) * cpu / budget
            res[(direct, sel)].append(dict(mse=mse, spp=st["spp"] * budget / cpu, time=budget, mrays=st["rays"] / cpu / 1e6))
            print(f"  round {r}: {direct:3s} {sel:7s} {st['spp']:5d} spp in {cpu:.2f} CPU s "
                  f"(wall {st['time_s']:.2f} s), {st['rays'] / cpu / 1e6:.2f} MRays per CPU s, "
                  f"RMSE at the budget {np.sqrt(max(mse, 0)):.5f}", flush=True)

    base = statistics.median(x["mse"] * x["time"] for x in res[MODES[0]])
    rows = []
    for m in MODES:
        runs = res[m]
        mse = statistics.median(x["mse"] for x in runs)
        eff = base / statistics.median(x["mse"] * x["time"] for x in runs)
        rows.append(f"| `{m[0]}` {m[1]} | {statistics.median(x['spp'] for x in runs):.0f} | "
                    f"{statistics.median(x['mrays'] for x in runs):.2f} | {np.sqrt(max(mse, 0)):.5f} | "
                    f"{min(np.sqrt(max(x['mse'], 0)) for x in runs):.5f}-{max(np.sqrt(max(x['mse'], 0)) for x in runs):.5f} | "
                    f"{eff:.2f} |")
    table = "\n".join([
        f"{n_lights} lights ({args.area} area, {args.point} point), 96x72, path max_depth 3, "
        f"{args.seconds:g} s x {threads} threads = {budget:g} CPU s per run, median of {args.repeats} "
        f"({time.strftime('%Y-%m-%d')}); reference {ref.spp} spp (`one` power, {args.ref_seconds * threads:g} CPU s):",
        "",
        "| mode | spp in the time | MRays per CPU s | RMSE (median) | RMSE (range) | efficiency vs `one` uniform |",
        "|---|---|---|---|---|---|",
        *rows])
    print()
    print(table)
    print(f"(total {time.time() - t0:.0f} s)")
    if args.out:
        with open(args.out, "w") as f:
            f.write(table + "\n")


if __name__ == "__main__":
    main()
