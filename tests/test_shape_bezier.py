"""Bicubic Bezier patches (cpp/include/hybridgi/shapes/bezier.h) against float64
references in NumPy.

Reference roots: Newton's method in float64 on the same 2-plane system, seeded
from the hits of a fine tessellation (found by the core's separately tested
watertight triangle BVH, only to pick candidates), and from the core's own hit
(to check that it is a true root). The reference surface is the patches with
their control points rounded to float32, as the core stores them.
Watertightness: closed surfaces made of patches (a surface of revolution with
poles at both ends like the teapot's lid and bottom, and a cube of bulged faces
meeting at creases) must stop every ray from inside, including rays aimed at
shared edges, corners, poles and sub-patch boundaries.
"""
import json
import re
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
import hybridgi.scene.shapes
from hybridgi.codecs.bezier_patches import parse_patches, read_patches
from hybridgi.errors import SceneError
from hybridgi.scene.analytic.bezier import BezierKernel, bernstein, subdivide
from conftest import iid

TEAPOT = Path(__file__).parent / "data" / "bezier" / "teapot"
RAY_EPS = 8.940697e-05  # shapes/mesh.h kRayEpsilon: the integrator's spawn offset is (1 + |p|) * this
K = 0.5522847498307936  # control-point offset of a quarter circle as a cubic, 4/3 tan(pi/8)


# ---------------------------------------------------------------- helpers
def core_surface(k: BezierKernel) -> BezierKernel:
    """The same patches with the float32 control points the core intersects."""
    return BezierKernel(k.control_points.astype(np.float32).astype(np.float64), k.subdivision)


def session(kernel, transform=None):
    """A CPU session: its users test the core's host hooks (surfaces, intersect, occluded, bvh_arrays)."""
    root = hg.Node("root")
    root.add_child(hg.Node("x", kernel=kernel, transform=transform, material=hg.Material("m", reflectance=0.5)))
    cam = hg.Camera.look_at([0, -10, 4], [0, 0, 1.5], [0, 0, 1], width=8, height=8)
    return hg.Session(hg.Scene(root, camera=cam), device="cpu")


def query(s, o, d, tmax=None):
    o = np.ascontiguousarray(o, np.float32)
    d = np.ascontiguousarray(d, np.float32)
    tmax = np.full(len(o), np.inf, np.float32) if tmax is None else np.ascontiguousarray(tmax, np.float32)
    return testing.surfaces(s._core, o, d, tmax)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def ray_planes(d):
    D = unit(d)
    a = np.where(np.abs(D[:, :1]) < 0.6, [[1.0, 0, 0]], [[0, 1.0, 0]])
    n1 = unit(np.cross(D, a))
    return n1, np.cross(D, n1)


def newton64(cp, o, d, u, v, iters=40):
    """float64 Newton on the two-plane system (Martin et al. 2000) for patches cp
    (M, 16, 3) and rays (o, d): (u, v, t, distance of S(u, v) from the ray)."""
    P = cp.reshape(-1, 4, 4, 3) - o[:, None, None, :]
    n1, n2 = ray_planes(d)
    q1 = np.einsum("mijk,mk->mij", P, n1)
    q2 = np.einsum("mijk,mk->mij", P, n2)
    w = np.einsum("mijk,mk->mij", P, d) / (d * d).sum(1)[:, None, None]
    u, v = np.array(u, np.float64), np.array(v, np.float64)
    ev = lambda a, b, q: np.einsum("mi,mj,mij->m", a, b, q)
    for _ in range(iters):
        (bu, dbu), (bv, dbv) = bernstein(u), bernstein(v)
        f1, f2 = ev(bv, bu, q1), ev(bv, bu, q2)
        a1, a2, b1, b2 = ev(bv, dbu, q1), ev(bv, dbu, q2), ev(dbv, bu, q1), ev(dbv, bu, q2)
        det = a1 * b2 - a2 * b1
        with np.errstate(all="ignore"):
            du, dv = (f1 * b2 - f2 * b1) / det, (a1 * f2 - a2 * f1) / det
        ok = np.isfinite(du) & np.isfinite(dv)
        u = np.where(ok, np.clip(u - np.where(ok, du, 0), -0.5, 1.5), u)
        v = np.where(ok, np.clip(v - np.where(ok, dv, 0), -0.5, 1.5), v)
    bu, bv = bernstein(u)[0], bernstein(v)[0]
    return u, v, ev(bv, bu, w), np.hypot(ev(bv, bu, q1), ev(bv, bu, q2))


