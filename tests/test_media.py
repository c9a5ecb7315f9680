"""Participating media (issue #17; cpp/include/hybridgi/media/, scene/media/): free-flight
sampling by chi-square (homogeneous: the exponential density of each hero channel; a grid: delta
tracking against a dense float64 quadrature of the density along the ray), the transmittance
estimators' means against Beer-Lambert and a float64 ray-marched reference (within K standard
errors), the emission estimator, the majorant grid (bounds sigma_t everywhere) and its DDA
(exactly the bricks the ray crosses), each with a negative control; parameter and file errors.
CPU-only: host hooks (_core.testing)."""
from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

from hybridgi import _core
from hybridgi.codecs.mitsuba_vol import write_vol
from hybridgi.errors import SceneError
from hybridgi.math.transform import rotate, scale, translate
from hybridgi.scene.media import MEDIUM_TYPES, Medium, majorant_grid, medium_record_dtype, pack_media
from hybridgi.scene.phases import Phase
from hybridgi.scene.registry import core_tables

if os.path.dirname(os.path.abspath(__file__)) not in sys.path:
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chi2 import ChiSquareTest, IntervalDomain

T = _core.testing
K = 4.5  # standard errors a mean may stray (per channel and case; ~1e-5 two-sided each)
ESCAPE, SCATTER, ABSORB = 0, 1, 2
ALPHA = 0.01 / 5  # the accept-expected chi-square cases of this file


def f32(a):
    return np.ascontiguousarray(a, np.float32)


class Packed:
    """One medium packed as the core reads it, with the hooks bound to it."""

    def __init__(self, medium: Medium):
        recs, self.data = pack_media([medium])
        self.rec = np.frombuffer(recs.tobytes(), np.uint8)
        self.medium = medium

    def rays(self, o, d, tmax, n):
        o = f32(np.broadcast_to(o, (n, 3)))
        d = f32(np.broadcast_to(np.asarray(d) / np.linalg.norm(d), (n, 3)))
        return o, d, f32(np.full(n, tmax))

    def free_flight(self, o, d, tmax, n, hero, seed=1, emission=True):
        o, d, t = self.rays(o, d, tmax, n)
        h = np.ascontiguousarray(np.broadcast_to(hero, (n,)), np.uint32)
        return T.medium_free_flight(self.rec, self.data, 0, o, d, t, h, seed, emission)

    def transmittance(self, o, d, tmax, n, hero, seed=2):
        o, d, t = self.rays(o, d, tmax, n)
        h = np.ascontiguousarray(np.broadcast_to(hero, (n,)), np.uint32)
        return T.medium_transmittance(self.rec, self.data, 0, o, d, t, h, seed)

    def sigma_t(self, points):
        sa, ss, _le = T.medium_properties(self.rec, self.data, 0, f32(points))
        return sa.astype(np.float64) + ss


def random_heroes(n, seed=7):
    return np.random.default_rng(seed).integers(0, 3, n).astype(np.uint32)


def mean_se(x):
    x = np.asarray(x, np.float64)
    return x.mean(axis=0), x.std(axis=0, ddof=1) / math.sqrt(x.shape[0])


def within(mean, se, ref):
    return np.all(np.abs(mean - ref) <= K * se + 1e-7)


# ----------------------------------------------------------------------------- float64 references
def trilinear(grid, p):
    """Float64 cell-centred trilinear lookup with clamped edges of grid (z, y, x, c) at unit-cube
    points p (N, 3); zero outside the cube (media/heterogeneous.h)."""
    g = np.asarray(grid, np.float64)
    g = g[..., None] if g.ndim == 3 else g
    res = np.array(g.shape[:3][::-1])  # x, y, z
    x = p * res - 0.5
    i0 = np.floor(x).astype(int)
    f = x - i0
    lo, hi = np.clip(i0, 0, res - 1), np.clip(i0 + 1, 0, res - 1)
    out = 0.0
    for cx in (0, 1):
        for cy in (0, 1):
            for cz in (0, 1):
                w = ((f[:, 0] if cx else 1 - f[:, 0]) * (f[:, 1] if cy else 1 - f[:, 1]) *
                     (f[:, 2] if cz else 1 - f[:, 2]))
                ix, iy, iz = (hi if cx else lo)[:, 0], (hi if cy else lo)[:, 1], (hi if cz else lo)[:, 2]
                out = out + w[:, None] * g[iz, iy, ix]
    inside = np.all((p >= 0) & (p <= 1), axis=1)
    return np.where(inside[:, None], out, 0.0)


