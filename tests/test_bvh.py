"""BVH, the builders (binned SAH, SBVH, PLOC): closest hit equals brute force, any-hit agrees, builder
invariants, watertightness."""
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from hybridgi import _core
from hybridgi.io.obj import load_obj

from conftest import mesh_scene

DATA = Path(__file__).parent / "data"


def random_soup(rng, n):
    centers = rng.uniform(-1, 1, (n, 1, 3))
    sizes = rng.uniform(0.01, 0.3, (n, 1, 1))
    tris = centers + sizes * rng.normal(size=(n, 3, 3))
    return tris.reshape(-1, 3).astype(np.float32), np.arange(3 * n, dtype=np.uint32).reshape(-1, 3)


def spot_mesh():
    k = load_obj(DATA / "meshes" / "spot.obj")
    return k.positions, k.indices


def random_rays(rng, n, pos):
    """Origins around the mesh's box, aimed at random points inside it (plus some random directions)."""
    lo, hi = pos.min(0), pos.max(0)
    c, e = (lo + hi) / 2, (hi - lo) / 2
    o = c + e * rng.uniform(-1.5, 1.5, (n, 3))
    d = c + e * rng.uniform(-1, 1, (n, 3)) - o
    d[: n // 4] = rng.normal(size=(n // 4, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o.astype(np.float32), d.astype(np.float32)


BUILDERS = ["binned", "sbvh", "ploc"]


@pytest.mark.parametrize("builder", BUILDERS)
@pytest.mark.parametrize("which", ["soup", "spot"])
def test_closest_and_any_hit_match_brute_force(rng, which, builder):
    pos, idx = random_soup(rng, 3000) if which == "soup" else spot_mesh()
    session = hg.Session(mesh_scene(pos, idx), bvh_builder=builder)
    assert session.stats["bvh_builder"] == builder
    o, d = random_rays(rng, 100_000, pos)
    hit = session.ray_intersect(o, d)
    t_ref, prim_ref = _core.testing.brute_force_intersect(pos, idx, o, d)
    found = np.isfinite(t_ref)
    assert found.sum() > 20_000, "test rays should hit often"
    np.testing.assert_array_equal(np.isfinite(hit["t"]), found)
    np.testing.assert_allclose(hit["t"][found], t_ref[found], rtol=1e-6)
    # Same primitive unless two triangles tie exactly at the hit distance.
    differ = found & (hit["prim"] != prim_ref)
    assert np.all(hit["t"][differ] == t_ref[differ])
    assert differ.mean() < 1e-3
    # Any-hit: occluded over (0, inf) iff there is a hit; nothing is closer than the closest hit.
    np.testing.assert_array_equal(session.ray_test(o, d), found)
    short = np.where(found, t_ref * 0.999, np.float32(1.0)).astype(np.float32)
    assert not session.ray_test(o[found], d[found], short[found]).any()


def _leaf_and_bounds_invariants(session, pos, idx):
    nodes, prim_index = testing.bvh_arrays(session._core)
    if session.stats["bvh_builder"] == "sbvh" and session.stats["bvh_update"] == "build":
        # split references: a triangle in several leaves, each box cut to its piece (test_sbvh.py)
        from test_sbvh import check_cover
        check_cover(nodes, prim_index, pos, idx)
        return
    raw = nodes.view(np.uint32)
    lo, hi = nodes[:, 0:3], nodes[:, 4:7]
    first, count = raw[:, 3], raw[:, 7]
    tri_lo = pos[idx].min(axis=1)
    tri_hi = pos[idx].max(axis=1)
    seen = np.zeros(len(idx), np.int64)
    stack = [0]
    while stack:
        n = stack.pop()
        if count[n]:
            ps = prim_index[first[n]:first[n] + count[n]]
            np.add.at(seen, ps, 1)
            assert np.all(tri_lo[ps] >= lo[n]) and np.all(tri_hi[ps] <= hi[n]), "leaf box must hold its triangles"
        else:
            for c in (first[n], first[n] + 1):
                assert np.all(lo[c] >= lo[n]) and np.all(hi[c] <= hi[n]), "child box must lie inside the parent's"
                stack.append(c)
    if session.stats["bvh_builder"] == "sbvh":  # a refit tree: split references keep their leaves
        assert np.all(seen >= 1)
    else:
        np.testing.assert_array_equal(seen, 1)  # every primitive in exactly one leaf


@pytest.mark.parametrize("builder", BUILDERS)
def test_builder_invariants(rng, builder):
    for pos, idx in (random_soup(rng, 5000), spot_mesh()):
        s = hg.Session(mesh_scene(pos, idx), bvh_builder=builder)
        _leaf_and_bounds_invariants(s, pos, idx)
        assert s.stats["primitives"] == len(idx)
        assert s.stats["sah_cost"] > 0 and s.stats["bvh_depth"] < 64


@pytest.mark.parametrize("builder", BUILDERS)
def test_build_is_identical_for_any_thread_count(rng, builder):
    pos, idx = random_soup(rng, 20000)
    a = testing.bvh_arrays(hg.Session(mesh_scene(pos, idx), threads=1, bvh_builder=builder)._core)
    b = testing.bvh_arrays(hg.Session(mesh_scene(pos, idx), threads=2, bvh_builder=builder)._core)
    np.testing.assert_array_equal(a[0].view(np.uint32), b[0].view(np.uint32))
    np.testing.assert_array_equal(a[1], b[1])


def _median_split_sah(lo, hi, leaf=16, traversal=2.0, block=4):
    """SAH cost of an object-median tree with leaves of at most `leaf` triangles, in the builders'
    own metric (bvh_sah_cost, build_result.h; BuildConfig's defaults): `traversal` per interior node,
    1 per leaf block of `block` triangles, each weighted by its area relative to the root's. The
    baseline any SAH builder must beat."""
    def half_area(l, h):
        e = h - l
        return e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
    root = half_area(lo.min(0), hi.max(0))
    cost, stack = 0.0, [np.arange(len(lo))]
    while stack:
        ids = stack.pop()
        a = half_area(lo[ids].min(0), hi[ids].max(0)) / root
        if len(ids) <= leaf:
            cost += a * -(-len(ids) // block)
            continue
        cost += traversal * a
        c = (lo[ids] + hi[ids]) / 2
        axis = np.argmax(c.max(0) - c.min(0))
        order = ids[np.argsort(c[:, axis], kind="stable")]
        stack += [order[: len(ids) // 2], order[len(ids) // 2:]]
    return cost


@pytest.mark.parametrize("builder", BUILDERS)
@pytest.mark.parametrize("which", ["soup", "spot"])
def test_sah_cost_beats_median_split(rng, which, builder):
    pos, idx = random_soup(rng, 20000) if which == "soup" else spot_mesh()
    s = hg.Session(mesh_scene(pos, idx), bvh_builder=builder)
    tri = pos[idx]
    baseline = _median_split_sah(tri.min(1), tri.max(1), leaf=16)  # BuildConfig::max_leaf, its best leaf size
    assert s.stats["sah_cost"] < 0.95 * baseline, (s.stats["sah_cost"], baseline)


@pytest.mark.parametrize("builder", BUILDERS)
def test_watertight_on_shared_edges_and_vertices(builder):
    # A 64x64 grid of triangle pairs; rays aimed exactly at vertices and edge
    # midpoints must never slip through the cracks between triangles.
    n = 64
    g = np.linspace(-1, 1, n + 1, dtype=np.float32)
    xv, yv = np.meshgrid(g, g, indexing="ij")
    pos = np.stack([xv.ravel(), yv.ravel(), np.zeros(xv.size, np.float32)], 1)
    i = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
    i = i.ravel()
    idx = np.concatenate([np.stack([i, i + n + 1, i + 1], 1), np.stack([i + 1, i + n + 1, i + n + 2], 1)]).astype(np.uint32)
    s = hg.Session(mesh_scene(pos, idx), bvh_builder=builder)
    targets = np.concatenate([pos[(np.abs(pos[:, 0]) < 1) & (np.abs(pos[:, 1]) < 1)],
                              0.5 * (pos[idx[:, 0]] + pos[idx[:, 1]]), 0.5 * (pos[idx[:, 1]] + pos[idx[:, 2]])])
    rng = np.random.default_rng(7)
    origins = (targets + rng.uniform(-3, 3, targets.shape) * [1, 1, 0] + [0, 0, 2]).astype(np.float32)
    d = targets - origins
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    inside = (np.abs(targets[:, 0]) < 0.999) & (np.abs(targets[:, 1]) < 0.999)
    hit = s.ray_intersect(origins[inside], d[inside])
    assert np.all(np.isfinite(hit["t"])), f"{np.sum(~np.isfinite(hit['t']))} rays leaked through shared edges"
