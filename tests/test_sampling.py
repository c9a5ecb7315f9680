"""Chi-square tests of the core's warping functions, discrete sampling and
light sampling (see tests/chi2.py for the harness).

Every test that expects the harness to ACCEPT is registered with
``@chi2_case``; the significance level 0.01 is Bonferroni-corrected over
them, so the whole file has a ~1% false-alarm rate.  The ``*_rejects_*`` tests
feed the harness deliberately wrong pdfs / samplers and require a decisive
rejection, so a harness that accepts everything cannot pass.
"""
from __future__ import annotations

import math
import os
import sys

import numpy as np
from scipy import stats

from hybridgi import _core

if os.path.dirname(os.path.abspath(__file__)) not in sys.path:  # e.g. under --import-mode=importlib
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chi2 import (ChiSquareTest, DiscreteDomain, IntervalDomain, PlanarDomain, SphericalDomain, pearson_test,
                  pool_cells)

S = _core.testing.sampling
N = 1_000_000
FAMILY_ALPHA = 0.01
REJECT_P = 1e-12  # a wrong pdf must be rejected at least this decisively

_CHI2_CASES: list = []


def chi2_case(fn):
    """Register a test that runs accept-expected chi-square tests (one each)."""
    _CHI2_CASES.append(fn.__name__)
    return fn


def alpha() -> float:
    """Per-test significance: Bonferroni over every registered chi-square case
    (all decorators have run at import time, before any test executes)."""
    return FAMILY_ALPHA / len(_CHI2_CASES)


def f32(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


# ============================================================================ harness self-checks
def test_pool_cells_merges_small_cells():
    obs = np.array([10, 0, 1, 2, 3, 40, 0])
    exp = np.array([12.0, 0.0, 1.0, 2.0, 3.0, 38.0, 0.5])
    o, e = pool_cells(obs, exp, 5.0)
    assert o.sum() == obs.sum() and np.isclose(e.sum(), exp.sum())
    assert np.all(e >= 5.0)
    assert sorted(e.tolist()) == [6.5, 12.0, 38.0]


def test_pearson_zero_expected_with_samples_rejects():
    stat, dof, p = pearson_test(np.array([100.0, 0.0, 7.0]), np.array([100.0, 7.0, 0.0]), min_expected=0.0)
    assert math.isinf(stat) and p == 0.0


def _uniform_hemisphere(u):
    z = u[:, 0].astype(np.float64)
    phi = 2.0 * np.pi * u[:, 1]
    s = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


def test_harness_flags_samples_outside_the_domain():
    def sample(u):
        v = _uniform_hemisphere(u)
        v[:3, 2] *= -1.0  # three samples below the horizon
        return v

    r = ChiSquareTest(SphericalDomain(cos_range=(0.0, 1.0)), sample, lambda v: np.full(v.shape[0], 0.5 / np.pi), 2,
                      sample_count=100_000, res=(10, 20), seed=20).run(alpha())
    assert r.outside == 3 and not r.passed


def test_harness_flags_wrong_mass():
    # A density scaled by 0.9 with 10% of the samples reported invalid fits the
    # histogram, but the mass check against the documented 1 must fail.
    def sample(u):
        return _uniform_hemisphere(u), u[:, 0] < 0.9

    r = ChiSquareTest(SphericalDomain(cos_range=(0.0, 0.9)), sample, lambda v: np.full(v.shape[0], 0.5 / np.pi), 2,
                      sample_count=100_000, res=(10, 20), seed=21, expected_mass=1.0).run(alpha())
    assert abs(r.integral - 0.9) < 1e-6 and not r.mass_ok and not r.passed
    r = ChiSquareTest(SphericalDomain(cos_range=(0.0, 0.9)), sample, lambda v: np.full(v.shape[0], 0.5 / np.pi), 2,
                      sample_count=100_000, res=(10, 20), seed=21, expected_mass=0.9).run(alpha())
    assert r.mass_ok and r.p_value > 1e-6, r.summary()


@chi2_case
def test_harness_accepts_exact_numpy_sampler():
    # Uniform sphere drawn in float64 by NumPy: the harness must accept it
    # (guards against a harness that rejects everything).
    def sample(u):
        z = 1.0 - 2.0 * u[:, 0].astype(np.float64)
        phi = 2.0 * np.pi * u[:, 1]
        s = np.sqrt(np.maximum(0.0, 1.0 - z * z))
        return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)

    t = ChiSquareTest(SphericalDomain(), sample, lambda v: np.full(v.shape[0], 1.0 / (4.0 * np.pi)), 2,
                      sample_count=N, res=(40, 80), seed=1)
    r = t.run(alpha())
    assert r.passed, r.summary()


