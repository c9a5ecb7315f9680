"""The device-portable collapse (bvh/collapse_device.h) and the device BVH path
(bvh/device_bvh.h: boxes, ids, PLOC, collapse and refit where the geometry is), run on
cpu::Backend: byte-for-byte equal to the host collapse (collapse.h) and the host refit on
binned and PLOC trees, meshes with shape primitives, one triangle, flat and coincident
geometry and a 1M-triangle torus. tests/test_cuda.py runs the same checks on the GPU."""
import re

import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from hybridgi import _core

from conftest import mesh_scene
from test_bvh import random_rays, random_soup, spot_mesh
from test_ploc import boxes_of, torus


def tree_of(pos, idx, builder, extra_boxes=None):
    """A binary tree over the triangles (and extra boxes: shape primitives, ids >= T)."""
    b, c = boxes_of(pos, idx)
    if extra_boxes is not None:
        b = np.ascontiguousarray(np.concatenate([b, extra_boxes]), np.float32)
        c = np.ascontiguousarray(np.concatenate([c, (extra_boxes[:, :3] + extra_boxes[:, 3:]) / 2]), np.float32)
    return _core.testing.build_bvh(b, c, builder)


def assert_same_wide(a, b):
    for k in ("nodes", "blocks", "src"):
        assert a[k].shape == b[k].shape, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def wide_walk_invariants(w, prim_index, nodes2, num_tris):
    """Breadth-first numbering: every wide node but the root is referenced once, by an
    earlier node, and each node's interior children are consecutive; every primitive of the
    binary tree is in exactly one block lane; src names each lane's binary node."""
    n = w["nodes"]
    child, count = n[:, 48:56], n[:, 56:64]
    refs = np.zeros(len(n), np.int64)
    seen = np.zeros(int(prim_index.max()) + 1 if len(prim_index) else 0, np.int64)
    raw2 = nodes2.view(np.uint32)
    for i in range(len(n)):
        inner = [int(child[i, l]) for l in range(8) if count[i, l] == 0]
        assert inner == list(range(inner[0], inner[0] + len(inner))) if inner else True
        for c in inner:
            assert c > i
            refs[c] += 1
        for l in range(8):
            s = w["src"][8 * i + l]
            if count[i, l] == 0xFFFFFFFF:
                assert s == 0xFFFFFFFF
                continue
            np.testing.assert_array_equal(n[i, [l, 8 + l, 16 + l]], raw2[s, :3])  # lane box = binary node box
            if count[i, l] == 0:
                continue
            t, sh = count[i, l] & 0xFFFF, count[i, l] >> 16
            assert t + sh == raw2[s, 7]
            f = int(child[i, l])
            tb, sb = (t + 3) // 4, (sh + 3) // 4
            lanes = w["blocks"][f:f + tb, 36:40].ravel()
            tri = lanes[lanes != 0xFFFFFFFF]
            assert len(tri) == t
            seen[tri] += 1
            sl = w["blocks"][f + tb:f + tb + sb, 36:40].ravel()
            seen[sl[sl != 0xFFFFFFFF].astype(np.int64) + num_tris] += 1
    assert refs[0] == 0 and np.all(refs[1:] == 1)
    np.testing.assert_array_equal(seen[prim_index], 1)


def both(pos, idx, r, num_tris=-1, threads=0):
    args = (r["nodes"], r["prim_index"], pos, idx, num_tris)
    return _core.testing.collapse_bvh(*args, mode="host"), _core.testing.collapse_bvh(*args, mode="cpu", threads=threads)


@pytest.mark.parametrize("builder", ["binned", "ploc"])
def test_device_collapse_equals_host_collapse(rng, builder):
    meshes = [spot_mesh(), random_soup(rng, 5000), torus(60, 40)]
    for pos, idx in meshes:
        r = tree_of(pos, idx, builder)
        h, d = both(pos, idx, r)
        assert_same_wide(h, d)
        wide_walk_invariants(h, r["prim_index"], r["nodes"], len(idx))
    # 1 and 2 threads give the same bytes
    pos, idx = random_soup(rng, 30000)
    r = tree_of(pos, idx, builder)
    one, two = (_core.testing.collapse_bvh(r["nodes"], r["prim_index"], pos, idx, mode="cpu", threads=t) for t in (1, 2))
    assert_same_wide(one, two)


