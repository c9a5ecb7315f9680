"""Lights (issue #5): for every light the pdf returned by sample() is pdf() at the sampled
point, and the sampled value is what the light emits there; chi-square tests of the sky's
sampling (the 2-D table and the sun cone as one mixture density); emitted power by Monte Carlo
against the value the core uses for power-proportional selection; `one` (uniform and power
selection) and `all` agree on the same scene; the sky against Mitsuba's sunsky value by value;
PFM environment maps; bad parameters."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from hybridgi._core import testing
import hybridgi.scene.shapes as shapes
from hybridgi.scene.storage import light_view

from chi2 import ChiSquareTest, SphericalDomain
from conftest import iid

DATA = Path(__file__).parent / "data"
REF = DATA / "references"


def _rot(axis, deg):
    from hybridgi.math.transform import rotate
    return rotate(axis, deg)


def _at(p, m=None):
    t = np.eye(4) if m is None else np.array(m, dtype=np.float64)
    t[:3, 3] = p
    return t


def _env_kernel(kind):
    if kind == "constant":
        return hg.ConstantLightKernel((0.3, 0.5, 0.8))
    if kind == "envmap":
        rng = np.random.default_rng(3)
        t = rng.uniform(0.05, 2.0, (8, 16, 3)).astype(np.float32)
        t[2, 5] = 30.0
        return hg.EnvmapKernel(hg.Texture(t, filter="nearest"), 0.7)
    e = np.radians(35)
    return hg.SunskyKernel((np.cos(e) * 0.6, np.sin(e), np.cos(e) * 0.8), turbidity=4.0, albedo=(0.2, 0.3, 0.4))


def all_lights_scene(env="sky", selection="uniform", direct="one", *, device):
    """A small box and floor under every kind of light: two area lights (one-sided facing
    down, two-sided tilted), point, spot, directional and one environment (constant,
    envmap or sky, its zenith turned to +y)."""
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=shapes.rectangle(), transform=_rot([1, 0, 0], -90) @ np.diag([2, 2, 1, 1]),
                           material=hg.Material("grey", reflectance=0.5)))
    root.add_child(hg.Node("box", kernel=shapes.cube(), transform=_at([0.3, 0.25, -0.2], np.diag([0.25] * 3 + [1])),
                           material=hg.Material("orange", reflectance=(0.7, 0.4, 0.2))))
    root.add_child(hg.Node("lamp", kernel=shapes.rectangle(),
                           transform=_at([-0.4, 1.4, 0.3], _rot([1, 0, 0], 90) @ np.diag([0.2, 0.3, 1, 1])),
                           emitter=hg.AreaEmitter(radiance=(6.0, 5.0, 4.0))))
    root.add_child(hg.Node("panel", kernel=shapes.rectangle(),
                           transform=_at([0.9, 0.8, 0.4], _rot([0, 1, 0], -60) @ np.diag([0.15, 0.25, 1, 1])),
                           emitter=hg.AreaEmitter(radiance=(1.0, 2.0, 3.0), two_sided=True)))
    root.add_child(hg.Node("point", kernel=hg.PointLightKernel((2.0, 1.5, 1.0)), transform=_at([-0.8, 1.0, -0.5])))
    root.add_child(hg.Node("spot", kernel=hg.SpotLightKernel((6.0, 6.0, 5.0), 35, 20),
                           transform=hg.look_at([0.6, 1.6, 0.9], [0, 0, 0], [0, 1, 0])))
    d = np.array([-0.3, -1.0, -0.2])
    root.add_child(hg.Node("sun", kernel=hg.DirectionalLightKernel((0.8, 0.7, 0.6)),
                           transform=hg.look_at([0, 0, 0], d, [1, 0, 0])))
    if env is not None:
        root.add_child(hg.Node("env", kernel=_env_kernel(env), transform=_rot([1, 0, 0], -90) if env == "sky" else None))
    cam = hg.Camera.look_at([0, 1.6, 2.8], [0, 0.3, 0], [0, 1, 0], fov=50, width=24, height=24)
    # i.i.d. samples: the statistic uses Session.variance()
    return hg.Session(iid(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=3, direct=direct))), seed=1,
                      light_selection=selection, device=device)


def _points(n, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-1, 1, n), rng.uniform(0.0, 0.9, n), rng.uniform(-1, 1, n)]).astype(np.float32)


def _kinds(s):
    c = s._consts
    names = {c["LIGHT_AREA"]: "area", c["LIGHT_POINT"]: "point", c["LIGHT_SPOT"]: "spot",
             c["LIGHT_DIRECTIONAL"]: "directional", c["LIGHT_CONSTANT"]: "constant", c["LIGHT_ENVMAP"]: "envmap",
             c["LIGHT_SKY"]: "sky"}
    return [names[t] for t in s._storages._light_recs["type"]]


# ------------------------------------------------------------------ pdf and value consistency
@pytest.mark.parametrize("env", ["constant", "envmap", "sky"])
@pytest.mark.parametrize("selection", ["uniform", "power"])
def test_sampled_pdf_is_the_pdf_for_every_light(env, selection):
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    s = all_lights_scene(env, selection, device="cpu")
    kinds = _kinds(s)
    assert sorted(set(kinds)) == sorted({"area", "point", "spot", "directional", "constant" if env == "constant"
                                         else env})
    power = np.array(s.stats["light_power"])
    p_sel = power / power.sum() if selection == "power" else np.full(len(kinds), 1 / len(kinds))
    n = 40_000
    x = _points(n, 7)
    u = np.random.default_rng(8).random((n, 3)).astype(np.float32)
    for k in [-1] + list(range(len(kinds))):  # k = -1: `one` (light chosen by p_L); k: light k alone (`all`)
        d = testing.light_samples(s._core, x, u, k)
        light, pdf, delta = d["light"], d["pdf"].astype(np.float64), d["delta"].astype(bool)
        sel = p_sel[light] if k < 0 else np.ones(n)
        ok = pdf > 0
        assert ok.mean() > 0.3, (k, ok.mean())
        for j in np.unique(light[ok]):
            m = ok & (light == j)
            kind = kinds[j]
            if kind in ("point", "spot", "directional"):
                # Delta lights: the "pdf" is the selection probability alone; MIS never sees them.
                assert delta[m].all(), kind
                np.testing.assert_allclose(pdf[m], sel[m], rtol=1e-6, err_msg=kind)
                again = testing.light_pdfs(s._core, int(j), x[m], d["p"][m], d["n"][m], d["wi"][m], k >= 0)
                assert np.all(again == 0), kind
                continue
            assert not delta[m].any(), kind
            again = testing.light_pdfs(s._core, int(j), x[m], d["p"][m], d["n"][m], d["wi"][m], k >= 0).astype(np.float64)
            np.testing.assert_allclose(pdf[m], again, rtol=2e-5, err_msg=f"{kind} (k={k})")
            # The value is the light's emission along the sampled direction.
            if kind == "area":
                want = np.array([(6.0, 5.0, 4.0), (1.0, 2.0, 3.0)])[[i for i, t in enumerate(kinds) if t == "area"].index(j)]
                np.testing.assert_allclose(d["value"][m], np.broadcast_to(want, (m.sum(), 3)), rtol=1e-6)
                # It points at the sampled point, which lies on the light's emitting side.
                wi = (d["p"][m] - x[m]) / np.linalg.norm(d["p"][m] - x[m], axis=1, keepdims=True)
                np.testing.assert_allclose(wi, d["wi"][m], atol=1e-4)
                np.testing.assert_allclose(np.linalg.norm(d["p"][m] - x[m], axis=1), d["dist"][m], rtol=1e-5)
            else:
                rad, env_pdf = testing.environment(s._core, d["wi"][m])
                np.testing.assert_allclose(d["value"][m], rad, rtol=1e-5, atol=1e-7)
                np.testing.assert_allclose(pdf[m], env_pdf * (sel[m]), rtol=2e-5)
                assert np.all(np.isinf(d["dist"][m]))


def test_a_one_sided_light_is_not_sampled_from_behind():
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    s = all_lights_scene("constant", device="cpu")
    k = _kinds(s).index("area")  # the lamp faces down (-y)
    x = np.array([[-0.4, 1.6, 0.3], [-0.4, 1.2, 0.3]], np.float32)
    d = testing.light_samples(s._core, x, np.full((2, 3), 0.5, np.float32), k)
    assert d["pdf"][0] == 0 and np.all(d["value"][0] == 0) and d["pdf"][1] > 0


# ------------------------------------------------------------------ chi-square of the sky
def _sky_session(sun_dir, frame=None, **kw):
    root = hg.Node("root")
    root.add_child(hg.Node("sky", kernel=hg.SunskyKernel(sun_dir, **kw), transform=frame))
    return hg.Session(hg.Scene(root, camera=hg.Camera(width=2, height=2)))


def _sky_chi2(s, seed, pdf=None, res=(48, 96)):
    x = np.zeros((1, 3), np.float32)
    store = {}

    def sample(u):
        d = testing.light_samples(s._core, np.repeat(x, len(u), axis=0), np.ascontiguousarray(u, np.float32))
        store.update(d)
        return d["wi"], d["pdf"] > 0

    ref = pdf or (lambda w: testing.environment(s._core, np.ascontiguousarray(w, np.float32))[1].astype(np.float64))
    return ChiSquareTest(SphericalDomain(), sample, ref, 3, sample_count=300_000, res=res, seed=seed,
                         expected_mass=1.0, mass_tol=3e-3), store


SKY_CASES = {  # sun direction, frame, kernel parameters (a wide sun, so the grid resolves its cone)
    "high_sun": ((0.5, 0.2, 0.8), None, dict(turbidity=3.0, sun_aperture=12.0)),
    "low_sun_rotated": ((0.2, 0.1, -0.95), _rot([1, 0, 0], -90) @ _rot([0, 0, 1], 40),
                        dict(turbidity=8.0, albedo=0.6, sun_aperture=20.0, sun_model="uniform")),
    "sky_only": ((0.3, 0.5, 0.4), None, dict(turbidity=2.0, sun_scale=0.0)),
}


@pytest.mark.parametrize("case", list(SKY_CASES))
def test_sky_sampling_matches_its_density(case):
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    sun, frame, kw = SKY_CASES[case]
    s = _sky_session(sun, frame, **kw)
    t, store = _sky_chi2(s, seed=list(SKY_CASES).index(case) + 20)
    r = t.run(0.01 / len(SKY_CASES))
    assert r.passed, r.summary()
    assert r.invalid == 0


def test_sky_chi2_rejects_a_density_without_the_sun():
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    # The same samples against the table's share alone (the sun cone's mixture weight
    # moved onto the table) must fail: the test can see a wrong mixture.
    sun, frame, kw = SKY_CASES["high_sun"]
    s = _sky_session(sun, frame, **kw)
    sd = np.array(sun) / np.linalg.norm(sun)
    cos_a = np.cos(np.radians(6.0))

    def wrong(w):
        p = testing.environment(s._core, np.ascontiguousarray(w, np.float32))[1].astype(np.float64)
        return np.where(w @ sd >= cos_a, 0.5 * p, p)

    t, _ = _sky_chi2(s, seed=30, pdf=wrong)
    r = t.run(0.01)
    assert not r.passed


def test_sun_cone_share_at_the_real_aperture():
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    # At the default 0.5358 degree aperture the cone is below the chi-square grid; check
    # instead that the fraction of samples inside it is p_sun (binomial) plus the table's
    # tiny share, and that the cone is sampled uniformly in 1 - cos(gamma).
    e = np.radians(40)
    sun = np.array([np.cos(e), 0.0, np.sin(e)])
    s = _sky_session(sun, turbidity=3.0)
    n = 200_000
    d = testing.light_samples(s._core, np.zeros((n, 3), np.float32), np.random.default_rng(4).random((n, 3)).astype(np.float32))
    w = d["wi"].astype(np.float64)
    one_minus_cos = 1 - w @ sun
    half = np.radians(0.5 * 0.5358)
    inside = one_minus_cos <= 2 * np.sin(half / 2) ** 2
    # p_sun from the pdf: inside the cone pdf = (1 - p_sun) p_table + p_sun / (2 pi (1 - cos a))
    omega = 2 * np.pi * 2 * np.sin(half / 2) ** 2
    p_sun_est = np.median(d["pdf"][inside]) * omega
    assert 0.1 <= p_sun_est <= 0.9
    k = inside.sum()
    assert stats.binomtest(int(k), n, p_sun_est).pvalue > 1e-3
    h = one_minus_cos[inside] / (2 * np.sin(half / 2) ** 2)
    assert stats.kstest(np.clip(h, 0, 1), "uniform").pvalue > 1e-3


# ------------------------------------------------------------------ power
def _sphere_points(n, rng):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _mc_power(s, k, center, radius, n, outward, seed):
    """Power through a sphere by Monte Carlo with the light's own samples: points uniform on
    the sphere, E = value |cos| / pdf per point (light k alone), times the sphere's area.
    outward: the light is inside (its flux leaves the sphere); else the light is outside
    (an environment or directional light) and the flux entering the sphere is counted."""
    rng = np.random.default_rng(seed)
    nrm = _sphere_points(n, rng)
    x = (center + radius * nrm).astype(np.float32)
    d = testing.light_samples(s._core, x, rng.random((n, 3)).astype(np.float32), k)
    pdf = d["pdf"].astype(np.float64)
    cos = np.einsum("ij,ij->i", d["wi"].astype(np.float64), nrm)
    cos = np.abs(cos) if outward else np.maximum(cos, 0.0)
    c = np.where(pdf > 0, d["value"].astype(np.float64).sum(axis=1) * cos / np.where(pdf > 0, pdf, 1), 0.0)
    area = 4 * np.pi * radius ** 2
    return area * c.mean(), area * c.std(ddof=1) / np.sqrt(n)


@pytest.mark.parametrize("env", ["constant", "envmap", "sky"])
def test_light_power_by_monte_carlo(env):
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    s = all_lights_scene(env, device="cpu")
    kinds = _kinds(s)
    power = s.stats["light_power"]
    pos = s._storages.arrays()["positions"].astype(np.float64)
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    center, r = 0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo)
    recs = s._storages._light_recs
    for k, kind in enumerate(kinds):
        if kind in ("point", "spot"):
            c, rad, tol = light_view(recs[k:k + 1], kind)["position"][0].astype(np.float64), 0.5, 0.0
        elif kind == "area":
            c, rad, tol = center, 2.5 * r, 0.0  # a sphere around the whole scene
        else:  # infinite: the flux into the scene's bounding sphere (the core's definition)
            c, rad, tol = center, r, (0.01 if kind == "sky" else 0.002)  # sky: 4x4-point quadrature of the table
        n = 2_000_000 if kind == "spot" else 200_000  # few points on the sphere see the spot's cone
        est, se = _mc_power(s, k, c, rad, n, kind in ("point", "spot", "area"), seed=k + 40)
        assert abs(est - power[k]) < 4 * se + max(tol, 1e-5) * power[k], (kind, est, se, power[k])
        assert se < 0.006 * power[k], (kind, se, power[k])  # fine enough to see a 3% error


def test_power_selection_follows_the_power():
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    s = all_lights_scene("sky", "power", device="cpu")
    power = np.array(s.stats["light_power"])
    n = 200_000
    d = testing.light_samples(s._core, _points(n, 1), np.random.default_rng(2).random((n, 3)).astype(np.float32))
    counts = np.bincount(d["light"], minlength=len(power))
    assert stats.chisquare(counts, power / power.sum() * n).pvalue > 1e-3
    assert power.max() / power.min() > 5  # the selection is far from uniform here


def test_light_selection_from_the_scene_and_the_cli(tmp_path):
    # CPU only: light_samples is a C++ hook that runs on the host.
    # integrator.light_selection in JSON picks p_L(k); the Session argument overrides it.
    d = {"integrator": {"light_selection": "power"},
         "kernels": {"a": {"type": "point", "intensity": 1}, "b": {"type": "point", "intensity": 9}},
         "nodes": [{"name": "a", "kernel": "a"}, {"name": "b", "kernel": "b"}]}
    u = np.random.default_rng(0).random((20_000, 3)).astype(np.float32)
    x = np.full((20_000, 3), 5.0, np.float32)
    share = {}
    for sel in (None, "uniform"):
        s = hg.Session(hg.load_dict(d), light_selection=sel)
        share[sel] = np.mean(testing.light_samples(s._core, x, u)["light"] == 1)
    assert abs(share[None] - 0.9) < 0.01 and abs(share["uniform"] - 0.5) < 0.01
    with pytest.raises(hg.SceneError, match='integrator.light_selection: expected one of "uniform", "power"'):
        hg.load_dict({"integrator": {"light_selection": "max"}})
    # The writer keeps it; the CLI sets it.
    from hybridgi.loaders.json_writer import write_file
    write_file(hg.load_dict(d), tmp_path / "s.json")
    assert hg.load_file(tmp_path / "s.json").integrator.light_selection == "power"
    from hybridgi import cli
    assert cli.main(["render", str(tmp_path / "s.json"), "-o", str(tmp_path / "o.exr"), "--spp", "1", "--width", "4",
                     "--height", "4", "--light-selection", "uniform", "--device", "cpu"]) == 0
    assert cli.main(["render", str(tmp_path / "s.json"), "--light-selection", "max"]) != 0


# ------------------------------------------------------------------ modes agree
def _z_agree(a, b, block=4):
    # z of 4x4-pixel block sums: per-pixel z at 48 spp is heavy-tailed (a pixel whose few
    # samples all agree reports zero variance). The variances are i.i.d. estimates:
    assert a.scene.integrator.sampler == b.scene.integrator.sampler == "independent"
    def blk(x):
        h, w, _ = x.shape
        return x.reshape(h // block, block, w // block, block, 3).sum(axis=(1, 3))
    z = (blk(a.image()) - blk(b.image())) / np.sqrt(blk(a.variance()) + blk(b.variance()) + 1e-12)
    p = 2 * stats.norm.sf(np.abs(z))
    assert p.min() > 0.01 / p.size, np.abs(z).max()
    # and over all blocks: the worst block misses an error spread thinly over the image; the mean of z^2
    # (chi-square / n, mean 1, sd sqrt(2/n)) does not (as assert_matches_reference's block test)
    chi = float(np.mean(z ** 2))
    assert chi < 1 + 4 * np.sqrt(2 / z.size), chi
    # image means agree within their own noise (and 1%)
    n = a.image()[..., 0].size
    se = np.sqrt((a.variance().sum(axis=(0, 1)) + b.variance().sum(axis=(0, 1))) / n ** 2)
    diff = np.abs(a.image().mean(axis=(0, 1)) - b.image().mean(axis=(0, 1)))
    assert np.all(diff < 4 * se + 1e-3 * a.image().mean(axis=(0, 1))), (diff, se)
    assert np.all(diff < 0.01 * a.image().mean(axis=(0, 1)) + 4 * se)


class _Scaled:
    """A session's image (and its noise) scaled by f: the negative control of _z_agree."""
    def __init__(self, s, f):
        self.s, self.f, self.scene = s, f, s.scene

    def image(self):
        return self.s.image() * self.f

    def variance(self):
        return self.s.variance() * self.f ** 2


