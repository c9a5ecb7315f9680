#!/usr/bin/env python3
"""Mitsuba 3 references for the light tests (tests/test_lights_mitsuba.py, tests/test_lights.py).

1. Renders of tests/data/mitsuba/lights/<light>.xml (point, spot, directional, constant,
   envmap, sunsky; each includes geometry.xml: a floor and two boxes, 64x64, box rfilter,
   path max_depth 3): the very files hybridgi imports with hybridgi.load_file, rendered here
   with mi.load_file -> tests/data/references/light_<light>.npz. Each reference is the mean
   of K independently seeded renders; their spread gives a per-pixel standard error
   (storage rule and metadata as scripts/make_material_references.py).

2. sunsky_eval.npz: Mitsuba's `sunsky` radiance (emitter.eval) along fixed directions for a
   set of sun elevations, turbidities, albedos and both sun models, to check hybridgi's sky
   (lights/sky.h) value by value without Mitsuba at test time.

Run from outside the repository (Mitsuba 3.9.1 crashes when started in its root):

    cd /tmp && DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 /work/main/scripts/make_light_references.py [--chunks K] [--only NAME] [--no-eval]
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from reference_io import save_reference, summary  # scripts/ is on sys.path when run as a script
import mitsuba as mi

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "tests/data/mitsuba/lights"
OUT = ROOT / "tests/data/references"
RES = 64
SPP = {"point": 256, "spot": 256, "directional": 256, "constant": 256, "envmap": 512, "sunsky": 512}
SEED_BASE = {name: 40000 + 1000 * i for i, name in enumerate(SPP)}

# sunsky_eval configurations: (sun elevation deg, sun azimuth deg, turbidity, albedo rgb, complex_sun, aperture deg)
EVAL_CONFIGS = [
    (50.0, 30.0, 3.0, (0.3, 0.3, 0.3), True, 0.5358),
    (10.0, 200.0, 2.5, (0.1, 0.2, 0.4), True, 0.5358),
    (4.0, 90.0, 7.3, (0.8, 0.8, 0.8), True, 0.5358),
    (80.0, 300.0, 10.0, (0.0, 0.0, 0.0), True, 0.5358),
    (25.0, 10.0, 1.0, (1.0, 1.0, 1.0), True, 2.0),
    (35.0, 150.0, 4.0, (0.3, 0.3, 0.3), False, 0.5358),
    (12.0, 250.0, 6.0, (0.2, 0.2, 0.2), False, 0.5358),
    (-5.0, 0.0, 3.0, (0.3, 0.3, 0.3), True, 0.5358),  # the sun below the horizon: all black
]


def sun_dir(elev, azim):
    e, a = np.radians(elev), np.radians(azim)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def eval_table(rng):
    dirs, vals, cfgs = [], [], []
    for elev, azim, turb, alb, complex_sun, aperture in EVAL_CONFIGS:
        s = sun_dir(elev, azim)
        w = rng.normal(size=(200, 3))
        w[:, 2] = np.abs(w[:, 2]) * np.where(np.arange(200) < 180, 1, -1)  # a few below the horizon
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        # 40 directions inside the sun's disk
        t = np.cross(s, [0.0, 0.0, 1.0])
        t = t / np.linalg.norm(t) if np.linalg.norm(t) > 0 else np.array([1.0, 0, 0])
        b = np.cross(s, t)
        half = np.radians(0.5 * aperture)
        g = np.sqrt(rng.uniform(0, 0.97, 40)) * half
        ph = rng.uniform(0, 2 * np.pi, 40)
        ws = s[None] * np.cos(g)[:, None] + (t[None] * np.cos(ph)[:, None] + b[None] * np.sin(ph)[:, None]) * np.sin(g)[:, None]
        w = np.concatenate([w, ws / np.linalg.norm(ws, axis=1, keepdims=True)])
        e = mi.load_dict({"type": "sunsky", "sun_direction": mi.ScalarVector3f(*s), "turbidity": turb,
                          "albedo": {"type": "rgb", "value": list(alb)}, "complex_sun": complex_sun,
                          "sun_aperture": aperture})
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(-w[:, 0], -w[:, 1], -w[:, 2])
        v = np.array(e.eval(si))
        v = v.T if v.shape == (3, len(w)) else v
        dirs.append(w)
        vals.append(v)
        cfgs.append(dict(sun_direction=s.tolist(), turbidity=turb, albedo=list(alb), complex_sun=complex_sun,
                         sun_aperture=aperture))
    return np.stack(dirs), np.stack(vals), cfgs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=32)
    ap.add_argument("--only", action="append", choices=sorted(SPP))
    ap.add_argument("--spp", type=int, help="override spp per chunk (for trials)")
    ap.add_argument("--no-eval", action="store_true", help="skip sunsky_eval.npz")
    args = ap.parse_args()
    mi.set_variant("llvm_ad_rgb")  # needs DRJIT_LIBLLVM_PATH
    OUT.mkdir(parents=True, exist_ok=True)

    if not args.no_eval:
        dirs, vals, cfgs = eval_table(np.random.default_rng(2024))
        np.savez_compressed(OUT / "sunsky_eval.npz", dirs=dirs.astype(np.float32), values=vals.astype(np.float32),
                            configs=np.array(json.dumps(cfgs)),
                            metadata=np.array(json.dumps(dict(mitsuba_version=mi.__version__, variant=mi.variant()))))
        print(f"sunsky_eval.npz: {len(cfgs)} configurations x {dirs.shape[1]} directions")

    for name in args.only or list(SPP):
        spp = args.spp or SPP[name]
        xml = SCENES / f"{name}.xml"
        scene = mi.load_file(str(xml))
        size = scene.sensors()[0].film().size()
        assert (size[0], size[1]) == (RES, RES)
        seeds = [SEED_BASE[name] + k for k in range(args.chunks)]
        t0 = time.time()
        chunks = np.stack([np.array(mi.render(scene, spp=spp, seed=s), dtype=np.float64) for s in seeds])
        dt = time.time() - t0
        spp_total = spp * args.chunks
        meta = dict(mitsuba_version=mi.__version__, variant="llvm_ad_rgb", scene=str(xml.relative_to(ROOT)),
                    rfilter="box", width=RES, height=RES, integrator="path", max_depth=3, chunks=args.chunks,
                    spp_per_chunk=spp, spp_total=spp_total, seeds=seeds, render_seconds=round(dt, 1))
        path = OUT / f"light_{name}.npz"
        info = save_reference(path, chunks, meta)
        print(summary(path, args.chunks, spp, dt, info), flush=True)


if __name__ == "__main__":
    main()