class GridReference:
    """sigma_t(t) = sigma_t * grid(to_local(o + t d)) along one ray, and its optical depth by a
    dense trapezoid rule in float64."""

    def __init__(self, grid, sigma_t, to_world, o, d, tmax, steps=200_001):
        self.grid, self.sigma_t = np.asarray(grid, np.float64), np.asarray(sigma_t, np.float64)
        self.to_local = np.linalg.inv(to_world)
        self.o, self.d = np.asarray(o, np.float64), np.asarray(d, np.float64) / np.linalg.norm(d)
        self.t = np.linspace(0.0, tmax, steps)
        s = self.sigma(self.t)
        self.tau = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(self.t)[:, None], axis=0)])

    def sigma(self, t):
        p = self.o + t[:, None] * self.d
        q = p @ self.to_local[:3, :3].T + self.to_local[:3, 3]
        v = trilinear(self.grid, q)
        return self.sigma_t * (v if v.shape[1] == 3 else np.repeat(v, 3, axis=1))

    def transmittance(self):
        return np.exp(-self.tau[-1])

    def depth(self, t):
        return np.stack([np.interp(t, self.t, self.tau[:, c]) for c in range(3)], axis=1)


def smoke(shape=(5, 4, 6), channels=1, seed=3, empty=0.4):
    """A small random grid (z, y, x[, c]) with empty voxels (sparse smoke)."""
    rng = np.random.default_rng(seed)
    g = rng.random((*shape, channels)) * 2.0
    g[rng.random(shape) < empty] = 0.0
    return g if channels > 1 else g[..., 0]


TO_WORLD = translate([-1.0, 0.5, 0.2]) @ rotate([1, 2, 3], 30.0) @ scale([2.0, 1.5, 1.8])
RAY_O, RAY_D = np.array([-2.5, 0.9, 1.7]), np.array([1.0, 0.35, -0.3])  # crosses the box of TO_WORLD


def test_ray_crosses_the_test_box():
    loc = np.linalg.inv(TO_WORLD)
    d = RAY_D / np.linalg.norm(RAY_D)
    q = (RAY_O + np.linspace(0, 6, 1000)[:, None] * d) @ loc[:3, :3].T + loc[:3, 3]
    assert np.all((q >= 0) & (q <= 1), axis=1).sum() > 300


# ----------------------------------------------------------------------------- registries
def test_medium_registry_matches_the_core():
    core = core_tables()["media"]
    assert list(MEDIUM_TYPES) == sorted(core, key=core.get) == ["homogeneous", "heterogeneous", "dvr"]
    for name in ("MediumRecord", "PhaseRecord"):
        size, fields = core_tables()[name]
        assert size == (192 if name == "MediumRecord" else 16) and fields
    # each type's payload (media/<name>.h) is its own: a field list of its own names that fits the record
    payloads = core_tables()["medium_payloads"]
    assert sorted(payloads) == sorted(core)
    room = dict((f[0], f[3]) for f in core_tables()["MediumRecord"][1])["payload"] * 4
    for name, (size, fields) in payloads.items():
        own = {"table_offset"} if name == "dvr" else {"sigma_t"}  # dvr: sigma_t from its transfer-function table
        assert 0 < size <= room and {f[0] for f in fields} >= own, name
    assert "to_local" not in {f[0] for f in payloads["homogeneous"][1]}


# ----------------------------------------------------------------------------- homogeneous
def exponential_chi2(packed, sigma, tmax, hero):
    def sample(u):
        ev, t, *_rest = packed.free_flight([0.1, 0.2, 0.3], [1.0, 2.0, -1.0], tmax, u.shape[0], hero)
        return t, ev != ESCAPE

    return ChiSquareTest(IntervalDomain(0.0, tmax), sample, lambda t: sigma * np.exp(-sigma * t), 1,
                         sample_count=1_000_000, res=(64,), expected_mass=1 - math.exp(-sigma * tmax)).run(ALPHA)


@pytest.mark.parametrize("hero", [0, 2])
def test_homogeneous_free_flight_samples_the_hero_channel_exponential(hero):
    sigma_t = (0.7, 1.1, 0.4)
    p = Packed(Medium("homogeneous", sigma_t=sigma_t, albedo=(0.6, 0.3, 0.9)))
    r = exponential_chi2(p, sigma_t[hero], 2.5, hero)
    assert r.passed, r.summary()


def test_homogeneous_free_flight_chi2_rejects_a_2_percent_wrong_sigma():
    p = Packed(Medium("homogeneous", sigma_t=0.7 / 1.02, albedo=0.6))
    r = exponential_chi2(p, 0.7, 2.5, 0)
    assert not r.passed and r.p_value < 1e-8, r.summary()


def test_homogeneous_real_collisions_scatter_with_the_albedo():
    p = Packed(Medium("homogeneous", sigma_t=(0.7, 1.1, 0.4), albedo=(0.6, 0.3, 0.9)))
    for hero, a in ((0, 0.6), (1, 0.3)):
        ev = p.free_flight([0, 0, 0], [0, 0, 1], 50.0, 200_000, hero)[0]
        real = ev != ESCAPE
        frac = np.mean(ev[real] == SCATTER)
        se = math.sqrt(a * (1 - a) / real.sum())
        assert abs(frac - a) < K * se and abs(frac - a * 1.02) > K * se  # and the negative control


