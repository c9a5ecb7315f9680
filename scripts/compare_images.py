"""Bit-identity check for refactors: render a fixed set of test scenes on the CPU and compare.

    python scripts/compare_images.py render OUT.npz        # with the build under test
    python scripts/compare_images.py compare A.npz B.npz   # exit 1 unless every image is bit-identical

The set covers every integrator (raycast, whitted, path, bdpt), every light and BxDF type of the
Mitsuba test scenes, the analytic shapes and the built-in scenes, at a small size so one render of
all of them takes about a minute. BDPT runs on one thread: its splat film's atomic double sums may
round differently with more (docs/ARCHITECTURE.md).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # integrator_scenes
sys.path.insert(0, str(ROOT / "bench" / "shapes"))  # one scene per analytic kind


def _xml_scenes():
    base = ROOT / "tests" / "data" / "mitsuba"
    for p in sorted(base.rglob("*.xml")):
        if "fragments" in p.parts or p.name == "geometry.xml":  # an include, not a scene
            continue
        yield f"xml:{p.relative_to(base)}", p


def _cases():
    import hybridgi as hg
    import integrator_scenes as isc

    def small(scene, w=40, h=30):
        scene.camera.width, scene.camera.height = w, h
        return scene

    for name, path in _xml_scenes():
        yield name, lambda path=path: small(hg.load_file(path, lenient=True)), {}
    yield "builtin:cornell_box", lambda: small(hg.cornell_box()), {}
    yield "builtin:fig8", lambda: small(__import__("hybridgi.scenes", fromlist=["fig8"]).fig8()), {}
    for integ in ("raycast", "whitted", "path", "bdpt"):
        def make(integ=integ):
            s = isc.small_cornell_box()
            s.integrator.type = integ
            return s
        yield f"small_cbox:{integ}", make, {"threads": 1} if integ == "bdpt" else {}
    for fn in (isc.caustic_scene, isc.light_up_room):
        for integ in ("path", "bdpt"):
            def make(fn=fn, integ=integ):
                s = fn()
                s.integrator.type = integ
                return s
            yield f"{fn.__name__}:{integ}", make, {"threads": 1} if integ == "bdpt" else {}
    import importlib
    for kind in ("bezier", "isosurface", "sdf", "julia", "mandelbulb", "quadric"):
        def make(kind=kind):
            mod = importlib.import_module(kind)
            kw = {"generated": True} if kind == "isosurface" else {}
            scene = small(mod.make_scene(**kw))
            if kind in ("sdf", "julia", "mandelbulb"):  # unlit bench scenes: add a sky
                scene.root.add_child(hg.Node("sky", kernel=hg.ConstantLightKernel((1.0, 1.0, 1.0))))
            return scene
        yield f"shapes:{kind}", make, {}
    for sobol in (False, True):
        def make(sobol=sobol):
            s = small(hg.cornell_box())
            if sobol:
                s.integrator.sampler = "sobol"
            return s
        yield f"cornell_box:sampler={'sobol' if sobol else 'independent'}", make, {}


def render_all(out: Path, only: str | None) -> None:
    import hybridgi as hg
    images = {}
    for name, make, kw in _cases():
        if only and only not in name:
            continue
        try:
            img = hg.render(make(), spp=16, seed=7, **kw)
        except Exception as e:  # a scene the build cannot render is recorded, not skipped silently
            print(f"{name}: ERROR {type(e).__name__}: {e}")
            images[name] = np.array([type(e).__name__])  # paths in the message differ between trees
            continue
        images[name] = img
        print(f"{name}: {img.shape} mean {float(np.mean(img)):.6g}")
    np.savez_compressed(out, **images)


def compare(a: Path, b: Path) -> int:
    A, B = np.load(a), np.load(b)
    bad = 0
    for k in sorted(set(A.files) | set(B.files)):
        if k not in A.files or k not in B.files:
            print(f"{k}: only in {'A' if k in A.files else 'B'}")
            bad += 1
            continue
        x, y = A[k], B[k]
        same = x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
        if not same:
            bad += 1
            diff = np.max(np.abs(x - y)) if x.shape == y.shape and x.dtype.kind == "f" else "n/a"
            print(f"{k}: DIFFERENT (max abs diff {diff})")
    n = len(set(A.files) | set(B.files))
    print(f"{n - bad} of {n} images bit-identical")
    return 1 if bad else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render")
    r.add_argument("out", type=Path)
    r.add_argument("--only", help="render only cases whose name contains this")
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = ap.parse_args()
    if args.cmd == "render":
        render_all(args.out, args.only)
    else:
        sys.exit(compare(args.a, args.b))


if __name__ == "__main__":
    main()
