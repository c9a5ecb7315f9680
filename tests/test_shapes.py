"""Analytic shapes (sphere, disk, rectangle, cylinder): intersection against float64
analytic solutions on many random rays (grazing rays and rays starting on the surface
included), bounds, shape area lights (chi-square of their sampling against their pdf,
pdf consistency), and a render compared with Mitsuba 3 through the same XML file."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from hybridgi.scene.analytic.cylinder import CylinderKernel
from hybridgi.scene.analytic.disk import DiskKernel
from hybridgi.scene.analytic.rectangle import RectangleKernel
from hybridgi.scene.analytic.sphere import SphereKernel

from chi2 import ChiSquareTest, SphericalDomain
from test_render import REF, compare_to_reference
from conftest import iid

RAY_EPS = 8.940697e-05  # shapes/mesh.h kRayEpsilon: the integrators' origin offset


def _affine(rng, uniform=False):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    s = np.full(3, rng.uniform(0.5, 2.0)) if uniform else rng.uniform(0.4, 2.5, 3)
    m = np.eye(4)
    m[:3, :3] = q @ np.diag(s)
    m[:3, 3] = rng.uniform(-3, 3, 3)
    return m


def _session(kernel, m, emitter=None, extra=()):
    """A CPU session: the tests that use it call the core's host hooks (surfaces, occluded,
    bvh_arrays, sample_lights, light_pdfs_along)."""
    root = hg.Node("root")
    root.add_child(hg.Node("shape", kernel, m, hg.Material("m", reflectance=0.5), emitter))
    for n in extra:
        root.add_child(n)
    return hg.Session(hg.Scene(root, hg.Camera(width=4, height=4)), device="cpu")


# ---- float64 references in object space (canonical shapes)
def _ref_sphere(o, d):
    a, b, c = (d * d).sum(1), 2 * (o * d).sum(1), (o * o).sum(1) - 1
    disc = b * b - 4 * a * c
    sq = np.sqrt(np.maximum(disc, 0))
    t0, t1 = (-b - sq) / (2 * a), (-b + sq) / (2 * a)
    t = np.where(t0 > 0, t0, t1)
    t = np.where((disc >= 0) & (t > 0), t, np.inf)
    return t, o + d * t[:, None]


def _ref_plane(o, d, inside):
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[:, 2] / d[:, 2]
    p = o + d * t[:, None]
    ok = (t > 0) & inside(p)
    return np.where(ok, t, np.inf), p


def _ref_cylinder(o, d):
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - 1
    disc = b * b - 4 * a * c
    sq = np.sqrt(np.maximum(disc, 0))
    best = np.full(len(o), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in ((-b + sq) / (2 * a), (-b - sq) / (2 * a)):  # far first, so the near root wins
            z = o[:, 2] + d[:, 2] * t
            ok = (disc >= 0) & (t > 0) & (z >= 0) & (z <= 1)
            best = np.where(ok, t, best)
    return best, o + d * np.where(np.isfinite(best), best, 0)[:, None]


KINDS = {
    "sphere": (lambda: SphereKernel(), _ref_sphere, lambda p: p),
    "disk": (lambda: DiskKernel(), lambda o, d: _ref_plane(o, d, lambda p: p[:, 0] ** 2 + p[:, 1] ** 2 <= 1),
             lambda p: np.tile([0.0, 0, 1], (len(p), 1))),
    "rectangle": (lambda: RectangleKernel(),
                  lambda o, d: _ref_plane(o, d, lambda p: (np.abs(p[:, 0]) <= 1) & (np.abs(p[:, 1]) <= 1)),
                  lambda p: np.tile([0.0, 0, 1], (len(p), 1))),
    "cylinder": (lambda: CylinderKernel(), _ref_cylinder, lambda p: p * [1, 1, 0]),
}


@pytest.mark.parametrize("kind", list(KINDS))
def test_hits_match_float64_reference(kind):
    # CPU only: the core's host hooks (surfaces, occluded, bvh_arrays, sample_lights) are tested.
    make, ref, normal = KINDS[kind]
    rng = np.random.default_rng(7)
    for trial in range(3):
        m = _affine(rng, uniform=(trial == 0))  # a similarity, then non-uniform scales (ellipsoids...)
        inv = np.linalg.inv(m)
        s = _session(make(), m)
        n = 20000
        # Targets on and near the object (some outside: misses and grazing rays), origins around it.
        target_obj = rng.uniform(-1.3, 1.3, (n, 3))
        target_obj[:, 2] = rng.uniform(-0.2, 1.2, n) if kind == "cylinder" else target_obj[:, 2]
        if kind in ("disk", "rectangle"):
            target_obj[:, 2] = 0
        target = target_obj @ m[:3, :3].T + m[:3, 3]
        origin = target + rng.normal(size=(n, 3)) * 6
        d = target - origin
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        t, prim, p, ng, uv = testing.surfaces(s._core, origin.astype(np.float32), d.astype(np.float32),
                                             np.full(n, np.inf, np.float32))
        o64, d64 = origin.astype(np.float32).astype(np.float64), d.astype(np.float32).astype(np.float64)
        oo, do = o64 @ inv[:3, :3].T + inv[:3, 3], d64 @ inv[:3, :3].T
        tr, pr = ref(oo, do)
        hit_r, hit = np.isfinite(tr), np.isfinite(t)
        # Hits and misses agree except for rays within float precision of the silhouette/edge.
        disagree = hit_r != hit
        assert disagree.mean() < 2e-4, (kind, trial, disagree.sum())
        both = hit_r & hit
        assert both.sum() > n // 5
        scale = np.abs(tr[both]) + 1
        assert np.percentile(np.abs(t[both] - tr[both]) / scale, 99.9) < 2e-5, kind
        assert np.max(np.abs(t[both] - tr[both]) / scale) < 1e-3, kind
        # Normals: the object normal mapped by the inverse transpose, unit length.
        nr = normal(pr[both]) @ inv[:3, :3]
        nr /= np.linalg.norm(nr, axis=1, keepdims=True)
        cos = (ng[both] * nr).sum(1)
        assert np.percentile(np.abs(1 - np.abs(cos)), 99.9) < 1e-4 and np.all(cos > 0.99), kind
        # Points lie on the surface where the ray says.
        # (Grazing rays on flat shapes amplify the float32 error of the object-space
        # origin by 1/|cos|, hence the looser tail.)
        pw = o64[both] + d64[both] * tr[both, None]
        err = np.linalg.norm(p[both] - pw, axis=1) / (1 + np.abs(pw).max(1))
        assert np.median(err) < 1e-6 and np.percentile(err, 99.9) < 1e-4, kind


def test_sphere_rays_from_the_surface_do_not_self_intersect():
    # CPU only: the core's host hooks (surfaces, occluded, bvh_arrays, sample_lights) are tested.
    rng = np.random.default_rng(3)
    for m in (_affine(rng, uniform=True), _affine(rng)):
        s = _session(SphereKernel(), m)
        n = 20000
        w = rng.normal(size=(n, 3))
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        p = w @ m[:3, :3].T + m[:3, 3]
        ng = w @ np.linalg.inv(m)[:3, :3]
        ng /= np.linalg.norm(ng, axis=1, keepdims=True)
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        out = (d * ng).sum(1) > 0
        off = (1 + np.abs(p).max(1)) * RAY_EPS
        o = p + ng * np.where(out, off, -off)[:, None]
        t, prim, *_ = testing.surfaces(s._core, o.astype(np.float32), d.astype(np.float32), np.full(n, np.inf, np.float32))
        assert not np.isfinite(t[out]).any()  # leaving a convex surface: nothing to hit
        assert np.isfinite(t[~out]).all()     # entering: the far side, never the start point
        # the far side is far: the chord length from p along d, not ~0
        inv = np.linalg.inv(m)
        oo, do = o[~out] @ inv[:3, :3].T + inv[:3, 3], d[~out] @ inv[:3, :3].T
        tr, _ = _ref_sphere(oo, do)
        np.testing.assert_allclose(t[~out], tr, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("kernel", [RectangleKernel, DiskKernel], ids=["rectangle", "disk"])
def test_planar_kinds_respect_the_ray_range_and_parallel_rays(kernel):
    # CPU only: the core's host hooks (surfaces, occluded, bvh_arrays, sample_lights) are tested.
    # The planar kinds test the world ray without branches (shapes/shape_common.h plane_z0_hit):
    # a ray parallel to the plane (t = +-inf or NaN), a crossing behind the origin or beyond tmax
    # must all miss, for closest-hit and shadow queries alike; the crossing just inside tmax hits.
    rng = np.random.default_rng(11)
    m = np.eye(4)
    m[:3, :3] = np.diag([2.0, 0.5, 1.0])
    m[:3, 3] = [0.3, -0.2, 1.5]
    s = _session(kernel(), m)
    n = 2000
    xy = rng.uniform(-0.6, 0.6, (n, 2)) * [2.0, 0.5] + [0.3, -0.2]  # inside both shapes' outline
    f32 = np.float32
    # Parallel to the plane z = 1.5: in the plane itself and 0.5 above it, along random in-plane directions.
    phi = rng.uniform(0, 2 * np.pi, n)
    d_par = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], 1).astype(f32)
    for z in (1.5, 2.0):
        o = np.concatenate([xy - 5 * d_par[:, :2], np.full((n, 1), z)], 1).astype(f32)
        for tmax in (np.inf, 100.0):
            tm = np.full(n, tmax, f32)
            t, *_ = testing.surfaces(s._core, o, d_par, tm)
            assert not np.isfinite(t).any()
            assert not s._core.occluded(o, d_par, tm).any()
    # Crossing the plane at distance 1 (from z = 2.5, straight down): behind, beyond tmax, inside tmax.
    o = np.concatenate([xy, np.full((n, 1), 2.5)], 1).astype(f32)
    down, up = np.tile(f32([0, 0, -1]), (n, 1)), np.tile(f32([0, 0, 1]), (n, 1))
    for d, tmax, hits in ((up, np.inf, False), (down, 0.999, False), (down, 1.001, True)):
        tm = np.full(n, tmax, f32)
        t, *_ = testing.surfaces(s._core, o, d, tm)
        assert (np.isfinite(t) == hits).all()
        assert (s._core.occluded(o, d, tm) == hits).all()
        if hits:
            np.testing.assert_allclose(t, 1.0, rtol=1e-6)


@pytest.mark.parametrize("kind", list(KINDS))
def test_bounds_contain_the_surface(kind):
    # CPU only: the core's host hooks (surfaces, occluded, bvh_arrays, sample_lights) are tested.
    rng = np.random.default_rng(5)
    m = _affine(rng)
    s = _session(KINDS[kind][0](), m)
    nodes, _ = testing.bvh_arrays(s._core)
    lo, hi = nodes[0, 0:3], nodes[0, 4:7]
    u = rng.uniform(0, 1, (20000, 2))
    if kind == "sphere":
        z = 1 - 2 * u[:, 0]
        r = np.sqrt(1 - z * z)
        p = np.c_[r * np.cos(2 * np.pi * u[:, 1]), r * np.sin(2 * np.pi * u[:, 1]), z]
    elif kind == "cylinder":
        p = np.c_[np.cos(2 * np.pi * u[:, 1]), np.sin(2 * np.pi * u[:, 1]), u[:, 0]]
    elif kind == "disk":
        r = np.sqrt(u[:, 0])
        p = np.c_[r * np.cos(2 * np.pi * u[:, 1]), r * np.sin(2 * np.pi * u[:, 1]), 0 * r]
    else:
        p = np.c_[2 * u - 1, np.zeros(len(u))]
    pw = p @ m[:3, :3].T + m[:3, 3]
    assert np.all(pw >= lo) and np.all(pw <= hi)
    # and tightly for the exact-box kinds
    if kind in ("sphere", "disk"):
        assert np.all(pw.min(0) - lo < 1e-2 * (hi - lo)) and np.all(hi - pw.max(0) < 1e-2 * (hi - lo))


# ---- shape area lights
LIGHT_CASES = {
    # name: (kernel, transform, reference point, flip_normals)
    "sphere-cone": (SphereKernel((0.3, -0.2, 0.1), 0.7), np.eye(4), (0.5, 2.4, 1.0)),
    "sphere-close": (SphereKernel((0, 0, 0), 1.0), np.eye(4), (0.0, 0.0, 1.0005)),
    "ellipsoid": (SphereKernel(), np.diag([1.5, 0.5, 0.8, 1.0]), (2.0, 1.5, -1.0)),
    "sphere-inside": (SphereKernel(radius=2.0, flip_normals=True), np.eye(4), (0.3, -0.5, 0.2)),
    "disk": (DiskKernel(), np.diag([1.2, 0.7, 1.0, 1.0]), (0.4, 0.2, 1.1)),
    "rectangle": (RectangleKernel(), np.diag([0.8, 1.5, 1.0, 1.0]), (-0.3, 0.6, 0.9)),
    # solid-angle sampled (Urena et al. 2013): close above, and rotated with unequal sides
    "rectangle-near": (RectangleKernel(), np.diag([0.8, 1.5, 1.0, 1.0]), (0.5, -0.9, 0.12)),
    "rectangle-rotated": (RectangleKernel(), None, (0.7, 1.1, -0.4)),
    # sheared into a parallelogram: sampled by area
    "rectangle-sheared": (RectangleKernel(), np.array([[1.0, 0.6, 0, 0], [0, 0.8, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
                          (0.2, 0.3, 0.8)),
    "cylinder": (CylinderKernel((0, 0, -0.5), (0.3, 0, 0.8), 0.6), np.eye(4), (1.8, -0.7, 0.4)),
}


# Area-sampled curved lights have a solid-angle pdf that diverges (integrably, as 1/cos)
# at their silhouettes, where cell quadrature cannot give expected counts; they are checked
# by moments instead (test_area_sampled_curved_lights_have_the_right_moments).
CHI2_CASES = ["sphere-cone", "sphere-close", "sphere-inside", "disk", "rectangle", "rectangle-near",
              "rectangle-rotated", "rectangle-sheared"]


def _rotated_rectangle():
    """A rectangle rotated off the axes, sides 2.4 and 1.0, centred at (0.3, 0.2, -0.1)."""
    c, s = np.cos(0.7), np.sin(0.7)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    c, s = np.cos(-1.1), np.sin(-1.1)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    m = np.eye(4)
    m[:3, :3] = rx @ rz @ np.diag([1.2, 0.5, 1.0])
    m[:3, 3] = (0.3, 0.2, -0.1)
    return m


def _light_case(case):
    kernel, m, x = LIGHT_CASES[case]
    return kernel, (_rotated_rectangle() if m is None else m), x


@pytest.mark.parametrize("case", CHI2_CASES)
def test_shape_light_sampling_matches_its_pdf(case):
    # CPU only: the core's host hooks (surfaces, occluded, bvh_arrays, sample_lights) are tested.
    kernel, m, x = _light_case(case)
    s = _session(kernel, m, hg.AreaEmitter(radiance=1.0))
    x = np.asarray(x, np.float32)[None]
    store = {}

    def sample(u):
        wi, pdf, dist = testing.sample_lights(s._core, np.repeat(x, len(u), 0), np.ascontiguousarray(u, np.float32))
        store.update(wi=wi, pdf=pdf)
        return wi, pdf > 0

    def pdf(w):
        return testing.light_pdfs_along(s._core, np.repeat(x, len(w), 0), np.ascontiguousarray(w, np.float32)).astype(np.float64)

    # The sampled density is pdf() wherever the light is visible from x; sampled
    # points on the back of a one-sided light are invalid (the missing mass).
    t = ChiSquareTest(SphericalDomain(), sample, pdf, 3, sample_count=200_000, res=(48, 96), seed=4)
    r = t.run(0.01 / len(CHI2_CASES))
    assert r.passed, r.summary()
    v = store["pdf"] > 0
    back = pdf(store["wi"][v].astype(np.float64))
    assert np.mean(np.abs(store["pdf"][v] - back) <= 1e-3 * back) > 0.999, case


@pytest.mark.parametrize("case", ["ellipsoid", "cylinder"])
def test_area_sampled_curved_lights_have_the_right_moments(case):
    # CPU only: the core's host hooks (surfaces, occluded, bvh_arrays, sample_lights) are tested.
    # E[g(w) / pdf(w)] over light samples = integral of g over the directions in which x
    # sees the light's front, estimated independently by uniform directions and the
    # first-hit test (light_pdfs > 0). Several g probe the shape of the density, not
    # just its mass; the pdf returned with a sample is pdf() at its direction.
    kernel, m, x = LIGHT_CASES[case]
    s = _session(kernel, m, hg.AreaEmitter(radiance=1.0))
    x = np.asarray(x, np.float32)[None]
    rng = np.random.default_rng(9)
    n = 400_000
    wi, pdf, _ = testing.sample_lights(s._core, np.repeat(x, n, 0), rng.uniform(size=(n, 3)).astype(np.float32))
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    seen = testing.light_pdfs_along(s._core, np.repeat(x, n, 0), w.astype(np.float32)) > 0
    v = pdf > 0
    assert 0.05 < v.mean() < 0.95
    wi64 = wi.astype(np.float64)
    for g in (lambda d: np.ones(len(d)), lambda d: d[:, 0], lambda d: d[:, 1], lambda d: d[:, 2],
              lambda d: d[:, 0] * d[:, 1], lambda d: d[:, 2] ** 2):
        a = np.where(v, g(wi64) / np.where(v, pdf, 1), 0.0)
        b = 4 * np.pi * g(w) * seen
        se = np.sqrt(a.var() / n + b.var() / n)
        assert abs(a.mean() - b.mean()) < 4.5 * se + 1e-6, (case, a.mean(), b.mean(), se)
    back = testing.light_pdfs_along(s._core, np.repeat(x, v.sum(), 0), wi[v])
    rel = np.abs(pdf[v] - back) / np.maximum(back, 1e-30)  # back = 0: the first hit missed (silhouette)
    # pdf ~ 1/cos near the silhouette amplifies float32 direction rounding there.
    assert np.median(rel) < 1e-5 and np.mean(rel <= 1e-3) > 0.98, case


def _rectangle_solid_angle(m, x):
    """Solid angle of the world rectangle m @ [-1, 1]^2 at x, two triangles by Van Oosterom & Strackee
    (1983): tan(omega / 2) = |a . (b x c)| / (abc + (a.b) c + (a.c) b + (b.c) a). Independent of the core."""
    c = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1.0]]) @ m.T
    v = c[:, :3] - np.asarray(x, np.float64)
    total = 0.0
    for i, j, k in ((0, 1, 2), (0, 2, 3)):
        a, b, cc = v[i], v[j], v[k]
        la, lb, lc = np.linalg.norm(a), np.linalg.norm(b), np.linalg.norm(cc)
        num = abs(np.dot(a, np.cross(b, cc)))
        den = la * lb * lc + np.dot(a, b) * lc + np.dot(a, cc) * lb + np.dot(b, cc) * la
        total += 2 * np.arctan2(num, den)
    return total


@pytest.mark.parametrize("case", ["rectangle", "rectangle-near", "rectangle-rotated", "rectangle-sheared", "far",
                                  "small"])
def test_rectangle_light_is_uniform_in_solid_angle(case):
    # CPU only: the core's host hooks (sample_lights) are tested.
    # A rectangle light is sampled uniformly in solid angle: every sample's pdf is 1 / omega, omega
    # the analytic solid angle; where that sampler does not apply (a parallelogram; a solid angle
    # under 0.1 sr: a 0.6 x 0.6 square 2 units away, 0.09 sr; far away) by area, whose pdf varies.
    if case == "far":
        kernel, m, x = RectangleKernel(), np.diag([0.01, 0.01, 1.0, 1.0]), (0.5, -0.3, 4.0)
    elif case == "small":
        kernel, m, x = RectangleKernel(), np.diag([0.3, 0.3, 1.0, 1.0]), (0.1, -0.2, 2.0)
    else:
        kernel, m, x = _light_case(case)
    s = _session(kernel, m, hg.AreaEmitter(radiance=1.0))
    x = np.asarray(x, np.float32)[None]
    u = np.random.default_rng(2).uniform(size=(20_000, 3)).astype(np.float32)
    wi, pdf, _ = testing.sample_lights(s._core, np.repeat(x, len(u), 0), u)
    pdf = pdf[pdf > 0].astype(np.float64)
    assert len(pdf) > 1000
    omega = _rectangle_solid_angle(m, x[0].astype(np.float64))
    if case in ("rectangle-sheared", "far", "small"):
        assert np.ptp(pdf) / pdf.mean() > 1e-3, case
    else:
        np.testing.assert_allclose(1 / pdf, omega, rtol=2e-4)


def test_rectangle_chi2_rejects_a_density_one_and_a_half_percent_off():
    # CPU only: the core's host hooks (sample_lights, light_pdfs_along) are tested.
    # Negative control: the solid-angle samples against a pdf 1.5% high on the half of the rectangle
    # with x > 0 and 1.5% low on the other half (the same mass) must fail.
    kernel, m, x = _light_case("rectangle-near")
    s = _session(kernel, m, hg.AreaEmitter(radiance=1.0))
    x = np.asarray(x, np.float32)[None]

    def sample(u):
        wi, pdf, _ = testing.sample_lights(s._core, np.repeat(x, len(u), 0), np.ascontiguousarray(u, np.float32))
        return wi, pdf > 0

    def wrong(w):
        p = testing.light_pdfs_along(s._core, np.repeat(x, len(w), 0), np.ascontiguousarray(w, np.float32)).astype(np.float64)
        t = -x[0, 2] / np.where(w[:, 2] != 0, w[:, 2], 1e-30)  # where the direction meets z = 0
        return p * np.where(x[0, 0] + t * w[:, 0] > 0, 1.015, 0.985)

    t = ChiSquareTest(SphericalDomain(), sample, wrong, 3, sample_count=1_000_000, res=(48, 96), seed=11)
    r = t.run(0.01)
    assert not r.passed, r.summary()


@pytest.mark.parametrize("kind", ["rectangle", "disk"])
@pytest.mark.parametrize("flip", [False, True])
def test_one_sided_planar_lights_sample_nothing_behind_their_plane(kind, flip):
    # CPU only: the core's host hooks (sample_lights) are tested.
    # A one-sided rectangle or disk light returns no sample for a point behind its plane (it skips the
    # sampler there, shapes/shape.h shape_behind_plane) and samples with pdf > 0 in front; flipped
    # normals swap the sides, a two-sided emitter lights both. The transform rotates and scales, so the
    # side is decided in object coordinates as the world normal decides it.
    kernel = (RectangleKernel if kind == "rectangle" else DiskKernel)(flip_normals=flip)
    c, s_ = np.cos(0.4), np.sin(0.4)
    m = np.array([[1.5 * c, 0, s_, 0.2], [0, 0.7, 0, -0.1], [-1.5 * s_, 0, c, 0.3], [0, 0, 0, 1.0]])
    n_world = np.linalg.inv(m[:3, :3]).T @ [0, 0, 1.0]
    n_world *= -1 if flip else 1
    centre = m[:3, 3]
    u = np.random.default_rng(4).uniform(size=(500, 3)).astype(np.float32)
    for two_sided in (False, True):
        s = _session(kernel, m, hg.AreaEmitter(radiance=1.0, two_sided=two_sided))
        for side in (1.0, -1.0):
            x = (centre + side * 0.8 * n_world / np.linalg.norm(n_world)).astype(np.float32)[None]
            _, pdf, _ = testing.sample_lights(s._core, np.repeat(x, len(u), 0), u)
            lit = (pdf > 0).mean()
            if side > 0 or two_sided:
                assert lit > 0.99, (kind, flip, two_sided, side, lit)
            else:
                assert lit == 0.0, (kind, flip, two_sided, side, lit)


def _outline_points(kind, n=4000):
    """Object-space points whose highest point along any direction is the shape's (to 1e-6)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    if kind == "rectangle":
        return np.array([[x, y, 0.0] for x in (-1, 1) for y in (-1, 1)])
    if kind == "disk":
        return np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], 1)
    g = np.random.default_rng(0).normal(size=(200_000, 3))
    return g / np.linalg.norm(g, axis=1, keepdims=True)