def test_homogeneous_transmittance_is_beer_lambert_exactly():
    st = np.array([0.7, 1.1, 0.4])
    p = Packed(Medium("homogeneous", sigma_t=st / 2, scale=2.0))
    for tmax in (0.0, 0.3, 2.5, np.inf):
        beta, ru, rl = p.transmittance([0, 0, 0], [0, 1, 0], tmax, 4, 1)
        np.testing.assert_allclose(beta, np.broadcast_to(np.exp(-st * tmax), (4, 3)), rtol=1e-6)
        assert np.all(ru == 1) and np.all(rl == 1)


def test_homogeneous_free_flight_estimates_beer_lambert_with_spectral_mis():
    """The escape weight beta / average(r_u), heroes uniform: an unbiased transmittance estimate
    per channel (track-length); a 2% wrong sigma_t is outside the error bars."""
    st, tmax, n = np.array([0.3, 1.2, 2.0]), 1.3, 400_000
    p = Packed(Medium("homogeneous", sigma_t=st, albedo=0.5))
    ev, t, beta, ru, rl, le, nulls = p.free_flight([0, 0, 0], [1, 1, 1], tmax, n, random_heroes(n))
    est = np.where((ev == ESCAPE)[:, None], beta / ru.mean(axis=1, keepdims=True), 0.0)
    m, se = mean_se(est)
    assert within(m, se, np.exp(-st * tmax)), (m, se, np.exp(-st * tmax))
    assert not within(m, se, np.exp(-1.02 * st * tmax))
    assert nulls.max() == 0  # the majorant is sigma_t: no null collisions


def test_homogeneous_emission_estimate():
    """Emission before the first real collision: E = Le sigma_a / sigma_t (1 - exp(-sigma_t L))."""
    st, alb, le, L, n = np.array([0.5, 1.5, 0.9]), np.array([0.2, 0.5, 0.0]), np.array([2.0, 1.0, 3.0]), 2.0, 400_000
    p = Packed(Medium("homogeneous", sigma_t=st, albedo=alb, emission=le))
    emitted = p.free_flight([0, 0, 0], [0, 0, 1], L, n, random_heroes(n))[5]
    m, se = mean_se(emitted)
    ref = le * (1 - alb) * (1 - np.exp(-st * L))
    assert within(m, se, ref), (m, se, ref)
    assert not within(m, se, ref * 1.02)
    assert np.all(p.free_flight([0, 0, 0], [0, 0, 1], L, 1000, 0, emission=False)[5] == 0)


# ----------------------------------------------------------------------------- heterogeneous
def grid_medium(grid, sigma_t=(1.0, 1.0, 1.0), **kw):
    return Medium("heterogeneous", density=grid, sigma_t=sigma_t, to_world=TO_WORLD, majorant_res=(3, 2, 2), **kw)


def delta_tracking_chi2(packed, ref, tmax, hero=0):
    def sample(u):
        ev, t, *_rest = packed.free_flight(RAY_O, RAY_D, tmax, u.shape[0], hero, seed=11)
        return t, ev != ESCAPE

    pdf = lambda t: ref.sigma(t)[:, hero] * np.exp(-ref.depth(t)[:, hero])
    return ChiSquareTest(IntervalDomain(0.0, tmax), sample, pdf, 1, sample_count=1_000_000, res=(80,),
                         expected_mass=1 - float(ref.transmittance()[hero]), mass_tol=2e-4).run(ALPHA)


@pytest.mark.parametrize("channels, hero", [(1, 0), (3, 2)])
def test_delta_tracking_in_a_grid_matches_the_collision_density(channels, hero):
    """The first real collision of the hero channel: density sigma_t(t) exp(-tau(t)) on [0, tmax]."""
    g, tmax, st = smoke(channels=channels, seed=3 + channels), 6.0, (1.3, 0.7, 1.9)
    ref = GridReference(g, st, TO_WORLD, RAY_O, RAY_D, tmax)
    r = delta_tracking_chi2(Packed(grid_medium(g, st, albedo=0.7)), ref, tmax, hero)
    assert r.passed, r.summary()


def test_delta_tracking_chi2_rejects_a_2_percent_denser_reference():
    g, tmax = smoke(), 6.0
    ref = GridReference(g, (1.3 * 1.02,) * 3, TO_WORLD, RAY_O, RAY_D, tmax)
    r = delta_tracking_chi2(Packed(grid_medium(g, 1.3, albedo=0.7)), ref, tmax)
    assert not r.passed and r.p_value < 1e-6, r.summary()