def grid_tessellation(k, n):
    """Unwelded n x n grid per patch: positions, triangles, vertex uvs, triangle -> patch."""
    N = k.num_patches
    g = np.linspace(0, 1, n + 1)
    vv, uu = np.meshgrid(g, g, indexing="ij")
    pp = np.repeat(np.arange(N), (n + 1) ** 2).reshape(N, n + 1, n + 1)
    pos = k.evaluate(pp, np.broadcast_to(uu, pp.shape), np.broadcast_to(vv, pp.shape)).reshape(-1, 3)
    uvs = np.broadcast_to(np.stack([uu, vv], -1), (N, n + 1, n + 1, 2)).reshape(-1, 2)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    base = (np.arange(N)[:, None, None] * (n + 1) ** 2 + i * (n + 1) + j).reshape(-1)
    tris = np.concatenate([np.stack([base, base + 1, base + n + 2], 1), np.stack([base, base + n + 2, base + n + 1], 1)])
    return pos, tris, uvs, np.tile(np.repeat(np.arange(N), n * n), 2)


def revolved(profile):
    """A closed surface of revolution: profile (3m + 1, 2) control points (r, z) of m
    cubic segments from pole (r = 0) to pole; 4 quarter-turn patches per segment,
    as the teapot's body is built. Shared edges have identical control points."""
    arc = np.array([[1, 0], [1, K], [K, 1], [0, 1]])
    rot = [np.array(m) for m in ([[1, 0], [0, 1]], [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]])]
    out = []
    for s in range((len(profile) - 1) // 3):
        seg = profile[3 * s: 3 * s + 4]
        for q in range(4):
            a = arc @ rot[q].T
            P = np.zeros((4, 4, 3))
            P[..., 0], P[..., 1] = seg[:, None, 0] * a[None, :, 0], seg[:, None, 0] * a[None, :, 1]
            P[..., 2] = seg[:, None, 1]
            out.append(P)
    return np.array(out)


VASE = np.array([[0, -1], [0.8, -1], [1.2, -0.6], [1.1, 0], [1.0, 0.6], [0.7, 1.0], [0, 1.1]], float)


def pillow_cube(bulge=0.4):
    """Six bulged faces of [-1, 1]^3: straight shared edges, creases between faces,
    three patches at each corner; normals outward."""
    g = np.array([-1, -1 / 3, 1 / 3, 1])
    faces = []
    for axis in range(3):
        for sgn in (-1, 1):
            a, b = (axis + 1) % 3, (axis + 2) % 3
            P = np.zeros((4, 4, 3))
            for i in range(4):
                for j in range(4):
                    P[i, j, axis] = sgn * (1 + (bulge if 0 < i < 3 and 0 < j < 3 else 0))
                    P[i, j, a], P[i, j, b] = g[j], g[i]
            faces.append(P[:, ::-1] if sgn < 0 else P)
    return np.array(faces)


@pytest.fixture(scope="module")
def teapot():
    return BezierKernel.from_file(TEAPOT)


# ---------------------------------------------------------------- data and files
def test_teapot_file(teapot):
    cp = teapot.control_points
    assert cp.shape == (32, 16, 3) and teapot.subdivision == 3 and not teapot.area_sampling
    np.testing.assert_array_equal(cp.reshape(-1, 3).min(0), [-3, -2, 0])
    np.testing.assert_array_equal(cp.reshape(-1, 3).max(0), [3.525, 2, 3.15])
    # the lid's apex and the bottom's centre are poles: a row of 4 equal points
    assert (np.ptp(cp.reshape(32, 4, 4, 3)[:, 0], axis=1).max(-1) == 0).sum() == 8


def test_patch_file_layouts(teapot, tmp_path):
    cp = teapot.control_points
    verts, index = np.unique(cp.reshape(-1, 3), axis=0, return_inverse=True)
    index = index.reshape(32, 16)
    fmt = lambda p: " ".join(repr(float(x)) for x in p)
    plain = "\n".join([f"patches {len(index)}"] + [" ".join(map(str, r)) for r in index]
                      + [f"vertices {len(verts)}"] + [fmt(p) for p in verts])
    np.testing.assert_array_equal(parse_patches(plain), cp)
    bpt = "\n".join([str(len(cp))] + sum([["3 3"] + [fmt(p) for p in patch] for patch in cp], []))
    (tmp_path / "teapot.bpt").write_text("# a comment\n" + bpt + "\n")
    np.testing.assert_array_equal(read_patches(tmp_path / "teapot.bpt"), cp)
    np.testing.assert_array_equal(BezierKernel(cp.reshape(32, 4, 4, 3)).control_points, cp)


@pytest.mark.parametrize("text,message", [
    ("", "empty Bezier patch file"),
    ("2\n" + "1," * 15 + "1\n", ":2: file ends early"),
    ("1\n1 2 3\n", ":2: expected 16 vertex indices (16 numbers), got 3"),
    ("1\n2 3\n" + "0 0 0\n" * 16, ":2: patch 0: degrees 2 3; only bicubic"),
    ("1\n3 3\n" + "0 0 0\n" * 15 + "0 0 x\n", ":18: expected a control point"),
    ("1\n3 3\n" + "0 0 0\n" * 15 + "0 0 nan\n", ":18: a control point x y z is not finite"),
    ("1\n" + ",".join(["1"] * 15 + ["3"]) + "\n2\n0,0,0\n1,1,1\n", ":2: vertex index 3 out of range (1..2)"),
    ("1\n" + ",".join(["1"] * 16) + "\n1\n0,0,0\n5\n", ":5: unexpected data after the 1 vertices"),
    ("patches 1\n" + " ".join(["0"] * 16) + "\nverts 1\n", ":3: expected `vertices N`"),
    ("0\n", ":1: expected a positive count"),
])
def test_patch_file_errors(text, message):
    with pytest.raises(SceneError, match="^<string>.*" + re.escape(message)):
        parse_patches(text)


def test_missing_patch_file(tmp_path):
    with pytest.raises(SceneError, match="Bezier patch file not found"):
        BezierKernel.from_file(tmp_path / "nope")


@pytest.mark.parametrize("args,message", [
    (([[0, 0, 0]] * 16,), "shape \\(N, 16, 3\\)"),
    ((np.zeros((0, 16, 3)),), "N >= 1"),
    ((np.full((1, 16, 3), np.nan),), "NaN or infinity"),
    ((np.zeros((1, 16, 3)), 7), "subdivision must be an integer 0..6"),
    ((np.zeros((1, 16, 3)), 2.5), "subdivision must be an integer"),
    ((np.zeros((1, 16, 3)), True), "subdivision must be an integer"),
    (("abc",), "control points must be numbers"),
])
def test_kernel_errors(args, message):
    with pytest.raises(SceneError, match=message):
        BezierKernel(*args)


def test_subdivision_is_exact_and_shares_edges(teapot):
    cp = core_surface(teapot).control_points
    for level in (1, 3):
        nets = subdivide(cp, level).reshape(32, 2 ** level, 2 ** level, 4, 4, 3)
        rng = np.random.default_rng(level)
        p, iv, iu = rng.integers(0, 32, 500), rng.integers(0, 2 ** level, 500), rng.integers(0, 2 ** level, 500)
        a, b = rng.uniform(0, 1, 500), rng.uniform(0, 1, 500)
        sub = BezierKernel(nets.reshape(-1, 16, 3), 0)
        s = (p * 4 ** level + iv * 2 ** level + iu)
        k = BezierKernel(cp, 0)
        np.testing.assert_allclose(sub.evaluate(s, a, b), k.evaluate(p, (iu + a) / 2 ** level, (iv + b) / 2 ** level),
                                   rtol=0, atol=1e-13)
        # neighbouring sub-patches share their boundary rows bit for bit, in float32 too
        f32 = teapot.data().reshape(-1, 54)[:, :48].reshape(nets.shape) if level == 3 else nets.astype(np.float32)
        np.testing.assert_array_equal(f32[:, :, 1:, :, 0], f32[:, :, :-1, :, 3])  # u: column 0 = column 3 of the left one
        np.testing.assert_array_equal(f32[:, 1:, :, 0], f32[:, :-1, :, 3])        # v: row 0 = row 3 of the one below
    # across patches: the body's 4 quarters share their side edges
    data = teapot.data().reshape(32, 8, 8, 54)[..., :48].reshape(32, 8, 8, 4, 4, 3)
    for q in range(4):
        np.testing.assert_array_equal(data[4 + q, :, -1, :, 3], data[4 + (q + 1) % 4, :, 0, :, 0])


# ---------------------------------------------------------------- rays vs the float64 reference
def teapot_rays(k, rng, n):
    """n // 3 rays each: from outside at random points of the teapot's box; grazing
    (0.05..5 degrees off a random surface point's tangent plane); leaving a random
    surface point from the offset origin the integrator uses. Unnormalised."""
    c = np.array([0.25, 0, 1.575])
    n1 = n2 = n // 3
    n3 = n - n1 - n2
    o1 = c + 8 * unit(rng.normal(size=(n1, 3)))
    d1 = rng.uniform([-3, -2, 0], [3.525, 2, 3.15], (n1, 3)) - o1
    p, u, v = rng.integers(0, k.num_patches, n2), rng.uniform(0, 1, n2), rng.uniform(0, 1, n2)
    S, N = k.evaluate(p, u, v), k.normal(p, u, v)
    ang = np.radians(rng.uniform(0.05, 5, n2)) * rng.choice([-1, 1], n2)
    d2 = unit(np.cross(N, rng.normal(size=(n2, 3)))) * np.cos(ang)[:, None] + N * np.sin(ang)[:, None]
    o2 = S - 5 * d2
    p, u, v = rng.integers(0, k.num_patches, n3), rng.uniform(0, 1, n3), rng.uniform(0, 1, n3)
    S, N = k.evaluate(p, u, v), k.normal(p, u, v)
    d3 = unit(rng.normal(size=(n3, 3)))
    side = np.sign((d3 * N).sum(1))[:, None]
    o3 = S + N * side * ((1 + np.abs(S).max(1)) * RAY_EPS)[:, None]
    o, d = np.concatenate([o1, o2, o3]), np.concatenate([d1, d2, d3]) * rng.uniform(0.5, 2, (n, 1))
    return o.astype(np.float32), d.astype(np.float32), np.repeat([0, 1, 2], [n1, n2, n3])


def test_teapot_rays_vs_float64_reference(teapot):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    n = 12000
    rng = np.random.default_rng(7)
    ref = core_surface(teapot)
    o, d, kind = teapot_rays(ref, rng, n)
    t, prim, p, ng, uv = query(session(teapot), o, d)
    o64, d64 = o.astype(np.float64), d.astype(np.float64)
    dl = np.linalg.norm(d64, axis=1)
    scale = np.abs(o64).max(1) + 3.525  # magnitude of the coordinates involved
    hit = np.isfinite(t)
    assert hit[kind == 1].all(), "a grazing ray through a surface point missed"
    assert 0.3 < hit[kind == 0].mean() < 0.8 and 0.3 < hit[kind == 2].mean() < 0.9

    # 1. Every hit is a true root: its point on the patch lies on the ray, at t.
    patch = (prim[hit] & 0x7FFFFFFF) >> (2 * teapot.subdivision)
    S = ref.evaluate(patch, uv[hit, 0], uv[hit, 1])
    rel = S - o64[hit]
    tp = (rel * d64[hit]).sum(1) / dl[hit] ** 2
    off = np.linalg.norm(rel - tp[:, None] * d64[hit], axis=1)
    assert (off <= 1e-5 * scale[hit]).all(), f"hit off the ray by {(off / scale[hit]).max():.2e} (relative)"
    assert (np.abs(tp - t[hit]) * dl[hit] <= 1e-5 * scale[hit]).all()
    assert (np.linalg.norm(p[hit] - S, axis=1) <= 1e-5 * scale[hit]).all()
    # normals: cross(dS/du, dS/dv), unit, at the reported uv
    nerr = np.linalg.norm(unit(ng[hit].astype(np.float64)) - ref.normal(patch, uv[hit, 0], uv[hit, 1]), axis=1)
    assert nerr.max() < 2e-4, nerr.max()
    # rays leaving the surface never hit it again at the origin
    assert not (hit & (kind == 2) & (t * dl < 4 * RAY_EPS * (1 + np.abs(o64).max(1)))).any()

    # 2. Nothing nearer is missed: roots seeded from a 32 x 32-per-patch tessellation.
    pos, tris, tuv, tpatch = grid_tessellation(ref, 32)
    tm, tri, b1, b2 = session(hg.MeshKernel(pos, tris))._core.intersect(o, d, np.full(n, np.inf, np.float32))
    cand = np.nonzero(np.isfinite(tm))[0]
    ia, ib, ic = tris[tri[cand]].T
    seed = tuv[ia] * (1 - b1[cand] - b2[cand])[:, None] + tuv[ib] * b1[cand][:, None] + tuv[ic] * b2[cand][:, None]
    pc = tpatch[tri[cand]]
    u, v, tr, res = newton64(ref.control_points[pc], o64[cand], d64[cand], seed[:, 0], seed[:, 1])
    real = (res < 1e-10 * scale[cand]) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1) & (tr > 0)
    cand, tr = cand[real], tr[real]
    cos = np.abs((ref.normal(pc[real], u[real], v[real]) * unit(d64[cand])).sum(1))
    # The distance along the ray is ill-conditioned for grazing rays (1 / cos).
    late = (t[cand] - tr) * dl[cand] * np.maximum(cos, 1e-3) > 1e-5 * scale[cand]
    assert hit[cand].all(), f"{(~hit[cand]).sum()} rays missed a true hit"
    assert not late.any(), f"{late.sum()} rays missed a nearer hit"
    assert len(cand) > 0.45 * n  # the reference has roots for most rays
    # where the core hit the reference's root, distances agree
    same = np.abs(t[cand] - tr) * dl[cand] * np.maximum(cos, 1e-3) <= 1e-5 * scale[cand]
    assert same.mean() > 0.95