@pytest.mark.parametrize("builder", ["binned", "ploc"])
def test_device_collapse_with_shape_primitives(rng, builder):
    """Ids >= num_tris are shapes: leaves hold triangle blocks, then shape blocks (prim only)."""
    pos, idx = random_soup(rng, 3000)
    lo = rng.uniform(-1, 1, (700, 3))
    extra = np.concatenate([lo, lo + rng.uniform(0.01, 0.2, (700, 3))], 1).astype(np.float32)
    r = tree_of(pos, idx, builder, extra)
    h, d = both(pos, idx, r, num_tris=len(idx))
    assert_same_wide(h, d)
    wide_walk_invariants(h, r["prim_index"], r["nodes"], len(idx))
    cnt = h["nodes"][:, 56:64]
    leaf = (cnt != 0) & (cnt != 0xFFFFFFFF)
    assert np.any(leaf & ((cnt >> 16) > 0) & ((cnt & 0xFFFF) > 0))  # mixed leaves occur


@pytest.mark.parametrize("case", ["one", "two", "flat", "coincident", "line"])
def test_device_collapse_degenerate_trees(case):
    rng = np.random.default_rng(7)
    if case == "one":
        pos, idx = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32), np.array([[0, 1, 2]], np.uint32)
    elif case == "two":
        pos, idx = random_soup(rng, 2)
    elif case == "flat":  # every triangle in z = 0: flat boxes, zero areas tie in the greedy rule
        pos, idx = random_soup(rng, 4000)
        pos[:, 2] = 0
    elif case == "coincident":
        pos, idx = random_soup(rng, 1)
        pos, idx = np.tile(pos, (3000, 1)), np.arange(9000, dtype=np.uint32).reshape(-1, 3)
    else:  # degenerate (zero-area) triangles along a line
        pos = np.zeros((9000, 3), np.float32)
        pos[:, 0] = np.arange(9000) / 3
        idx = np.arange(9000, dtype=np.uint32).reshape(-1, 3)
    for builder in ("binned", "ploc"):
        r = tree_of(pos, idx, builder)
        h, d = both(pos, idx, r)
        assert_same_wide(h, d)
        wide_walk_invariants(h, r["prim_index"], r["nodes"], len(idx))
        if case == "one":
            assert h["nodes"].shape == (1, 64) and h["blocks"].shape == (1, 40)


def test_device_collapse_equals_host_on_a_1m_triangle_torus():
    pos, idx = torus(1000, 500)
    r = tree_of(pos, idx, "binned")
    h, d = both(pos, idx, r)
    assert len(h["nodes"]) > 10_000
    assert_same_wide(h, d)


def test_collapse_hook_rejects_bad_trees():
    pos, idx = spot_mesh()
    r = tree_of(pos, idx, "binned")
    bad = r["nodes"].copy()
    bad.view(np.uint32)[0, 3] = 0  # the root's children at itself
    with pytest.raises(ValueError, match="children out of range"):
        _core.testing.collapse_bvh(bad, r["prim_index"], pos, idx)
    with pytest.raises(ValueError, match="mode must be"):
        _core.testing.collapse_bvh(r["nodes"], r["prim_index"], pos, idx, mode="gpu")


# --------------------------------------------------------------------------- the device path in a Session
def device_session(scene, **kw):
    """A Session whose BVH takes the GPU's path (build, collapse and refit on a backend,
    host copies downloaded on demand), run on cpu::Backend."""
    s = hg.Session(scene, bvh_builder="ploc", **kw)
    s._core.set_bvh_options("ploc", s.bvh_update, 1.3, "cpu-device")
    s._scene_version = None
    s._upload()
    return s


def assert_same_session_bvh(a, b):
    for x, y in zip(testing.wide_arrays(a._core), testing.wide_arrays(b._core)):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(testing.bvh_arrays(a._core), testing.bvh_arrays(b._core)):
        np.testing.assert_array_equal(x.view(np.uint32), y.view(np.uint32))


def test_device_path_builds_the_host_paths_tree_and_refits_like_it(rng):
    from test_dynamic import wave
    pos, idx = spot_mesh()
    scenes = mesh_scene(pos, idx), mesh_scene(pos, idx)  # one per Session (each keeps its storages)
    host = hg.Session(scenes[0], bvh_builder="ploc", bvh_update="refit")
    dev = device_session(scenes[1], bvh_update="refit")
    assert dev.stats["bvh_builder"] == "ploc (cpu-device)" and host.stats["bvh_builder"] == "ploc"
    assert dev.stats["bvh_nodes"] == host.stats["bvh_nodes"] and dev.stats["sah_cost"] == host.stats["sah_cost"]
    assert_same_session_bvh(host, dev)
    for k in range(3):  # refits on the backend: boxes, binary tree, wide lanes and blocks
        moved = wave(pos, 0.03 * (k + 1), phase=k)
        for sc in scenes:
            sc.set_vertices("mesh", moved)
        o, d = random_rays(rng, 20_000, moved)
        hh, hd = host.ray_intersect(o, d), dev.ray_intersect(o, d)
        assert host.stats["bvh_update"] == dev.stats["bvh_update"] == "refit"
        assert dev.stats["sah_cost"] == pytest.approx(host.stats["sah_cost"], rel=1e-9)
        assert_same_session_bvh(host, dev)
        np.testing.assert_array_equal(hh["t"], hd["t"])
    img = [s.render_pass(1) and s.image() for s in (host, dev)]
    np.testing.assert_array_equal(img[0], img[1])


