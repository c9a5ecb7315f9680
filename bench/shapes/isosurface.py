#!/usr/bin/env python3
"""Isosurface intersection throughput (shapes/isosurface.h).

make_scene() is the scene bench/bench_shapes.py times: the MNI ICBM152 T1
brain template (197 x 233 x 189 uint8, 1 mm; ../shared/scenes/volume-mni152-t1-nilearn,
read as a gzipped raw volume after its 352-byte NIfTI header) at iso 130
(the cortex), on a triangle floor under a rectangle light. Without ../shared
it falls back to a generated 160^3 'skull-like' uint8 volume of the same kind
(a noisy shell with holes), so the script runs anywhere.

Run directly for a table: BVH build, primitives (bricks), and closest-hit /
any-hit rays per second for camera rays and for random rays through the
volume box, median of --repeats, for --bricks sizes; "iso hit %" is the share of
box rays whose closest hit is the isosurface (it covers 25-29 % of the camera rays).

  PYTHONPATH=src python3 bench/shapes/isosurface.py [--repeats 5] [--bricks 4,8,16] [--generated]

HYBRIDGI_SHARED=/path/to/shared overrides where ../shared is looked for.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import hybridgi as hg  # noqa: E402
from hybridgi.scene import shapes  # noqa: E402
from hybridgi.scene.analytic.isosurface import IsosurfaceKernel  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("HYBRIDGI_SHARED", REPO / ".." / "shared"))
BRAIN = SHARED / "scenes" / "volume-mni152-t1-nilearn" / "mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz"
BRAIN_DIMS, BRAIN_ISO, BRAIN_HEADER = [197, 233, 189], 130.0, 352
SHAPE_PRIM_BIT = 1 << 31  # ray hits on shape primitives (not triangles) carry it in prim


def generated_volume(n: int = 160, seed: int = 1) -> np.ndarray:
    """A uint8 noisy ellipsoidal shell with two holes, n^3 (z, y, x)."""
    rng = np.random.default_rng(seed)
    ax = np.arange(n) / (n - 1) * 2 - 1
    z, y, x = np.meshgrid(ax, ax, ax, indexing="ij", sparse=True)
    r = np.sqrt((x / 0.8) ** 2 + (y / 0.95) ** 2 + (z / 0.75) ** 2)
    v = 200 * np.clip(1 - np.abs(r - 0.85) / 0.08, 0, 1) + 60 * (r < 0.77)
    for ex in (-0.3, 0.3):
        v = np.where((x - ex) ** 2 + (y - 0.8) ** 2 + (z - 0.1) ** 2 < 0.04, 0, v)
    w = rng.normal(size=(n, n, n))
    k = np.meshgrid(*[np.fft.fftfreq(n)] * 3, indexing="ij", sparse=True)
    w = np.real(np.fft.ifftn(np.fft.fftn(w) * np.exp(-2 * (np.pi * 2.0) ** 2 * sum(q * q for q in k))))
    v = v + 12 * w / w.std()
    return np.clip(np.round(v), 0, 255).astype(np.uint8)


def make_kernel(brick: int = 8, generated: bool = False) -> tuple[IsosurfaceKernel, str]:
    if BRAIN.is_file() and not generated:
        k = IsosurfaceKernel.from_file(BRAIN, BRAIN_ISO, dims=BRAIN_DIMS, dtype="uint8", offset=BRAIN_HEADER,
                                       spacing=(0.01, 0.01, 0.01), origin=(-0.985, -1.165, -0.945), brick=brick)
        return k, "MNI152 T1 brain 197x233x189 uint8, iso 130"
    n = 160
    k = IsosurfaceKernel(generated_volume(n), 100.0, spacing=(2 / (n - 1),) * 3, origin=(-1, -1, -1), brick=brick)
    return k, f"generated skull-like {n}^3 uint8, iso 100"


def make_scene(brick: int = 8, generated: bool = False, width: int = 320, height: int = 240) -> hg.Scene:
    """The isosurface on a triangle floor, lit by a rectangle light."""
    k, what = make_kernel(brick, generated)
    root = hg.Node("root")
    floor = np.diag([6.0, 6.0, 1.0, 1.0])
    floor[2, 3] = -1.2
    root.add_child(hg.Node("floor", kernel=shapes.rectangle(), transform=floor,
                           material=hg.Material("floor", reflectance=(0.5, 0.5, 0.5))))
    light = np.diag([1.0, -1.0, -1.0, 1.0])
    light[2, 3] = 4.0
    root.add_child(hg.Node("light", kernel=shapes.rectangle(), transform=light,
                           material=hg.Material("black", reflectance=(0, 0, 0)),
                           emitter=hg.AreaEmitter(radiance=(6, 6, 6))))
    # Brain: its y axis is posterior -> anterior, z up (RAS); face the camera side.
    root.add_child(hg.Node("volume", kernel=k, material=hg.Material("tissue", reflectance=(0.8, 0.6, 0.55))))
    cam = hg.Camera.look_at([2.6, -3.4, 1.9], [0, 0, -0.1], [0, 0, 1], fov=27, width=width, height=height)
    s = hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=4), name="isosurface")
    s.description = what
    return s


def camera_rays(scene: hg.Scene):
    cam = scene.camera
    from hybridgi.render import camera_tangents
    tx, ty = camera_tangents(cam)
    j, i = np.meshgrid(np.arange(cam.height), np.arange(cam.width), indexing="ij")
    sx = (2 * (i + 0.5) / cam.width - 1) * tx
    sy = (1 - 2 * (j + 0.5) / cam.height) * ty
    m = cam.to_world
    d = (-sx[..., None] * m[:3, 0] + sy[..., None] * m[:3, 1] + m[:3, 2]).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(m[:3, 3], d.shape)
    return o.astype(np.float32), d.astype(np.float32)


def box_rays(kernel: IsosurfaceKernel, n: int, seed: int = 0):
    """Random rays between two random points of the volume's world box."""
    rng = np.random.default_rng(seed)
    lo = kernel.origin
    hi = kernel.origin + kernel.spacing * (np.array(kernel.dims) - 1)
    a, b = rng.uniform(lo, hi, (n, 3)), rng.uniform(lo, hi, (n, 3))
    d = b - a
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return a.astype(np.float32), d.astype(np.float32)


