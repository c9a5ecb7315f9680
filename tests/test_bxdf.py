"""BxDF components (issue #4, paper §3.1.5): chi-square goodness of fit of each
component's sampling against its pdf over the sphere, for several roughness /
anisotropy values and incident angles; pdfs integrate to at most 1; sample
weights equal f cos / pdf; reciprocity of reflection; hemispherical albedo at
most 1; Fresnel and Snell for the smooth dielectric."""
import zlib

import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
from hybridgi.scene.storage import MaterialStorage
from chi2 import ChiSquareTest, SphericalDomain

LAYOUT = _core.record_layouts()
TYPES = LAYOUT["components"]
_size, _fields = LAYOUT["ComponentRecord"]
DTYPE = np.dtype({"names": [f[0] for f in _fields],
                  "formats": [f[2] if f[3] == 1 else (f[2], (f[3],)) for f in _fields],
                  "offsets": [f[1] for f in _fields], "itemsize": _size})

N = 400_000
# (name, parameters p[0..7]) — the cases every statistical test runs over.
CASES = [
    ("lambert", []),
    ("oren_nayar", [0.35]),
    ("oren_nayar", [1.2]),
    ("ward", [0.15, 0.15]),
    ("ward", [0.4, 0.1]),
    ("blinn", [20.0]),
    ("blinn", [300.0]),
    ("rough_conductor", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2, 0.15, 0.15]),
    ("rough_conductor", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2, 0.5, 0.12]),
    ("rough_dielectric", [1.5, 0, 0, 0, 0, 0, 0.2, 0.2]),
    ("rough_dielectric", [1.33, 0, 0, 0, 0, 0, 0.5, 0.3]),
    # Beckmann (a "/beckmann" suffix sets the component's kComponentBeckmann flag)
    ("rough_conductor/beckmann", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2, 0.15, 0.15]),
    ("rough_conductor/beckmann", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2, 0.5, 0.12]),
    ("rough_conductor/beckmann", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2, 1.0, 1.0]),
    ("rough_dielectric/beckmann", [1.5, 0, 0, 0, 0, 0, 0.2, 0.2]),
    ("rough_dielectric/beckmann", [1.33, 0, 0, 0, 0, 0, 0.5, 0.3]),
    # plastics: p = diffuse RGB, specular RGB, eta, alpha (rough) -- records made by the storage
    ("plastic", [0.94, 0.271, 0.361, 1, 1, 1, 1.9]),
    ("plastic/nonlinear", [0.5, 0.5, 0.5, 0.7, 0.8, 0.9, 1.49]),
    ("rough_plastic", [0.94, 0.271, 0.361, 1, 1, 1, 1.9, 0.1]),
    ("rough_plastic", [0.5, 0.5, 0.5, 1, 1, 1, 1.49, 0.6]),
    ("rough_plastic/beckmann", [0.94, 0.271, 0.361, 1, 1, 1, 1.9, 0.1]),
    ("rough_plastic/beckmann/nonlinear", [0.8, 0.3, 0.1, 0.9, 0.9, 0.9, 1.33, 0.35]),
]
ANGLES = [12.0, 55.0, 82.0]
STAT_CASES = [(n, p, a) for n, p in CASES for a in ANGLES]
ALPHA = 0.01 / (len(STAT_CASES) + 2)  # Bonferroni over the chi-square runs in this file


def record(name, p=(), weight=(1.0, 1.0, 1.0)):
    """One ComponentRecord (and its side data) as bytes; name is a component type, optionally with
    "/beckmann" and "/nonlinear"."""
    name, *opts = name.split("/")
    dist = "beckmann" if "beckmann" in opts else "ggx"
    if name in ("plastic", "rough_plastic"):  # through the storage: specular weight, side data
        params = {"diffuse_reflectance": p[0:3], "specular_reflectance": p[3:6], "eta": p[6],
                  "nonlinear": "nonlinear" in opts}
        if name == "rough_plastic":
            params.update(alpha=p[7], distribution=dist)
        st = MaterialStorage()
        st.index_of(hg.Material("m", type="bsdf", components=[hg.Component(name, weight, params)]))
        comps = st.records()[1]
        assert comps.dtype.itemsize == DTYPE.itemsize
        return np.frombuffer(comps.tobytes(), np.uint8)
    r = np.zeros((), DTYPE)
    r["type"] = TYPES[name]
    r["flags"] = LAYOUT["constants"]["COMPONENT_BECKMANN"] if dist == "beckmann" else 0
    r["weight"] = weight
    pp = np.zeros(8, np.float32)
    pp[:len(p)] = p
    r["p"] = pp
    r["weight_texture"] = -1
    return np.frombuffer(r.tobytes(), np.uint8)


