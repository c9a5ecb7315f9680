"""The device-portable BVH path on the CPU backend: radix sort and scan exactly against NumPy,
the PLOC builder's tree (invariants, SAH within 10% of binned SAH, determinism, degenerate
inputs), and refit for deforming meshes. The same sources run as CUDA kernels
(scripts/gpu_check.sh compares them there)."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core

from conftest import mesh_scene
from test_bvh import random_rays, random_soup, spot_mesh


def torus(nu, nv, R=1.0, r=0.35):
    """A bumpy torus grid (2 nu nv triangles): a large smooth mesh for builder tests."""
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    U, V = np.meshgrid(u, v, indexing="ij")
    rr = r * (1 + 0.15 * np.sin(7 * U) * np.sin(5 * V) + 0.05 * np.sin(31 * U + 3 * V))
    P = np.stack([(R + rr * np.cos(V)) * np.cos(U), (R + rr * np.cos(V)) * np.sin(U), rr * np.sin(V)], -1)
    i, j = np.arange(nu)[:, None], np.arange(nv)[None, :]
    a, b = i * nv + j, ((i + 1) % nu) * nv + j
    c, d = ((i + 1) % nu) * nv + (j + 1) % nv, i * nv + (j + 1) % nv
    idx = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return P.reshape(-1, 3).astype(np.float32), idx.astype(np.uint32)


def boxes_of(pos, idx):
    tri = pos[idx]
    lo, hi = tri.min(1), tri.max(1)
    return (np.ascontiguousarray(np.concatenate([lo, hi], 1), np.float32),
            np.ascontiguousarray((lo + hi) / 2, np.float32))


def tree_invariants(r, lo, hi):
    """Every primitive in exactly one leaf, leaf boxes hold their primitives, child boxes
    lie in their parent's, children follow their parent; depth and SAH as reported."""
    nodes, prim = r["nodes"], r["prim_index"]
    raw = nodes.view(np.uint32)
    nlo, nhi, first, count = nodes[:, 0:3], nodes[:, 4:7], raw[:, 3], raw[:, 7]
    seen = np.zeros(len(lo), np.int64)
    depth = np.zeros(len(nodes), np.int64)
    for n in range(len(nodes)):  # children always come after the parent
        if count[n]:
            ps = prim[first[n]:first[n] + count[n]]
            seen[ps] += 1
            assert np.all(lo[ps] >= nlo[n]) and np.all(hi[ps] <= nhi[n]), "leaf box must hold its primitives"
        else:
            c = np.array([first[n], first[n] + 1])
            assert np.all(c > n) and np.all(c < len(nodes))
            assert np.all(nlo[c] >= nlo[n]) and np.all(nhi[c] <= nhi[n]), "child box must lie inside the parent's"
            depth[c] = depth[n] + 1
    np.testing.assert_array_equal(seen, 1)
    assert depth.max() == r["depth"]
    assert r["sah_cost"] == pytest.approx(_core.testing.bvh_sah_cost(nodes), rel=1e-4)


