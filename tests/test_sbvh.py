"""The sbvh builder (binned SAH with spatial splits, bvh/sbvh_builder.h): split references, the leaves'
clipped boxes still cover every triangle, the reference budget, the same tree for any thread count,
budget 0 is the binned tree, and renders equal the binned tree's."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
from hybridgi._core import testing

from conftest import mesh_scene
from test_bvh import random_rays


def needles(rng, n):
    """n small triangles and n / 10 long thin ones crossing the cube in random directions: the long ones'
    boxes overlap most of the small ones', the case spatial splits are for (architecture's large
    triangles among small detail; Stich et al. 2009)."""
    small = rng.uniform(-1, 1, (n, 1, 3)) + 0.03 * rng.normal(size=(n, 3, 3))
    m = n // 10
    a = rng.uniform(-1, 1, (m, 3))
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    long = np.stack([a, a + 1.5 * d, a + 0.02 * rng.normal(size=(m, 3))], 1)
    tris = np.concatenate([small, long]).reshape(-1, 3).astype(np.float32)
    return tris, np.arange(len(tris), dtype=np.uint32).reshape(-1, 3)


def leaf_pairs(nodes, prim_index):
    """(leaf box lo, hi, primitive id) for every leaf entry, and each child box inside its parent's."""
    raw = nodes.view(np.uint32)
    lo, hi = nodes[:, 0:3], nodes[:, 4:7]
    first, count = raw[:, 3], raw[:, 7]
    los, his, ids = [], [], []
    stack = [0]
    while stack:
        n = stack.pop()
        if count[n]:
            ps = prim_index[first[n]:first[n] + count[n]]
            ids.append(ps)
            los.append(np.repeat(lo[n][None], len(ps), 0))
            his.append(np.repeat(hi[n][None], len(ps), 0))
        else:
            for c in (first[n], first[n] + 1):
                assert np.all(lo[c] >= lo[n]) and np.all(hi[c] <= hi[n]), "child box must lie inside the parent's"
                stack.append(c)
    return np.concatenate(los), np.concatenate(his), np.concatenate(ids)


def check_cover(nodes, prim_index, pos, idx, samples=48, seed=3):
    """Every triangle is in some leaf, and every point of it (its vertices, edge midpoints and random
    points) lies in the box of one of the leaves that reference it: a split triangle's pieces are
    spread over several leaves, each box cut to its piece. Raises AssertionError otherwise."""
    lo, hi, ids = leaf_pairs(nodes, prim_index)
    seen = np.bincount(ids, minlength=len(idx))
    assert np.all(seen >= 1), f"{np.sum(seen == 0)} triangles in no leaf"
    tri = pos[idx].astype(np.float64)  # (T, 3, 3)
    r = np.random.default_rng(seed).uniform(size=(len(idx), samples, 2))
    r = np.where(r.sum(-1, keepdims=True) > 1, 1 - r, r)  # uniform on the triangle
    pts = tri[:, :1] + r[..., :1] * (tri[:, 1:2] - tri[:, :1]) + r[..., 1:] * (tri[:, 2:3] - tri[:, :1])
    pts = np.concatenate([tri, 0.5 * (tri + np.roll(tri, 1, axis=1)), pts], 1)  # (T, K, 3)
    tol = 1e-6 * (np.abs(pos).max() + 1)
    covered = np.zeros(pts.shape[:2], bool)
    for s in range(0, len(ids), 65536):  # chunks of leaf entries
        p = pts[ids[s:s + 65536]]
        inside = np.all((p >= lo[s:s + 65536, None] - tol) & (p <= hi[s:s + 65536, None] + tol), -1)
        np.logical_or.at(covered, ids[s:s + 65536], inside)
    assert covered.all(), f"{np.sum(~covered)} points of {np.sum(~covered.all(1))} triangles outside their leaves"
    return seen