def direction(theta_deg, phi_deg=30.0, below=False):
    t, f = np.radians(theta_deg), np.radians(phi_deg)
    v = np.array([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], np.float32)
    if below:
        v[2] = -v[2]
    return v


def eval_pdf(rec, wo, wi):
    return _core.testing.bxdf.eval_pdf(rec, wo, np.ascontiguousarray(wi, np.float32))


def is_transmissive(name):
    return name.split("/")[0] in ("rough_dielectric", "dielectric")


def chi2_run(rec, wo, full_sphere, seed, pdf_override=None):
    def sample(u):
        wi, _w, _pdf, valid, delta, _eta = _core.testing.bxdf.sample(rec, wo, u)
        return wi, valid.astype(bool) & ~delta.astype(bool)

    pdf = pdf_override or (lambda w: eval_pdf(rec, wo, w)[1].astype(np.float64))
    dom = SphericalDomain() if full_sphere else SphericalDomain(cos_range=(0.0, 1.0))
    res = (48, 96) if full_sphere else (32, 64)
    # Sharp transmission lobes (Beckmann's light tails lose few samples) need the pdf integral to ~1e-5,
    # or the missing-sample cell of the statistic is off by the quadrature error: with refine_tol 0.03
    # the anisotropic Beckmann dielectric at 12 degrees expected 87 missing samples of 400k where the
    # sampler loses 176 (0.005 and depth 9: 162), so the cell alone added ~100 to the statistic and the
    # test failed for some seeds. The finer quadrature costs little (about 1.4 s for the four dielectrics).
    tol, depth = (0.005, 9) if full_sphere else (0.03, 7)
    return ChiSquareTest(dom, sample, pdf, 3, sample_count=N, res=res, seed=seed, expected_mass=None,
                         refine_tol=tol, max_depth=depth).run(ALPHA)


@pytest.mark.parametrize("name,p,angle", STAT_CASES)
def test_sampling_matches_pdf(name, p, angle):
    rec = record(name, p)
    wo = direction(angle)
    # zlib.crc32, not hash(): str hashes change with every process (PYTHONHASHSEED), so the seed did too
    r = chi2_run(rec, wo, is_transmissive(name), seed=zlib.crc32(repr((name, tuple(p), angle)).encode()))
    assert r.passed, r.summary()


@pytest.mark.parametrize("name,p", [c for c in CASES if c[0].startswith("rough_dielectric")])
def test_rough_dielectric_from_inside(name, p):
    rec = record(name, p)
    r = chi2_run(rec, direction(40.0, below=True), True, seed=7)
    assert r.passed, r.summary()


def test_chi2_rejects_a_wrong_pdf():
    # GGX samples checked against the pdf of a rougher GGX must fail.
    rec = record("rough_conductor", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2, 0.2, 0.2])
    wrong = record("rough_conductor", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2, 0.26, 0.26])
    wo = direction(30.0)
    r = chi2_run(rec, wo, False, seed=3, pdf_override=lambda w: eval_pdf(wrong, wo, w)[1].astype(np.float64))
    assert not r.passed