@pytest.mark.parametrize("level", [0, 2, 5])
def test_subdivision_levels_agree(teapot, level):
    """The BVH subdivision is only an acceleration: hits are the same at any level."""
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    rng = np.random.default_rng(level)
    n = 4000
    o = np.array([1.0, -9, 5]) + rng.normal(size=(n, 3)) * 0.1
    d = rng.uniform([-3, -2, 0], [3.5, 2, 3.2], (n, 3)) - o
    t3, _, _, ng, _ = query(session(teapot), o, d)
    tl = query(session(BezierKernel(teapot.control_points, level)), o, d)[0]
    assert np.array_equal(np.isfinite(t3), np.isfinite(tl))
    h = np.isfinite(t3)
    # distances agree to float precision over the cosine (grazing rays are ill-conditioned)
    cos = np.abs((unit(d[h]) * ng[h]).sum(1))
    assert (np.abs(tl[h] - t3[h]) * np.linalg.norm(d[h], axis=1) * cos < 1e-5 * 10).all()


def test_transformed_teapot(teapot):
    """Node transforms: rotation, non-uniform scale and translation."""
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    a = np.radians(30)
    M = np.array([[np.cos(a), -np.sin(a), 0, 1], [np.sin(a), np.cos(a), 0, -2], [0, 0, 1, 0.5], [0, 0, 0, 1]])
    M = M @ np.diag([0.5, 1.5, 2.0, 1.0])
    rng = np.random.default_rng(5)
    n = 3000
    o = (M @ np.r_[0.25, -10, 5, 1])[:3] + rng.normal(size=(n, 3))
    d = (M[:3, :3] @ rng.uniform([-3, -2, 0], [3.5, 2, 3.2], (n, 3)).T).T + M[:3, 3] - o
    t, prim, p, ng, uv = query(session(teapot, M), o, d)
    h = np.isfinite(t)
    assert h.mean() > 0.4
    ref = core_surface(teapot)
    patch = (prim[h] & 0x7FFFFFFF) >> 6
    S = (M[:3, :3] @ ref.evaluate(patch, uv[h, 0], uv[h, 1]).T).T + M[:3, 3]
    np.testing.assert_allclose(p[h], S, atol=2e-5 * 10)
    np.testing.assert_allclose(o[h] + t[h, None] * d[h], S, atol=2e-4)
    nw = unit((np.linalg.inv(M[:3, :3]).T @ ref.normal(patch, uv[h, 0], uv[h, 1]).T).T)
    assert np.linalg.norm(ng[h] - nw, axis=1).max() < 2e-4