def test_spatial_splits_on_overlapping_needles(rng):
    pos, idx = needles(rng, 3000)
    sb = hg.Session(mesh_scene(pos, idx), bvh_builder="sbvh")
    bn = hg.Session(mesh_scene(pos, idx), bvh_builder="binned")
    st = sb.stats
    assert st["bvh_builder"] == "sbvh" and st["primitives"] == len(idx)
    # references were split, within the budget (SbvhConfig::split_budget = 0.3 of the primitives)
    assert len(idx) * 1.05 < st["bvh_references"] <= len(idx) * 1.3 + 1, st["bvh_references"]
    assert bn.stats["bvh_references"] == len(idx)
    assert st["sah_cost"] < 0.8 * bn.stats["sah_cost"], (st["sah_cost"], bn.stats["sah_cost"])
    nodes, prim_index = testing.bvh_arrays(sb._core)
    assert len(prim_index) == st["bvh_references"]
    seen = check_cover(nodes, prim_index, pos, idx)
    assert seen.max() > 1
    # the same hits as brute force (closest and any)
    o, d = random_rays(rng, 60_000, pos)
    hit = sb.ray_intersect(o, d)
    t_ref, prim_ref = _core.testing.brute_force_intersect(pos, idx, o, d)
    found = np.isfinite(t_ref)
    assert found.sum() > 5000
    np.testing.assert_array_equal(np.isfinite(hit["t"]), found)
    np.testing.assert_allclose(hit["t"][found], t_ref[found], rtol=1e-6)
    differ = found & (hit["prim"] != prim_ref)
    assert np.all(hit["t"][differ] == t_ref[differ])
    np.testing.assert_array_equal(sb.ray_test(o, d), found)
    short = np.where(found, t_ref * 0.999, np.float32(1.0)).astype(np.float32)
    assert not sb.ray_test(o[found], d[found], short[found]).any()
    # packets (coherent=True) on the same tree
    hp = sb.ray_intersect(o, d, coherent=True)
    np.testing.assert_array_equal(hp["t"], hit["t"])


def test_cover_check_rejects_a_leaf_box_two_percent_short(rng):
    """Negative control for check_cover: one leaf's box pulled in by 2% of its extent on the side where
    an unsplit triangle's vertex touches it."""
    pos, idx = needles(rng, 1500)
    nodes, prim_index = testing.bvh_arrays(hg.Session(mesh_scene(pos, idx), bvh_builder="sbvh")._core)
    seen = check_cover(nodes, prim_index, pos, idx)
    raw = nodes.view(np.uint32)
    bad = nodes.copy()
    for n in np.flatnonzero(raw[:, 7]):
        ps = prim_index[raw[n, 3]:raw[n, 3] + raw[n, 7]]
        top = pos[idx[ps]][:, :, 0].max(1)
        k = np.flatnonzero((seen[ps] == 1) & (top == nodes[n, 4]))
        if len(k):
            bad[n, 4] -= 0.02 * (nodes[n, 4] - nodes[n, 0])
            break
    else:
        pytest.fail("no leaf whose x extent an unsplit triangle sets")
    with pytest.raises(AssertionError, match="outside their leaves"):
        check_cover(bad, prim_index, pos, idx)


def test_same_tree_for_any_thread_count(rng):
    pos, idx = needles(rng, 20_000)  # above binned_job_size: the parallel phase runs
    a = hg.Session(mesh_scene(pos, idx), threads=1, bvh_builder="sbvh")
    b = hg.Session(mesh_scene(pos, idx), threads=2, bvh_builder="sbvh")
    assert a.stats["bvh_references"] > len(idx)
    na, pa = testing.bvh_arrays(a._core)
    nb, pb = testing.bvh_arrays(b._core)
    np.testing.assert_array_equal(na.view(np.uint32), nb.view(np.uint32))
    np.testing.assert_array_equal(pa, pb)


def leaf_sets(r):
    raw = r["nodes"].view(np.uint32)
    return sorted(tuple(sorted(r["prim_index"][raw[i, 3]:raw[i, 3] + raw[i, 7]])) for i in np.flatnonzero(raw[:, 7]))