@pytest.mark.parametrize("name,p", CASES)
@pytest.mark.parametrize("angle", ANGLES)
def test_weight_is_f_cos_over_pdf_and_albedo_at_most_one(name, p, angle):
    rec = record(name, p)
    wo = direction(angle)
    u = np.random.default_rng(5).random((200_000, 3), dtype=np.float32)
    wi, w, pdf, valid, delta, eta = _core.testing.bxdf.sample(rec, wo, u)
    v = valid.astype(bool) & ~delta.astype(bool)  # (the plastics' coating lobe is delta)
    f, pdf2 = eval_pdf(rec, wo, wi[v])
    np.testing.assert_allclose(pdf[v], pdf2, rtol=2e-3, atol=1e-6)
    ok = pdf[v] > 1e-3  # away from the tails, where f / pdf is ill-conditioned in float32
    np.testing.assert_allclose(w[v][ok], f[ok] / pdf[v][ok, None], rtol=5e-3, atol=1e-6)
    # Hemispherical albedo (importance form: transmission counts eta^2 back).
    energy = w[:, 0] * np.where(valid, 1.0, 0.0) * np.where(wi[:, 2] * wo[2] < 0, eta.astype(np.float64) ** 2, 1.0)
    mean, se = energy.mean(), energy.std() / np.sqrt(len(energy))
    assert mean <= 1.0 + 4 * se + 1e-4, f"albedo {mean:.4f} > 1"
    if name == "lambert":
        assert abs(mean - 1.0) < 1e-6


@pytest.mark.parametrize("name,p", [c for c in CASES if not is_transmissive(c[0])])
def test_reflection_is_reciprocal(name, p):
    rec = record(name, p)
    rng = np.random.default_rng(11)
    a = rng.normal(size=(2000, 3))
    b = rng.normal(size=(2000, 3))
    a[:, 2], b[:, 2] = np.abs(a[:, 2]) + 0.05, np.abs(b[:, 2]) + 0.05
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    fab = np.array([eval_pdf(rec, x.astype(np.float32), y[None])[0][0, 0] / y[2] for x, y in zip(a, b)])
    fba = np.array([eval_pdf(rec, y.astype(np.float32), x[None])[0][0, 0] / x[2] for x, y in zip(a, b)])
    np.testing.assert_allclose(fab, fba, rtol=2e-3, atol=1e-6)


def test_rough_dielectric_transmission_is_reciprocal_up_to_eta_squared():
    # f_t(wo, wi) / eta_i^2 = f_t(wi, wo) / eta_o^2 in radiance form (Veach 1997, eq. 5.14).
    eta = 1.5
    rec = record("rough_dielectric", [eta, 0, 0, 0, 0, 0, 0.3, 0.3])
    rng = np.random.default_rng(2)
    checked = 0
    for _ in range(400):
        a = rng.normal(size=3); a[2] = abs(a[2]) + 0.1; a /= np.linalg.norm(a)
        b = rng.normal(size=3); b[2] = -abs(b[2]) - 0.1; b /= np.linalg.norm(b)
        f_ab = eval_pdf(rec, a.astype(np.float32), b[None])[0][0, 0] / abs(b[2])  # wo outside, wi inside
        f_ba = eval_pdf(rec, b.astype(np.float32), a[None])[0][0, 0] / abs(a[2])
        if f_ab > 1e-4:
            np.testing.assert_allclose(f_ab * eta ** 2, f_ba, rtol=5e-3)
            checked += 1
    assert checked > 50


def test_reflection_only_components_are_exactly_the_ones_that_never_transmit():
    # A type that declares kReflectionOnly lets next-event estimation skip lights wholly below the
    # shading point's tangent plane (lights/light.h light_below_plane), so its eval must be zero for
    # every wi.z <= 0; the types that do not declare it must be the ones that transmit (a missing
    # declaration only costs speed, a wrong one darkens images). The transmitting cases are the
    # negative control: the same check finds their light below the surface.
    flagged = set(LAYOUT["reflection_only_components"])
    assert flagged == set(TYPES) - {"rough_dielectric", "dielectric", "thin_dielectric", "null"}
    rng = np.random.default_rng(7)
    wi = rng.normal(size=(2000, 3)).astype(np.float32)
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wi[:, 2] = -np.abs(wi[:, 2])
    wi[:10, 2] = 0.0
    wi[:10] /= np.linalg.norm(wi[:10], axis=1, keepdims=True)
    for name, p in CASES + [("mirror", []), ("conductor", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2]),
                            ("dielectric", [1.5]), ("thin_dielectric", [1.5])]:
        rec = record(name, p)
        for angle in ANGLES:
            f, _ = eval_pdf(rec, direction(angle), wi)
            if name.split("/")[0] in flagged:
                assert not f.any(), (name, angle)
            elif name.split("/")[0] == "rough_dielectric":
                assert (f > 0).any(), (name, angle)  # the control: transmission is seen