@pytest.mark.parametrize("channels", [1, 3])
def test_ratio_tracking_is_unbiased_on_a_random_grid(channels):
    """Means of the ratio-tracking estimates (heroes uniform, spectral MIS; and one fixed hero)
    against the float64 ray-marched transmittance, RGB; 2% more extinction is rejected."""
    g, st, tmax, n = smoke(channels=channels, seed=5), np.array([0.6, 1.4, 2.2]), 5.0, 300_000
    ref = GridReference(g, st, TO_WORLD, RAY_O, RAY_D, tmax).transmittance()
    ref_wrong = GridReference(g, st * 1.02, TO_WORLD, RAY_O, RAY_D, tmax).transmittance()
    p = Packed(grid_medium(g, st, albedo=0.5))
    beta, ru, rl = p.transmittance(RAY_O, RAY_D, tmax, n, random_heroes(n))
    m, se = mean_se(beta / rl.mean(axis=1, keepdims=True))
    assert within(m, se, ref), (m, se, ref)
    assert not within(m, se, ref_wrong)
    beta = p.transmittance(RAY_O, RAY_D, tmax, n, 1)[0]
    m, se = mean_se(beta)
    assert within(m, se, ref), (m, se, ref)
    assert not within(m, se, ref_wrong)


def test_delta_tracking_escape_weight_is_unbiased_on_a_chromatic_grid():
    g, st, tmax, n = smoke(channels=3, seed=8), np.array([0.9, 0.3, 1.6]), 5.0, 300_000
    ref = GridReference(g, st, TO_WORLD, RAY_O, RAY_D, tmax).transmittance()
    p = Packed(grid_medium(g, st, albedo=(0.8, 0.2, 0.5)))
    ev, t, beta, ru, rl, le, nulls = p.free_flight(RAY_O, RAY_D, tmax, n, random_heroes(n))
    est = np.where((ev == ESCAPE)[:, None], beta / ru.mean(axis=1, keepdims=True), 0.0)
    m, se = mean_se(est)
    assert within(m, se, ref), (m, se, ref)
    assert not within(m, se, ref * 1.02)
    assert nulls.mean() > 0.1  # the bricks' majorants are loose: null collisions happen


@pytest.mark.parametrize("kind", ["homogeneous", "grid"])
def test_scattering_weights_are_unbiased_with_spectral_mis(kind):
    """The throughput at the first scattering collision, beta / average(r_u) with heroes uniform:
    its mean per channel is int sigma_s(t) T(t) dt over [0, tmax] (the single-scattering source),
    by float64 quadrature; 2% more is rejected. Albedos differ strongly per channel."""
    tmax, n, st, alb = 5.0, 400_000, np.array([0.9, 0.3, 1.6]), np.array([0.8, 0.05, 0.5])
    if kind == "homogeneous":
        p = Packed(Medium("homogeneous", sigma_t=st, albedo=alb))
        expect = alb * (1 - np.exp(-st * tmax))
    else:
        g = smoke(channels=3, seed=13)
        p = Packed(grid_medium(g, st, albedo=alb))
        ref = GridReference(g, st, TO_WORLD, RAY_O, RAY_D, tmax)
        f = alb * ref.sigma(ref.t) * np.exp(-ref.tau)
        expect = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(ref.t)[:, None], axis=0)
    ev, t, beta, ru, rl, le, nulls = p.free_flight(RAY_O, RAY_D, tmax, n, random_heroes(n))
    est = np.where((ev == SCATTER)[:, None], beta / ru.mean(axis=1, keepdims=True), 0.0)
    m, se = mean_se(est)
    assert within(m, se, expect), (m, se, expect)
    assert not within(m, se, expect * 1.02)


def test_grid_emission_estimate():
    """Emission of a grid with an emission grid, before the first real collision:
    E = int sigma_a(t) Le(t) exp(-tau(t)) dt, by float64 quadrature."""
    g, tmax, n = smoke(seed=9), 6.0, 300_000
    eg = np.random.default_rng(4).random((*g.shape, 3))
    st, alb, le = np.array([1.0, 0.5, 2.0]), 0.4, np.array([1.5, 0.5, 1.0])
    p = Packed(grid_medium(g, st, albedo=alb, emission=eg * le))
    emitted = p.free_flight(RAY_O, RAY_D, tmax, n, random_heroes(n))[5]
    ref = GridReference(g, st, TO_WORLD, RAY_O, RAY_D, tmax)
    e = GridReference(eg * le, (1.0,) * 3, TO_WORLD, RAY_O, RAY_D, tmax, steps=2)
    s, tt = ref.sigma(ref.t), ref.t
    f = (1 - alb) * s * e.sigma(tt) * np.exp(-ref.tau)
    expect = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(tt)[:, None], axis=0)
    m, se = mean_se(emitted)
    assert within(m, se, expect), (m, se, expect)
    assert not within(m, se, expect * 1.02)