@pytest.mark.parametrize("kind", ["rectangle", "disk", "sphere"])
def test_lights_wholly_below_a_tangent_plane_are_found_exactly(kind):
    # CPU only: the core's host hook lights_below_plane (shapes/shape.h shape_below_plane).
    # Next-event estimation skips a light that lies wholly below a reflection-only surface's tangent
    # plane. Saying "below" for a light with any point above the plane would darken the image, so:
    # never where the light's highest point over the plane (brute force over its outline under the
    # same sheared, rotated, scaled transform) is above it; and always where that point is clearly
    # below (the support function is exact for these kinds, not merely safe). Both answers occur.
    kernel = {"rectangle": RectangleKernel(), "disk": DiskKernel(), "sphere": SphereKernel()}[kind]
    m = np.array([[1.5, 0.4, 0.3, 0.2], [-0.2, 0.7, 0.5, -0.1], [0.3, -0.6, 1.1, 0.3], [0, 0, 0, 1.0]])
    s = _session(kernel, m, hg.AreaEmitter(radiance=1.0, two_sided=True))
    rng = np.random.default_rng(11)
    x = rng.uniform(-3, 3, size=(3000, 3)).astype(np.float32)
    n = rng.normal(size=(3000, 3))
    n = (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)
    below = testing.lights_below_plane(s._core, x, n)[:, 0] > 0.5
    world = _outline_points(kind) @ m[:3, :3].T + m[:3, 3]
    top = np.max(world @ n.T.astype(np.float64), axis=0) - (x * n).sum(1)  # highest point over the plane
    assert not (below & (top > 1e-5)).any()
    assert below[top < -1e-2].all()
    assert 0.2 < below.mean() < 0.8