@pytest.mark.parametrize("below", [False, True])
def test_null_passes_straight_through(below):
    # bsdfs/null.h: wi = -wo from either side, weight 1, a delta lobe with no density elsewhere
    rec = record("null")
    wo = direction(37.0, below=below)
    wi, w, pdf, valid, delta, eta = _core.testing.bxdf.sample(rec, wo, np.random.default_rng(1).random((10, 3), dtype=np.float32))
    assert valid.all() and delta.all()
    np.testing.assert_allclose(wi, np.tile(-wo, (10, 1)), atol=1e-7)
    np.testing.assert_allclose(w, 1.0)
    np.testing.assert_allclose(eta, 1.0)
    f, p = eval_pdf(rec, wo, wi)
    assert np.all(f == 0) and np.all(p == 0)


def test_mirror():
    rec = record("mirror")
    wo = direction(37.0)
    wi, w, pdf, valid, delta, eta = _core.testing.bxdf.sample(rec, wo, np.random.default_rng(0).random((10, 3), dtype=np.float32))
    assert valid.all() and delta.all()
    np.testing.assert_allclose(wi, np.tile([-wo[0], -wo[1], wo[2]], (10, 1)), atol=1e-7)
    np.testing.assert_allclose(w, 1.0)  # white furnace: a mirror returns all energy
    f, p = eval_pdf(rec, wo, wi)
    assert np.all(f == 0) and np.all(p == 0)  # delta lobes have no density off the delta


@pytest.mark.parametrize("eta", [1.5, 1.33])
def test_smooth_dielectric_fresnel_snell_and_energy(eta):
    rec = record("dielectric", [eta])
    u = np.random.default_rng(1).random((400_000, 3), dtype=np.float32)
    # Normal incidence: F = ((eta - 1) / (eta + 1))^2.
    wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, np.array([0, 0, 1], np.float32), u)
    refl = wi[:, 2] > 0
    F0 = ((eta - 1) / (eta + 1)) ** 2
    assert abs(refl.mean() - F0) < 4 * np.sqrt(F0 * (1 - F0) / len(u))
    np.testing.assert_allclose(pdf[refl], F0, rtol=1e-5)
    # Snell at 50 degrees from outside: sin_t = sin_i / eta; energy (importance form) is exactly 1.
    wo = direction(50.0)
    wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, wo, u)
    t = wi[:, 2] < 0
    sin_t = np.hypot(wi[t, 0], wi[t, 1])
    np.testing.assert_allclose(sin_t, np.sin(np.radians(50.0)) / eta, rtol=1e-5)
    np.testing.assert_allclose(w[t, 0] * e[t] ** 2, 1.0, rtol=1e-5)
    np.testing.assert_allclose(w[~t, 0], 1.0)
    # From inside beyond the critical angle: total internal reflection.
    crit = np.degrees(np.arcsin(1 / eta))
    wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, direction(crit + 5, below=True), u[:1000])
    assert np.all(wi[:, 2] < 0) and np.all(pdf == 1.0)  # reflected back inside


def test_conductor_fresnel_at_normal_incidence():
    # F0 = ((eta - 1)^2 + k^2) / ((eta + 1)^2 + k^2); a smooth-ish lobe's weight at normal incidence tends to it.
    eta, k = 0.2, 3.9
    rec = record("rough_conductor", [eta, eta, eta, k, k, k, 0.01, 0.01])
    wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, np.array([0, 0, 1], np.float32),
                                                   np.random.default_rng(4).random((1000, 3), dtype=np.float32))
    F0 = ((eta - 1) ** 2 + k ** 2) / ((eta + 1) ** 2 + k ** 2)
    np.testing.assert_allclose(w[valid.astype(bool), 0].mean(), F0, rtol=2e-3)


def test_smooth_conductor_reflects_with_fresnel():
    eta, k = (0.2, 0.9, 1.1), (3.9, 2.4, 2.2)
    rec = record("conductor", [*eta, *k])
    wo = direction(0.0)
    wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, wo, np.zeros((4, 3), np.float32))
    assert valid.all() and delta.all()
    F0 = [((n - 1) ** 2 + kk ** 2) / ((n + 1) ** 2 + kk ** 2) for n, kk in zip(eta, k)]
    np.testing.assert_allclose(w[0], F0, rtol=1e-4)
    # Grazing incidence reflects everything.
    wi, w, *_ = _core.testing.bxdf.sample(rec, direction(89.99), np.zeros((1, 3), np.float32))
    assert np.all(w[0] > 0.99)