def test_one_uniform_and_power_agree_on_many_lights(device):
    from test_render import _many_lights_scene
    a = hg.Session(_many_lights_scene("one"), seed=11, light_selection="uniform", device=device)
    a.render_pass(256)
    b = hg.Session(_many_lights_scene("one"), seed=12, light_selection="power", device=device)
    b.render_pass(256)
    _z_agree(a, b)
    for f in (0.98, 1.02):  # negative control: 2% more or less light is rejected
        with pytest.raises(AssertionError):
            _z_agree(a, _Scaled(b, f))


@pytest.mark.parametrize("env", ["envmap", "sky"])
def test_one_and_all_agree_with_every_light(env, device):
    # All light types at once, with MIS for the area lights and the environment, in the
    # three ways of choosing them.
    runs = []
    for i, (selection, direct, spp) in enumerate([("uniform", "one", 256), ("power", "one", 256), ("uniform", "all", 48)]):
        s = all_lights_scene(env, selection, direct, device=device)
        s.seed = 70 + i
        s.render_pass(spp)
        runs.append(s)
    _z_agree(runs[0], runs[2])
    _z_agree(runs[1], runs[2])


# ------------------------------------------------------------------ the sky against Mitsuba
def test_sky_radiance_matches_mitsuba_sunsky():
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    ref = np.load(REF / "sunsky_eval.npz")
    configs = json.loads(str(ref["configs"]))
    for i, cfg in enumerate(configs):
        model = "limb_darkened" if cfg["complex_sun"] else "uniform"
        s = _sky_session(cfg["sun_direction"], turbidity=cfg["turbidity"], albedo=cfg["albedo"],
                         sun_aperture=cfg["sun_aperture"], sun_model=model)
        w, want = ref["dirs"][i], ref["values"][i].astype(np.float64)
        got = testing.environment(s._core, w)[0].astype(np.float64)
        assert np.array_equal(got > 0, want > 0), i  # black below the horizon (and for a sun below it)
        sun = np.array(cfg["sun_direction"])
        in_sun = w @ sun >= np.cos(np.radians(0.5 * cfg["sun_aperture"])) - 1e-7
        sky = ~in_sun & (want.max(axis=1) > 0)
        np.testing.assert_allclose(got[sky], want[sky], rtol=2e-5, err_msg=f"sky, config {i}")
        if not in_sun.any() or want[in_sun].max() == 0:
            continue
        if cfg["complex_sun"]:  # the same solar radiance polynomials: float32 evaluation apart
            np.testing.assert_allclose(got[in_sun], want[in_sun], rtol=3e-3, err_msg=f"sun, config {i}")
        else:
            # Mitsuba's uniform sun is its irradiance table (every 3 degrees of elevation) over the
            # disk's solid angle; ours is the exact disk average of the same limb-darkened model:
            # within 1% at elevations of 10 degrees and more (docs/lights.md).
            np.testing.assert_allclose(got[in_sun], want[in_sun], rtol=1e-2, err_msg=f"sun, config {i}")