@pytest.mark.parametrize("channels", [1, 3])
def test_grid_properties_match_a_float64_lookup(channels, tmp_path):
    """sigma_a, sigma_s and Le at world points against the float64 trilinear reference, with albedo
    and emission grids (the albedo one from a .vol file), and zero outside the box."""
    g = smoke(shape=(4, 6, 5), channels=channels, seed=21)
    rng = np.random.default_rng(22)
    alb, em = rng.random((4, 6, 5, 3)), rng.random((4, 6, 5, 1)) * 3
    write_vol(tmp_path / "albedo.vol", alb)
    st, le = np.array([0.5, 2.0, 1.5]), np.array([1.0, 0.5, 2.0])
    p = Packed(grid_medium(g, st, scale=2.0, albedo=str(tmp_path / "albedo.vol"), emission=em * le))
    q = rng.random((3000, 3)) * 1.2 - 0.1
    pts = q @ TO_WORLD[:3, :3].T + TO_WORLD[:3, 3]
    sa, ss, got_le = T.medium_properties(p.rec, p.data, 0, f32(pts))
    d = trilinear(g, q)
    sig = 2.0 * st * (d if channels == 3 else np.repeat(d, 3, axis=1))
    a = trilinear(alb, q)
    inside = np.all((q > 1e-4) & (q < 1 - 1e-4), axis=1)
    np.testing.assert_allclose(ss[inside], (sig * a)[inside], rtol=2e-5, atol=1e-6)
    np.testing.assert_allclose(sa[inside], (sig * (1 - a))[inside], rtol=2e-5, atol=1e-5)
    np.testing.assert_allclose(got_le[inside], (trilinear(em, q) * le)[inside], rtol=2e-5, atol=1e-6)
    outside = np.any((q < -1e-4) | (q > 1 + 1e-4), axis=1)
    assert outside.sum() > 100 and np.all(sa[outside] == 0) and np.all(ss[outside] == 0) and np.all(got_le[outside] == 0)


def test_media_are_addressed_by_index_in_one_pool():
    """Several media packed together: each record reads its own grids (offsets into one pool)."""
    g1, g2 = smoke(seed=31), smoke(shape=(3, 3, 3), channels=3, seed=32)
    media = [Medium("heterogeneous", density=g1, sigma_t=1.0), Medium("homogeneous", sigma_t=(1, 2, 3), albedo=0.5),
             Medium("heterogeneous", density=g2, sigma_t=2.0, albedo=np.full((3, 3, 3), 0.25))]
    recs, data = pack_media(media)
    rec = np.frombuffer(recs.tobytes(), np.uint8)
    q = np.random.default_rng(0).random((500, 3))
    for i, (g, s) in enumerate(((g1, 1.0), (None, None), (g2, 2.0))):
        sa, ss, _le = T.medium_properties(rec, data, i, f32(q))
        if g is None:
            assert np.allclose(ss, [0.5, 1.0, 1.5]) and np.allclose(sa, [0.5, 1.0, 1.5])
            continue
        d = trilinear(g, q)
        np.testing.assert_allclose(sa + ss, s * (d if d.shape[1] == 3 else np.repeat(d, 3, axis=1)), rtol=2e-5, atol=1e-6)
    with pytest.raises(ValueError, match="medium index out of range"):
        T.medium_properties(rec, data, 3, f32(q))
    with pytest.raises(ValueError, match="density grid outside the data"):
        T.medium_properties(rec, data[:10].copy(), 0, f32(q))
    for field, value, msg in (("channels", 2, "density channels must be 1 or 3"), ("type", 9, "unknown medium type"),
                              ("phase_type", 99, "unknown phase type"), ("maj_res", (0, 1, 1), "empty grid")):
        bad = recs.copy().view(medium_record_dtype("heterogeneous"))
        bad[0][field] = value
        with pytest.raises(ValueError, match=msg):
            T.medium_properties(np.frombuffer(bad.tobytes(), np.uint8), data, 0, f32(q))


def test_albedo_and_emission_grids_keep_their_own_resolution():
    """Grids of one medium at different resolutions (Mitsuba's gridvolumes of a medium need not
    agree): each is looked up trilinearly at its own resolution over the same unit cube; resampling
    the albedo to the density's resolution (the negative control) gives different values."""
    dens = smoke(shape=(4, 5, 6), seed=41) + 0.1
    rng = np.random.default_rng(42)
    alb = rng.uniform(0.1, 0.9, (7, 3, 9, 3))
    emi = rng.uniform(0.0, 2.0, (2, 6, 3, 3))
    recs, data = pack_media([Medium("heterogeneous", density=dens, sigma_t=(1.0, 2.0, 0.5), albedo=alb, emission=emi)])
    q = rng.random((800, 3))
    sa, ss, le = T.medium_properties(np.frombuffer(recs.tobytes(), np.uint8), data, 0, f32(q))
    st = np.repeat(trilinear(dens, q), 3, axis=1) * [1.0, 2.0, 0.5]
    np.testing.assert_allclose(ss, st * trilinear(alb, q), rtol=5e-5, atol=1e-6)
    np.testing.assert_allclose(sa, st * (1 - trilinear(alb, q)), rtol=5e-4, atol=1e-5)
    np.testing.assert_allclose(le, trilinear(emi, q), rtol=5e-5, atol=1e-6)
    # negative control: the albedo grid read at the density's resolution is something else
    z, y, x = (np.mgrid[0:4, 0:5, 0:6] + 0.5) / np.array([4, 5, 6])[:, None, None, None]
    resampled = trilinear(alb, np.column_stack([x.ravel(), y.ravel(), z.ravel()])).reshape(4, 5, 6, 3)
    assert np.abs(ss - st * trilinear(resampled, q)).max() > 1e-2


