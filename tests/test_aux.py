"""The auxiliary buffers (AOVs) of every integrator (issue #21; cpp/include/hybridgi/integrators/aov.h):
depth, and the normal and albedo of the first non-delta vertex reached through mirrors and glass, as
Open Image Denoise asks for them (docs/integrators.md, "AOVs").

Analytic scenes, for path and bdpt (the two drivers) and the other integrators where cheap: a diffuse
wall's albedo is its reflectance exactly (one Lambert sample's weight f cos / pdf is the reflectance);
a sphere's pixel-averaged normals are the analytic ones; a wall seen in a mirror gives the wall's
albedo x the mirror's reflectance and the wall's normal; a wall behind a smooth glass slab gives its
albedo x (1 - R) / (1 + R) (the Fresnel blend over the slab's inter-reflections, a z-test); escaped
rays give 0 everywhere. Each check is run on a deliberately wrong expectation (2% off, a sphere 2%
larger, a wall where the sky was) that it must reject. The image is bit-identical with AOVs on or
off (the walk has its own random stream)."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi.errors import HybridGIError, SceneError
from hybridgi.render import camera_tangents
from hybridgi.scene.analytic.sphere import SphereKernel

from integrator_scenes import quad, small_cornell_box, _rot, _scale, _tr

W = 24
RHO = (0.6, 0.5, 0.4)
DRIVERS = ("path", "bdpt")  # the megakernel driver and BDPT's stage driver
ALL = ("raycast", "whitted", "path", "bdpt", "volpath", "dvr")


def _camera(fov=30.0):
    return hg.Camera(to_world=np.diag([-1.0, 1.0, -1.0, 1.0]), fov=fov, width=W, height=W)  # looks along -z


def _dirs(cam, ox, oy):
    """Unit directions of the rays through film offsets (ox, oy) of every pixel (rows: image y)."""
    tx, ty = camera_tangents(cam)
    x = (2 * (np.arange(W)[None, :] + ox) / W - 1) * tx
    y = (1 - 2 * (np.arange(W)[:, None] + oy) / W) * ty
    d = np.stack(np.broadcast_arrays(x, y, -np.ones_like(x + y)), -1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _aovs(scene, integ, spp, device, seed=1, **kw):
    scene.integrator.type = integ
    s = hg.Session(scene, seed=seed, device=device, aovs=True, threads=1 if integ == "bdpt" else None, **kw)
    s.render_pass(spp)
    return s.aovs()


def _lamp():
    return hg.Node("lamp", kernel=hg.PointLightKernel(5.0), transform=_tr(0, 0, 0))


def _close(a, expected, rtol=1e-5):
    return bool(np.allclose(a, np.broadcast_to(expected, a.shape), rtol=rtol, atol=1e-6))


# ---------------------------------------------------------------- a diffuse wall
def _wall_scene(rho=RHO):
    root = hg.Node("root")
    root.add_child(quad("wall", _tr(0, 0, -3) @ _scale(10), hg.Material("wall", reflectance=rho)))
    root.add_child(_lamp())
    return hg.Scene(root, camera=_camera(), integrator=hg.Integrator(max_depth=3))


@pytest.mark.parametrize("integ", ALL)
def test_diffuse_wall_albedo_is_its_reflectance(device, integ):
    a = _aovs(_wall_scene(), integ, 4, device)
    assert _close(a["albedo"], RHO) and _close(a["normal"], (0.0, 0.0, 1.0))
    assert not _close(a["albedo"], np.multiply(RHO, 1.02))  # negative control: a reflectance 2% off
    # depth: the distance to the plane along the pixel's rays, 3 / cos(theta), averaged over the pixel
    g = (np.arange(8) + 0.5) / 8
    ex = np.mean([3.0 / -_dirs(_camera(), ox, oy)[..., 2] for oy in g for ox in g], axis=0)
    np.testing.assert_allclose(a["depth"], ex, rtol=2e-3)
    assert np.isin(a["prim_id"], [0, 1]).all() and np.all(a["shape_id"] == -1)  # the pixel-centre ray's triangles


# ---------------------------------------------------------------- a sphere's normals
def _sphere_normals(cam, c, r, n=16):
    """Pixel-averaged analytic normals of a sphere (centre c, radius r) and the pixels it covers whole."""
    g = (np.arange(n) + 0.5) / n
    acc, whole = np.zeros((W, W, 3)), np.ones((W, W), bool)
    for oy in g:
        for ox in g:
            d = _dirs(cam, ox, oy)
            b = d @ c
            disc = b * b - (c @ c - r * r)
            whole &= disc > 0
            acc += (np.sqrt(np.maximum(disc, 0.0))[..., None] * -d + (b[..., None] * d - c)) / r
    return acc / n / n, whole


@pytest.mark.parametrize("integ", DRIVERS)
def test_sphere_normals_are_analytic(device, integ):
    c, r = np.array([0.2, -0.1, -3.0]), 1.0
    root = hg.Node("root")
    root.add_child(hg.Node("ball", kernel=SphereKernel(c, r), material=hg.Material("b", reflectance=(0.2, 0.7, 0.3))))
    root.add_child(_lamp())
    sc = hg.Scene(root, camera=_camera(40.0), integrator=hg.Integrator(max_depth=3))
    a = _aovs(sc, integ, 64, device)
    ex, whole = _sphere_normals(sc.camera, c, r)
    _, touched = _sphere_normals(sc.camera, c, 1.3 * r)
    assert whole.sum() > W * W // 4
    # the jittered mean of 64 samples against a 16 x 16 grid over the footprint: 4e-4 apart at most (rim)
    err = lambda e: float(np.abs(a["normal"][whole] - e[whole]).max())
    assert err(ex) < 2e-3
    assert err(_sphere_normals(sc.camera, c, 1.02 * r)[0]) > 2e-3  # negative control: a sphere 2% larger (0.03)
    assert _close(a["albedo"][whole], (0.2, 0.7, 0.3))
    far = ~touched  # pixels well off the sphere: escaped rays (no surface)
    assert far.sum() > 10 and not a["normal"][far].any() and not a["albedo"][far].any()


# ---------------------------------------------------------------- through a mirror
def _mirror_scene(env=None, m=(0.9, 0.8, 0.7)):
    """A mirror at 45 degrees fills the view and reflects it onto a wall at x = 3 facing -x."""
    root = hg.Node("root")
    mirror = hg.Material("mirror", type="bsdf", components=[hg.Component("mirror", weight=m)])
    root.add_child(quad("mirror", _tr(0, 0, -2) @ _rot("y", 45) @ _scale(3), mirror))
    if env is None:
        root.add_child(quad("wall", _tr(3, 0, -2) @ _rot("y", -90) @ _scale(10), hg.Material("wall", reflectance=RHO)))
    else:
        root.add_child(hg.Node("sky", kernel=hg.ConstantLightKernel(env)))
    root.add_child(_lamp())
    return hg.Scene(root, camera=_camera(), integrator=hg.Integrator(max_depth=4))


def _mirror_depth(cam, n=8):
    """Pixel-averaged distance to the mirror plane through (0, 0, -2) with normal (1, 0, 1) / sqrt 2."""
    g = (np.arange(n) + 0.5) / n
    nrm = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    return np.mean([(np.array([0, 0, -2.0]) @ nrm) / (_dirs(cam, ox, oy) @ nrm) for oy in g for ox in g], axis=0)


@pytest.mark.parametrize("integ", DRIVERS)
def test_wall_seen_in_a_mirror(device, integ):
    m = (0.9, 0.8, 0.7)
    a = _aovs(_mirror_scene(m=m), integ, 16, device)
    # a delta lobe is followed: the wall's albedo times the mirror's reflectance, the wall's normal (-x)
    assert _close(a["albedo"], np.multiply(m, RHO)) and _close(a["normal"], (-1.0, 0.0, 0.0))
    assert not _close(a["albedo"], np.multiply(RHO, m) * 1.02)  # negative control: 2% off
    assert not _close(a["albedo"], RHO) and not _close(a["albedo"], m)  # neither surface alone
    np.testing.assert_allclose(a["depth"], _mirror_depth(_camera()), rtol=2e-3)  # the first hit's distance


def _fresnel(cos_i, eta):
    """Unpolarised Fresnel reflectance of a dielectric interface (incidence from the outside)."""
    ct = np.sqrt(1 - (1 - cos_i ** 2) / eta ** 2)
    rs = (cos_i - eta * ct) / (cos_i + eta * ct)
    rp = (eta * cos_i - ct) / (eta * cos_i + ct)
    return 0.5 * (rs * rs + rp * rp)


# ---------------------------------------------------------------- through glass
@pytest.mark.parametrize("integ", DRIVERS)
def test_wall_seen_through_smooth_glass(device, integ):
    # A slab of smooth glass (eta 1.5, two parallel faces) in front of the wall. Each sample follows one
    # Fresnel branch; reflected back to the camera it escapes (albedo 0). Over the inter-reflections the
    # wall is reached with probability T^2 sum R^2k = (1 - R) / (1 + R): the expected albedo is rho times
    # that (R = 4% at normal incidence, at each pixel's angle here), and the expected normal that times +z.
    root = hg.Node("root")
    glass = hg.Material("glass", type="bsdf", components=[hg.Component("dielectric", params={"eta": 1.5})])
    root.add_child(quad("front", _tr(0, 0, -1.5) @ _scale(5), glass))
    root.add_child(quad("back", _tr(0, 0, -1.7) @ _rot("x", 180) @ _scale(5), glass))
    root.add_child(quad("wall", _tr(0, 0, -3) @ _scale(10), hg.Material("wall", reflectance=RHO)))
    root.add_child(_lamp())
    sc = hg.Scene(root, camera=_camera(10.0), integrator=hg.Integrator(max_depth=6, sampler="independent"))
    a = _aovs(sc, integ, 128, device)
    R = _fresnel(-_dirs(sc.camera, 0.5, 0.5)[..., 2], 1.5)  # (varies by 3e-6 over the 10 degree view)
    p = (1 - R) / (1 + R)

    def z(expected):
        """z-score of the image mean of albedo / expected (the pixels' means are i.i.d. estimates)."""
        r = a["albedo"] / expected
        return (r.mean() - 1) / (r.std() / np.sqrt(r.size))

    ex = np.asarray(RHO) * p[..., None]
    assert abs(z(ex)) < 4, z(ex)
    assert abs(z(1.02 * ex)) > 4  # negative control: 2% off (z about -33)
    assert abs(z(np.asarray(RHO) * np.ones_like(ex))) > 4  # the wall's albedo without the glass
    nz = a["normal"][..., 2] / p
    assert abs((nz.mean() - 1) / (nz.std() / np.sqrt(nz.size))) < 4
    assert np.abs(a["normal"][..., :2]).max() < 1e-6
    np.testing.assert_allclose(a["depth"], 1.5 / -_dirs(sc.camera, 0.5, 0.5)[..., 2], rtol=1e-3)  # the front face


# ---------------------------------------------------------------- escaped rays and emitters
def _escaped(a, mask=None):
    """What the aux buffers hold where no surface is seen (OIDN: albedo and normal 0, here depth 0 too)."""
    mask = np.ones(a["depth"].shape, bool) if mask is None else mask
    return not (a["depth"][mask].any() or a["normal"][mask].any() or a["albedo"][mask].any())


@pytest.mark.parametrize("integ", DRIVERS)
def test_escaped_rays_and_emitters(device, integ):
    root = hg.Node("root")
    root.add_child(hg.Node("sky", kernel=hg.ConstantLightKernel(0.7)))
    sky = hg.Scene(root, camera=_camera(), integrator=hg.Integrator(max_depth=3, type=integ))
    s = hg.Session(sky, seed=1, device=device, aovs=True)
    s.render_pass(4)
    assert s.image().min() > 0.5  # the sky is seen ...
    assert _escaped(s.aovs())      # ... but it is no surface: albedo, normal and depth 0
    assert not _escaped(_aovs(_wall_scene(), integ, 1, device))  # negative control: a wall there
    # the sky seen in a mirror: albedo and normal 0 as seen directly, depth the mirror's
    a = _aovs(_mirror_scene(env=0.7), integ, 16, device)
    assert not a["albedo"].any() and not a["normal"].any()
    np.testing.assert_allclose(a["depth"], _mirror_depth(_camera()), rtol=2e-3)
    # an emitter is a surface: its material's albedo (its emission is illumination), its normal
    root = hg.Node("root")
    root.add_child(quad("panel", _tr(0, 0, -3) @ _scale(10), hg.Material("panel", reflectance=0.3),
                        emitter=hg.AreaEmitter(radiance=(4.0, 4.0, 4.0))))
    a = _aovs(hg.Scene(root, camera=_camera(), integrator=hg.Integrator(max_depth=3)), integ, 2, device)
    assert _close(a["albedo"], 0.3) and not _close(a["albedo"], 0.3 * 1.02) and _close(a["normal"], (0, 0, 1.0))


# ---------------------------------------------------------------- the image does not change
@pytest.mark.parametrize("integ", [i for i in ALL if i != "raycast"])  # (raycast records them always)
def test_image_is_bit_identical_with_aovs_on_or_off(device, integ):
    def render(aovs, seed=3):
        sc = small_cornell_box(16, 16)
        sc.integrator.type = integ
        sc.integrator.max_depth = 4
        s = hg.Session(sc, seed=seed, device=device, aovs=aovs, threads=1 if integ == "bdpt" else None)
        s.render_pass(3)
        s.render_pass(2)
        return s.image(), s.variance(), s
    img0, var0, s0 = render(False)
    img1, var1, s1 = render(True)
    assert np.array_equal(img0, img1) and np.array_equal(var0, var1)
    assert s1.aovs()["albedo"].max() > 0.1  # the AOVs were recorded ...
    with pytest.raises(HybridGIError, match="no AOVs rendered yet"):
        s0.aovs()  # ... and not without them
    assert not np.array_equal(img0, render(False, seed=4)[0])  # negative control: the check sees a change


# ---------------------------------------------------------------- the API
def test_aov_switch_and_partial_passes():
    with pytest.raises(SceneError, match="aovs must be True or False"):
        hg.Session(_wall_scene(), aovs="yes")
    s = hg.Session(_wall_scene())
    assert s.record_aovs is False
    s.render_pass(1)
    with pytest.raises(HybridGIError, match=r"no AOVs rendered yet: render a pass with Session\(\.\.\., aovs=True\)"):
        s.aovs()
    s.record_aovs = True  # from the next pass on; the AOVs average the passes that recorded them
    s.render_pass(1, crop=(0, 0, W // 2, W))
    a = s.aovs()
    assert _close(a["albedo"][:, : W // 2], RHO) and not a["albedo"][:, W // 2:].any()  # per-pixel counts
    s.render_pass(2)
    assert _close(s.aovs()["albedo"], RHO)
    s.scene.set_material("wall", hg.Material("wall2", reflectance=0.25))  # an edit restarts the film ...
    s.render_pass(1)
    assert _close(s.aovs()["albedo"], 0.25)  # ... and the AOVs with it


def test_every_integrator_records_the_same_aovs(device):
    # One walk for all: the camera ray comes from the first numbers of each sample's stream in every
    # driver and the walk has its own stream, so the AOVs are the same bits whatever the integrator --
    # raycast's included, which hands its primary hit over instead of the walk tracing it again.
    def aovs(integ, seed=2):
        sc = _mirror_scene()
        sc.root.add_child(hg.Node("ball", kernel=SphereKernel((0.3, 0.1, -1.5), 0.25),
                                  material=hg.Material("glass", type="bsdf",
                                                       components=[hg.Component("dielectric", params={"eta": 1.5})])))
        return _aovs(sc, integ, 4, device, seed=seed)
    ref = aovs("path")
    assert 0 < ref["albedo"].min() and ref["albedo"].max() < 1  # some pixels see the wall through the glass ball
    for integ in ALL:
        a = aovs(integ)
        for k in ("depth", "normal", "albedo", "prim_id", "shape_id"):
            # Each integrator's pass is its own unit, whose multiply-adds the compiler contracts into
            # FMAs as it finds them (nvcc on the GPU, g++ -ffp-contract=fast on the CPU): the same
            # walk, rounded differently; the ids are exact.
            if k in ("prim_id", "shape_id"):
                assert np.array_equal(a[k], ref[k]), (integ, k)
            else:
                np.testing.assert_allclose(a[k], ref[k], atol=1e-4, err_msg=f"{integ} {k}")
    assert not np.array_equal(aovs("raycast", seed=3)["albedo"], ref["albedo"])  # negative control: other streams