def test_device_path_with_shapes_and_topology_changes():
    from hybridgi.scene import shapes
    scenes = hg.cornell_box(), hg.cornell_box()  # analytic walls: shape primitives mixed with the boxes' triangles
    host = hg.Session(scenes[0], bvh_builder="ploc")
    dev = device_session(scenes[1])
    assert_same_session_bvh(host, dev)
    for sc in scenes:
        sc.add_node(hg.Node("extra", kernel=shapes.cube(), transform=np.diag([0.1, 0.1, 0.1, 1.0])))
    host.ray_test(np.zeros((1, 3)), [[0, 0, 1]]), dev.ray_test(np.zeros((1, 3)), [[0, 0, 1]])
    assert dev.stats["bvh_update"] == "build" and dev.stats["bvh_builds"] == 3  # (device_session built twice)
    assert_same_session_bvh(host, dev)
    for sc in scenes:  # freed triangle slots: the live ids come from a scan
        sc.remove_node(sc.find("small-box"))
    host.ray_test(np.zeros((1, 3)), [[0, 0, 1]]), dev.ray_test(np.zeros((1, 3)), [[0, 0, 1]])
    assert_same_session_bvh(host, dev)
    assert dev.stats["primitives"] == host.stats["primitives"]


def assert_exact_refit(s, pos, idx, before):
    """What a refit must give, bit for bit (min/max are exact): the topology of the tree it
    had (`before`: wide_arrays() then), leaf boxes = union of their moved triangles' boxes,
    interior boxes = union of the children's, every wide lane the box of its binary node,
    every block lane its triangle's moved vertices."""
    nodes, prim = testing.bvh_arrays(s._core)
    wn, wb, src = testing.wide_arrays(s._core)
    np.testing.assert_array_equal(wn[:, 48:64], before[0][:, 48:64])  # children and counts
    np.testing.assert_array_equal(wb[:, 36:40], before[1][:, 36:40])  # block primitives
    np.testing.assert_array_equal(src, before[2])
    raw = nodes.view(np.uint32)
    first, count = raw[:, 3], raw[:, 7]
    tri = pos[idx]
    tlo, thi = tri.min(1), tri.max(1)
    lo, hi = np.empty((len(nodes), 3), np.float32), np.empty((len(nodes), 3), np.float32)
    for n in range(len(nodes) - 1, -1, -1):  # children come after their parent
        if count[n]:
            ps = prim[first[n]:first[n] + count[n]]
            lo[n], hi[n] = tlo[ps].min(0), thi[ps].max(0)
        else:
            c = first[n]
            lo[n], hi[n] = np.minimum(lo[c], lo[c + 1]), np.maximum(hi[c], hi[c + 1])
    np.testing.assert_array_equal(nodes[:, 0:3], lo)
    np.testing.assert_array_equal(nodes[:, 4:7], hi)
    lanes = np.nonzero(src != 0xFFFFFFFF)[0]
    w, l = lanes // 8, lanes % 8
    boxes = wn.view(np.float32)[w[:, None], l[:, None] + 8 * np.arange(6)[None, :]]
    np.testing.assert_array_equal(boxes, nodes[src[lanes]][:, [0, 1, 2, 4, 5, 6]])
    bp = wb[:, 36:40]
    bv = wb[:, :36].view(np.float32).reshape(-1, 3, 3, 4)  # [block][vertex][axis][lane]
    b, ln = np.nonzero(bp != 0xFFFFFFFF)
    np.testing.assert_array_equal(bv[b, :, :, ln], pos[idx[bp[b, ln]]])


def test_device_refit_is_exact(rng):
    from test_dynamic import wave
    pos, idx = spot_mesh()
    scene = mesh_scene(pos, idx)
    dev = device_session(scene, bvh_update="refit")
    before = [a.copy() for a in testing.wide_arrays(dev._core)]
    moved = wave(pos, 0.08)
    scene.set_vertices("mesh", moved)
    dev.ray_test(np.zeros((1, 3)), [[0, 0, 1]])
    assert dev.stats["bvh_update"] == "refit"
    assert_exact_refit(dev, moved, idx, before)


