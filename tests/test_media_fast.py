"""Ray casting and Whitted through participating media (issue #17; integrators/raycast.h, whitted.h,
the helpers fast_media_segment / medium_light_sampling / surface_light_sampling in volpath.h).

raycast estimates volpath's max_depth-2 image without the paths whose second vertex is found by
BSDF or phase sampling; Whitted does so along its delta chains. So: Beer-Lambert and the emission
of an absorbing medium in closed form per pixel; raycast == volpath max_depth 2 (single
scattering, camera outside or inside the fog, chromatic sigma_t, a point and an area light);
Whitted == volpath on a glass sphere holding an emitting, absorbing chromatic medium in front of
emitting panels (every light path is a delta chain there); Whitted through a mirror == raycast of
the mirrored scene; Whitted == raycast sample for sample without delta surfaces. Each comparison
has a negative control (sigma_t, albedo or emission 2% off) that it must reject."""
import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from hybridgi.scene.analytic.sphere import SphereKernel
from hybridgi.scene.media import Medium
from hybridgi.scene.phases import Phase
from hybridgi.scene import shapes

from test_integrators import assert_same_image, render
from test_volpath import _expected_transmittance

NULL = hg.Material("boundary", type="bsdf", components=[{"type": "null"}])
SIGMA = np.array([0.5, 1.0, 2.0])  # chromatic extinction


def _tr(x=0.0, y=0.0, z=0.0, s=(1.0, 1.0, 1.0)):
    m = np.diag([*s, 1.0])
    m[:3, 3] = (x, y, z)
    return m


def _ball_scene(medium, kind="raycast", env=True, width=24):
    """A unit sphere of `medium` behind a null boundary (camera at z = 4, as test_volpath), under a
    constant environment of radiance 1 or in the dark."""
    root = hg.Node("root")
    root.add_child(hg.Node("ball", kernel=SphereKernel(), material=NULL, interior=medium))
    if env:
        root.add_child(hg.Node("env", kernel=hg.ConstantLightKernel(1.0)))
    cam = hg.Camera.look_at([0, 0, 4], [0, 0, 0], [0, 1, 0], fov=30, width=width, height=width)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type=kind, max_depth=-1))


def _covered(make, node, device):
    """Pixels that see `node` (pixel-averaged depth AOV of raycast differs with the node made opaque
    and with it removed): where a negative control's change shows, so its summed z is not diluted."""
    def depth(opaque):
        sc = make()
        sc.integrator.type, sc.integrator.max_depth = "raycast", 1
        if opaque:
            sc.find(node).material = hg.Material("opaque", reflectance=0.5)
        else:
            sc.remove_node(node)
        s = hg.Session(sc, seed=0, device=device)
        s.render_pass(4)
        return s.aovs()["depth"]
    m = np.abs(depth(True) - depth(False)) > 1e-4
    assert 10 < m.sum() < m.size
    return m


def summed_z(a, b, mask):
    """Per channel: the pixel z-scores of two independent renders summed over mask, / sqrt(count);
    standard normal when both estimate the same image (a sum over many pixels is Gaussian even where
    single pixels are heavy-tailed); a bias of the same sign over the mask makes it grow like
    sqrt(count * spp)."""
    (ia, va), (ib, vb) = a, b
    z = (ia - ib)[mask] / np.sqrt(va[mask] + vb[mask] + 1e-20)
    return z.sum(axis=0) / np.sqrt(mask.sum())


def assert_same_and_rejects(ref, good, bad, mask):
    """good estimates ref's image (block z-test over the image, summed z over mask below 4), bad does
    not (summed z over mask above 5 in some channel): the negative control."""
    assert_same_image(ref, good)
    zg, zb = summed_z(ref, good, mask), summed_z(ref, bad, mask)
    assert np.all(np.abs(zg) < 4), zg
    assert np.abs(zb).max() > 5, zb


def _finite(img):
    assert np.all(np.isfinite(img[0])) and np.all(np.isfinite(img[1])), "NaN or inf in the image"
    return img