def test_uniform_sun_is_the_mean_of_the_limb_darkened_one():
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    e = np.radians(30)
    sun = np.array([np.cos(e), 0.0, np.sin(e)])
    half = np.radians(0.5 * 0.5358)
    # directions uniform in the disk (by solid angle)
    rng = np.random.default_rng(1)
    h = rng.random(100_000) * 2 * np.sin(half / 2) ** 2
    ph = rng.random(100_000) * 2 * np.pi
    st = np.sqrt(h * (2 - h))
    t = np.array([0.0, 1.0, 0.0]); b = np.cross(sun, t)
    w = sun[None] * (1 - h)[:, None] + (t[None] * np.cos(ph)[:, None] + b[None] * np.sin(ph)[:, None]) * st[:, None]
    w = w.astype(np.float32)
    ld = testing.environment(_sky_session(sun, sun_model="limb_darkened", sky_scale=0.0)._core, w)[0].astype(np.float64)
    un = testing.environment(_sky_session(sun, sun_model="uniform", sky_scale=0.0)._core, w)[0].astype(np.float64)
    np.testing.assert_allclose(un.mean(axis=0), ld.mean(axis=0), rtol=2e-3)
    assert np.ptp(un, axis=0).max() == 0 and np.ptp(ld[:, 2]) > 0.2 * ld[:, 2].mean()  # limb darkening


