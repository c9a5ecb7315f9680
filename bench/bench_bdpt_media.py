#!/usr/bin/env python3
"""BDPT vs volpath at equal time on smoke in a closed room lit from outside the view (issue #17,
"BDPT with media": the case where the bidirectional configuration should pay off).

The scene: a closed 4 m room filled with homogeneous smoke (the camera's medium), lit only by a
small area light that faces up inside an open-topped chimney in a corner: the camera does not see
the light, only the lit smoke column above the chimney, the ceiling patch it lights and what the
smoke and the walls scatter from them. Next-event estimation from most smoke points
is blocked by the chimney's walls, while light subpaths leave through its opening.

A reference is rendered first (volpath and bdpt for --ref-budget CPU seconds each, combined by
inverse mean variance; cached in --cache). Then, --repeats times, each integrator renders
progressive passes for --budget seconds of process CPU time (all threads, so other work on a
shared machine does not count) and the RMSE of its image against the reference is recorded (the
reference's own noise, its per-pixel variance, subtracted from the squared error). Prints the
medians, the ratio of RMSEs at equal time and the efficiency ratio (MSE t) volpath / (MSE t) bdpt
(> 1: BDPT converges faster), and saves the numbers as JSON (--json).

Usage: python3 bench/bench_bdpt_media.py [--res 48] [--budget 20] [--ref-budget 300] [--repeats 3]
       [--threads 2] [--medium homogeneous|grid]
"""
import argparse
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import hybridgi as hg  # noqa: E402
from hybridgi.scene import shapes  # noqa: E402
from hybridgi.scene.media import Medium  # noqa: E402
from hybridgi.scene.phases import Phase  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _quad(name, m, mat, emitter=None):
    return hg.Node(name, kernel=shapes.rectangle(), transform=m, material=mat, emitter=emitter)


def _rt(t, r=None, s=(1.0, 1.0, 1.0)):
    """to_world = translate(t) rotate(r: (axis, degrees)) scale(s)."""
    from hybridgi.math.transform import rotate, scale, translate
    m = translate(t)
    if r is not None:
        m = m @ rotate(r[0], r[1])
    return m @ scale(s)


def smoke_room(res=48, medium="homogeneous", max_depth=8):
    wall = hg.Material("wall", reflectance=0.7)
    root = hg.Node("root")
    # the room [-2, 2]^3, every wall facing in
    root.add_child(_quad("floor", _rt([0, -2, 0], ([1, 0, 0], -90), (2, 2, 1)), wall))
    root.add_child(_quad("ceiling", _rt([0, 2, 0], ([1, 0, 0], 90), (2, 2, 1)), wall))
    root.add_child(_quad("back", _rt([0, 0, -2], None, (2, 2, 1)), wall))
    root.add_child(_quad("front", _rt([0, 0, 2], ([0, 1, 0], 180), (2, 2, 1)), wall))
    root.add_child(_quad("left", _rt([-2, 0, 0], ([0, 1, 0], 90), (2, 2, 1)), wall))
    root.add_child(_quad("right", _rt([2, 0, 0], ([0, 1, 0], -90), (2, 2, 1)), wall))
    # a 0.2 m light facing up on the floor of the back-left corner, in a 0.8 m chimney (two-sided walls)
    cx, cz, h, w = -1.4, -1.4, 0.8, 0.15
    chim = hg.Material("chimney", reflectance=0.5, two_sided=True)
    root.add_child(_quad("light", _rt([cx, -1.99, cz], ([1, 0, 0], -90), (0.1, 0.1, 1)), hg.Material("black", reflectance=0.0),
                         hg.AreaEmitter(radiance=(400.0, 360.0, 300.0))))
    for k, (dx, dz, ang) in enumerate([(w, 0, -90), (-w, 0, 90), (0, w, 180), (0, -w, 0)]):
        root.add_child(_quad(f"chimney{k}", _rt([cx + dx, -2 + h / 2, cz + dz], ([0, 1, 0], ang), (w, h / 2, 1)), chim))
    if medium == "grid":
        dens = np.random.default_rng(7).random((16, 16, 16)).astype(np.float32) ** 2
        to_world = _rt([-2, -2, -2], None, (4, 4, 4))
        smoke = Medium("heterogeneous", density=dens, sigma_t=0.8, albedo=0.9, to_world=to_world,
                       phase=Phase("henyey_greenstein", g=0.3))
    else:
        smoke = Medium("homogeneous", sigma_t=0.3, albedo=0.9, phase=Phase("henyey_greenstein", g=0.3))
    cam = hg.Camera.look_at([1.6, -0.6, 1.8], [-0.6, 0.2, -1.0], [0, 1, 0], fov=60, width=res, height=res, medium=smoke)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type="volpath", max_depth=max_depth), name="smoke_room")