def test_ellipsoid_light_is_sampled_by_area_and_sphere_by_cone():
    # CPU only: the core's host hooks (surfaces, occluded, bvh_arrays, sample_lights) are tested.
    # Same solid angle (a sphere seen from far), different samplers: the cone sampler's
    # pdf is constant over the cone; the area sampler's is not.
    for kernel, m, constant in ((SphereKernel(radius=0.5), np.eye(4), True),
                                (SphereKernel(radius=0.5), np.diag([1.0, 1.0, 1.0001, 1.0]), False)):
        s = _session(kernel, m, hg.AreaEmitter(radiance=1.0))
        x = np.array([[0, 0, 3.0]], np.float32)
        u = np.random.default_rng(1).uniform(size=(4000, 3)).astype(np.float32)
        _, pdf, _ = testing.sample_lights(s._core, np.repeat(x, len(u), 0), u)
        pdf = pdf[pdf > 0]
        assert (np.ptp(pdf) / pdf.mean() < 1e-3) == constant


def test_sphere_light_irradiance_is_analytic(device):
    # A diffuse plane under a spherical lamp: E = pi L sin^2(theta_max) cos(theta) (sphere = disk of the same
    # solid angle, Lambertian), so the plane radiance is rho E / pi.
    root = hg.Node("root")
    plane = np.diag([50.0, 50, 1, 1])
    root.add_child(hg.Node("floor", RectangleKernel(), plane, hg.Material("w", reflectance=0.5)))
    root.add_child(hg.Node("lamp", SphereKernel((0, 0, 2.0), 0.5), None, hg.Material("b", reflectance=0.0),
                           hg.AreaEmitter(radiance=3.0)))
    cam = hg.Camera.look_at((0, 0, 1.0), (0, 0, 0), (0, 1, 0), fov=2, width=4, height=4)
    # i.i.d. samples: the statistic uses Session.variance()
    s = hg.Session(iid(hg.Scene(root, cam, hg.Integrator(max_depth=2))), device=device, seed=5)
    s.render_pass(256)
    expected = 0.5 * 3.0 * (0.5 / 2.0) ** 2
    img = s.image()
    assert abs(img.mean() - expected) < 1e-3 * expected + 4 * np.sqrt(s.variance().mean() / img[..., 0].size)