def test_sun_below_the_horizon_is_black_and_scales_switch_parts_off():
    # CPU only: light_samples / light_pdfs / environment are C++ hooks that run on the host.
    s = _sky_session((0.5, 0.2, -0.1))
    w = _sphere_points(1000, np.random.default_rng(0)).astype(np.float32)
    assert np.all(testing.environment(s._core, w)[0] == 0)
    sun = np.array([0.5, 0.2, 0.6]) / np.linalg.norm([0.5, 0.2, 0.6])
    both = testing.environment(_sky_session(sun)._core, w)[0]
    sky = testing.environment(_sky_session(sun, sun_scale=0.0)._core, w)[0]
    twice = testing.environment(_sky_session(sun, sky_scale=2.0, sun_scale=0.0)._core, w)[0]
    np.testing.assert_allclose(twice, 2 * sky, rtol=1e-6)
    np.testing.assert_allclose(both, sky, rtol=1e-6)  # random directions miss the sun
    ws = np.repeat(sun[None].astype(np.float32), 2, axis=0)
    assert testing.environment(_sky_session(sun, sky_scale=0.0)._core, ws)[0].min() > 1e3  # the sun itself


def test_a_black_sky_renders_black(device):
    # A sun below the horizon and no sky: black, and its power is 0.
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=shapes.rectangle(), material=hg.Material("g", reflectance=0.5)))
    root.add_child(hg.Node("sky", kernel=hg.SunskyKernel((0, 1, -0.2))))
    cam = hg.Camera.look_at([0, 0, 2], [0, 0, 0], [0, 1, 0], fov=60, width=8, height=8)
    r = hg.Session(hg.Scene(root, camera=cam), device=device)
    r.render_pass(4)
    assert np.all(r.image() == 0) and r.stats["light_power"] == [0.0]