@pytest.mark.parametrize("n", [3000, 30_000])
def test_budget_zero_is_the_binned_tree_and_the_budget_bounds_references(rng, n):
    """Without a budget no reference is split: the binned builder's decisions, the same leaves and SAH
    (only the order of the nodes and of a leaf's entries may differ). With one, split references
    (here clipped by their boxes: the hook has no triangles) stay within it."""
    pos, idx = needles(rng, n)
    tri = pos[idx]
    boxes = np.concatenate([tri.min(1), tri.max(1)], 1).astype(np.float32)
    centers = (0.5 * (tri.min(1) + tri.max(1))).astype(np.float32)
    binned = testing.build_bvh(boxes, centers, builder="binned", max_leaf=16)
    zero = testing.build_bvh(boxes, centers, builder="sbvh", max_leaf=16, split_budget=0.0)
    assert zero["builder"] == "sbvh"
    assert zero["sah_cost"] == pytest.approx(binned["sah_cost"], rel=1e-9)
    assert leaf_sets(zero) == leaf_sets(binned)
    for budget in (0.05, 0.3):
        r = testing.build_bvh(boxes, centers, builder="sbvh", max_leaf=16, split_budget=budget)
        assert len(idx) < len(r["prim_index"]) <= len(idx) * (1 + budget) + 1
        assert r["sah_cost"] < binned["sah_cost"]
        np.testing.assert_array_equal(np.bincount(r["prim_index"], minlength=len(idx)) >= 1, True)
    with pytest.raises(ValueError, match="split_budget must be in 0..4"):
        testing.build_bvh(boxes, centers, builder="sbvh", split_budget=float("nan"))


def test_cornell_box_renders_as_with_the_binned_tree():
    """Triangles and analytic shapes (clipped by their boxes) in one tree: the same image as the binned
    tree's, pixel for pixel but for the rare exact ties between primitives."""
    imgs = []
    for b in ("binned", "sbvh"):
        scene = hg.cornell_box()
        scene.camera.width = scene.camera.height = 48
        s = hg.Session(scene, seed=5, max_depth=6, bvh_builder=b)
        s.render_pass(4)
        assert s.stats["bvh_builder"] == b
        imgs.append(np.asarray(s.image()))
    assert imgs[0].mean() > 0.05
    same = np.all(imgs[0] == imgs[1], axis=-1)
    assert same.mean() > 0.99, same.mean()


def test_a_reference_of_a_large_fraction_of_the_root_is_kept_whole(rng):
    """A floor box spanning the scene (a third of the root's area; Conference's floor is 0.55) among needles: with
    keep_whole_area 0.1 (the default) no node holding it is split spatially, so it is one reference; with
    0 the spatial splits cut it into several. The needles are split either way."""
    pos, idx = needles(rng, 3000)
    tri = pos[idx]
    boxes = np.concatenate([tri.min(1), tri.max(1)], 1).astype(np.float32)
    lo, hi = boxes[:, :3].min(0), boxes[:, 3:].max(0)
    floor = np.array([[lo[0], lo[1], lo[2], hi[0], hi[1], lo[2] + 0.01]], np.float32)
    boxes = np.concatenate([boxes, floor])
    centers = (0.5 * (boxes[:, :3] + boxes[:, 3:])).astype(np.float32)
    f = len(boxes) - 1
    counts = {}
    for keep in (0.0, 0.1, 0.4):
        r = testing.build_bvh(boxes, centers, builder="sbvh", max_leaf=16, keep_whole_area=keep)
        c = np.bincount(r["prim_index"], minlength=len(boxes))
        counts[keep] = c[f]
        assert c[:f].sum() > 1.05 * f, "the needles' references are split"
    assert counts[0.1] == 1
    assert counts[0.0] > 1
    assert counts[0.4] > 1  # only above the threshold: 0.4 is above the floor's third, so it is split again
    with pytest.raises(ValueError, match="keep_whole_area must be in 0..1"):
        testing.build_bvh(boxes, centers, builder="sbvh", keep_whole_area=-0.1)