# --------------------------------------------------------------------------- plastics, thin dielectric
@pytest.mark.parametrize("dist,alpha,eta", [("ggx", 0.3, 1.5), ("ggx", 0.8, 1.33), ("beckmann", 0.1, 1.9),
                                            ("beckmann", 0.5, 1.49)])
def test_rough_plastic_tables_match_rough_dielectric_albedo(dist, alpha, eta):
    # The host's quadrature of the coating's transmittance T(mu) and inside reflectance R(mu)
    # (scene/plastic_tables.py) against Monte Carlo with the rough_dielectric component's own sampling:
    # E[transmitted weight * eta^2] = T, E[reflected weight] with IOR 1 / eta = R.
    from hybridgi.scene.plastic_tables import albedo
    mus = np.array([0.05, 0.3, 0.7, 1.0])
    u = np.random.default_rng(1).random((1_000_000, 3), dtype=np.float32)
    for transmit, e in ((True, eta), (False, 1.0 / eta)):
        quad = albedo(dist, alpha, e, mus, transmit)
        rec = record(f"rough_dielectric/{dist}", [e, 0, 0, 0, 0, 0, alpha, alpha])
        for mu, q in zip(mus, quad):
            wo = np.array([np.sqrt(1 - mu * mu), 0, mu], np.float32)
            wi, w, pdf, valid, delta, et = _core.testing.bxdf.sample(rec, wo, u)
            side = (wi[:, 2] < 0) if transmit else (wi[:, 2] > 0)
            x = np.where(valid.astype(bool) & side, w[:, 0] * (et.astype(np.float64) ** 2 if transmit else 1.0), 0.0)
            se = x.std() / np.sqrt(len(x))
            assert abs(x.mean() - q) < 4.5 * se + 2e-4, (transmit, mu, q, x.mean(), se)


@pytest.mark.parametrize("eta", [1.2, 1.49, 1.9])
def test_plastic_albedo_with_a_white_base(eta):
    # Mitsuba's plastic: F + (1 - F) * (diffuse part); with a white base and s = 1 the albedo is 1 up to
    # the error of the diffuse-Fresnel fit Mitsuba uses (Egan & Hilgeman: +0.1% at eta 1.5, more above
    # eta 2, see docs/materials.md), for every incident angle.
    rec = record("plastic", [1, 1, 1, 1, 1, 1, eta])
    u = np.random.default_rng(2).random((400_000, 3), dtype=np.float32)
    for angle in (0.0, 45.0, 80.0, 89.0):
        wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, direction(angle), u)
        x = np.where(valid, w[:, 0], 0.0)
        assert abs(x.mean() - 1.0) < 2e-3 + 4 * x.std() / np.sqrt(len(x)), (angle, x.mean())


def test_plastic_coating_is_fresnel_weighted_delta():
    # The specular lobe: direction reflect(wo), probability F w / (F w + (1 - F)(1 - w)) with w =
    # mean(s) / (mean(d) + mean(s)), weight s F / probability.
    d, s, eta = np.array([0.94, 0.271, 0.361]), np.array([0.7, 0.8, 0.9]), 1.9
    rec = record("plastic", [*d, *s, eta])
    for angle in (10.0, 60.0, 85.0):
        wo = direction(angle)
        wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, wo, np.array([[0.3, 0.3, 0.0]], np.float32))
        c = wo[2]
        st = np.sqrt(1 - c * c) / eta
        ct = np.sqrt(1 - st * st)
        F = 0.5 * (((c - eta * ct) / (c + eta * ct)) ** 2 + ((eta * c - ct) / (eta * c + ct)) ** 2)
        wt = s.mean() / (d.mean() + s.mean())
        ps = F * wt / (F * wt + (1 - F) * (1 - wt))
        assert valid[0] and delta[0]
        np.testing.assert_allclose(wi[0], [-wo[0], -wo[1], wo[2]], atol=1e-6)
        np.testing.assert_allclose(pdf[0], ps, rtol=1e-5)
        np.testing.assert_allclose(w[0], s * F / ps, rtol=1e-5)