# --------------------------------------------------------------------------- parallel primitives
@pytest.mark.parametrize("dtype", [np.uint32, np.uint64])
@pytest.mark.parametrize("n", [0, 1, 2, 17, 5000, 200_000])
def test_radix_sort_pairs_equals_stable_sort(rng, dtype, n):
    bits = 8 * np.dtype(dtype).itemsize
    keys = rng.integers(0, np.iinfo(dtype).max, n, dtype=dtype, endpoint=True)
    keys[: n // 3] = keys[0] if n else 0  # many equal keys: stability matters
    vals = rng.permutation(n).astype(np.uint32)
    for b in sorted({bits, 30, 13, 1}):
        sk, sv = _core.testing.radix_sort_pairs(keys, vals, b)
        mask = dtype((1 << b) - 1) if b < bits else np.iinfo(dtype).max
        order = np.argsort(keys & mask, kind="stable")  # std::stable_sort semantics
        np.testing.assert_array_equal(sk, keys[order])
        np.testing.assert_array_equal(sv, vals[order])


@pytest.mark.parametrize("n", [0, 1, 1000, 65_535, 300_001])
def test_exclusive_scan_equals_cumsum(rng, n):
    x = rng.integers(0, 5, n).astype(np.uint32)
    out, total = _core.testing.exclusive_scan(x)
    ref = np.concatenate([[0], np.cumsum(x, dtype=np.uint64)[:-1]]) if n else np.zeros(0)
    np.testing.assert_array_equal(out, ref)
    assert total == int(x.sum())


# --------------------------------------------------------------------------- the PLOC tree
def _meshes(rng):
    yield "spot", spot_mesh()
    yield "soup-a", random_soup(rng, 20000)
    yield "soup-b", random_soup(np.random.default_rng(99), 50000)
    yield "torus-250k", torus(500, 250)


def test_ploc_sah_within_10_percent_of_binned(rng):
    for name, (pos, idx) in _meshes(rng):
        b, c = boxes_of(pos, idx)
        binned = _core.testing.build_bvh(b, c, "binned")
        ploc = _core.testing.build_bvh(b, c, "ploc")
        assert ploc["builder"] == "ploc" and ploc["note"] == ""
        assert ploc["sah_cost"] <= 1.10 * binned["sah_cost"], (name, ploc["sah_cost"], binned["sah_cost"])
        tree_invariants(ploc, b[:, :3], b[:, 3:])


def test_treelet_passes_lower_the_sah(rng):
    b, c = boxes_of(*torus(200, 100))
    costs = [_core.testing.build_bvh(b, c, "ploc", passes=p)["sah_cost"] for p in (0, 1, 3)]
    assert costs[0] > costs[1] > costs[2]


def test_ploc_is_deterministic_for_any_thread_count(rng):
    b, c = boxes_of(*random_soup(rng, 30000))
    one = _core.testing.build_bvh(b, c, "ploc", threads=1)
    two = _core.testing.build_bvh(b, c, "ploc", threads=2)
    np.testing.assert_array_equal(one["nodes"].view(np.uint32), two["nodes"].view(np.uint32))
    np.testing.assert_array_equal(one["prim_index"], two["prim_index"])


@pytest.mark.parametrize("morton_bits", [30, 60])
@pytest.mark.parametrize("radius", [1, 8, 25])
def test_ploc_settings_keep_the_invariants(rng, morton_bits, radius):
    b, c = boxes_of(*random_soup(rng, 4000))
    r = _core.testing.build_bvh(b, c, "ploc", radius=radius, morton_bits=morton_bits)
    tree_invariants(r, b[:, :3], b[:, 3:])


@pytest.mark.parametrize("case", ["one", "two", "coincident", "flat", "line", "exponential"])
def test_ploc_degenerate_inputs(case):
    n = {"one": 1, "two": 2}.get(case, 5000)
    if case == "coincident":  # identical boxes: every distance ties
        lo = np.zeros((n, 3), np.float32)
        hi = np.ones((n, 3), np.float32)
    elif case == "flat":  # all in the z = 0 plane, zero-thickness boxes
        lo = np.random.default_rng(3).uniform(-1, 1, (n, 3)).astype(np.float32)
        lo[:, 2] = 0
        hi = lo + np.float32(0.01) * np.array([1, 1, 0], np.float32)
    elif case == "line":
        lo = np.zeros((n, 3), np.float32)
        lo[:, 0] = np.arange(n)
        hi = lo + 0.5
    elif case == "exponential":  # clustering would chain these; the depth bound must hold
        n = 120
        lo = np.zeros((n, 3), np.float32)
        lo[:, 0] = 1.4 ** np.arange(n)
        hi = lo + np.array([1e-3, 1, 1], np.float32)
    else:
        lo = np.random.default_rng(1).uniform(-1, 1, (n, 3)).astype(np.float32)
        hi = lo + 0.1
    b = np.ascontiguousarray(np.concatenate([lo, hi], 1), np.float32)
    c = np.ascontiguousarray((lo + hi) / 2, np.float32)
    r = _core.testing.build_bvh(b, c, "ploc")
    tree_invariants(r, lo, hi)
    assert r["depth"] <= 60
    if case == "coincident":
        assert r["builder"] == "ploc" and r["iterations"] < 100, r["iterations"]  # not one merge per iteration


@pytest.mark.parametrize("builder", ["binned", "ploc"])
def test_builders_are_scale_invariant(builder):
    """The builders' costs use areas scaled by a power of two (BBox::area_scale): the scene
    scaled by 2^k gives the same tree, bit for bit, and the same SAH cost, for k from -100
    to 120. Unscaled float areas overflowed past extents of ~1.8e19: every cost inf or nan,
    so PLOC made one leaf of all primitives and the SAH cost was nan. The collapse's greedy
    rule (inf * 0 = nan on flat boxes) and the device path give the same wide tree too."""
    rng = np.random.default_rng(5)
    pos, idx = random_soup(rng, 2000)
    pos[:3000, 2] = pos[:3000, 2].mean()  # half the triangles flat in z: zero-thickness boxes
    ref = None
    for k in (0, -100, -60, 40, 64, 100, 120):
        s = np.float32(2.0 ** k)
        p = pos * s  # exact: a power of two
        b, c = boxes_of(p, idx)
        r = _core.testing.build_bvh(b, c, builder)
        tree_invariants(r, b[:, :3], b[:, 3:])
        w = _core.testing.collapse_bvh(r["nodes"], r["prim_index"], p, idx)
        wd = _core.testing.collapse_bvh(r["nodes"], r["prim_index"], p, idx, mode="cpu")
        assert np.isfinite(r["sah_cost"]) and r["depth"] > 8, (k, r["sah_cost"], r["depth"])
        if ref is None:
            ref = r, w
            continue
        assert r["sah_cost"] == ref[0]["sah_cost"], k
        np.testing.assert_array_equal(r["prim_index"], ref[0]["prim_index"])
        raw, raw0 = r["nodes"].view(np.uint32), ref[0]["nodes"].view(np.uint32)
        np.testing.assert_array_equal(raw[:, [3, 7]], raw0[:, [3, 7]])  # first / count: the topology
        np.testing.assert_array_equal(r["nodes"][:, [0, 1, 2, 4, 5, 6]], ref[0]["nodes"][:, [0, 1, 2, 4, 5, 6]] * s)
        for key in ("src",):
            np.testing.assert_array_equal(w[key], ref[1][key])
        np.testing.assert_array_equal(w["nodes"][:, 48:64], ref[1]["nodes"][:, 48:64])  # wide children and counts
        for key in ("nodes", "blocks", "src"):
            np.testing.assert_array_equal(wd[key], w[key])


def test_ploc_hits_equal_binned_on_a_large_mesh(rng):
    """>= 10^5 random rays on a 250k-triangle mesh (brute force would be too slow):
    the PLOC BVH's closest hits equal the binned BVH's (same watertight test)."""
    pos, idx = torus(500, 250)
    a = hg.Session(mesh_scene(pos, idx), bvh_builder="binned")
    p = hg.Session(mesh_scene(pos, idx), bvh_builder="ploc")
    assert p.stats["bvh_builder"] == "ploc"
    o, d = random_rays(rng, 200_000, pos)
    ha, hp = a.ray_intersect(o, d), p.ray_intersect(o, d)
    found = np.isfinite(ha["t"])
    assert found.sum() > 50_000
    np.testing.assert_array_equal(np.isfinite(hp["t"]), found)
    np.testing.assert_array_equal(hp["t"][found], ha["t"][found])  # bit-equal distances
    differ = found & (hp["prim"] != ha["prim"])
    assert differ.mean() < 1e-3  # only exact ties at the hit distance
    np.testing.assert_array_equal(p.ray_test(o, d), a.ray_test(o, d))


def test_bad_builder_names_are_errors():
    pos, idx = spot_mesh()
    with pytest.raises(hg.SceneError, match="builder must be 'binned', 'ploc' or 'sbvh'"):
        hg.Session(mesh_scene(pos, idx), bvh_builder="sweep")
    with pytest.raises(hg.SceneError, match="update must be 'auto', 'refit' or 'rebuild'"):
        hg.Session(mesh_scene(pos, idx), bvh_update="sometimes")
    b, c = boxes_of(pos, idx)
    with pytest.raises(ValueError, match="builder must be one of 'binned', 'ploc', 'sbvh', got 'lbvh'"):  # the core's table
        _core.testing.build_bvh(b, c, "lbvh")
