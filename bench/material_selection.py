"""Variance of the paper's component choice (eq. 16: q_i from the weights and
the path throughput, with absorption) against choice by weight alone, on the
Cornell box whose boxes get a two-component material. Same spp, same scene:
the mean per-pixel variance of the estimate (lower is better) and the time.
Not a test; results go to docs/materials.md."""
import os
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import time


import hybridgi as hg

SPP = int(os.environ.get("SPP", "256"))


def run(selection):
    scene = hg.cornell_box()
    m = hg.Material("mix", type="bsdf", selection=selection, components=[
        {"type": "lambert", "weight": (0.6, 0.3, 0.1)},
        {"type": "rough_conductor", "weight": 0.35, "alpha_x": 0.15}])
    for name in ("small-box", "large-box"):
        scene.set_material(name, m)
    scene.integrator.sampler = "independent"  # i.i.d. samples: the noise is Session.variance()
    s = hg.Session(scene, seed=3)
    t = time.perf_counter()
    s.render_pass(SPP)
    return s.image(), s.variance(), time.perf_counter() - t


if __name__ == "__main__":
    res = {sel: run(sel) for sel in ("throughput", "weight")}
    for sel, (img, var, t) in res.items():
        print(f"{sel:10s}: mean variance of the pixel estimate {var.mean():.4e}, {t:.2f} s, "
              f"variance x time {var.mean() * t:.4e}")
    a, b = res["throughput"][1].mean(), res["weight"][1].mean()
    print(f"eq. 16 / weight-only variance ratio: {a / b:.3f}; "
          f"efficiency ratio (variance x time): {a * res['throughput'][2] / (b * res['weight'][2]):.3f}")