# ---------------------------------------------------------------- watertightness
def edge_targets(k, rng, n):
    """Points on patch edges, corners and poles, and on the boundaries of BVH
    sub-patches and of the quadtree cells inside them (uv on a 2^-(L+4) grid)."""
    L = k.subdivision
    p, u, v = rng.integers(0, k.num_patches, n), rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    mode = rng.integers(0, 4, n)
    grid = rng.integers(0, 2 ** (L + 4) + 1, n) / 2 ** (L + 4)
    u = np.where(mode == 0, grid, np.where(mode >= 2, rng.integers(0, 2, n), u))
    v = np.where(mode == 1, grid, np.where(mode == 2, rng.integers(0, 2, n), v))
    return k.evaluate(p, u, v), k.normal(p, u, v)


@pytest.mark.parametrize("shape,level", [("vase", 1), ("vase", 3), ("cube", 1), ("cube", 4)])
def test_closed_surfaces_are_watertight(shape, level):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    cp = revolved(VASE) if shape == "vase" else pillow_cube()
    k = BezierKernel(cp, level)
    ref = core_surface(k)
    s = session(k)
    rng = np.random.default_rng(level)
    n = 6000
    inside = rng.uniform(-0.3, 0.3, (n, 3))
    # every ray from inside hits, whatever its direction
    t = query(s, inside, rng.normal(size=(n, 3)))[0]
    assert np.isfinite(t).all(), f"{(~np.isfinite(t)).sum()} rays escaped"
    # rays aimed at edges, corners, poles and sub-patch boundaries stop there (or
    # before), from inside and from outside
    tgt, nrm = edge_targets(ref, rng, n)
    for origin in (inside, None):
        if origin is None:
            w = unit(rng.normal(size=(n, 3)))
            w = np.where(((w * nrm).sum(1) < 0)[:, None], -w, w)  # outside: from the normal's side
            origin = tgt + 4 * w
        d = tgt - origin
        t, _, _, ng, _ = query(s, origin, d)
        assert np.isfinite(t).all(), f"{(~np.isfinite(t)).sum()} rays slipped through"
        over = overshoot(t, d, ng) / (np.abs(origin).max(1) + 2)  # relative to the coordinates' size
        assert (over <= 2e-5).all(), f"{(over > 2e-5).sum()} rays passed through an edge (max {over.max():.2e})"
    # and no false hits: rays from outside that point away from the object
    o = 3 * unit(rng.normal(size=(n, 3)))
    d = o + rng.normal(size=(n, 3)) * 0.3
    assert not np.isfinite(query(s, o, d)[0]).any()