# ----------------------------------------------------------------------------- majorants and DDA
def bound_violations(p: Packed, rays=300, per_segment=6, seed=0):
    """Points on random rays through the box where sigma_t exceeds its segment's majorant."""
    rng = np.random.default_rng(seed)
    bad = 0
    for _ in range(rays):
        a, b = rng.random(3) * 1.4 - 0.2, rng.random(3)
        o = TO_WORLD[:3, :3] @ a + TO_WORLD[:3, 3]
        d = TO_WORLD[:3, :3] @ (b - a)
        d /= np.linalg.norm(d)
        t0, t1, smaj, _brick = T.medium_majorants(p.rec, p.data, 0, f32(o), f32(d), 10.0)
        ts = t0[:, None] + (t1 - t0)[:, None] * rng.random((t0.size, per_segment))
        pts = o + ts.reshape(-1, 1) * d
        st = p.sigma_t(pts).reshape(t0.size, per_segment, 3)
        bad += int(np.sum(st > smaj[:, None, :].astype(np.float64)))
    return bad


def plane_grid(channels=1):
    """Thin dense sheets on the voxels next to brick faces (x = 3, y = 3 of the (3, 2, 2) bricks of
    an (11, 7, 9) grid), faint elsewhere: lookups just across a face read them."""
    g = np.full((9, 7, 11, channels), 0.1)
    g[:, :, 3] = 5.0
    g[:, 3, :] = 4.0
    return g if channels > 1 else g[..., 0]


@pytest.mark.parametrize("channels", [1, 3])
@pytest.mark.parametrize("kind", ["smoke", "planes"])
def test_majorant_grid_bounds_sigma_t_everywhere(channels, kind):
    g = smoke(shape=(9, 7, 11), channels=channels, seed=12, empty=0.6) if kind == "smoke" else plane_grid(channels)
    p = Packed(grid_medium(g, (0.5, 1.0, 2.0)))
    assert bound_violations(p) == 0
    # the Python majorants against a dense float64 sampling of the density, brick by brick
    gg = g if channels == 3 else g[..., None]
    maj = majorant_grid(gg, (3, 2, 2)).astype(np.float64)
    q = np.random.default_rng(1).random((200_000, 3))
    v = trilinear(gg, q)
    b = np.minimum((q * [3, 2, 2]).astype(int), [2, 1, 1])
    assert np.all(v <= maj[b[:, 2], b[:, 1], b[:, 0]])


def test_majorant_bound_check_catches_a_majorant_without_the_neighbour_voxels():
    """Negative control: bricks made of only the voxels whose centres lie inside them miss the
    neighbours a trilinear lookup near a face reads; the bound check must find the violations."""
    g = plane_grid()
    p = Packed(grid_medium(g, (0.5, 1.0, 2.0)))
    assert bound_violations(p) == 0
    rec = np.frombuffer(p.rec.tobytes(), medium_record_dtype("heterogeneous"))[0]
    naive = np.zeros((2, 2, 3))
    for bz in range(2):
        for by in range(2):
            for bx in range(3):
                sl = [slice(int(math.ceil(b * n / m - 0.5)), int(math.ceil((b + 1) * n / m - 0.5)))
                      for b, n, m in ((bz, 9, 2), (by, 7, 2), (bx, 11, 3))]
                naive[bz, by, bx] = g[tuple(sl)].max()
    p.data = p.data.copy()
    p.data[rec["maj_offset"]:rec["maj_offset"] + naive.size] = naive.reshape(-1)
    assert bound_violations(p) > 0


def bricks_crossed(o, d, tmax, res):
    """Float64 reference: every brick (x, y, z) of the unit cube's res grid whose slab interval
    with the ray has positive length, and that interval, sorted by entry."""
    out = []
    inv = np.where(d != 0, 1.0 / np.where(d != 0, d, 1.0), np.inf)
    for z in range(res[2]):
        for y in range(res[1]):
            for x in range(res[0]):
                lo, hi = np.array([x, y, z]) / res, (np.array([x, y, z]) + 1) / res
                with np.errstate(invalid="ignore"):
                    ta, tb = (lo - o) * inv, (hi - o) * inv
                inside = (o >= lo) & (o < hi)  # an axis the ray does not move along
                enter = np.where(d == 0, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb))
                leave = np.where(d == 0, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb))
                t0, t1 = max(0.0, enter.max()), min(tmax, leave.min())
                if t1 - t0 > 1e-9:
                    out.append(((x, y, z), t0, t1))
    return sorted(out, key=lambda e: e[1])


def same_walk(walk, ref, tol=2e-5):
    """The DDA's (brick, t0, t1) list equals the reference, up to slivers shorter than tol
    (a ray grazing an edge) and float32 rounding of the crossings."""
    ref = [e for e in ref if e[2] - e[1] > tol]
    walk = [e for e in walk if e[2] - e[1] > tol]
    return len(walk) == len(ref) and all(a[0] == b[0] and abs(a[1] - b[1]) < tol and abs(a[2] - b[2]) < tol
                                         for a, b in zip(walk, ref))


