"""Environment maps (issue #5): importance sampling by a piecewise-constant 2-D
distribution with the sin(theta) factor, converted to solid angle; chi-square
against an independent density; the sampled pdf matches; a white furnace."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from chi2 import ChiSquareTest, SphericalDomain
from conftest import iid

H, W = 8, 16


def _texture(seed=3):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.05, 4.0, (H, W, 3)).astype(np.float32)
    t[2, 5] = 40.0  # a bright "sun" texel
    return t


def _session(texels, rotate_deg=0.0, scale=1.0, *, device):
    root = hg.Node("root")
    m = np.eye(4)
    a = np.radians(rotate_deg)
    m[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    tex = hg.Texture(texels, filter="nearest")
    root.add_child(hg.Node("env", kernel=hg.EnvmapKernel(tex, scale), transform=m))
    return hg.Session(hg.Scene(root, camera=hg.Camera(width=4, height=4)), device=device)


def reference_pdf(texels, w, rotate_deg=0.0):
    """p(w) = p_texel * W * H / (2 pi^2 sin theta), p_texel ~ luminance * sin(theta_row)."""
    a = np.radians(rotate_deg)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    d = w @ rot  # world -> local (rot is orthonormal)
    lum = texels[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    st_row = np.sin(np.pi * (np.arange(H) + 0.5) / H)
    weight = lum * st_row[:, None] + 1e-12
    p_texel = weight / weight.sum()
    u = (np.arctan2(d[:, 0], -d[:, 2]) / (2 * np.pi)) % 1.0
    v = np.arccos(np.clip(d[:, 1], -1, 1)) / np.pi
    x = np.minimum((u * W).astype(int), W - 1)
    y = np.minimum((v * H).astype(int), H - 1)
    st = np.sqrt(np.maximum(0.0, 1 - d[:, 1] ** 2))
    return np.where(st > 0, p_texel[y, x] * W * H / (2 * np.pi ** 2 * np.maximum(st, 1e-300)), 0.0)


@pytest.mark.parametrize("rotate", [0.0, 70.0])
def test_envmap_sampling_matches_its_density(rotate):
    # CPU only: sample_lights is a C++ hook that runs on the host.
    tex = _texture()
    s = _session(tex, rotate, device="cpu")
    x = np.zeros((1, 3), np.float32)
    store = {}

    def sample(u):
        wi, pdf, dist = testing.sample_lights(s._core, np.repeat(x, len(u), axis=0), np.ascontiguousarray(u, np.float32))
        store.update(wi=wi, pdf=pdf)
        return wi, pdf > 0

    t = ChiSquareTest(SphericalDomain(), sample, lambda w: reference_pdf(tex, w, rotate), 3,
                      sample_count=400_000, res=(32, 64), seed=11, expected_mass=1.0, mass_tol=2e-3)
    r = t.run(0.01 / 3)
    assert r.passed, r.summary()
    # The pdf returned with each sample is the density at that direction.
    v = store["pdf"] > 0
    w = store["wi"][v].astype(np.float64)
    ref = reference_pdf(tex, w / np.linalg.norm(w, axis=1, keepdims=True), rotate)
    assert np.mean(np.abs(store["pdf"][v] - ref) <= 2e-3 * ref) > 0.999


def test_white_furnace_under_a_uniform_envmap(device):
    # A constant-valued map must behave exactly like the constant environment.
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=hg.scene.shapes.cube(), material=hg.Material("white", reflectance=1.0)))
    root.add_child(hg.Node("env", kernel=hg.EnvmapKernel(hg.Texture(np.ones((H, W, 3), np.float32)), scale=0.5)))
    cam = hg.Camera.look_at([2.5, 1.5, 3.0], [0, 0, 0], [0, 1, 0], fov=40, width=24, height=24)
    # i.i.d. samples: the statistic uses Session.variance()
    s = hg.Session(iid(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=-1))), seed=2, device=device)
    s.render_pass(64)
    img, var = s.image(), s.variance()
    assert abs(img.mean() - 0.5) < 5 * np.sqrt(var.sum()) / img.size + 1e-4


def test_envmap_is_seen_by_escaping_rays(device):
    tex = _texture()
    s = _session(tex, device=device)
    # Aim at the centre of texel (row 3, column 5): u = 5.5 / W, v = 3.5 / H, Mitsuba's
    # lat-long convention d = (sin phi sin theta, cos theta, -cos phi sin theta).
    u, v = 5.5 / W, 3.5 / H
    th, ph = np.pi * v, 2 * np.pi * u
    d = np.array([np.sin(ph) * np.sin(th), np.cos(th), -np.cos(ph) * np.sin(th)])
    s.scene.camera = hg.Camera.look_at([0, 0, 0], d, [0, 1, 0] if abs(d[1]) < 0.9 else [1, 0, 0],
                                       fov=0.1, width=1, height=1)
    s.render_pass(1)
    np.testing.assert_allclose(s.image()[0, 0], tex[3, 5], rtol=1e-4)