# ---- Mitsuba 3 comparison through one XML file
XML = Path(__file__).parent / "data" / "mitsuba" / "shapes"


def test_shapes_xml_matches_mitsuba(device):
    meta = json.loads(str(np.load(REF / "shapes_shapes.npz")["metadata"]))
    assert meta["scene"] == "tests/data/mitsuba/shapes/shapes.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every element is supported exactly
        scene = hg.load_file(XML / "shapes.xml")
    kinds = {type(n.kernel).__name__ for n in scene.nodes() if n.kernel is not None}
    assert kinds == {"RectangleKernel", "SphereKernel", "CylinderKernel", "DiskKernel"}
    spp = 256
    s = hg.Session(scene, device=device, seed=21)
    s.render_pass(spp)
    img = s.image()
    ref, ratio, z, p_min = compare_to_reference(img, s.variance(), "shapes_shapes.npz", spp, block=8)
    assert ratio < 1.2, f"squared error is {ratio:.3f}x what the noise explains"
    assert p_min > 0.01 / z.size, f"block z-test failed: max |z| = {np.abs(z).max():.2f}"
    np.testing.assert_allclose(img.mean((0, 1)), ref.mean((0, 1)), rtol=0.015)


def test_the_comparison_catches_a_wrong_radius(device):
    # The same test fails when the lamp is 3% larger (9% more power).
    scene = hg.load_file(XML / "shapes.xml")
    lamp = scene.find("lamp")
    lamp.kernel = SphereKernel(lamp.kernel.center, lamp.kernel.radius * 1.03)
    s = hg.Session(scene, device=device, seed=21)
    s.render_pass(256)
    ref, ratio, z, p_min = compare_to_reference(s.image(), s.variance(), "shapes_shapes.npz", 256, block=8)
    assert ratio > 1.2 or p_min < 0.01 / z.size