def overshoot(t, d, ng):
    """How far beyond the target (at t = 1) a hit is, times the cosine between the
    ray and the surface hit: a float32 ray aimed at an edge may pass just beside
    it and enter the next patch at a grazing angle, where the distance along the
    ray is ill-conditioned (1 / cos); a ray through a crack reaches the far side."""
    cos = np.abs((unit(d) * ng).sum(1))
    return np.maximum(t - 1, 0) * np.linalg.norm(d, axis=1) * cos


def test_teapot_seams(teapot):
    """Rays at the teapot's patch and sub-patch boundaries, its lid apex and bottom
    centre, from outside, hit at the target or before it."""
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    ref = core_surface(teapot)
    rng = np.random.default_rng(11)
    n = 8000
    tgt, nrm = edge_targets(ref, rng, n)
    w = unit(rng.normal(size=(n, 3)))
    w = np.where(((w * nrm).sum(1) < 0)[:, None], -w, w)
    o = tgt + 6 * w
    d = tgt - o
    t, _, _, ng, _ = query(session(teapot), o, d)
    assert np.isfinite(t).all()
    over = overshoot(t, d, ng) / (np.abs(o).max(1) + 3.5)
    assert (over <= 2e-5).all(), f"{(over > 2e-5).sum()} rays passed through a seam (max {over.max():.2e})"