def timed(fn, repeats):
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--bricks", default="4,8,16")
    ap.add_argument("--rays", type=int, default=400_000)
    ap.add_argument("--generated", action="store_true", help="use the generated volume even if ../shared has the brain")
    ap.add_argument("--image", default=None, help="also render the scene (64 spp) to this file")
    args = ap.parse_args()
    print(f"{'brick':>5} {'prims':>7} {'build ms':>9} {'camera closest':>15} {'camera any':>11} "
          f"{'box closest':>12} {'box any':>9} {'iso hit %':>9}   (M rays/s)")
    for B in (int(x) for x in args.bricks.split(",")):
        t0 = time.perf_counter()
        scene = make_scene(B, args.generated)
        s = hg.Session(scene)
        setup = time.perf_counter() - t0
        k = scene.find("volume").kernel
        oc, dc = camera_rays(scene)
        ob, db = box_rays(k, args.rays)
        res = []
        for o, d in ((oc, dc), (ob, db)):
            tc = timed(lambda: s.ray_intersect(o, d), args.repeats)
            ta = timed(lambda: s.ray_test(o, d), args.repeats)
            res += [len(o) / tc / 1e6, len(o) / ta / 1e6]
        hit = (s.ray_intersect(ob, db)["prim"] >= SHAPE_PRIM_BIT).mean() * 100  # the floor and light are triangles
        print(f"{B:>5} {s.stats['primitives']:>7} {s.stats['bvh_build_ms']:>9.1f} {res[0]:>15.2f} {res[1]:>11.2f} "
              f"{res[2]:>12.2f} {res[3]:>9.2f} {hit:>9.1f}   (scene + kernel setup {setup:.1f} s)")
    print(f"volume: {scene.description}; camera rays {len(oc)}, box rays {len(ob)}; "
          f"threads: all cores ({os.cpu_count()})")
    if args.image:
        hg.write_image(args.image, hg.render(make_scene(8, args.generated, 640, 480), spp=64))


if __name__ == "__main__":
    main()