# ---------------------------------------------------------------- closed forms
@pytest.mark.parametrize("kind", ["raycast", "whitted"])
def test_beer_lambert_behind_a_null_sphere(kind, device):
    # An absorbing sphere (albedo 0, chromatic sigma_t) in front of the environment: each pixel is the
    # pixel-area mean of exp(-sigma_t chord) per channel (delta tracking with spectral MIS).
    sc = _ball_scene(Medium("homogeneous", sigma_t=tuple(SIGMA), albedo=0.0), kind)
    spp = 512
    img, var = _finite(render(sc, spp, seed=2, device=device))
    t = _expected_transmittance(sc.camera, SIGMA)
    inside = t < 0.999
    assert np.all(img[~inside] == 1.0)  # the environment, seen past the sphere

    def z_of(sigma):
        ref, v1 = _expected_transmittance(sc.camera, sigma, moments=True)
        return ((img - ref) / np.sqrt(v1 / spp + 1e-12))[inside]

    z = z_of(SIGMA)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size, np.abs(z).max()
    assert abs(np.mean(z ** 2) - 1) < 4 * np.sqrt(2 / z.size), np.mean(z ** 2)
    assert np.abs(z.sum() / np.sqrt(z.size)) < 4
    # negative control: sigma_t 2% higher
    zw = z_of(SIGMA * 1.02)
    assert np.abs(zw.sum() / np.sqrt(zw.size)) > 5


@pytest.mark.parametrize("kind", ["raycast", "whitted"])
def test_emission_of_an_absorbing_medium(kind, device):
    # An emitting, absorbing sphere in the dark: L = Le (1 - exp(-sigma_t chord)) per ray, the
    # emission gathered at every collision of the primary ray's free flight.
    le = np.array([2.0, 1.0, 0.5])
    sc = _ball_scene(Medium("homogeneous", sigma_t=tuple(SIGMA), albedo=0.0, emission=tuple(le)), kind, env=False)
    img, var = _finite(render(sc, 256, seed=3, device=device))
    t = _expected_transmittance(sc.camera, SIGMA)
    assert np.all(img[t >= 0.999] == 0.0)
    inside = np.broadcast_to((t < 0.95).all(axis=-1, keepdims=True), t.shape)

    def z_of(le):
        return ((img - le * (1 - t)) / np.sqrt(var + 1e-12))[inside]

    z = z_of(le)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size, np.abs(z).max()
    assert np.abs(z.sum() / np.sqrt(z.size)) < 4
    zw = z_of(le * 0.98)  # negative control: 2% less emission
    assert np.abs(zw.sum() / np.sqrt(zw.size)) > 5


# ---------------------------------------------------------------- raycast == volpath max_depth 2
def _fog(scale=1.0, albedo=(0.9, 0.75, 0.6), grid=False):
    if grid:  # a random 16^3 density on the fog ball's bounding cube: null collisions, ratio tracking
        dens = np.random.default_rng(0).random((16, 16, 16)).astype(np.float32) ** 2
        return Medium("heterogeneous", density=dens, sigma_t=tuple(SIGMA * scale), albedo=albedo,
                      to_world=_tr(-0.9, -0.7, 0.1, s=(1.4, 1.4, 1.4)), phase=Phase("henyey_greenstein", g=0.4))
    return Medium("homogeneous", sigma_t=tuple(SIGMA * scale), albedo=albedo,
                  phase=Phase("henyey_greenstein", g=0.4))