# ============================================================================ warps
def _cos_hemisphere_pdf_core(v):
    return S.square_to_cosine_hemisphere_pdf(f32(v)).astype(np.float64)


@chi2_case
def test_cosine_hemisphere():
    t = ChiSquareTest(SphericalDomain(cos_range=(0.0, 1.0)), lambda u: S.square_to_cosine_hemisphere(f32(u)),
                      _cos_hemisphere_pdf_core, 2, sample_count=N, res=(40, 80), seed=2)
    r = t.run(alpha())
    assert r.passed, r.summary()
    assert r.invalid == 0 and r.outside == 0


def test_cosine_hemisphere_pdf_values():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(10000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    got = S.square_to_cosine_hemisphere_pdf(f32(v))
    ref = np.where(v[:, 2] > 0, v[:, 2] / np.pi, 0.0)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-7)
    w = S.square_to_cosine_hemisphere(f32(rng.random((10000, 2))))
    np.testing.assert_allclose(np.linalg.norm(w.astype(np.float64), axis=1), 1.0, atol=1e-5)
    assert np.all(w[:, 2] >= 0)


def test_cosine_hemisphere_rejects_uniform_hemisphere_pdf():
    t = ChiSquareTest(SphericalDomain(cos_range=(0.0, 1.0)), lambda u: S.square_to_cosine_hemisphere(f32(u)),
                      lambda v: np.full(v.shape[0], 1.0 / (2.0 * np.pi)), 2, sample_count=N, res=(40, 80), seed=2)
    r = t.run(alpha())
    assert r.mass_ok  # a proper density: only its shape is wrong
    assert not r.passed and r.p_value < REJECT_P, r.summary()


def _disk_pdf(p):
    return np.where(np.sum(p * p, axis=1) <= 1.0, 1.0 / np.pi, 0.0)


@chi2_case
def test_uniform_disk_concentric():
    t = ChiSquareTest(PlanarDomain(((-1, 1), (-1, 1))), lambda u: S.square_to_uniform_disk_concentric(f32(u)),
                      _disk_pdf, 2, sample_count=N, res=(80, 80), seed=4)
    r = t.run(alpha())
    assert r.passed, r.summary()
    d = S.square_to_uniform_disk_concentric(f32(np.random.default_rng(5).random((100000, 2))))
    assert np.all(np.sum(d.astype(np.float64) ** 2, axis=1) <= 1.0 + 1e-6)


def test_uniform_disk_rejects_perturbed_pdf():
    # 10% radial tilt of an otherwise normalised density.
    def pdf(p):
        r2 = np.sum(p * p, axis=1)
        return _disk_pdf(p) * (1.0 + 0.1 * (2.0 * r2 - 1.0))

    t = ChiSquareTest(PlanarDomain(), lambda u: S.square_to_uniform_disk_concentric(f32(u)), pdf, 2,
                      sample_count=N, res=(80, 80), seed=4)
    r = t.run(alpha())
    assert r.mass_ok
    assert not r.passed and r.p_value < REJECT_P, r.summary()


def _triangle_pdf(b):
    return np.where((b[:, 0] >= 0) & (b[:, 1] >= 0) & (b[:, 0] + b[:, 1] <= 1.0), 2.0, 0.0)


