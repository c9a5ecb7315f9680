"""Packet traversal (bvh/packet.h): 8 rays through the wide BVH together, their leaves by the one-ray
test (SIMD across the rays where they share the watertight test's axis permutation, ray by ray where
not). Its closest and any hits equal the one-ray traversal's on coherent bundles (camera-like rays from
one point, shadow-like rays to one area) and on incoherent rays (the packet then splits at once), with
meshes, analytic shapes, alpha cut-outs, finite ranges, rays that hit nothing, invalid rays inside a
packet and partial packets; and the CPU path tracer, which traces its camera rays in packets of a 4x2
pixel tile, renders what it rendered before (crop windows with partial tiles included)."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing

from conftest import mesh_scene
from test_bvh import random_rays, random_soup, spot_mesh
from test_cwbvh import STACK, mixed_scene

INF = np.float32(np.inf)


def trace(session, o, d, tmax, traversal):
    o, d = np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)
    return testing.trace_test(session._core, o, d, np.ascontiguousarray(tmax, np.float32), traversal, STACK)


def compare_packet(session, o, d, tmax=None, max_tie_fraction=1e-3):
    """Packet hits against one-ray hits: the same t bit for bit and the same primitive and
    barycentrics, except exact ties (two primitives met at the same or a few-ulp-apart t, whose
    winner depends on the order they are met in; bounded); any-hit equal everywhere.
    Returns the hit mask."""
    n = len(o)
    tmax = np.full(n, INF, np.float32) if tmax is None else tmax
    t1, p1, b11, b21, a1, _ = trace(session, o, d, tmax, "wide")
    tp, pp, b1p, b2p, ap, _ = trace(session, o, d, tmax, "packet")
    found = np.isfinite(t1)
    np.testing.assert_array_equal(np.isfinite(tp), found)
    same = (pp == p1) & (tp == t1)
    np.testing.assert_array_equal(tp[found & (pp == p1)], t1[found & (pp == p1)])
    assert np.all(np.abs(tp[found] - t1[found]) <= 4e-7 * np.abs(t1[found]))
    np.testing.assert_array_equal(b1p[same], b11[same])
    np.testing.assert_array_equal(b2p[same], b21[same])
    assert (found & ~same).sum() <= max_tie_fraction * max(found.sum(), 1)
    np.testing.assert_array_equal(ap, a1)
    return found


def bundles(rng, pos, n_packets, spread):
    """Coherent packets: 8 rays from one point (jittered by `spread` of the scene size) through
    neighbouring directions, as camera rays of a 4x2 tile are, towards random targets."""
    lo, hi = pos.min(0), pos.max(0)
    size = float(np.linalg.norm(hi - lo))
    eye = rng.uniform(lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo), (n_packets, 3))
    target = rng.uniform(lo, hi, (n_packets, 3))
    o = np.repeat(eye, 8, 0) + rng.normal(0, spread * size, (8 * n_packets, 3))
    d = np.repeat(target - eye, 8, 0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d += rng.normal(0, 0.01, d.shape)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o.astype(np.float32), d.astype(np.float32)


@pytest.mark.parametrize("which", ["soup", "spot"])
def test_packet_hits_equal_one_ray_hits_on_meshes(rng, which):
    pos, idx = random_soup(rng, 10_000) if which == "soup" else spot_mesh()
    s = hg.Session(mesh_scene(pos, idx))
    o, d = bundles(rng, pos, 4000, 0.0)
    found = compare_packet(s, o, d)
    assert found.sum() > 8000
    o, d = bundles(rng, pos, 4000, 0.01)  # origins spread too (shadow rays from neighbouring points)
    compare_packet(s, o, d)
    o, d = random_rays(rng, 40_000, pos)  # incoherent: every packet splits at the root
    assert compare_packet(s, o, d).sum() > 10_000
    # finite ranges, some ending before the hit (shadow rays)
    t1 = trace(s, o, d, np.full(len(o), INF, np.float32), "wide")[0]
    tm = np.where(np.isfinite(t1), t1 * rng.uniform(0.5, 1.5, len(o)), rng.uniform(0, 3, len(o))).astype(np.float32)
    compare_packet(s, o, d, tm)


def test_narrow_bundles_aimed_at_shared_vertices_and_edges_keep_every_hit(rng):
    # Camera-ray tiles (one origin, directions a fraction of a degree apart) and shadow-like bundles
    # (nearby origins): each packet's first ray is aimed exactly at a mesh vertex or an edge's midpoint,
    # where triangles of different leaves meet and a box test that is not conservative loses hits, and
    # the others within ~0.1 degree of it. (A frustum walk of such bundles, tried in session 20, failed
    # this with a hull 0.5% too tight; docs/benchmarks.md.)
    for pos, idx in (spot_mesh(), random_soup(rng, 20_000)):
        s = hg.Session(mesh_scene(pos, idx))
        lo, hi = pos.min(0), pos.max(0)
        n = 3000
        v = pos[idx[rng.integers(0, len(idx), n)]]  # (n, 3 corners, 3)
        target = np.where(rng.random((n, 1)) < 0.5, v[:, 0], 0.5 * (v[:, 0] + v[:, 1]))
        for origin_spread in (0.0, 1e-3):
            eye = rng.uniform(lo - (hi - lo), hi + (hi - lo), (n, 3))
            d0 = target - eye
            d0 /= np.linalg.norm(d0, axis=1, keepdims=True)
            jitter = rng.normal(0, 1e-3, (n, 8, 3))
            jitter[:, 0] = 0.0
            d = (d0[:, None, :] + jitter).reshape(-1, 3)
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            o = np.repeat(eye, 8, 0) + rng.normal(0, origin_spread * float(np.abs(hi - lo).max()), (8 * n, 3))
            o[::8] = eye
            # rays aimed at shared vertices and edges meet two or more triangles at the same t: which one
            # wins depends on the order leaves are met in, so ties are allowed more often here
            found = compare_packet(s, o.astype(np.float32), d.astype(np.float32), max_tie_fraction=0.02)
            assert found[::8].mean() > 0.5 and found.sum() > 4 * n
            # shadow-like: finite ranges ending just before or after each first hit
            t1 = trace(s, o, d, np.full(len(o), INF, np.float32), "wide")[0]
            tm = np.where(np.isfinite(t1), t1 * rng.choice([0.999, 1.001], len(o)), 10.0).astype(np.float32)
            compare_packet(s, o.astype(np.float32), d.astype(np.float32), tm, max_tie_fraction=0.02)


def test_packet_with_analytic_shapes_and_alpha_cutouts(rng):
    tex = rng.uniform(0, 1, (8, 8, 4)).astype(np.float32)
    tex[..., 3] = np.where(rng.uniform(size=(8, 8)) < 0.3, 0.0, rng.uniform(0.2, 1.0, (8, 8)))
    alpha = hg.scene.graph.Texture(tex, filter="nearest", wrap="repeat")
    for a in (None, alpha):
        scene, pos = mixed_scene(np.random.default_rng(7), alpha=a)
        s = hg.Session(scene)
        o, d = bundles(rng, pos, 3000, 0.005)
        found = compare_packet(s, o, d)
        p = trace(s, o, d, np.full(len(o), INF, np.float32), "packet")[1]
        assert found.sum() > 4000 and ((p >= 0) & ((p & 0x80000000) != 0)).sum() > 500  # shapes are hit


def test_packets_with_invalid_rays_mixed_axes_and_a_partial_last_packet(rng):
    pos, idx = spot_mesh()
    s = hg.Session(mesh_scene(pos, idx))
    o, d = bundles(rng, pos, 500, 0.0)
    # NaN and infinite rays inside packets hit nothing and do not disturb their packet's other rays
    o[3::8] = np.nan
    d[5::16] = np.inf
    # rays whose dominant axes differ within a packet take the ray-by-ray leaf test
    d[1::8] = d[1::8][:, [2, 0, 1]]
    found = compare_packet(s, o[:-3], d[:-3])  # 3997 rays: the last packet has 5
    t = trace(s, o, d, np.full(len(o), INF, np.float32), "packet")[0]
    assert not np.isfinite(t[3::8]).any() and not np.isfinite(t[5::16]).any()
    assert found.sum() > 1000


def test_an_empty_scene_and_rays_that_miss():
    s = hg.Session(hg.Scene(hg.Node("root"), camera=hg.Camera(width=4, height=4)))
    o = np.zeros((20, 3), np.float32)
    d = np.tile(np.float32([0, 0, 1]), (20, 1))
    t, p, _, _, a, _ = trace(s, o, d, np.full(20, INF, np.float32), "packet")
    assert not np.isfinite(t).any() and (p == -1).all() and not a.any()


@pytest.mark.parametrize("integrator", ["path", "raycast", "whitted"])
def test_packet_camera_rays_render_as_the_one_ray_traversal(integrator):
    # The CPU ray caster, Whitted and path tracers trace camera rays in packets on the wide tree and
    # one by one on the compressed tree: the Cornell box (meshes and analytic shapes) renders bit for
    # bit the same, AOVs included, at a size whose last tile column and row are partial (4x2 tiles).
    imgs, aovs = [], []
    for tr in ("wide", "cwbvh"):
        sc = hg.cornell_box()
        sc.camera.width, sc.camera.height = 47, 33
        sc.integrator.type = integrator
        s = hg.Session(sc, seed=3, max_depth=6, bvh_traversal=tr, aovs=True)
        s.render_pass(8)
        imgs.append(np.asarray(s.image()))
        aovs.append({k: np.asarray(v) for k, v in s.aovs().items()})
    assert imgs[0].mean() > 0.05
    np.testing.assert_array_equal(imgs[0], imgs[1])
    assert aovs[0].keys() == aovs[1].keys() and aovs[0]
    for k in aovs[0]:
        if k.endswith("_id"):  # which of two walls a pixel centre on their common edge sees: a tie
            assert (aovs[0][k] != aovs[1][k]).mean() < 0.005, k
        else:
            np.testing.assert_array_equal(aovs[0][k], aovs[1][k])


def test_crop_windows_with_partial_tiles_render_the_full_films_pixels():
    # Tiles start at the crop's corner: a crop of odd size and offset gets the same pixels as the
    # whole film (each pixel's samples and sums are its own, film/exact_sum.h).
    sc = hg.cornell_box()
    sc.camera.width, sc.camera.height = 30, 22
    full = hg.Session(sc, seed=9, max_depth=4)
    full.render_pass(4)
    part = hg.Session(sc, seed=9, max_depth=4)
    x, y, w, h = 5, 3, 13, 7
    part.render_pass(4, crop=(x, y, w, h))
    a, b = np.asarray(full.image()), np.asarray(part.image())
    np.testing.assert_array_equal(b[y:y + h, x:x + w], a[y:y + h, x:x + w])
    assert a[y:y + h, x:x + w].mean() > 0.02


def test_session_ray_queries_with_the_coherent_hint(rng):
    # Session.ray_intersect / ray_test(coherent=True): packets of 8 consecutive rays, the public face
    # of the packet query; the same answers as the one-ray queries (up to exact ties), partial last packet.
    scene, pos = mixed_scene(np.random.default_rng(3))
    s = hg.Session(scene)
    o, d = bundles(rng, pos, 1001, 0.002)
    o, d = o[:-5], d[:-5]
    one, pk = s.ray_intersect(o, d), s.ray_intersect(o, d, coherent=True)
    hit = np.isfinite(one["t"])
    assert hit.sum() > 1000
    np.testing.assert_array_equal(np.isfinite(pk["t"]), hit)
    same = pk["prim"] == one["prim"]
    assert (~same[hit]).mean() < 1e-3
    for k in ("t", "b1", "b2"):
        np.testing.assert_array_equal(pk[k][same], one[k][same])
    tm = np.where(hit, one["t"] * 0.99, 1.0).astype(np.float32)
    np.testing.assert_array_equal(s.ray_test(o, d, tm, coherent=True), s.ray_test(o, d, tm))
    assert s.ray_test(o, d, coherent=True).sum() == hit.sum()