def _fog_scene(medium, camera_inside=False, kind="raycast", max_depth=2, width=24):
    """A diffuse floor (z = 0) and a box, lit by a point light and a small downward area light;
    a null-bounded fog ball above the floor, or (camera_inside) a fog box around everything."""
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=shapes.rectangle(), transform=_tr(s=(3, 3, 1)),
                           material=hg.Material("floor", reflectance=(0.7, 0.6, 0.5))))
    root.add_child(hg.Node("box", kernel=shapes.cube(), transform=_tr(0.9, 0.4, 0.3, s=(0.3, 0.3, 0.3)),
                           material=hg.Material("box", reflectance=(0.2, 0.5, 0.8))))
    root.add_child(hg.Node("point", kernel=hg.PointLightKernel(6.0), transform=_tr(-1.0, 0.5, 2.2)))
    down = _tr(0.5, -0.5, 2.4, s=(0.3, 0.3, 1.0)) @ np.diag([1.0, -1.0, -1.0, 1.0])  # normal -z
    root.add_child(hg.Node("lamp", kernel=shapes.rectangle(), transform=down,
                           material=hg.Material("lamp", reflectance=0.0), emitter=hg.AreaEmitter(radiance=(8.0, 8.0, 8.0))))
    cam_medium = None
    if camera_inside:
        root.add_child(hg.Node("fogbox", kernel=shapes.cube(), transform=_tr(0, 0, 1.5, s=(3.5, 3.5, 3.5)),
                               material=NULL, interior=medium))
        cam_medium = medium
    else:
        root.add_child(hg.Node("fog", kernel=SphereKernel(), transform=_tr(-0.2, 0.0, 0.8, s=(0.7, 0.7, 0.7)),
                               material=NULL, interior=medium))
    cam = hg.Camera.look_at([0, -3.0, 2.4], [0, 0, 0.6], [0, 0, 1], fov=45, width=width, height=width,
                            medium=cam_medium)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type=kind, max_depth=max_depth))


@pytest.mark.parametrize("inside,grid", [(False, False), (True, False), (False, True)],
                         ids=["fog_ball", "camera_in_fog", "grid_ball"])
def test_raycast_is_volpath_at_depth_two(inside, grid, device):
    # Single scattering of a point and an area light (NEE alone in raycast; NEE + phase and BSDF
    # sampling by MIS in volpath), surfaces lit through the fog, chromatic sigma_t, spectral MIS
    # (with a grid: null collisions in delta tracking and ratio tracking on the shadow rays).
    scale, alb = (0.25 if inside else 6.0 if grid else 2.0), np.array((0.9, 0.75, 0.6))
    make = lambda a=alb, kind="raycast": _fog_scene(_fog(scale, tuple(a), grid), inside, kind)
    mask = np.ones((24, 24), bool) if inside else _covered(make, "fog", device)
    spp, direct = (4096, "one") if inside else (8192, "all")  # (all: less noise where the ball is small)
    vp = _finite(render(make(kind="volpath"), spp, seed=11, device=device, direct=direct))
    rc = _finite(render(make(), spp, seed=12, device=device, direct=direct))
    # negative control: the fog's albedo 2% lower in raycast
    bad = _finite(render(make(0.98 * alb), spp, seed=12, device=device, direct=direct))
    assert_same_and_rejects(vp, rc, bad, mask)


def test_whitted_is_raycast_without_delta_surfaces(device):
    # Every segment of Whitted is raycast's: on a scene without delta surfaces the two draw the
    # same samples (Whitted's extra component choice comes after the last contribution).
    for inside in (False, True):
        rc = render(_fog_scene(_fog(0.25), inside, "raycast", max_depth=-1), 4, seed=5, device=device)
        wh = render(_fog_scene(_fog(0.25), inside, "whitted", max_depth=-1), 4, seed=5, device=device)
        np.testing.assert_array_equal(rc[0], wh[0])
    # and max_depth 1 (emitters and medium emission only) differs
    wh1 = render(_fog_scene(_fog(0.25), True, "whitted", max_depth=1), 4, seed=5, device=device)
    assert not np.array_equal(rc[0], wh1[0])


# ---------------------------------------------------------------- Whitted along delta chains
def _glass_scene(medium, kind, width=24):
    """A glass sphere (eta 1.5) holding `medium` in front of three emitting panels (black, so every
    light path is a delta chain: Whitted and volpath estimate the same image at any depth)."""
    root = hg.Node("root")
    glass = hg.Material("glass", type="bsdf", components=[hg.Component("dielectric", params={"eta": 1.5})])
    root.add_child(hg.Node("sphere", kernel=SphereKernel(radius=0.6), material=glass, interior=medium))
    for i, (x, le) in enumerate([(-1.0, (0.9, 0.3, 0.2)), (0.0, (0.2, 0.7, 0.3)), (1.0, (0.2, 0.3, 0.9))]):
        root.add_child(hg.Node(f"panel{i}", kernel=shapes.rectangle(), transform=_tr(x, 0, -2, s=(0.5, 2, 1)),
                               material=hg.Material(f"black{i}", reflectance=0.0), emitter=hg.AreaEmitter(radiance=le)))
    cam = hg.Camera.look_at([0, 0.3, 4], [0, 0, 0], [0, 1, 0], fov=25, width=width, height=width)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type=kind, max_depth=-1))


