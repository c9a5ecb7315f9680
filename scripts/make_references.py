#!/usr/bin/env python3
"""Render Mitsuba 3 reference images of mi.cornell_box() for hybridgi's tests.

Each reference is the mean of K independently seeded renders; the spread of the
K chunk means gives a per-pixel standard error, so tests can compare against
the reference with a tolerance derived from actual noise instead of a guess.

Usage: DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \
       python3 scripts/make_references.py [--chunks K] [--out DIR]
"""
import argparse
import time
from pathlib import Path

import numpy as np

from reference_io import save_reference  # scripts/ is on sys.path when run as a script
import mitsuba as mi

# (max_depth, spp per chunk): depth 2 is ~3x cheaper, so it gets more samples
# for roughly the same wall time (~2-3 min each on 2 cores with llvm_ad_rgb).
CONFIGS = [(2, 768), (8, 256)]


def pick_variant():
    # llvm_ad_rgb is ~10x faster than scalar but needs libLLVM (DRJIT_LIBLLVM_PATH).
    for v in ("llvm_ad_rgb", "scalar_rgb"):
        try:
            mi.set_variant(v)
            return v
        except Exception as e:  # noqa: BLE001 - any failure means "try the next one"
            print(f"variant {v} unavailable: {e}")
    raise SystemExit("no usable Mitsuba variant")


def scene_dict(max_depth):
    d = mi.cornell_box()
    # Box filter: each pixel is the plain average of its own samples, which
    # is what hybridgi implements; the default gaussian would blur across pixels.
    d["sensor"]["film"]["rfilter"] = {"type": "box"}
    d["sensor"]["film"]["width"] = d["sensor"]["film"]["height"] = 256
    d["integrator"] = {"type": "path", "max_depth": max_depth}
    return d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=32)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "tests/data/references"))
    args = ap.parse_args()
    variant = pick_variant()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    for depth, spp in CONFIGS:
        scene = mi.load_dict(scene_dict(depth))
        t0 = time.time()
        # Distinct seed ranges per depth so the two references are independent too.
        chunks = np.stack([np.array(mi.render(scene, spp=spp, seed=1000 * depth + k), dtype=np.float64)
                           for k in range(args.chunks)])
        dt = time.time() - t0
        spp_total = spp * args.chunks
        meta = dict(mitsuba_version=mi.__version__, variant=variant, scene="mitsuba.cornell_box()",
                    rfilter="box", width=256, height=256, integrator="path", max_depth=depth,
                    chunks=args.chunks, spp_per_chunk=spp, spp_total=spp_total,
                    seeds=[1000 * depth + k for k in range(args.chunks)], render_seconds=round(dt, 1))
        path = out / f"cbox_d{depth}.npz"
        info = save_reference(path, chunks, meta)
        print(f"{path.name}: {spp_total} spp in {dt:.1f}s, dtype {info['dtype']}, {info['mb']:.2f} MB, "
              f"p99 f16-quant/stderr {info['ratio']:.3f}, median rel. stderr {info['median_rel_stderr']:.4f}")


if __name__ == "__main__":
    main()