@pytest.mark.parametrize("kw, msg", [
    (dict(turbidity=0.5), "turbidity must be a number in \\[1, 10\\]"),
    (dict(albedo=(0.2, 1.5, 0.1)), "albedo must be in \\[0, 1\\]"),
    (dict(sun_scale=-1), "sun_scale"),
    (dict(sun_aperture=90), "sun_aperture must be a number in \\(0, 90\\)"),
    (dict(sun_model="disk"), "sun_model must be one of limb_darkened, uniform"),
    (dict(sun_direction=(0, 0, 0)), "sun_direction must be a non-zero 3-vector"),
])
def test_bad_sky_parameters(kw, msg):
    args = dict(sun_direction=(0, 0, 1))
    args.update(kw)
    with pytest.raises(hg.SceneError, match=msg):
        hg.SunskyKernel(**args)


def test_one_environment_per_scene():
    # CPU only: the scene is refused on the host, before any backend.
    root = hg.Node("root")
    root.add_child(hg.Node("a", kernel=hg.SunskyKernel((0, 0, 1))))
    root.add_child(hg.Node("b", kernel=hg.ConstantLightKernel(1.0)))
    with pytest.raises(hg.SceneError, match="only one environment light .* nodes 'a', 'b' are all environments"):
        hg.Session(hg.Scene(root, camera=hg.Camera(width=2, height=2)))