@chi2_case
def test_uniform_triangle():
    t = ChiSquareTest(PlanarDomain(((0, 1), (0, 1))), lambda u: S.square_to_uniform_triangle(f32(u)), _triangle_pdf, 2, sample_count=N, res=(60, 60), seed=6)
    r = t.run(alpha())
    assert r.passed, r.summary()
    b = S.square_to_uniform_triangle(f32(np.random.default_rng(7).random((100000, 2)))).astype(np.float64)
    assert np.all(b >= 0) and np.all(b.sum(axis=1) <= 1.0 + 1e-6)


def test_uniform_triangle_rejects_naive_sampler():
    # The classic mistake b1 = u0, b2 = (1 - u0) u1 piles samples up at the b1 = 1 vertex.
    def sample(u):
        u = u.astype(np.float64)
        return np.stack([u[:, 0], (1.0 - u[:, 0]) * u[:, 1]], axis=1)

    t = ChiSquareTest(PlanarDomain(((0, 1), (0, 1))), sample, _triangle_pdf, 2, sample_count=N, res=(60, 60), seed=6)
    r = t.run(alpha())
    assert not r.passed and r.p_value < REJECT_P, r.summary()


TRI = np.array([[0.3, -1.2, 0.7], [2.9, 0.4, -0.1], [-0.6, 0.9, 1.8]], dtype=np.float32)


def _barycentrics(tri, p):
    v0, v1, v2 = (tri[i].astype(np.float64) for i in range(3))
    e = np.stack([v1 - v0, v2 - v0], axis=1)  # (3, 2)
    b, *_ = np.linalg.lstsq(e, (p.astype(np.float64) - v0).T, rcond=None)
    return b.T, p.astype(np.float64) - v0 - (e @ b).T


@chi2_case
def test_sample_triangle():
    out = {}

    def sample(u):
        s = S.sample_triangle(TRI, f32(u))
        out["s"] = s
        b, resid = _barycentrics(TRI, s[:, :3])
        out["resid"] = resid
        return b

    t = ChiSquareTest(PlanarDomain(((0, 1), (0, 1))), sample, _triangle_pdf, 2, sample_count=N, res=(60, 60), seed=8)
    r = t.run(alpha())
    assert r.passed, r.summary()
    t64 = TRI.astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(t64[1] - t64[0], t64[2] - t64[0]))
    np.testing.assert_allclose(out["s"][:, 3].astype(np.float64) * area, 1.0, rtol=1e-5)
    assert np.max(np.abs(out["resid"])) < 1e-5  # points lie in the triangle's plane


# ============================================================================ discrete distribution
WEIGHTS = np.array([0.0, 3.0, 0.0, 0.0, 1.0, 0.5, 7.0, 0.0, 2.5, 1e-3, 0.0], dtype=np.float32)
PMF = WEIGHTS.astype(np.float64) / WEIGHTS.astype(np.float64).sum()


def _discrete(seed, w=WEIGHTS, n=N):
    u = np.random.default_rng(seed).random(n, dtype=np.float32)
    idx, pmf, rem = S.discrete_sample(f32(w), u)
    return u, np.asarray(idx), np.asarray(pmf), np.asarray(rem)


@chi2_case
def test_discrete_index_histogram():
    out = {}

    def sample(u):
        idx, pmf, rem = S.discrete_sample(WEIGHTS, f32(u[:, 0]))
        out.update(idx=np.asarray(idx), pmf=np.asarray(pmf))
        return out["idx"]

    t = ChiSquareTest(DiscreteDomain(WEIGHTS.size), sample, lambda k: PMF[k], 1, sample_count=N, seed=9)
    r = t.run(alpha())
    assert r.passed, r.summary()
    idx = out["idx"]
    assert idx.dtype == np.int64
    assert not np.any(WEIGHTS[idx] == 0), "a zero-weight entry was chosen"
    np.testing.assert_allclose(out["pmf"], PMF[idx], rtol=1e-5, atol=2e-7)


def test_discrete_rejects_wrong_pmf():
    wrong = PMF.copy()
    wrong[[4, 5]] = wrong[[5, 4]]  # swap two weights
    t = ChiSquareTest(DiscreteDomain(WEIGHTS.size), lambda u: S.discrete_sample(WEIGHTS, f32(u[:, 0]))[0],
                      lambda k: wrong[k], 1, sample_count=N, seed=9)
    r = t.run(alpha())
    assert not r.passed and r.p_value < REJECT_P, r.summary()


