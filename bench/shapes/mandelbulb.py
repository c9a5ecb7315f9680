#!/usr/bin/env python3
"""Benchmark scene for the `mandelbulb` shape kind (issue #6 item 6): the power-8 Mandelbulb,
8 iterations, bailout 2, threshold 1e-3. `make_scene()` is used by bench/bench_shapes.py; run alone
for the intersection throughput."""
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import hybridgi as hg  # noqa: E402
from sdf import throughput  # noqa: E402


def make_scene() -> hg.Scene:
    root = hg.Node("root")
    root.add_child(hg.Node("mandelbulb", kernel=hg.MandelbulbKernel(power=8, iterations=8, bailout=2.0),
                           material=hg.Material("m", reflectance=0.6)))
    cam = hg.Camera.look_at([0, 0.5, 3.5], [0, 0, 0], [0, 1, 0], fov=40, width=256, height=256)
    return hg.Scene(root, camera=cam, name="bench-mandelbulb")


if __name__ == "__main__":
    print(make_scene().name, throughput(make_scene(), n=int(sys.argv[1]) if len(sys.argv) > 1 else 100_000))