def _xml(tmp_path, body):
    from test_mitsuba_xml import SENSOR  # one line: the emitter is on line 3
    p = tmp_path / "s.xml"
    p.write_text(f'<scene version="3.0.0">\n{SENSOR}\n{body}\n</scene>\n'.replace("\n\n", "\n"))
    return p


def test_mitsuba_sunsky_element(tmp_path):
    p = _xml(tmp_path, '<emitter type="sunsky"><vector name="sun_direction" value="0, 1, 1"/>'
                       '<float name="turbidity" value="6"/><rgb name="albedo" value="0.1, 0.2, 0.3"/>'
                       '<float name="sun_scale" value="2"/><float name="sky_scale" value="0.5"/>'
                       '<float name="sun_aperture" value="1"/>'
                       '<transform name="to_world"><rotate x="1" angle="-90"/></transform></emitter>')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = hg.load_file(p)
    k = [n for n in scene.nodes() if isinstance(n.kernel, hg.SunskyKernel)][0]
    assert (k.kernel.turbidity, k.kernel.albedo, k.kernel.sun_scale, k.kernel.sky_scale, k.kernel.sun_aperture,
            k.kernel.sun_model) == (6.0, (0.1, 0.2, 0.3), 2.0, 0.5, 1.0, "uniform")  # Mitsuba's default sun
    np.testing.assert_allclose(k.kernel.sun_direction, np.array([0, 1, 1]) / np.sqrt(2))
    np.testing.assert_allclose(k.world_transform(), _rot([1, 0, 0], -90), atol=1e-12)
    # The JSON writer keeps every parameter.
    from hybridgi.loaders.json_writer import write_file
    write_file(scene, tmp_path / "s.json")
    again = [n.kernel for n in hg.load_file(tmp_path / "s.json").nodes() if isinstance(n.kernel, hg.SunskyKernel)][0]
    a, b = dict(vars(again)), dict(vars(k.kernel))
    np.testing.assert_allclose(a.pop("sun_direction"), b.pop("sun_direction"), rtol=1e-15)
    assert a == b