@chi2_case
def test_discrete_remapped_u_uniform():
    t = ChiSquareTest(IntervalDomain(0.0, 1.0), lambda u: np.asarray(S.discrete_sample(WEIGHTS, f32(u[:, 0]))[2]),
                      lambda x: np.ones(x.shape[0]), 1, sample_count=N, res=(200,), seed=10)
    r = t.run(alpha())
    assert r.passed, r.summary()


@chi2_case
def test_discrete_remapped_u_independent_of_index():
    # Joint histogram of (index, remapped u) against pmf(k) * uniform: tests
    # uniformity of the remapped u within every chosen entry and independence.
    _, idx, _, rem = _discrete(11)
    assert np.all((rem >= 0) & (rem < 1))
    bins = 20
    obs = np.zeros((WEIGHTS.size, bins))
    np.add.at(obs, (idx, np.minimum((rem.astype(np.float64) * bins).astype(np.int64), bins - 1)), 1)
    exp = np.repeat(PMF[:, None] * N / bins, bins, axis=1)
    stat, dof, p = pearson_test(obs, exp)
    assert p >= alpha(), f"chi2 = {stat:.1f}, dof = {dof}, p = {p:.3g}"
    # A contingency test that does not trust the pmf (only the nonzero rows).
    rows = obs[obs.sum(axis=1) > 0]
    _, p_ind, _, _ = stats.chi2_contingency(rows[rows.sum(axis=1) > 100])
    assert p_ind >= 1e-6


def test_discrete_edge_values():
    w = WEIGHTS.astype(np.float64)
    cdf = np.concatenate([[0.0], np.cumsum(w) / w.sum()]).astype(np.float32)
    edges = np.unique(np.concatenate([cdf[:-1], np.nextafter(cdf[1:-1], np.float32(0)), np.nextafter(cdf[:-1], np.float32(1)),
                                      [np.nextafter(np.float32(1), np.float32(0))]]))
    edges = edges[(edges >= 0) & (edges < 1)].astype(np.float32)
    idx, pmf, rem = S.discrete_sample(WEIGHTS, f32(edges))
    idx = np.asarray(idx)
    assert not np.any(WEIGHTS[idx] == 0), f"zero-weight entries chosen for u = {edges[WEIGHTS[idx] == 0]}"
    assert np.all(np.asarray(pmf) > 0)
    assert np.all((np.asarray(rem) >= 0) & (np.asarray(rem) < 1))
    # A single nonzero weight between zeros: every u maps to it.
    idx, pmf, _ = S.discrete_sample(f32([0, 0, 2, 0]), f32(edges))
    assert np.all(np.asarray(idx) == 2) and np.all(np.asarray(pmf) == 1)


# ============================================================================ light sampling
def _orient(tri, toward, facing=True):
    """Wind triangle ``tri`` so its normal cross(v1-v0, v2-v0) points toward
    (facing=True) or away from the point ``toward``."""
    tri = np.asarray(tri, dtype=np.float64)
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    if (np.dot(n, np.asarray(toward) - tri.mean(axis=0)) > 0) != facing:
        tri = tri[[0, 2, 1]]
    return tri