def test_tessellation_is_closed():
    """The welded tessellation of the closed vase is a closed mesh (every edge in
    exactly two triangles): the patches meet exactly along their shared edges."""
    mesh = BezierKernel(revolved(VASE)).tessellate(6)
    e = np.sort(mesh.indices[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert (counts == 2).all()


# ---------------------------------------------------------------- bounds, shadows
def test_bounds_contain_surface(teapot):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    a = np.radians(40)
    M = np.array([[np.cos(a), 0, np.sin(a), 3], [0, 1, 0, 0], [-np.sin(a), 0, np.cos(a), 1], [0, 0, 0, 1]]) @ np.diag([2, 1, 0.5, 1])
    s = session(teapot, M)
    nodes, prim_index = testing.bvh_arrays(s._core)
    leaf = np.nonzero(nodes[:, 7].view(np.uint32) > 0)[0]
    box_of = np.empty((2048, 6), np.float32)
    for i in leaf:
        first, count = nodes[i, 3].view(np.uint32), nodes[i, 7].view(np.uint32)
        box_of[prim_index[first:first + count]] = nodes[i, [0, 1, 2, 4, 5, 6]]
    rng = np.random.default_rng(2)
    sub = np.repeat(np.arange(2048), 40)
    a, b = rng.uniform(0, 1, len(sub)), rng.uniform(0, 1, len(sub))
    a[::7], b[::5] = np.round(a[::7]), np.round(b[::5])  # include sub-patch edges and corners
    patch, cell = sub >> 6, sub & 63
    P = core_surface(teapot).evaluate(patch, ((cell & 7) + a) / 8, ((cell >> 3) + b) / 8)
    W = P @ M[:3, :3].T + M[:3, 3]
    bx = box_of[sub]
    assert (W >= bx[:, :3]).all() and (W <= bx[:, 3:]).all()
    assert (W >= nodes[0, :3]).all() and (W <= nodes[0, 4:7]).all()


def test_shadow_rays_agree_with_closest_hits(teapot):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    s = session(teapot)
    rng = np.random.default_rng(4)
    n = 5000
    o = np.array([0.25, 0, 1.5]) + 6 * unit(rng.normal(size=(n, 3)))
    d = rng.uniform([-3, -2, 0], [3.5, 2, 3.2], (n, 3)) - o
    tmax = rng.uniform(0.2, 1.5, n).astype(np.float32)
    t = query(s, o, d, tmax)[0]
    occ = s._core.occluded(o.astype(np.float32), d.astype(np.float32), tmax)
    assert np.array_equal(occ, np.isfinite(t) & (t < tmax))
    assert 0.1 < occ.mean() < 0.9


def test_flip_normals(teapot):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    o = np.array([[0.0, -8, 1.5]])
    d = np.array([[0.0, 1, 0]])
    n0 = query(session(teapot), o, d)[3]
    n1 = query(session(BezierKernel(teapot.control_points, flip_normals=True)), o, d)[3]
    assert n0[0, 1] < -0.9
    np.testing.assert_allclose(n1, -n0)


# ---------------------------------------------------------------- scene format
def test_json_scene(tmp_path, teapot):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "teapot").write_bytes(TEAPOT.read_bytes())
    one = teapot.control_points[:1].tolist()
    d = {"camera": {"to_world": [{"look_at": {"origin": [0, -10, 4], "target": [0, 0, 1.5], "up": [0, 0, 1]}}], "width": 8, "height": 8},
         "kernels": {"tp": {"type": "bezier", "file": "p/teapot"},
                     "one": {"type": "bezier", "patches": one, "subdivision": 2, "flip_normals": True}},
         "nodes": [{"kernel": "tp"}, {"kernel": "one", "transform": [{"translate": [5, 0, 0]}]}]}
    (tmp_path / "s.json").write_text(json.dumps(d))
    scene = hg.load_file(tmp_path / "s.json")
    ks = [n.kernel for n in scene.root.children]
    np.testing.assert_array_equal(ks[0].control_points, teapot.control_points)
    assert ks[1].subdivision == 2 and ks[1].flip_normals and ks[1].num_patches == 1
    spec = ks[1].spec()
    again = BezierKernel.from_spec(json.loads(json.dumps(spec)), "x")
    np.testing.assert_array_equal(again.control_points, ks[1].control_points)
    assert again.subdivision == 2 and again.flip_normals
    t = testing.surfaces(hg.Session(scene, device="cpu")._core, np.float32([[0, -8, 1.5]]), np.float32([[0, 1, 0]]), np.float32([np.inf]))[0]
    assert 5 < t[0] < 7


@pytest.mark.parametrize("kernel,message", [
    ({"type": "bezier"}, "exactly one of 'file'"),
    ({"type": "bezier", "file": "t", "patches": [[[0, 0, 0]] * 16]}, None),
    ({"type": "bezier", "file": "missing"}, "Bezier patch file not found"),
    ({"type": "bezier", "patches": [[[0, 0, 0]] * 15]}, "kernels.k"),
    ({"type": "bezier", "patches": [[[0, 0, 0]] * 16], "subdivision": 9}, "subdivision"),
    ({"type": "bezier", "patches": [[[0, 0, 0]] * 16], "radius": 1}, "radius"),
])
def test_json_errors(tmp_path, kernel, message):
    d = {"kernels": {"k": kernel}, "nodes": [{"kernel": "k"}]}
    with pytest.raises(SceneError, match=message):
        hg.load_dict(d, base_dir=tmp_path)


def test_an_emitter_without_area_sampling():
    d = {"kernels": {"k": {"type": "bezier", "patches": [[[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0],
                                                          [0, 1, 0], [1, 1, 0], [2, 1, 0], [3, 1, 0],
                                                          [0, 2, 0], [1, 2, 0], [2, 2, 0], [3, 2, 0],
                                                          [0, 3, 0], [1, 3, 0], [2, 3, 0], [3, 3, 0]]]}},
         "nodes": [{"kernel": "k", "emitter": {"type": "area", "radiance": [1, 1, 1]}}]}
    with pytest.warns(hg.SceneWarning, match="bezier has no area sampling"):
        hg.Session(hg.load_dict(d))


# ---------------------------------------------------------------- image
def teapot_scene(kernel):
    root = hg.Node("root")
    root.add_child(hg.Node("teapot", kernel=kernel, material=hg.Material("m", reflectance=[0.7, 0.5, 0.3])))
    root.add_child(hg.Node("floor", kernel=hg.scene.shapes.rectangle(), transform=np.diag([20, 20, 1, 1.0]),
                           material=hg.Material("f", reflectance=0.5)))
    root.add_child(hg.Node("sky", kernel=hg.ConstantLightKernel([0.6, 0.6, 0.6])))
    root.add_child(hg.Node("sun", kernel=hg.DirectionalLightKernel([2.0, 2.0, 2.0]),
                           transform=hg.look_at([0, 0, 0], [-0.4, 0.6, -1], [0, 0, 1])))
    cam = hg.Camera.look_at([1.5, -7.5, 4.5], [0.2, 0, 1.3], [0, 0, 1], fov=38, width=64, height=48)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=3))