def test_a_too_deep_ploc_tree_falls_back_to_binned_sah(rng):
    """A PLOC tree deeper than BuildConfig::max_depth (the traversal stacks' bound) is
    replaced by a binned SAH tree: on the host path (build.h) and on the device path (built
    on the host, uploaded, collapsed and later refit on the backend). No real scene reaches
    depth 60, so the limit is lowered to 8 through the test hook. Both paths give the
    binned builder's tree at that limit, say why in bvh_note, and count the PLOC try once."""
    from test_dynamic import wave
    pos, idx = spot_mesh()
    scenes = [mesh_scene(pos, idx) for _ in range(3)]
    ss = []
    for sc, builder, where in zip(scenes, ("ploc", "ploc", "binned"), ("cpu", "cpu-device", "cpu")):
        s = hg.Session(sc, bvh_builder=builder, bvh_update="refit")
        testing.set_bvh_max_depth(s._core, 8)
        s._core.set_bvh_options(builder, s.bvh_update, 1.3, where)
        s._scene_version = None
        s._upload()
        ss.append(s)
    host, dev, binned = ss
    for s in (host, dev):
        st = s.stats
        assert st["bvh_builder"] == "binned" and st["bvh_depth"] <= 8
        assert re.fullmatch(r"PLOC tree depth (\d+) > 8: built with binned SAH instead", st["bvh_note"]), st["bvh_note"]
        assert int(re.match(r"PLOC tree depth (\d+)", st["bvh_note"]).group(1)) > 8
        assert 0 < st["bvh_build_ms"] <= st["bvh_total_ms"]  # the PLOC try counted once
        assert_same_session_bvh(s, binned)
    assert binned.stats["bvh_note"] == "" and binned.stats["bvh_depth"] == 8  # the limit made leaves
    o, d = random_rays(rng, 20_000, pos)
    ref = hg.Session(mesh_scene(pos, idx)).ray_intersect(o, d)  # default depth limit
    for s in (host, dev):
        np.testing.assert_array_equal(s.ray_intersect(o, d)["t"], ref["t"])
    before = [a.copy() for a in testing.wide_arrays(dev._core)]
    moved = wave(pos, 0.05)
    for sc in scenes:
        sc.set_vertices("mesh", moved)
    for s in ss:
        s.ray_test(np.zeros((1, 3)), [[0, 0, 1]])
        assert s.stats["bvh_update"] == "refit"
    assert_exact_refit(dev, moved, idx, before)  # the uploaded host tree, refit on the backend
    assert_same_session_bvh(dev, host)
    img = [s.render_pass(1) and s.image() for s in (host, dev)]
    np.testing.assert_array_equal(img[0], img[1])


@pytest.mark.parametrize("depth", [0, 61])
def test_bvh_max_depth_hook_checks_its_range(depth):
    s = hg.Session(hg.cornell_box())
    with pytest.raises(ValueError, match="max_depth must be in 1..60"):
        testing.set_bvh_max_depth(s._core, depth)


def test_device_refit_of_moved_shapes_equals_the_host_refit(rng):
    """Moved analytic shapes (spheres, the Bezier teapot, a wall) refit on the backend: the
    shape boxes go up with the refit, and the binary tree, wide lanes, blocks and SAH equal
    the host refit's; triangle blocks keep their vertices, shape blocks their ids."""
    from test_dynamic import move_shapes, shapes_box
    scenes = shapes_box(), shapes_box()
    host = hg.Session(scenes[0], bvh_builder="ploc", bvh_update="refit")
    dev = device_session(scenes[1], bvh_update="refit")
    assert_same_session_bvh(host, dev)
    before = [a.copy() for a in testing.wide_arrays(dev._core)]
    for sc in scenes:
        move_shapes(sc, 1)
    o = rng.uniform(-0.95, 0.95, (20_000, 3))
    d = rng.normal(size=(20_000, 3))
    hh, hd = host.ray_intersect(o, d), dev.ray_intersect(o, d)
    assert host.stats["bvh_update"] == dev.stats["bvh_update"] == "refit"
    assert dev.stats["sah_cost"] == pytest.approx(host.stats["sah_cost"], rel=1e-9)
    assert_same_session_bvh(host, dev)
    after = testing.wide_arrays(dev._core)
    np.testing.assert_array_equal(after[0][:, 48:64], before[0][:, 48:64])  # same children and counts
    np.testing.assert_array_equal(after[1], before[1])  # blocks: no vertex moved, shape ids kept
    assert not np.array_equal(after[0], before[0])  # but the lanes' boxes moved
    np.testing.assert_array_equal(hh["t"], hd["t"])