# ---- bad input
@pytest.mark.parametrize("make, msg", [
    (lambda: SphereKernel(radius=0), "sphere radius: expected a positive number"),
    (lambda: SphereKernel(center=(0, 0)), "sphere center: expected 3 finite numbers"),
    (lambda: CylinderKernel(p0=(1, 1, 1), p1=(1, 1, 1)), "cylinder: p0 and p1 must differ"),
    (lambda: DiskKernel(flip_normals="yes"), "flip_normals must be true or false"),
])
def test_bad_kernel_arguments(make, msg):
    with pytest.raises(hg.SceneError, match=msg):
        make()


def test_singular_shape_transform_is_a_clear_error():
    # CPU only: the transform is refused on the host.
    with pytest.raises(hg.SceneError, match="node 'shape': transform of its sphere is singular"):
        _session(SphereKernel(), np.diag([1.0, 0.0, 1.0, 1.0]))


def test_gaussian_filter_matches_mitsuba_at_emitter_edges(device):
    # filter.xml has no rfilter: Mitsuba's default gaussian (stddev 0.5, radius 2). At 40x30 the
    # emitters' edges spread over ~4 pixels, so a wrong filter (box, or a Gaussian without
    # Mitsuba's "minus g(r)" truncation) shows up at every edge pixel. The far tail (pixel
    # values below 2% of the radiance) is left out: filter importance sampling reaches it
    # with rare samples, so its per-pixel variance estimate is unreliable there (Mitsuba
    # splats every sample with a small weight instead: same mean, different noise).
    from scipy import stats
    from test_render import load_reference, noise_variance
    ref, ref_se, ref_spp = load_reference("shapes_filter.npz")
    keep = (ref.max(-1) > 0.08)[..., None]

    def error_ratio(filter_, radius, stddev=0.5, spp=4096, **integ):
        scene = hg.load_file(XML / "filter.xml")
        scene.camera.filter, scene.camera.filter_radius, scene.camera.filter_stddev = filter_, radius, stddev
        for k, v in integ.items():
            setattr(scene.integrator, k, v)
        s = hg.Session(scene, seed=3, device=device)
        s.render_pass(spp)
        noise = noise_variance(s.variance(), ref_se, ref_spp, spp)
        k = np.broadcast_to(keep, noise.shape)
        return ((s.image() - ref) ** 2)[k].sum() / noise[k].sum()

    scene = hg.load_file(XML / "filter.xml")
    assert (scene.camera.filter, scene.camera.filter_radius, scene.camera.filter_stddev) == ("gaussian", 2.0, 0.5)
    # Squared error over the edge pixels against what the noise explains (a per-pixel max-z
    # test would trust variance estimates made from a handful of rare tail samples).
    good = error_ratio("gaussian", 2.0)
    bad = error_ratio("box", 0.5)
    narrow = error_ratio("gaussian", 2.0, 0.45)  # a 10% narrower Gaussian is caught too
    assert good < 1.5 and bad > 20 * good and narrow > 4 * good, (good, bad, narrow)
    # BDPT: eye rays drawn from the filter and light-tracing splats spread by it (t = 1; with
    # eye_length 1 the image is splats alone) give Mitsuba's filtered edges too
    for integ in (dict(type="bdpt"), dict(type="bdpt", eye_length=1)):
        good = error_ratio("gaussian", 2.0, spp=2048, **integ)
        bad = error_ratio("box", 0.5, spp=2048, **integ)
        narrow = error_ratio("gaussian", 2.0, 0.45, spp=2048, **integ)
        assert good < 1.5 and bad > 10 * good and narrow > 3 * good, (integ, good, bad, narrow)