def test_render_matches_fine_tessellation(teapot, device):
    """The Bezier teapot against a 32 x 32-per-patch tessellation (65k triangles, exact
    vertex normals) in the same scene, independent seeds: the squared difference is
    what the two renders' noise explains. A 2 x 2 tessellation fails the same bound."""
    spp = 128
    images = {}
    for name, kern, seed in (("bezier", teapot, 1), ("fine", teapot.tessellate(32), 2), ("coarse", teapot.tessellate(2), 3)):
        # i.i.d. samples: the statistic uses Session.variance()
        s = hg.Session(iid(teapot_scene(kern)), seed=seed, device=device)
        s.render_pass(spp)
        images[name] = (s.image(), s.variance())
    img, var = images["bezier"]
    assert np.isfinite(img).all() and img.mean() > 0.1
    ratio = {}
    for name in ("fine", "coarse"):
        ref, rvar = images[name]
        ratio[name] = ((img - ref) ** 2).sum() / (var + rvar).sum()
        rel_mse = ((img - ref) ** 2).mean() / (ref ** 2).mean()
        print(f"{name}: squared error / noise {ratio[name]:.3f}, relative MSE {rel_mse:.2e}")
    assert ratio["fine"] < 1.15, ratio
    assert ratio["coarse"] > 1.5, ratio