def run(scene, integ, budget, threads, seed):
    """Progressive passes (1, 2, 4, ... spp, at most 32 per pass) for `budget` CPU seconds."""
    scene.integrator.type = integ
    scene.integrator.sampler = "independent"  # i.i.d. samples: the efficiency uses Session.variance()
    s = hg.Session(scene, seed=seed, threads=threads)
    spp, t, n = 1, 0.0, 0
    while t < budget:
        c0 = time.process_time()
        s.render_pass(spp)
        t += time.process_time() - c0
        n += spp
        spp = min(2 * spp, 32)
    return s.image().astype(np.float64), s.variance().astype(np.float64), t, n


def reference(args):
    cache = Path(args.cache) / f"bdpt_media_ref_{args.medium}_{args.res}.npz"
    if cache.exists():
        z = np.load(cache)
        return z["img"], z["var"]
    parts = [run(smoke_room(args.res, args.medium), i, args.ref_budget, args.threads, 1000 + k)
             for k, i in enumerate(("volpath", "bdpt"))]
    w = [1.0 / max(float(v.mean()), 1e-30) for _, v, _, _ in parts]
    img = sum(wi * im for wi, (im, _, _, _) in zip(w, parts)) / sum(w)
    var = sum(wi * wi * v for wi, (_, v, _, _) in zip(w, parts)) / sum(w) ** 2
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(cache, img=img, var=var)
    return img, var


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=48)
    ap.add_argument("--budget", type=float, default=20.0, help="CPU seconds per integrator and repeat")
    ap.add_argument("--ref-budget", type=float, default=300.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--medium", choices=["homogeneous", "grid"], default="homogeneous")
    ap.add_argument("--cache", default=str(ROOT / "build" / "bench_cache"))  # build/: ignored by git
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    ref, ref_var = reference(args)
    rows = {"volpath": [], "bdpt": []}
    for r in range(args.repeats):
        for integ in rows:
            img, var, t, n = run(smoke_room(args.res, args.medium), integ, args.budget, args.threads, 10 * r + 1)
            mse = max(float(np.mean((img - ref) ** 2) - np.mean(ref_var)), 0.0)
            rows[integ].append(dict(rmse=mse ** 0.5, cpu_s=t, spp=n, mse_t=mse * t))
            print(f"repeat {r} {integ:8s} spp {n:5d} cpu {t:6.1f} s  rmse {mse ** 0.5:.5f}", flush=True)
    med = {k: {q: float(np.median([x[q] for x in v])) for q in ("rmse", "cpu_s", "spp", "mse_t")} for k, v in rows.items()}
    ratio_rmse = med["volpath"]["rmse"] / med["bdpt"]["rmse"]
    eff = med["volpath"]["mse_t"] / med["bdpt"]["mse_t"]
    print(f"\n| integrator | spp | CPU s | RMSE |\n|---|---|---|---|")
    for k, v in med.items():
        print(f"| {k} | {v['spp']:.0f} | {v['cpu_s']:.1f} | {v['rmse']:.5f} |")
    print(f"\nRMSE volpath / bdpt at equal time: {ratio_rmse:.2f}; efficiency (MSE t) volpath / bdpt: {eff:.2f}")
    out = dict(args=vars(args), machine=platform.processor() or platform.machine(), rows=rows, median=med,
               rmse_ratio=ratio_rmse, efficiency_ratio=eff, ref_mean=float(ref.mean()))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
