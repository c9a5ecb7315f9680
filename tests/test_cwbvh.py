"""The compressed wide BVH (bvh/cwbvh.h, bvh/cwbvh_traverse.h; Ylitie et al. 2017), the GPU-style
traversal, run on the CPU: its closest and any hits equal the wide traversal's on many random rays
(meshes large and degenerate, huge and tiny coordinates, analytic shapes, alpha cut-outs), the
conversion checked independently in NumPy (conservative and tight 8-bit planes, renumbering,
blocks), determinism, the stack-overflow fallback, whole renders, and the CUDA device path (skipped
without a GPU)."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from hybridgi import _core
from hybridgi.scene.analytic.cylinder import CylinderKernel
from hybridgi.scene.analytic.disk import DiskKernel
from hybridgi.scene.analytic.rectangle import RectangleKernel
from hybridgi.scene.analytic.sphere import SphereKernel

from conftest import mesh_scene
from test_bvh import random_rays, random_soup, spot_mesh
from test_ploc import torus

gpu = pytest.mark.skipif(not _core.cuda_available() or _core.cuda_device_count()[0] == 0,
                         reason="no CUDA device (or built without CUDA)")

STACK = 32  # cwbvh_traverse.h kCwStackSize

CW_DTYPE = np.dtype({"names": ["p", "e", "imask", "child_base", "block_base", "meta", "qlo", "qhi"],
                     "formats": [("<f4", 3), ("i1", 3), "u1", "<u4", "<u4", ("u1", 8), ("u1", (3, 8)), ("u1", (3, 8))],
                     "offsets": [0, 12, 15, 16, 20, 24, 32, 56], "itemsize": 80})
WIDE_DTYPE = np.dtype({"names": ["lo", "hi", "child", "count"],
                       "formats": [("<f4", (3, 8)), ("<f4", (3, 8)), ("<u4", 8), ("<u4", 8)],
                       "offsets": [0, 96, 192, 224], "itemsize": 256})
EMPTY = 0xFFFFFFFF


def compare_traversals(session, o, d, tmax=None, max_tie_fraction=1e-3, mesh=None, finite_math=True):
    """Closest hits of the compressed traversal equal the wide one's: the same t (bit for bit)
    and primitive, except exact ties (two primitives at the same t; counted and bounded); any-hit
    says occluded exactly where there is a closest hit; no ray overflows the default stack; with
    a 2-entry stack rays overflow, fall back to the wide traversal and still agree.
    Returns (hit mask, number of prim ties)."""
    n = len(o)
    tmax = np.full(n, np.inf, np.float32) if tmax is None else np.ascontiguousarray(tmax, np.float32)
    o, d = np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)
    tw, pw, b1w, b2w, aw, _ = testing.trace_test(session._core, o, d, tmax, "wide", STACK)
    tc, pc, b1c, b2c, ac, ovf = testing.trace_test(session._core, o, d, tmax, "cwbvh", STACK)
    found = np.isfinite(tw)
    np.testing.assert_array_equal(np.isfinite(tc), found)
    # Ties: two primitives at the same t, or within a few ulps of it (the triangle test's range
    # check T <= det * tmax rounds, so which of two near-coincident hits wins depends on the
    # order they are met in; brute force itself agrees only to 1e-6, tests/test_bvh.py).
    same = (pc == pw) & (tc == tw)
    np.testing.assert_array_equal(tc[found & (pc == pw)], tw[found & (pc == pw)])
    near = np.abs(tc[found] - tw[found]) <= 4e-7 * np.abs(tw[found])
    assert near.all(), np.abs(tc[found] - tw[found]).max()
    np.testing.assert_array_equal(b1c[same], b1w[same])
    np.testing.assert_array_equal(b2c[same], b2w[same])
    ties = int((found & ~same).sum())
    if mesh is not None and ties:  # both primitives of a tie really are hit at (nearly) that t
        pos, idx = mesh
        k = np.nonzero(found & ~same)[0]
        for prim, t in ((pw[k], tw[k]), (pc[k], tc[k])):
            tt = np.array([_core.testing.brute_force_intersect(pos, idx[p:p + 1], o[i:i + 1], d[i:i + 1])[0][0]
                           for i, p in zip(k, prim)])
            np.testing.assert_allclose(tt, t, rtol=1e-6)
    assert ties <= max_tie_fraction * max(found.sum(), 1), (ties, found.sum())
    # (finite_math=False: coordinates whose cubes overflow, where the triangle test itself is
    # inconsistent; then only the two traversals' any-hit answers are compared)
    np.testing.assert_array_equal(ac, aw)
    if finite_math:
        np.testing.assert_array_equal(aw.astype(bool), found)
    assert ovf == 0, f"{ovf} rays overflowed the {STACK}-entry stack"
    t2, p2, _, _, a2, ovf2 = testing.trace_test(session._core, o, d, tmax, "cwbvh", 2)
    np.testing.assert_array_equal(np.isfinite(t2), found)
    assert np.all(np.abs(t2[found] - tw[found]) <= 4e-7 * np.abs(tw[found]))
    np.testing.assert_array_equal(a2, aw)
    # Nothing closer than the closest hit (any-hit over a range ending just before it).
    if found.any():
        short = (tw[found] * np.float32(0.999)).astype(np.float32)
        _, _, _, _, a_short, _ = testing.trace_test(session._core, o[found], d[found], short, "cwbvh", STACK)
        assert not a_short.any()
    return found, ties, ovf2


def check_conversion(session):
    """Independent check of the compressed tree against the wide tree it came from."""
    a = testing.cwbvh_arrays(session._core)
    cw = a["nodes"].reshape(-1).view(CW_DTYPE)
    wide = a["wide_nodes"].reshape(-1).view(WIDE_DTYPE)
    n = len(wide)
    assert len(cw) == n
    ni, perm = a["new_index"].astype(np.int64), a["perm"]
    assert ni[0] == 0 and np.array_equal(np.sort(ni), np.arange(n)), "renumbering is a permutation, root first"
    c = cw[ni]  # compressed node of each wide node
    e = c["e"].astype(np.int64)
    assert e.min() >= -126 and e.max() <= 120
    s = np.ldexp(np.float32(1), e).astype(np.float32)  # (n, 3)
    p = c["p"]
    lanes = (perm[:, None] >> (4 * np.arange(8, dtype=np.uint32))) & 0xF  # (n, 8): wide lane per slot
    valid = lanes < 8
    lane = np.where(valid, lanes, 0).astype(np.int64)
    rows = np.arange(n)[:, None]
    cnt = np.where(valid, wide["count"][rows, lane], EMPTY)
    child = wide["child"][rows, lane]
    # every wide child in exactly one slot
    nvalid = (wide["count"] != EMPTY).sum(1)
    assert np.array_equal(valid.sum(1), nvalid)
    for k in range(8):
        m = valid[:, k:k + 1] & valid & (np.arange(8) > k)
        assert not np.any(m & (lanes == lanes[:, k:k + 1])), "a lane in two slots"
    interior = valid & (cnt == 0)
    imask_bits = (c["imask"][:, None] >> np.arange(8)) & 1
    assert np.array_equal(imask_bits.astype(bool), interior)
    tris, shapes = (cnt & 0xFFFF).astype(np.int64), (cnt >> 16).astype(np.int64)
    tb, sb = (tris + 3) // 4, (shapes + 3) // 4
    leaf = valid & ~interior
    meta = c["meta"].astype(np.int64)
    assert np.array_equal(meta, np.where(leaf, tb | (sb << 4), 0))
    # interior children: contiguous from child_base in slot order
    rank = np.cumsum(interior, 1) - interior
    want = c["child_base"][:, None].astype(np.int64) + rank
    assert np.array_equal(np.where(interior, ni[np.where(interior, child, 0)], 0), np.where(interior, want, 0))
    # planes: conservative (contain the wide box) and tight (the next grid step would not)
    plane = lambda q, ax: (p[:, ax:ax + 1] + q.astype(np.float32) * s[:, ax:ax + 1]).astype(np.float32)
    for ax in range(3):
        lo = np.take_along_axis(wide["lo"][:, ax, :], lane, 1)
        hi = np.take_along_axis(wide["hi"][:, ax, :], lane, 1)
        ql, qh = c["qlo"][:, ax, :].astype(np.int64), c["qhi"][:, ax, :].astype(np.int64)
        pl, ph = plane(ql, ax), plane(qh, ax)
        assert np.all(~valid | (pl <= lo)) and np.all(~valid | (ph >= hi)), "quantized box does not contain the child"
        assert np.all(~valid | (ql == 255) | (plane(np.minimum(ql + 1, 255), ax) > lo)), "lo plane not tight"
        assert np.all(~valid | (qh == 0) | (plane(np.maximum(qh - 1, 0), ax) < hi)), "hi plane not tight"
        # (ql > qh happens: far from the origin p + q s plateaus over several q; still conservative)
        # origin: the lowest child plane; exponent: the smallest whose 255 steps reach the highest
        lo_min = np.where(valid, lo, np.inf).min(1)
        hi_max = np.where(valid, hi, -np.inf).max(1)
        assert np.array_equal(p[:, ax], lo_min.astype(np.float32))
        smaller = np.ldexp(np.float32(1), np.maximum(e[:, ax] - 1, -126)).astype(np.float32)
        reach = (p[:, ax] + np.float32(255) * smaller).astype(np.float32)
        assert np.all((e[:, ax] == -126) | (reach < hi_max)), "exponent not minimal"
    # leaf blocks: the wide tree's blocks of that leaf, copied in slot order from block_base
    blocks, wblocks = a["blocks"], a["wide_blocks"]
    off = c["block_base"][:, None].astype(np.int64) + np.cumsum(np.where(leaf, tb + sb, 0), 1) - np.where(leaf, tb + sb, 0)
    for k in range(2 * 15):
        m = leaf & (tb + sb > k)
        if not m.any():
            break
        assert np.array_equal(blocks[off[m] + k], wblocks[child[m].astype(np.int64) + k])
    assert len(blocks) == int(np.where(leaf, tb + sb, 0).sum())
    return a


def wide_depth(a):
    """Depth of the compressed tree (root 0) from its child ranges."""
    cw = a["nodes"].reshape(-1).view(CW_DTYPE)
    depth = np.full(len(cw), -1, np.int64)
    depth[0] = 0
    frontier = [0]
    while frontier:
        nxt = []
        for i in frontier:
            k = int(bin(int(cw["imask"][i])).count("1"))
            for j in range(int(cw["child_base"][i]), int(cw["child_base"][i]) + k):
                assert depth[j] == -1
                depth[j] = depth[i] + 1
                nxt.append(j)
        frontier = nxt
    assert (depth >= 0).all(), "every node reachable once"
    return int(depth.max())


def rays64(rng, n, pos):
    """random_rays computed in float64 (a box far from the origin and small against its
    distance leaves float32 differences of zero)."""
    p = pos.astype(np.float64)
    lo, hi = p.min(0), p.max(0)
    c, e = (lo + hi) / 2, (hi - lo) / 2
    rel_o = e * rng.uniform(-1.5, 1.5, (n, 3))
    d = e * rng.uniform(-1, 1, (n, 3)) - rel_o
    d[: n // 4] = rng.normal(size=(n // 4, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return (c + rel_o).astype(np.float32), d.astype(np.float32)


def session_for(pos, idx, builder="binned", **kw):
    return hg.Session(mesh_scene(pos, idx), bvh_builder=builder, **kw)


# ------------------------------------------------------------------ triangle meshes
@pytest.mark.parametrize("builder", ["binned", "sbvh", "ploc"])
@pytest.mark.parametrize("which", ["soup", "spot"])
def test_closest_and_any_hit_equal_the_wide_traversal(rng, which, builder):
    # 10,000 triangles: a soup of 3,000 makes a tree too shallow for the 2-entry stack to overflow
    pos, idx = random_soup(rng, 10_000) if which == "soup" else spot_mesh()
    s = session_for(pos, idx, builder)
    o, d = random_rays(rng, 60_000, pos)
    found, ties, ovf2 = compare_traversals(s, o, d, mesh=(pos, idx))
    assert found.sum() > 15_000 and ovf2 > 0, (found.sum(), ovf2)
    # finite ray ranges too
    tm = rng.uniform(0.0, 3.0, len(o)).astype(np.float32)
    compare_traversals(s, o, d, tm)
    check_conversion(s)


def test_million_triangle_torus():
    rng = np.random.default_rng(7)
    pos, idx = torus(1000, 500)
    s = session_for(pos, idx)
    o, d = random_rays(rng, 40_000, pos)
    found, _, _ = compare_traversals(s, o, d)
    assert found.sum() > 20_000
    a = check_conversion(s)
    depth = wide_depth(a)
    assert depth < STACK, depth


def flat_and_degenerate(rng):
    """A flat grid (every z = 0), slivers 1e-7 wide, zero-area triangles (repeated and collinear
    vertices), exact duplicates (ties) and axis-aligned quads."""
    g = np.linspace(-1, 1, 31, dtype=np.float32)
    X, Y = np.meshgrid(g, g)
    P = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(30), np.arange(30), indexing="ij")
    a = (i * 31 + j).ravel()
    quads = np.concatenate([np.stack([a, a + 1, a + 32], 1), np.stack([a, a + 32, a + 31], 1)])
    parts = [P[quads].reshape(-1, 3)]
    c = rng.uniform(-1, 1, (300, 1, 3)).astype(np.float32)
    sliver = c + np.array([[0, 0, 0], [0.3, 0, 0], [0.15, 1e-7, 0]], np.float32)
    parts.append(sliver.reshape(-1, 3))
    pt = rng.uniform(-1, 1, (200, 1, 3)).astype(np.float32)
    parts.append(np.repeat(pt, 3, 1).reshape(-1, 3))  # points
    base = rng.uniform(-1, 1, (200, 1, 3)).astype(np.float32)
    step = rng.normal(size=(200, 1, 3)).astype(np.float32) * 0.1
    parts.append((base + step * np.array([0, 1, 2], np.float32)[None, :, None]).reshape(-1, 3))  # collinear
    dup = (rng.uniform(-1, 1, (100, 1, 3)) + 0.2 * rng.normal(size=(100, 3, 3))).astype(np.float32)
    parts.append(np.concatenate([dup, dup, dup]).reshape(-1, 3))  # each three times
    pos = np.concatenate(parts).astype(np.float32)
    return pos, np.arange(len(pos), dtype=np.uint32).reshape(-1, 3)


@pytest.mark.parametrize("builder", ["binned", "sbvh", "ploc"])
def test_flat_thin_degenerate_and_duplicate_triangles(rng, builder):
    pos, idx = flat_and_degenerate(rng)
    s = session_for(pos, idx, builder)
    o, d = random_rays(rng, 40_000, pos)
    # rays along the flat grid's plane and axis-aligned rays (zero direction components)
    o2 = rng.uniform(-1.2, 1.2, (4000, 3)).astype(np.float32)
    d2 = np.zeros((4000, 3), np.float32)
    d2[np.arange(4000), rng.integers(0, 3, 4000)] = rng.choice([-1.0, 1.0], 4000)
    o = np.concatenate([o, o2]); d = np.concatenate([d, d2])
    o[:2000, 2] = 0.0
    d[:2000, 2] = 0.0
    d[:2000] /= np.maximum(np.linalg.norm(d[:2000], axis=1, keepdims=True), 1e-12)
    d[:2000][np.linalg.norm(d[:2000], axis=1) == 0] = [1, 0, 0]
    found, ties, _ = compare_traversals(s, o, d, max_tie_fraction=0.05, mesh=(pos, idx))
    assert found.sum() > 10_000
    check_conversion(s)


# The watertight triangle test forms cubes of coordinates, so it hits nothing beyond about 1e12
# or below 1e-12 (both traversals alike); the grids are checked at 1e30 and 1e-30 all the same.
@pytest.mark.parametrize("scale,offset,hits", [(1e11, 0.0, True), (1e-10, 0.0, True), (1.0, 1e5, True), (1e-2, 1e3, True),
                                               (1.0, -3e6, True), (1e30, 0.0, False), (1e-30, 0.0, False),
                                               (1e-5, 1.0, True), (1e18, 1e20, False)])
def test_huge_and_tiny_coordinates(rng, scale, offset, hits):
    pos, idx = random_soup(rng, 2000)
    pos = (pos.astype(np.float64) * scale + offset).astype(np.float32)
    s = session_for(pos, idx)
    o, d = rays64(rng, 30_000, pos)
    # far from the origin the soup snaps to a coarse float grid: many coplanar, coincident triangles
    found, _, _ = compare_traversals(s, o, d, max_tie_fraction=0.01 if offset else 1e-3, mesh=(pos, idx),
                                   finite_math=hits)
    assert (found.sum() > 3000) == hits, found.sum()
    check_conversion(s)


def test_mixed_magnitudes(rng):
    # most triangles near the origin, a few far away: the root's grid is coarse, its children's fine
    pos, idx = random_soup(rng, 2000)
    far = (rng.uniform(-1, 1, (30, 1, 3)) * 1e10 + rng.normal(size=(30, 3, 3)) * 1e8).reshape(-1, 3)
    pos = np.concatenate([pos, far.astype(np.float32)])
    idx = np.arange(len(pos), dtype=np.uint32).reshape(-1, 3)
    s = session_for(pos, idx)
    o, d = random_rays(rng, 20_000, pos[:6000])
    found, _, _ = compare_traversals(s, o, d)
    assert found.sum() > 3000
    check_conversion(s)


def test_a_scene_too_large_for_the_grid_keeps_the_wide_traversal():
    tri = np.array([[-3e38, 0, 0], [-3e38, 1, 0], [-3e38, 0, 1], [3e38, 0, 0], [3e38, 1, 0], [3e38, 0, 1]], np.float32)
    s = session_for(tri, np.arange(6, dtype=np.uint32).reshape(2, 3), bvh_traversal="cwbvh")
    assert s.stats["bvh_traversal"] == "wide"
    assert "cwbvh traversal not used" in s.stats["bvh_note"] and "8-bit grid" in s.stats["bvh_note"]
    hit = s.ray_intersect(np.array([[0, 0.2, 0.2]], np.float32), np.array([[1, 0, 0]], np.float32))
    assert hit["prim"][0] == 1


# ------------------------------------------------------------------ shapes and alpha
def mixed_scene(rng, n_shapes=60, alpha=None, soup=800):
    """A triangle soup and spheres, rectangles, disks and cylinders under random affine maps;
    optionally an alpha texture (fractional values: stochastic cut-outs) on everything."""
    root = hg.Node("root")
    mat = hg.Material("m", reflectance=0.5, alpha=alpha)
    pos, idx = random_soup(rng, soup)
    uv = rng.uniform(0, 1, (len(pos), 2)).astype(np.float32)
    root.add_child(hg.Node("soup", kernel=hg.MeshKernel(pos, idx, uvs=uv), material=mat))
    kinds = [SphereKernel, RectangleKernel, DiskKernel, CylinderKernel]
    for k in range(n_shapes):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        m = np.eye(4)
        m[:3, :3] = q @ np.diag(rng.uniform(0.05, 0.4, 3))
        m[:3, 3] = rng.uniform(-1, 1, 3)
        root.add_child(hg.Node(f"s{k}", kernel=kinds[k % 4](), transform=m, material=mat))
    return hg.Scene(root, camera=hg.Camera(width=4, height=4)), pos


@pytest.mark.parametrize("builder", ["binned", "ploc"])
def test_meshes_and_analytic_shapes(rng, builder):
    scene, pos = mixed_scene(rng)
    s = hg.Session(scene, bvh_builder=builder)
    o, d = random_rays(rng, 40_000, pos)
    found, _, _ = compare_traversals(s, o, d)
    tc, pc = testing.trace_test(s._core, o, d, np.full(len(o), np.inf, np.float32), "cwbvh", STACK)[:2]
    shape_hits = (pc >= 0) & ((pc & 0x80000000) != 0)
    assert found.sum() > 10_000 and shape_hits.sum() > 2000
    check_conversion(s)


def test_alpha_cutouts(rng):
    tex = rng.uniform(0, 1, (8, 8, 4)).astype(np.float32)
    tex[..., 3] = np.where(rng.uniform(size=(8, 8)) < 0.3, 0.0, rng.uniform(0.2, 1.0, (8, 8)))
    alpha = hg.scene.graph.Texture(tex, filter="nearest", wrap="repeat")
    scene, pos = mixed_scene(np.random.default_rng(99), alpha=alpha)
    s = hg.Session(scene)
    o, d = random_rays(rng, 40_000, pos)
    found, _, _ = compare_traversals(s, o, d)
    assert found.sum() > 5000
    # the cut-outs matter: the same scene without them has other hits on many rays
    opaque, _ = mixed_scene(np.random.default_rng(99))
    t_opaque = testing.trace_test(hg.Session(opaque)._core, o, d, np.full(len(o), np.inf, np.float32), "cwbvh", STACK)[0]
    t_alpha = testing.trace_test(s._core, o, d, np.full(len(o), np.inf, np.float32), "cwbvh", STACK)[0]
    assert (t_opaque != t_alpha).mean() > 0.05


def test_conversion_is_deterministic():
    pos, idx = torus(300, 150)
    s = session_for(pos, idx, "ploc")
    a, b = testing.cwbvh_arrays(s._core, 1), testing.cwbvh_arrays(s._core, 2)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    s2 = session_for(pos, idx, "ploc")
    c = testing.cwbvh_arrays(s2._core, 2)
    np.testing.assert_array_equal(a["nodes"], c["nodes"])


# ------------------------------------------------------------------ sessions and renders
def test_session_option_and_errors(monkeypatch):
    pos, idx = random_soup(np.random.default_rng(1), 50)
    assert session_for(pos, idx).stats["bvh_traversal"] == "wide"
    s = session_for(pos, idx, bvh_traversal="cwbvh")
    assert s.stats["bvh_traversal"] == "cwbvh" and s.bvh_traversal == "cwbvh"
    with pytest.raises(hg.SceneError, match="bvh_traversal must be"):
        session_for(pos, idx, bvh_traversal="bvh4")
    from hybridgi.render import GPU_TRAVERSAL_DEFAULT, _resolve_traversal
    assert _resolve_traversal(None, "cpu") == "wide"
    monkeypatch.delenv("HYBRIDGI_GPU_TRAVERSAL", raising=False)
    assert _resolve_traversal(None, "cuda") == GPU_TRAVERSAL_DEFAULT
    monkeypatch.setenv("HYBRIDGI_GPU_TRAVERSAL", "cwbvh")
    assert _resolve_traversal(None, "cuda") == "cwbvh" and _resolve_traversal("wide", "cuda") == "wide"
    monkeypatch.setenv("HYBRIDGI_GPU_TRAVERSAL", "fast")
    with pytest.raises(hg.SceneError, match="HYBRIDGI_GPU_TRAVERSAL"):
        _resolve_traversal(None, "cuda")


def _small(scene, w=48):
    scene.camera.width = scene.camera.height = w
    return scene


def test_cornell_box_render_is_bit_identical():
    imgs = []
    for tr in ("wide", "cwbvh"):
        s = hg.Session(_small(hg.cornell_box()), seed=3, max_depth=6, bvh_traversal=tr)
        st = s.render_pass(8)
        assert st["bvh_traversal"] == tr
        imgs.append(s.image())
    assert imgs[0].mean() > 0.05
    np.testing.assert_array_equal(imgs[0], imgs[1])


def test_render_with_shapes_alpha_and_refit_is_identical(rng):
    tex = np.ones((4, 4, 4), np.float32)
    tex[::2, ::2, 3] = 0.0
    tex[1::2, ::2, 3] = 0.5
    scene = _small(hg.cornell_box(), 32)
    alpha = hg.scene.graph.Texture(tex, filter="nearest")
    m = np.diag([0.3, 0.3, 0.3, 1.0]); m[:3, 3] = [0.2, -0.3, 0.1]
    scene.root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=m, material=hg.Material("b", reflectance=0.7)))
    m2 = np.diag([0.5, 0.5, 1.0, 1.0]); m2[:3, 3] = [-0.2, 0.2, 0.3]
    scene.root.add_child(hg.Node("screen", kernel=RectangleKernel(), transform=m2,
                                 material=hg.Material("s", reflectance=0.5, two_sided=True, alpha=alpha)))
    imgs = []
    for tr in ("wide", "cwbvh"):
        s = hg.Session(scene, seed=5, max_depth=4, bvh_traversal=tr)
        s.render_pass(4)
        imgs.append(s.image())
    np.testing.assert_array_equal(imgs[0], imgs[1])
    # A deforming mesh: the refit path rebuilds the compressed tree too.
    pos, idx = torus(60, 30)
    sc = _small(mesh_scene(pos, idx, 24, 24), 24)
    res = []
    for tr in ("wide", "cwbvh"):
        s = hg.Session(sc, bvh_traversal=tr, bvh_update="refit")
        node = sc.root.children[0]
        sc.set_vertices(node, pos * np.float32(1.1))
        rng2 = np.random.default_rng(2)
        o, d = random_rays(rng2, 5000, pos * 1.1)
        h = s.ray_intersect(o, d)
        assert s.stats["bvh_update"] == "refit" and s.stats["bvh_traversal"] == tr
        res.append(h["t"])
        sc.set_vertices(node, pos)
    np.testing.assert_array_equal(res[0], res[1])
    assert np.isfinite(res[0]).sum() > 1000


# ------------------------------------------------------------------ CUDA
@gpu
@pytest.mark.parametrize("which", ["cbox", "torus"])
def test_cuda_renders_agree_between_traversals(which):
    scene = _small(hg.cornell_box(), 64)
    if which == "torus":  # 80k triangles in the box
        pos, idx = torus(200, 200)
        p = pos - (pos.max(0) + pos.min(0)) / 2
        scene.root.add_child(hg.Node("torus", kernel=hg.MeshKernel((p * (1.1 / np.abs(p).max())).astype(np.float32), idx),
                                     material=hg.Material("torus", reflectance=(0.7, 0.6, 0.4))))
    imgs = []
    for tr in ("wide", "cwbvh"):
        s = hg.Session(scene, seed=9, device="cuda", bvh_traversal=tr)
        st = s.render_pass(16)
        assert st["bvh_traversal"] == tr, st.get("traversal_note")
        imgs.append(s.image())
    assert imgs[0].max() > 0
    # the same closest hits give the same image; allow rare exact-tie pixels
    differ = np.any(imgs[0] != imgs[1], axis=-1)
    assert differ.mean() < 0.01, differ.mean()


@gpu
def test_cuda_cwbvh_render_matches_cpu_cwbvh_in_expectation():
    scene = _small(hg.cornell_box(), 32)
    means = []
    for dev in ("cpu", "cuda"):
        s = hg.Session(scene, seed=1, device=dev, max_depth=4, bvh_traversal="cwbvh")
        s.render_pass(256)
        means.append((s.image().mean(), s.variance().mean()))
    (m0, v0), (m1, v1) = means
    assert abs(m0 - m1) < 5 * np.sqrt((v0 + v1) / (32 * 32)) + 1e-4
