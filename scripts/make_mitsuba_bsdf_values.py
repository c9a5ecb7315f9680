#!/usr/bin/env python3
"""Point values of Mitsuba 3 BSDFs for tests/test_bxdf.py (test_components_match_mitsuba_values):
f * cos and pdf of plastic, roughplastic (GGX and Beckmann), roughconductor and roughdielectric
(Beckmann) at fixed direction pairs, and the sampled weight / probability of the delta lobes of
plastic and thindielectric, in Mitsuba's scalar_rgb variant, stored in
tests/data/references/mitsuba_bsdf_values.json. Each case also names the hybridgi component and
parameters (as in test_bxdf.record) that model the same BSDF.

Run from a directory other than the repository root (Mitsuba 3.9.1 crashes when started in it):

    cd /tmp && python3 /work/main/scripts/make_mitsuba_bsdf_values.py
"""
import json
from pathlib import Path

import numpy as np
import mitsuba as mi

ROOT = Path(__file__).resolve().parents[1]
RGB = lambda v: {"type": "rgb", "value": v}
ETA, K = [0.2, 0.9, 1.1], [3.9, 2.4, 2.2]
# (label, hybridgi record name, record parameters, Mitsuba dict)
CASES = [
    ("plastic", "plastic", [0.94, 0.271, 0.361, 1, 1, 1, 1.9],
     {"type": "plastic", "diffuse_reflectance": RGB([0.94, 0.271, 0.361]), "int_ior": 1.9, "ext_ior": 1.0}),
    ("plastic nonlinear", "plastic/nonlinear", [0.5, 0.5, 0.5, 0.7, 0.8, 0.9, 1.49],
     {"type": "plastic", "nonlinear": True, "diffuse_reflectance": RGB([0.5, 0.5, 0.5]),
      "specular_reflectance": RGB([0.7, 0.8, 0.9]), "int_ior": 1.49, "ext_ior": 1.0}),
    ("roughplastic ggx", "rough_plastic", [0.94, 0.271, 0.361, 1, 1, 1, 1.9, 0.1],
     {"type": "roughplastic", "distribution": "ggx", "alpha": 0.1, "diffuse_reflectance": RGB([0.94, 0.271, 0.361]),
      "int_ior": 1.9, "ext_ior": 1.0}),
    ("roughplastic ggx rough", "rough_plastic", [0.5, 0.5, 0.5, 1, 1, 1, 1.49, 0.6],
     {"type": "roughplastic", "distribution": "ggx", "alpha": 0.6, "diffuse_reflectance": RGB([0.5, 0.5, 0.5]),
      "int_ior": 1.49, "ext_ior": 1.0}),
    ("roughplastic beckmann nonlinear", "rough_plastic/beckmann/nonlinear", [0.8, 0.3, 0.1, 0.9, 0.9, 0.9, 1.33, 0.35],
     {"type": "roughplastic", "distribution": "beckmann", "nonlinear": True, "alpha": 0.35,
      "diffuse_reflectance": RGB([0.8, 0.3, 0.1]), "specular_reflectance": RGB([0.9, 0.9, 0.9]),
      "int_ior": 1.33, "ext_ior": 1.0}),
    ("roughconductor beckmann", "rough_conductor/beckmann", [*ETA, *K, 0.3, 0.3],
     {"type": "roughconductor", "distribution": "beckmann", "alpha": 0.3, "eta": RGB(ETA), "k": RGB(K)}),
    ("roughconductor beckmann anisotropic", "rough_conductor/beckmann", [*ETA, *K, 0.4, 0.1],
     {"type": "roughconductor", "distribution": "beckmann", "alpha_u": 0.4, "alpha_v": 0.1, "eta": RGB(ETA),
      "k": RGB(K)}),
    ("roughdielectric beckmann", "rough_dielectric/beckmann", [1.5, 0, 0, 0, 0, 0, 0.3, 0.3],
     {"type": "roughdielectric", "distribution": "beckmann", "alpha": 0.3, "int_ior": 1.5, "ext_ior": 1.0}),
]
DELTA = [
    ("plastic", "plastic", [0.94, 0.271, 0.361, 1, 1, 1, 1.9], CASES[0][3]),
    ("plastic nonlinear", "plastic/nonlinear", [0.5, 0.5, 0.5, 0.7, 0.8, 0.9, 1.49], CASES[1][3]),
    ("thindielectric", "thin_dielectric", [1.5], {"type": "thindielectric", "int_ior": 1.5, "ext_ior": 1.0}),
]


def directions(rng, n, lower=False):
    a = rng.normal(size=(n, 3))
    a[:, 2] = np.abs(a[:, 2]) + 0.05
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    if lower:
        a[::2, 2] *= -1  # every other one transmitted
    return a


def main():
    mi.set_variant("scalar_rgb")
    ctx = mi.BSDFContext()
    rng = np.random.default_rng(2024)
    out = {"mitsuba_version": mi.__version__, "variant": "scalar_rgb", "eval": [], "delta": []}
    for label, name, p, d in CASES:
        b = mi.load_dict(d)
        wo, wi = directions(rng, 48), directions(rng, 48, lower=name.startswith("rough_dielectric"))
        f, pdf = [], []
        for a, c in zip(wo, wi):
            si = mi.SurfaceInteraction3f()
            si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
            si.wi = mi.Vector3f(*[float(x) for x in a])
            v = mi.Vector3f(*[float(x) for x in c])
            f.append([float(x) for x in b.eval(ctx, si, v)])
            pdf.append(float(b.pdf(ctx, si, v)))
        out["eval"].append(dict(label=label, record=name, p=p, mitsuba=d, wo=wo.tolist(), wi=wi.tolist(), f=f,
                                pdf=pdf))
    for label, name, p, d in DELTA:
        b = mi.load_dict(d)
        rows = []
        for angle in (0.0, 30.0, 60.0, 85.0):
            t = np.radians(angle)
            for below in (False, True) if name == "thin_dielectric" else (False,):
                wo = [float(np.sin(t) * np.cos(0.5)), float(np.sin(t) * np.sin(0.5)), float(np.cos(t) * (-1 if below else 1))]
                si = mi.SurfaceInteraction3f()
                si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
                si.wi = mi.Vector3f(*wo)
                bs, w = b.sample(ctx, si, 0.0, mi.Point2f(0.3, 0.3))  # sample1 = 0: the reflection lobe
                rows.append(dict(wo=wo, wi=[float(x) for x in bs.wo], weight=[float(x) for x in w], pdf=float(bs.pdf)))
        out["delta"].append(dict(label=label, record=name, p=p, mitsuba=d, samples=rows))
    path = ROOT / "tests/data/references/mitsuba_bsdf_values.json"
    def short(x):  # 7 significant digits: float32 precision
        if isinstance(x, float):
            return float(f"{x:.7g}")
        if isinstance(x, list):
            return [short(y) for y in x]
        if isinstance(x, dict):
            return {k: short(v) for k, v in x.items()}
        return x
    path.write_text(json.dumps(short(out), separators=(",", ":")))
    print(f"{path}: {len(out['eval'])} eval cases, {len(out['delta'])} delta cases")


if __name__ == "__main__":
    main()