@pytest.mark.parametrize("body, msg", [
    ('<emitter type="sunsky"><float name="hour" value="12"/></emitter>',
     "sun position from a location and time \\(hour\\) is not supported: give 'sun_direction'"),
    ('<emitter type="sunsky"/>', "Mitsuba defaults to Tokyo"),
    ('<emitter type="sunsky"><vector name="sun_direction" value="0, 0, 1"/><float name="day" value="3"/></emitter>',
     "give either 'sun_direction' or the location and time \\(day\\), not both"),
    ('<emitter type="sunsky"><vector name="sun_direction" value="0, 0, 1"/><float name="turbidity" value="12"/>'
     '</emitter>', "s.xml:\\d+: emitter type 'sunsky': sunsky: turbidity must be a number in \\[1, 10\\]"),
])
def test_mitsuba_sunsky_errors(tmp_path, body, msg):
    with pytest.raises(hg.SceneError, match=msg):
        hg.load_file(_xml(tmp_path, body))


def test_sunsky_from_json(tmp_path):
    s = hg.load_dict({"kernels": {"sky": {"type": "sunsky", "sun_direction": [0, 1, 1], "turbidity": 4,
                                          "albedo": [0.1, 0.2, 0.3], "sun_model": "uniform"}},
                      "nodes": [{"name": "sky", "kernel": "sky"}]})
    k = s.find("sky").kernel
    assert (k.turbidity, k.albedo, k.sun_model) == (4.0, (0.1, 0.2, 0.3), "uniform")
    for bad, msg in [({"turbidity": 11}, "turbidity: expected a number in \\[1, 10\\]"),
                     ({"sun_model": "x"}, "sun_model: expected one of"), ({"foo": 1}, "unknown field 'foo'")]:
        with pytest.raises(hg.SceneError, match=msg):
            hg.load_dict({"kernels": {"sky": {"type": "sunsky", "sun_direction": [0, 1, 1], **bad}},
                          "nodes": [{"name": "sky", "kernel": "sky"}]})
    with pytest.raises(hg.SceneError, match="missing required field 'sun_direction'"):
        hg.load_dict({"kernels": {"sky": {"type": "sunsky"}}, "nodes": [{"name": "sky", "kernel": "sky"}]})