def dda_cases(seed=0, n=200):
    rng = np.random.default_rng(seed)
    for i in range(n):
        o = rng.random(3) * 1.6 - 0.3 if i % 3 else rng.random(3)  # outside or inside the cube
        d = rng.normal(size=3)
        if i % 7 == 0:
            d[rng.integers(3)] = 0.0  # parallel to a face: that axis never steps
        d /= np.linalg.norm(d)
        yield o, d, (rng.random() * 2.0 if i % 5 == 0 else 10.0)


def test_dda_visits_exactly_the_bricks_the_ray_crosses():
    res = (4, 3, 5)
    g = smoke(shape=(10, 6, 8), seed=2)
    p = Packed(Medium("heterogeneous", density=g, majorant_res=res))
    maj = majorant_grid(g[..., None], res)
    total = 0
    for o, d, tmax in dda_cases():
        t0, t1, smaj, brick = T.medium_majorants(p.rec, p.data, 0, f32(o), f32(d), tmax)
        walk = [(tuple(int(v) for v in b), a, c) for b, a, c in zip(brick, t0, t1)]
        assert same_walk(walk, bricks_crossed(o, d, tmax, np.array(res))), (o, d, tmax, walk)
        for (x, y, z), s in zip(brick, smaj):
            assert s[0] == np.float32(maj[z, y, x, 0])
        assert np.all(np.diff(t0) >= 0) and np.all(t0[1:] == t1[:-1])  # contiguous, in order
        total += len(walk)
    assert total > 300
    # negative control: the comparison notices one dropped or one wrong brick
    o, d, tmax = np.array([-0.2, 0.3, 0.4]), np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1]), 10.0
    ref = bricks_crossed(o, d, tmax, np.array(res))
    assert len(ref) > 3 and same_walk(ref, ref)
    assert not same_walk(ref[:2] + ref[3:], ref)
    assert not same_walk([((ref[1][0][0] + 1, *ref[1][0][1:]), ref[1][1], ref[1][2])] + ref[1:], ref)


def test_empty_bricks_cost_no_collisions():
    """A grid that is empty but for one corner voxel: rays missing that brick sample nothing."""
    g = np.zeros((16, 16, 16))
    g[0, 0, 0] = 5.0
    p = Packed(Medium("heterogeneous", density=g, sigma_t=3.0))
    ev, t, beta, ru, rl, le, nulls = p.free_flight([0.5, 0.5, -1.0], [0, 0, 1], 10.0, 2000, 0)
    assert np.all(ev == ESCAPE) and np.all(nulls == 0) and np.allclose(beta, 1.0)


# ----------------------------------------------------------------------------- files and errors
def test_vol_file_grid_fills_its_box(tmp_path):
    g = smoke(shape=(4, 5, 6), seed=1)
    box = ((-1.0, 0.0, 2.0), (1.0, 0.5, 3.0))
    write_vol(tmp_path / "smoke.vol", g, box)
    a = Packed(Medium("heterogeneous", density=str(tmp_path / "smoke.vol"), sigma_t=2.0))
    b = Packed(Medium("heterogeneous", density=g, sigma_t=2.0,
                      to_world=translate(box[0]) @ scale(np.subtract(box[1], box[0]))))
    pts = np.random.default_rng(0).random((1000, 3)) * [2.4, 0.7, 1.2] + [-1.2, -0.1, 1.9]
    np.testing.assert_array_equal(a.sigma_t(pts), b.sigma_t(pts))
    assert np.any(a.sigma_t(pts) > 0) and np.all(a.sigma_t(pts[np.any((pts < box[0]) | (pts > box[1]), axis=1)]) == 0)


def test_bad_vol_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.vol"
    write_vol(bad, np.ones((2, 2, 2)))
    bad.write_bytes(bad.read_bytes()[:-4])
    with pytest.raises(SceneError, match=r"bad\.vol: \.vol data: .*truncated"):
        Medium("heterogeneous", density=str(bad))
    with pytest.raises(SceneError, match="missing.vol"):
        Medium("heterogeneous", density=str(tmp_path / "missing.vol"))


NAN = np.ones((3, 3, 3))
NAN[1, 2, 0] = np.nan
NEG = np.ones((3, 3, 3))
NEG[0, 1, 2] = -0.5


