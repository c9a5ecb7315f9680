#!/usr/bin/env python3
"""Quadric intersection benchmark scene (shapes/quadric.h) for bench/bench_shapes.py.

make_scene(): a 4 x 3 grid of quadrics (the six named forms and six random
10-coefficient quadrics clipped to boxes) under random affine node transforms,
seen by a camera that frames the grid; no triangles besides a floor.

Run directly for a quick standalone number: closest-hit queries through
Renderer.intersect on camera-like rays (million rays/s, median of repeats;
the rays that hit nothing still traverse the BVH and count).
"""
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from _rays import camera_rays  # bench/shapes/ is on sys.path (script dir, or bench_shapes.py)

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
import hybridgi as hg  # noqa: E402
from hybridgi.scene.analytic import quadric as Q  # noqa: E402
from hybridgi.scene.analytic.sphere import SphereKernel  # noqa: E402


def _random_quadric(rng):
    c = rng.normal(size=10)
    lo = -rng.uniform(0.5, 1.0, 3)
    hi = rng.uniform(0.5, 1.0, 3)
    c[9] -= Q.evaluate(c, rng.uniform(lo, hi))  # the surface passes through the box
    return Q.QuadricKernel(c, lo, hi)


def make_scene(width=256, height=192, ellipsoids_as=None):
    """ellipsoids_as="quadric" or "sphere": twelve ellipsoids instead (the same
    ones as quadric kernels or as sphere kernels under scaled transforms), to
    compare the general quadric path with the sphere's."""
    rng = np.random.default_rng(1)
    kernels = [Q.EllipsoidKernel(radii=[1.0, 0.7, 0.5]), Q.EllipticCylinderKernel(radius=[0.6, 0.9], z_min=-1, z_max=1),
               Q.ConeKernel(radius=0.8, height=1.0, apex=0.0, z_min=-1.0, z_max=1.0), Q.ParaboloidKernel(radius=0.9, height=1.5, z_min=0, z_max=1.5),
               Q.Hyperboloid1Kernel(radius=0.5, c=0.6, z_min=-1, z_max=1), Q.Hyperboloid2Kernel(radius=0.6, c=0.4, z_min=-1.2, z_max=1.2)]
    kernels += [_random_quadric(rng) for _ in range(6)]
    if ellipsoids_as is not None:
        radii = [np.exp(rng.uniform(-0.4, 0.1, 3)) for _ in range(12)]
        kernels = [Q.EllipsoidKernel(radii=r) for r in radii]
    root = hg.Node("root")
    floor = hg.MeshKernel([[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]], [[0, 1, 2], [0, 2, 3]])
    root.add_child(hg.Node("floor", kernel=floor, material=hg.Material("grey", reflectance=0.5),
                           transform=np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -1.5], [0, 0, 0, 1.0]])))
    for i, k in enumerate(kernels):
        q, r = np.linalg.qr(rng.normal(size=(3, 3)))
        M = np.eye(4)
        M[:3, :3] = q * np.sign(np.diag(r)) * 0.9 @ np.diag(np.exp(rng.uniform(-0.3, 0.3, 3)))
        M[:3, 3] = [-3.3 + 2.2 * (i % 4), 0.0, 1.6 - 1.6 * (i // 4)]
        if ellipsoids_as == "sphere":  # the same surface: a unit sphere scaled by the radii
            M = M @ np.diag([*radii[i], 1.0])
            k = SphereKernel()
        root.add_child(hg.Node(f"quadric{i}", kernel=k, transform=M,
                               material=hg.Material(f"m{i}", reflectance=rng.uniform(0.2, 0.8, 3))))
    lamp = np.eye(4)
    lamp[:3, 3] = [0, -6, 6]
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(200.0), transform=lamp))
    cam = hg.Camera.look_at([0, -9, 0.3], [0, 0, 0], [0, 0, 1], fov=40, width=width, height=height)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=4))


def throughput(scene, n=1_000_000, repeats=7):
    """(million closest-hit rays per second, fraction hitting a shape, fraction hitting anything)."""
    core = hg.Session(scene)._core
    o, d = camera_rays(scene, n, np.random.default_rng(0))
    tmax = np.full(n, np.inf, np.float32)
    _, prim, _, _ = core.intersect(o, d, tmax)
    bit = int(hg._core.record_layouts()["constants"]["SHAPE_PRIM_BIT"])
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        core.intersect(o, d, tmax)
        times.append(time.perf_counter() - t0)
    return n / statistics.median(times) / 1e6, ((prim >= 0) & ((prim & bit) != 0)).mean(), (prim >= 0).mean()


if __name__ == "__main__":
    print(f"{os.cpu_count()} threads, closest hit through Renderer.intersect, median of 7 x 1M camera rays")
    for label, sc in (("quadric grid", make_scene()), ("12 ellipsoids as quadrics", make_scene(ellipsoids_as="quadric")),
                      ("12 ellipsoids as spheres", make_scene(ellipsoids_as="sphere"))):
        mrays, shape, anything = throughput(sc)
        print(f"{label:28s} {mrays:6.2f} M rays/s   {shape:.1%} hit a shape, {anything:.1%} hit anything")