@pytest.mark.parametrize("builder", ["binned", "ploc"])
def test_builders_cost_each_shape_like_a_block(builder):
    # CPU only: the core's host hooks (surfaces, occluded, bvh_arrays, sample_lights) are tested.
    # A room of five analytic wall rectangles: counted like triangles (a quarter of a block
    # each) they shared one leaf spanning the room, which every ray then tested in full; with
    # the per-shape cost (BuildConfig::shape_cost) they spread over several leaves.
    from hybridgi.scene.analytic.rectangle import RectangleKernel
    root = hg.Node("root")
    rot = {"floor": (-90, "x", (0, -1, 0)), "ceiling": (90, "x", (0, 1, 0)), "back": (0, "x", (0, 0, -1)),
           "left": (90, "y", (-1, 0, 0)), "right": (-90, "y", (1, 0, 0))}
    for name, (deg, axis, t) in rot.items():
        c, s_ = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        r = np.eye(4)
        if axis == "x":
            r[1:3, 1:3] = [[c, -s_], [s_, c]]
        else:
            r[0, 0], r[0, 2], r[2, 0], r[2, 2] = c, s_, -s_, c
        m = r.copy()
        m[:3, 3] = t
        root.add_child(hg.Node(name, kernel=RectangleKernel(), transform=m, material=hg.Material(name, reflectance=0.5)))
    s = hg.Session(hg.Scene(root), bvh_builder=builder, device="cpu")
    assert s.stats["bvh_builder"].startswith(builder)
    nodes, prim = testing.bvh_arrays(s._core)
    u = nodes.view(np.uint32)
    leaves = [(int(u[i, 6]), int(u[i, 7])) for i in range(len(u)) if u[i, 7] > 0]
    assert sum(c for _, c in leaves) == 5
    assert len(leaves) >= 3 and max(c for _, c in leaves) <= 2, leaves