@pytest.mark.parametrize("kw, msg", [
    (dict(type="homogeneous", sigma_t=-1.0), "homogeneous medium: sigma_t: expected a non-negative RGB"),
    (dict(type="homogeneous", sigma_t=(1, 2)), "sigma_t: expected a non-negative RGB triple"),
    (dict(type="homogeneous", albedo=1.2), r"albedo: must be in \[0, 1\]"),
    (dict(type="homogeneous", sigma_t=1.0, sigma_s=2.0), "sigma_s must not exceed sigma_t"),
    (dict(type="homogeneous", albedo=0.5, sigma_s=0.5), "give albedo or sigma_s, not both"),
    (dict(type="homogeneous", scale=0.0), "scale: must be positive"),
    (dict(type="homogeneous", scale=float("nan")), "scale: expected a finite number"),
    (dict(type="homogeneous", emission=(-1, 0, 0)), "emission: expected a non-negative RGB"),
    (dict(type="homogeneous", density=NAN), r"unknown parameter\(s\) \['density'\]"),
    (dict(type="fog"), "medium type must be one of homogeneous, heterogeneous"),
    (dict(type="heterogeneous"), "density is required"),
    (dict(type="heterogeneous", density=NAN), r"density: 1 value\(s\) are NaN or infinite, the first at \(z, y, x, c\) = \(1, 2, 0, 0\)"),
    (dict(type="heterogeneous", density=NEG), r"density: values must be >= 0, got -0.5 at \(z, y, x, c\) = \(0, 1, 2, 0\)"),
    (dict(type="heterogeneous", density=np.ones((3, 3))), r"density: expected a \(z, y, x\) or \(z, y, x, c\) array .* got shape \(3, 3\)"),
    (dict(type="heterogeneous", density=np.ones((3, 3, 3, 2))), r"c in \[1, 3\].*got shape \(3, 3, 3, 2\)"),
    (dict(type="heterogeneous", density=np.ones((0, 3, 3))), "every size >= 1"),
    (dict(type="heterogeneous", density=np.array([["a"]])), "expected an array of numbers"),
    (dict(type="heterogeneous", density=NEG * 0 + 1, albedo=np.ones((3, 3, 4, 2))), r"albedo.*c in \[1, 3\]"),
    (dict(type="heterogeneous", density=NEG * 0 + 1, albedo=np.full((3, 3, 3), 1.5)), r"albedo grid values must be in \[0, 1\]"),
    (dict(type="heterogeneous", density=NEG * 0 + 1, emission=NAN), "emission: 1 value"),
    (dict(type="heterogeneous", density=NEG * 0 + 1, to_world=np.zeros((4, 4))), "to_world must be a finite affine"),
    (dict(type="heterogeneous", density=NEG * 0 + 1, to_world=np.diag([1, 0, 1, 1])), "to_world must be invertible"),
    (dict(type="heterogeneous", density=NEG * 0 + 1, majorant_res=(2, 0, 2)), "majorant_res must be a positive integer"),
    (dict(type="heterogeneous", density=NEG * 0 + 1, majorant_res=2.5), "majorant_res must be a positive integer"),
])
def test_bad_medium_parameters_are_clear_scene_errors(kw, msg):
    with pytest.raises(SceneError, match=msg):
        Medium(**kw)


def test_medium_phase_must_be_a_phase_and_is_packed():
    with pytest.raises(SceneError, match="phase must be a Phase"):
        Medium("homogeneous", phase="isotropic")
    recs, _data = pack_media([Medium("homogeneous", phase=Phase("two_lobe_hg", g1=0.5, g2=-0.2, weight=0.25))])
    assert recs[0]["phase_type"] == core_tables()["phases"]["two_lobe_hg"]
    np.testing.assert_allclose(recs[0]["phase_p"], [0.5, -0.2, 0.25], rtol=1e-7)


def test_the_generator_collects_phase_and_medium_types(tmp_path):
    """cpp/tools/gen_registry.py knows the two sets: their folders, enums and name tables, and a
    registration in the wrong folder is refused."""
    import subprocess
    from pathlib import Path
    gen = Path(__file__).resolve().parents[1] / "cpp" / "tools" / "gen_registry.py"

    def run(files):
        inc = tmp_path / f"inc{len(list(tmp_path.iterdir()))}"
        for rel, text in files.items():
            (inc / "hybridgi" / rel).parent.mkdir(parents=True, exist_ok=True)
            (inc / "hybridgi" / rel).write_text(text)
        out = inc.with_name(inc.name + "_out")
        return subprocess.run([sys.executable, str(gen), str(inc), str(out)], capture_output=True, text=True), out

    r, out = run({"phase/p.h": 'HG_REGISTER(phase, kP, 0, "p", P);\n', "media/m.h": 'HG_REGISTER(medium, kM, 0, "m", M);\n'})
    assert r.returncode == 0, r.stderr
    g = out / "hybridgi" / "generated"
    assert "kPhaseTypeCount = 1" in (g / "phase_types.h").read_text() and '{"p", 0u}' in (g / "phase_types.h").read_text()
    assert "kMediumTypeCount = 1" in (g / "medium_types.h").read_text()
    assert (g / "medium_list.h").read_text().endswith('#include "hybridgi/media/m.h"\n')
    r, _out = run({"media/p.h": 'HG_REGISTER(phase, kP, 0, "p", P);\n'})
    assert r.returncode != 0 and "in the media/ folder" in r.stderr
