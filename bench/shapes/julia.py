#!/usr/bin/env python3
"""Benchmark scene for the `julia` shape kind (issue #6 item 6): the quaternion Julia set of the
Fig. 8 example (c = -0.2 + 0.6i + 0.2j + 0.2k, 12 iterations, escape radius 4, threshold 2e-3).
`make_scene()` is used by bench/bench_shapes.py; run alone for the intersection throughput."""
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import hybridgi as hg  # noqa: E402
from sdf import throughput  # noqa: E402  (the same measurement as the sdf kind)


def make_scene() -> hg.Scene:
    k = hg.JuliaKernel(c=(-0.2, 0.6, 0.2, 0.2), slice_w=0.0, iterations=12, escape_radius=4.0, threshold=2e-3)
    root = hg.Node("root")
    root.add_child(hg.Node("julia", kernel=k, material=hg.Material("m", reflectance=0.6)))
    cam = hg.Camera.look_at([0, 0.5, 4.0], [0, 0, 0], [0, 1, 0], fov=40, width=256, height=256)
    return hg.Scene(root, camera=cam, name="bench-julia")


if __name__ == "__main__":
    print(make_scene().name, throughput(make_scene(), n=int(sys.argv[1]) if len(sys.argv) > 1 else 100_000))