def _glass_medium(scale=1.0):
    return Medium("homogeneous", sigma_t=tuple(SIGMA * scale), albedo=0.0, emission=(0.15, 0.3, 0.45))


def test_whitted_is_volpath_through_glass_holding_a_medium(device):
    # Refraction into the sphere's interior medium (the dielectric is its boundary), absorption and
    # emission along every segment of the chain, total internal reflection, out again to the panels.
    make = lambda scale=1.0, kind="whitted": _glass_scene(_glass_medium(scale), kind)
    vp = _finite(render(make(kind="volpath"), 12288, seed=31, device=device))
    wh = _finite(render(make(), 12288, seed=32, device=device))
    bad = _finite(render(make(1.02), 12288, seed=32, device=device))  # negative control: sigma_t 2% higher
    assert_same_and_rejects(vp, wh, bad, _covered(make, "sphere", device))


def _mirror_scene(albedo, kind, unfolded, width=24):
    """A fog ball lit by a point light, seen only in a mirror (z = 0); `unfolded`: the same world
    mirrored through z = 0 with the mirror taken away (what the camera sees in the mirror)."""
    f = -1.0 if unfolded else 1.0
    root = hg.Node("root")
    if not unfolded:
        root.add_child(hg.Node("mirror", kernel=shapes.rectangle(), transform=_tr(s=(20, 20, 1)),
                               material=hg.Material("mirror", type="bsdf", components=[hg.Component("mirror")])))
    fog = Medium("homogeneous", sigma_t=tuple(SIGMA), albedo=albedo, phase=Phase("henyey_greenstein", g=0.3))
    root.add_child(hg.Node("fog", kernel=SphereKernel(center=(2.0, 0.0, 2.0 * f), radius=0.7), material=NULL,
                           interior=fog))
    root.add_child(hg.Node("point", kernel=hg.PointLightKernel(5.0), transform=_tr(1.0, 1.5, 3.0 * f)))
    cam = hg.Camera.look_at([-2, 0, 2], [0, 0, 0], [0, 1, 0], fov=30, width=width, height=width)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type=kind, max_depth=-1 if kind == "whitted" else 2))


def test_whitted_single_scattering_seen_in_a_mirror(device):
    # After a mirror, Whitted's next segment is raycast's primary ray in the mirrored world.
    alb = np.array([0.9, 0.7, 0.5])
    wh = _finite(render(_mirror_scene(tuple(alb), "whitted", False), 4096, seed=41, device=device))
    rc = _finite(render(_mirror_scene(tuple(alb), "raycast", True), 4096, seed=42, device=device))
    assert wh[0].max() > 0.05  # the fog is in view
    bad = _finite(render(_mirror_scene(tuple(0.98 * alb), "raycast", True), 4096, seed=42, device=device))
    mask = _covered(lambda: _mirror_scene(tuple(alb), "raycast", True), "fog", device)
    assert_same_and_rejects(wh, rc, bad, mask)  # negative control: albedo 2% lower


# ---------------------------------------------------------------- AOVs see through null boundaries
def test_raycast_aovs_describe_the_first_non_null_surface(device):
    # A fog ball in front of the floor: depth, normal and albedo are the floor's, as without the ball.
    def aovs(with_fog):
        sc = _fog_scene(_fog(3.0), False, "raycast")
        if not with_fog:
            sc.remove_node("fog")
        s = hg.Session(sc, seed=7, device=device)
        s.render_pass(16)
        return s.aovs()
    a, b = aovs(True), aovs(False)
    for k in ("depth", "normal", "albedo"):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-5)
    # control: a ball that is a surface (not null) is seen in the depth AOV
    sc = _fog_scene(_fog(3.0), False, "raycast")
    sc.find("fog").material = hg.Material("opaque", reflectance=0.5)
    s = hg.Session(sc, seed=7, device=device)
    s.render_pass(16)
    assert np.abs(s.aovs()["depth"] - b["depth"]).max() > 0.1