# ------------------------------------------------------------------ environment maps: PFM, rotation
def test_pfm_reads_an_independent_writer():
    from hybridgi.codecs.image import read_image
    a = read_image(DATA / "textures" / "mitsuba_4x3.pfm")  # written by Mitsuba 3's Bitmap.write
    want = 0.25 * (12 * np.arange(3)[:, None, None] + 3 * np.arange(4)[None, :, None] + np.arange(3)) + 0.5
    want[0, 0] = (0.001, 7.5, 1234.5)
    np.testing.assert_array_equal(a, want.astype(np.float32))


def test_pfm_byte_order_grey_and_round_trip(tmp_path):
    from hybridgi.codecs.image import read_image, read_texture
    g = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]], np.float32)  # 3 rows, 2 columns
    (tmp_path / "g.pfm").write_bytes(b"Pf\n2 3\n1.0\n" + g[::-1].astype(">f4").tobytes())  # big endian, bottom up
    np.testing.assert_array_equal(read_image(tmp_path / "g.pfm"), np.repeat(g[..., None], 3, axis=2))
    rgb = np.random.default_rng(0).uniform(0, 9, (5, 7, 3)).astype(np.float32)
    hg.write_image(tmp_path / "c.pfm", rgb)
    np.testing.assert_array_equal(read_image(tmp_path / "c.pfm"), rgb)
    t = read_texture(tmp_path / "c.pfm")
    assert t.shape == (5, 7, 4) and np.all(t[..., 3] == 1)
    for data, msg in [(b"P6\n2 2\n255\n", "not a PFM file"), (b"PF\n2 2\n0\n" + bytes(48), "non-zero scale"),
                      (b"PF\n2 2\n-1\n" + bytes(20), "truncated PFM data: 20 bytes for 2x2x3 floats \\(48 expected\\)")]:
        (tmp_path / "bad.pfm").write_bytes(data)
        with pytest.raises(hg.SceneError, match=msg):
            read_image(tmp_path / "bad.pfm")


def test_envmap_from_pfm_rotated_and_scaled(tmp_path):
    # CPU only: environment() is a C++ hook that runs on the host.
    # A PFM lat-long map through the JSON scene format; the node's rotation turns the map
    # and scale multiplies it: an escaping ray sees the texel it aims at.
    H, W = 8, 16
    t = np.random.default_rng(2).uniform(0.1, 5, (H, W, 3)).astype(np.float32)
    hg.write_image(tmp_path / "sky.pfm", t)
    scene = hg.load_dict({"kernels": {"env": {"type": "envmap", "file": "sky.pfm", "scale": 2.5}},
                          "nodes": [{"name": "env", "kernel": "env",
                                     "transform": [{"rotate": {"axis": [0, 1, 0], "angle": 90}}]}]},
                         base_dir=tmp_path)
    s = hg.Session(scene)
    # Texel (row 3, column 5) as Mitsuba places it: u at the column centre, v = row / (H - 1).
    u, v = 5.5 / W, 3 / (H - 1)
    th, ph = np.pi * v, 2 * np.pi * u
    local = np.array([np.sin(ph) * np.sin(th), np.cos(th), -np.cos(ph) * np.sin(th)])
    world = _rot([0, 1, 0], 90)[:3, :3] @ local
    rad, _ = testing.environment(s._core, world[None].astype(np.float32))
    np.testing.assert_allclose(rad[0], 2.5 * t[3, 5], rtol=1e-4)
    # Unrotated, the same world direction sees another texel.
    plain = hg.load_dict({"kernels": {"env": {"type": "envmap", "file": "sky.pfm", "scale": 2.5}},
                          "nodes": [{"name": "env", "kernel": "env"}]}, base_dir=tmp_path)
    other = testing.environment(hg.Session(plain)._core, world[None].astype(np.float32))[0]
    assert np.abs(other[0] - rad[0]).max() > 0.05