class LightScene:
    """A tiny scene for Renderer.sample_lights plus an independent NumPy
    reference of the solid-angle density of the sampled directions."""

    def __init__(self, lights, selection):
        L = _core.record_layouts()
        self.consts = L["constants"]
        positions = [[-5, -5, -3], [5, -5, -3], [0, 5, -3]]  # a non-emissive triangle first
        indices = [[0, 1, 2]]
        tri_light = [-1]
        light_tris = []
        self.lights = []
        rows = []
        for k, spec in enumerate(lights):
            if spec["type"] == "area":
                row = {"radiance": spec["value"], "radiance_texture": -1}
                tris = [np.asarray(t, dtype=np.float32).astype(np.float64) for t in spec["tris"]]
                ids = []
                for t in tris:
                    base = len(positions)
                    positions.extend(t.tolist())
                    indices.append([base, base + 1, base + 2])
                    tri_light.append(k)
                    ids.append(len(indices) - 1)
                ids = ids[::-1]  # light_tris order differs from the triangle order
                row.update(type=self.consts["LIGHT_AREA"], tri_offset=len(light_tris), tri_count=len(ids),
                           flags=self.consts["LIGHT_TWO_SIDED"] if spec.get("two_sided") else 0)
                light_tris.extend(ids)
                areas = [0.5 * np.linalg.norm(np.cross(t[1] - t[0], t[2] - t[0])) for t in tris]
                self.lights.append(dict(spec, tris=tris, area=float(sum(areas))))
            else:
                row = {"type": self.consts["LIGHT_POINT"], "intensity": spec["value"], "position": spec["position"]}
                self.lights.append(dict(spec))
            rows.append(row)
        # power: pi * A * sum(L) for a diffuse area light (twice that if two-sided), 4 pi * sum(I)
        # for a point light
        if selection == "uniform":
            sel = np.ones(len(lights))
        else:
            sel = np.array([math.pi * l["area"] * sum(l["value"]) * (2 if l.get("two_sided") else 1)
                            if l["type"] == "area" else 4 * math.pi * sum(l["value"]) for l in self.lights])
        self.p_sel = sel / sel.sum()

        # Each record through its type's payload layout, as the core exports it.
        size, head = L["LightRecord"]
        at = {f[0]: f[1] for f in head}["payload"]
        names = {t: n for n, t in L["lights"].items()}

        def typed(name):
            fields = [f for f in head if f[0] != "payload"]
            fields += [(f[0], at + f[1], f[2], f[3]) for f in L["light_payloads"][name][1]]
            return np.dtype({"names": [f[0] for f in fields],
                             "formats": [(f[2], (f[3],)) if f[3] > 1 else f[2] for f in fields],
                             "offsets": [f[1] for f in fields], "itemsize": size})
        recs = np.zeros(len(rows), np.dtype((np.void, size)))
        for i, row in enumerate(rows):
            r = recs[i:i + 1].view(typed(names[row["type"]]))
            for key, val in row.items():
                r[0][key] = val
        from hybridgi.scene.storage import MaterialStorage
        mats, comps, texs, texels = MaterialStorage().records()  # the default material (one Lambert component)
        self.arrays = dict(
            positions=f32(positions), indices=np.ascontiguousarray(indices, dtype=np.uint32),
            tri_material=np.zeros(len(indices), np.uint32), tri_light=np.ascontiguousarray(tri_light, dtype=np.int32),
            materials=mats.view(np.uint8), components=comps.view(np.uint8), textures=texs.view(np.uint8),
            texels=texels, lights=recs.view(np.uint8),
            light_tris=np.ascontiguousarray(light_tris, dtype=np.uint32))
        self.renderer = _core.Renderer()
        self.renderer.set_scene(self.arrays, light_selection=selection, threads=1)

    def sample(self, x, u):
        X = f32(np.broadcast_to(np.asarray(x, dtype=np.float32), (u.shape[0], 3)))
        wi, pdf, dist = _core.testing.sample_lights(self.renderer, X, f32(u))
        return np.asarray(wi), np.asarray(pdf), np.asarray(dist)

    def _triangles(self):
        """Per area-light triangle: light index, v0, unit normal, and the dual
        basis (a1, a2) of its edges (a_i . e_j = delta_ij, a_i . n = 0)."""
        if not hasattr(self, "_tri_cache"):
            ks, v0s, cols = [], [], []
            for k, l in enumerate(self.lights):
                if l["type"] != "area":
                    continue
                for t3 in l["tris"]:
                    e1, e2 = t3[1] - t3[0], t3[2] - t3[0]
                    n = np.cross(e1, e2)
                    n /= np.linalg.norm(n)
                    g = np.array([[e1 @ e1, e1 @ e2], [e1 @ e2, e2 @ e2]])
                    a1, a2 = np.linalg.solve(g, np.stack([e1, e2]))
                    ks.append(k); v0s.append(t3[0]); cols.append(np.stack([n, a1, a2], axis=1))
            self._tri_cache = (np.array(ks), np.array(v0s), np.concatenate(cols, axis=1))  # (T,), (T,3), (3,3T)
        return self._tri_cache

    def _hits(self, x, w):
        """For every area-light triangle j hit by the rays x + t w (t > 0, on
        its emitting side): t[:, j] (NaN for a miss) and cos[:, j] = w . n_j.
        Returns (light index per triangle, t, cos)."""
        ks, v0s, m = self._triangles()
        T = ks.size
        x = np.asarray(x, dtype=np.float64)
        proj = (w @ m).reshape(w.shape[0], T, 3)  # w.n, w.a1, w.a2 per triangle
        q = x - v0s
        qm = np.einsum("tk,ktc->tc", q, m.reshape(3, T, 3))  # q.n, q.a1, q.a2
        cos = proj[:, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -qm[None, :, 0] / cos
            b1 = qm[None, :, 1] + t * proj[:, :, 1]
            b2 = qm[None, :, 2] + t * proj[:, :, 2]
            hit = (cos != 0) & (t > 0) & (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1)
        one_sided = np.array([not self.lights[k].get("two_sided") for k in ks])
        hit &= ~one_sided[None, :] | (cos < 0)  # one-sided: emits on the side of its normal
        return ks, np.where(hit, t, np.nan), cos

    def pdf(self, x, w, p_sel=None):
        """Solid-angle density of the sampled direction w (no visibility: the
        sampler does not trace shadow rays, so overlapping lights add up).
        ``p_sel`` overrides the light selection probabilities."""
        p_sel = self.p_sel if p_sel is None else np.asarray(p_sel)
        ks, t, cos = self._hits(x, w)
        area = np.array([self.lights[k]["area"] for k in ks])
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(np.isfinite(t), p_sel[ks] * t * t / (np.abs(cos) * area), 0.0)
        return c.sum(axis=1)

    def hit_distance_error(self, x, w, dist):
        """Relative |t - dist| to the closest-matching light triangle along w."""
        _, t, _ = self._hits(x, w)
        return np.nanmin(np.where(np.isfinite(t), np.abs(t - dist[:, None]) / dist[:, None], np.inf), axis=1)


X0 = np.array([0.1, -0.15, 0.05])
_TRAP = [(-1, -1, 1), (1.5, -1, 1), (0.5, 1, 1), (-1, 1, 1)]  # trapezoid over X0: triangles of area 2.5 and 1.5
LIGHT_TOP = {"type": "area", "value": (1.0, 2.0, 3.0),
             "tris": [_orient([_TRAP[0], _TRAP[1], _TRAP[2]], X0), _orient([_TRAP[0], _TRAP[2], _TRAP[3]], X0)]}
_A, _B, _C, _D = (1.6, -0.9, -0.7), (1.7, 1.0, -0.4), (2.2, 0.1, 0.8), (1.5, -0.6, 0.6)
LIGHT_SIDE = {"type": "area", "value": (1.0, 1.0, 1.0), "two_sided": True,  # non-planar "tent", one face turned away
              "tris": [_orient([_A, _B, _C], X0, True), _orient([_A, _C, _D], X0, False)]}
_Q = [(-0.5, -0.5, -1), (0.5, -0.5, -1), (0.5, 0.5, -1), (-0.5, 0.5, -1)]
LIGHT_BACK = {"type": "area", "value": (5.0, 5.0, 5.0),  # one-sided, facing away from X0: never reachable
              "tris": [_orient([_Q[0], _Q[1], _Q[2]], X0, False), _orient([_Q[0], _Q[2], _Q[3]], X0, False)]}
LIGHT_POINT = {"type": "point", "value": (10.0, 10.0, 10.0), "position": (-1.0, 0.4, 0.3)}

_SCENES: dict = {}


def scene(name) -> LightScene:
    if name not in _SCENES:
        if name == "area_power":
            _SCENES[name] = LightScene([LIGHT_TOP, LIGHT_SIDE], "power")
        elif name == "mixed_uniform":
            _SCENES[name] = LightScene([LIGHT_TOP, LIGHT_POINT, LIGHT_SIDE, LIGHT_BACK], "uniform")
    return _SCENES[name]


def _light_test(sc, ref_pdf, seed, expected_mass, store):
    def sample(u):
        wi, pdf, dist = sc.sample(X0, u)
        store.update(wi=wi, pdf=pdf, dist=dist)
        valid = pdf > 0
        for k, l in enumerate(sc.lights):  # delta samples are not part of the density
            if l["type"] == "point":
                d = np.asarray(l["position"]) - X0
                is_pt = (np.abs(dist - np.linalg.norm(d)) < 1e-4 * np.linalg.norm(d)) & (wi @ (d / np.linalg.norm(d)) > 1 - 1e-6)
                store["point"] = is_pt
                valid &= ~is_pt
        store["valid"] = valid
        return wi, valid

    return ChiSquareTest(SphericalDomain(), sample, lambda w: ref_pdf(X0, w), 3, sample_count=N, res=(64, 128),
                         seed=seed, expected_mass=expected_mass, mass_tol=2e-3)


def _check_returned_pdf(sc, store):
    v = store["valid"]
    wi = store["wi"][v].astype(np.float64)
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    ref = sc.pdf(X0, wi)
    rel = np.abs(store["pdf"][v] - ref) / ref
    # Directions at a triangle edge may miss it in the float64 reference.
    assert np.mean(rel < 1e-3) > 0.9999, f"returned pdf differs from the reference (median rel. error {np.median(rel):.3g})"
    derr = sc.hit_distance_error(X0, wi, store["dist"][v].astype(np.float64))
    assert np.mean(derr < 1e-4) > 0.9999, "returned dist does not reach the light"


@chi2_case
def test_area_light_sampling_power_selection():
    sc = scene("area_power")
    assert sc.p_sel[0] > 0.6  # power selection is far from uniform here
    store = {}
    r = _light_test(sc, sc.pdf, 12, 1.0, store).run(alpha())
    assert r.passed, r.summary()
    assert r.invalid == 0  # every sample lands on an emitting side
    _check_returned_pdf(sc, store)


def test_area_light_chi2_rejects_wrong_selection():
    # Same samples, but the reference assumes uniform light selection.
    sc = scene("area_power")

    def wrong_pdf(x, w):
        return sc.pdf(x, w, p_sel=[0.5, 0.5])

    r = _light_test(sc, wrong_pdf, 12, 1.0, {}).run(alpha())
    assert not r.passed and r.p_value < REJECT_P, r.summary()


@chi2_case
def test_light_sampling_mixed_uniform_selection():
    # Area light, point light, two-sided area light, back-facing one-sided
    # light, uniform selection: the continuous part has mass 2/4.
    sc = scene("mixed_uniform")
    store = {}
    r = _light_test(sc, sc.pdf, 13, 0.5, store).run(alpha())
    assert r.passed, r.summary()
    _check_returned_pdf(sc, store)
    pdf, pt, wi, dist = store["pdf"], store["point"], store["wi"], store["dist"]
    # Point light: chosen with p = 1/4, reported pdf = selection probability.
    assert abs(pt.mean() - 0.25) < 5 * math.sqrt(0.25 * 0.75 / N)
    np.testing.assert_allclose(pdf[pt], 0.25, rtol=1e-6)
    # Back-facing one-sided light: chosen with p = 1/4, never emits towards X0.
    zero = pdf == 0
    assert abs(zero.mean() - 0.25) < 5 * math.sqrt(0.25 * 0.75 / N)
    p = X0 + wi[zero].astype(np.float64) * dist[zero, None]
    np.testing.assert_allclose(p[:, 2], -1.0, atol=1e-4)
    assert np.all(np.abs(p[:, :2]) <= 0.5 + 1e-4)