@pytest.mark.parametrize("eta", [1.5, 1.33])
def test_thin_dielectric(eta):
    rec = record("thin_dielectric", [eta])
    u = np.random.default_rng(3).random((200_000, 3), dtype=np.float32)
    for angle, below in ((0.0, False), (50.0, False), (75.0, True)):
        wo = direction(angle, below=below)
        wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, wo, u)
        assert valid.all() and delta.all() and np.all(e == 1.0)
        np.testing.assert_allclose(w, 1.0)  # no absorption, no radiance scaling
        refl = wi[:, 2] * wo[2] > 0
        np.testing.assert_allclose(wi[refl], np.tile([-wo[0], -wo[1], wo[2]], (refl.sum(), 1)), atol=1e-6)
        np.testing.assert_allclose(wi[~refl], np.tile(-wo, ((~refl).sum(), 1)), atol=1e-6)  # straight through
        # R' = R + T^2 R / (1 - R^2) with R the Fresnel reflectance at the incident angle (either side)
        c = abs(wo[2])
        st = np.sqrt(1 - c * c) / eta
        ct = np.sqrt(1 - st * st)
        R = 0.5 * (((c - eta * ct) / (c + eta * ct)) ** 2 + ((eta * c - ct) / (eta * c + ct)) ** 2)
        Rp = R + (1 - R) ** 2 * R / (1 - R * R)
        np.testing.assert_allclose(pdf[refl], Rp, rtol=1e-5)
        np.testing.assert_allclose(pdf[~refl], 1 - Rp, rtol=1e-5)
        assert abs(refl.mean() - Rp) < 4 * np.sqrt(Rp * (1 - Rp) / len(u))
        f, p = eval_pdf(rec, wo, wi[:10])
        assert np.all(f == 0) and np.all(p == 0)


# Mitsuba's Beckmann Smith G1 is Walter et al.'s rational fit (< 0.35% error), hybridgi's the exact
# Lambda: values differ by up to ~1% where both G1 deviate; GGX models agree to float/quadrature precision.
MITSUBA_TOL = {"plastic": 2e-5, "rough_plastic": 3e-3, "beckmann": 1.5e-2}


def test_components_match_mitsuba_values():
    # f cos and pdf at fixed direction pairs, and the delta lobes' weight and probability, against
    # Mitsuba 3.9.1 (scripts/make_mitsuba_bsdf_values.py -> tests/data/references/mitsuba_bsdf_values.json).
    import json
    from pathlib import Path
    data = json.loads((Path(__file__).parent / "data/references/mitsuba_bsdf_values.json").read_text())
    for case in data["eval"]:
        rec = record(case["record"], case["p"])
        tol = MITSUBA_TOL["beckmann" if "beckmann" in case["record"] else case["record"].split("/")[0]]
        rel_f, rel_p = [], []
        for wo, wi, fm, pm in zip(case["wo"], case["wi"], case["f"], case["pdf"]):
            f, p = eval_pdf(rec, np.array(wo, np.float32), np.array([wi]))
            fm = np.array(fm)
            np.testing.assert_allclose(f[0], fm, rtol=tol, atol=1e-6, err_msg=case["label"])
            np.testing.assert_allclose(p[0], pm, rtol=tol, atol=1e-6, err_msg=case["label"])
            if fm.max() > 1e-3:
                rel_f.append(np.abs(f[0] / fm - 1).max())
            if pm > 1e-3:
                rel_p.append(abs(p[0] / pm - 1))
        assert np.median(rel_f) < tol / 3 and np.median(rel_p) < tol / 3, case["label"]
    for case in data["delta"]:
        rec = record(case["record"], case["p"])
        for s in case["samples"]:
            wi, w, pdf, valid, delta, e = _core.testing.bxdf.sample(rec, np.array(s["wo"], np.float32),
                                                           np.array([[0.3, 0.3, 0.0]], np.float32))
            assert valid[0] and delta[0], case["label"]
            np.testing.assert_allclose(wi[0], s["wi"], atol=1e-6, err_msg=case["label"])
            np.testing.assert_allclose(w[0], s["weight"], rtol=1e-5, err_msg=case["label"])
            np.testing.assert_allclose(pdf[0], s["pdf"], rtol=1e-5, err_msg=case["label"])
