"""volpath against Mitsuba 3.9.1 volpath on the rest of issue #17's list of media images, and emissive media
against exact references (Mitsuba 3.9.1 has no medium emission: its homogeneous and heterogeneous media take
no `radiance`, so those are compared with the radiative transfer equation's own solutions instead).

Mitsuba scenes (tests/data/mitsuba/media/, references tests/data/references/media_<name>.npz by
scripts/make_media_references.py): an absorbing-only medium under a spot light (spot_absorb), Mitsuba's own
heterogeneous grids sigmat.vol + albedo.vol (mitsuba_grid), a scattering medium in a dielectric box under an
environment map (glass_box_env), and nested media: a medium sphere inside a medium-filled box, the inner
boundary's exterior the outer medium (nested). The cases already covered by tests/test_volpath.py: a
homogeneous medium behind a null boundary and a camera in fog around an HG medium in a dielectric sphere.

Each comparison: test_render's three whole-image checks (squared error against the noise, block z-test,
channel means) and the z of the summed pixels that see the medium (|z| < 4); its negative control (a medium
2% off, or the wrong nesting) is rejected by the same summed z (> 5) or the whole-image checks."""
import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from hybridgi.scene.analytic.sphere import SphereKernel
from hybridgi.scene.media import Medium
from hybridgi.scene.phases import Phase

from media_compare import masked_z, node_mask, render_xml, shadow_mask
from test_render import assert_matches_reference, compare_to_reference
from conftest import iid

# Per scene: samples per pixel of our render (the references: 4096, 8192 for mitsuba_grid and glass_box_env,
# whose controls need the most), and the pixels whose summed z is tested: those that see the medium, and for the
# spot light the medium's shadow on the floor too.
SPP = {"spot_absorb": 1024, "mitsuba_grid": 4096, "glass_box_env": 1024, "nested": 1024, "nullbox_room": 1024}
MASKS = {"spot_absorb": lambda sc: node_mask(sc.camera, sc.find("slab"))
         | shadow_mask(sc.camera, sc.find("slab"), (0.5, 3.2, 0.6)),  # spot_absorb.xml's spot position
         "mitsuba_grid": lambda sc: node_mask(sc.camera, sc.find("box")),
         "glass_box_env": lambda sc: node_mask(sc.camera, sc.find("glass")),
         "nested": lambda sc: node_mask(sc.camera, sc.find("ball")),
         "nullbox_room": lambda sc: node_mask(sc.camera, sc.find("smoke-box"))}


def _render(name, device, params=None, edit=None):
    return render_xml(name, device, SPP[name], params=params, edit=edit)


def _check(name, img, var, sc):
    ref = f"media_{name}.npz"
    assert_matches_reference(img, var, ref, SPP[name])
    z = masked_z(img, var, ref, SPP[name], MASKS[name](sc))
    assert np.all(np.abs(z) < 4), z


def _rejected(name, img, var, sc):
    """The negative controls' verdict: the medium's summed z, or the whole-image test, sees the error."""
    ref = f"media_{name}.npz"
    z = masked_z(img, var, ref, SPP[name], MASKS[name](sc))
    _, ratio, zb, p_min = compare_to_reference(img, var, ref, SPP[name])
    assert np.abs(z).max() > 5 or ratio > 1.15 or p_min < 0.01 / zb.size, (z, ratio, p_min)


def _scaled_albedo(node, f):
    """An edit: the node's interior medium with its albedo (constant or grid) times f."""
    def edit(sc):
        n = sc.find(node)
        m, p = n.interior, n.interior.params
        if m.type == "homogeneous":
            new = Medium("homogeneous", phase=m.phase, sigma_t=p["sigma_t"], albedo=tuple(np.asarray(p["albedo"]) * f),
                         scale=p["scale"])
        else:
            albedo = p["albedo"] if p["albedo_grid"] is None else p["albedo_grid"]
            new = Medium("heterogeneous", phase=m.phase, density=p["density"], sigma_t=p["sigma_t"], scale=p["scale"],
                         to_world=p["to_world"], albedo=np.asarray(albedo) * f)
        sc.set_media(n, interior=new, exterior=n.exterior)
    return edit


# ---------------------------------------------------------------- an absorbing-only medium under a spot light
def test_absorbing_medium_under_a_spot_light_matches_mitsuba(device):
    # The floor's coloured shadow is the shadow rays' transmittance (closed form in a homogeneous medium),
    # the box itself free flight with spectral MIS (absorption ends the path).
    _check("spot_absorb", *_render("spot_absorb", device))


@pytest.mark.parametrize("scale", [2 * 1.02, 2 * 0.98])
def test_spot_absorb_comparison_rejects_a_wrong_extinction(scale, device):
    _rejected("spot_absorb", *_render("spot_absorb", device, params={"sigma_scale": repr(scale)}))


# ---------------------------------------------------------------- Mitsuba's sigmat.vol and albedo.vol
def test_mitsuba_grids_match_mitsuba(device):
    # 16^3 sigma_t (0..5) and RGB albedo grids in a null-bounded cube: delta tracking against the majorant
    # bricks, ratio tracking on shadow rays, HG phase, three kinds of light.
    _check("mitsuba_grid", *_render("mitsuba_grid", device))


def test_mitsuba_grid_comparison_rejects_a_wrong_albedo(device):
    # the albedo grid 2% darker (a 2% sigma_t change moves this dense, bright smoke by only about 2-4 sigma
    # at this sample count: multiple scattering hides it)
    _rejected("mitsuba_grid", *_render("mitsuba_grid", device, edit=_scaled_albedo("box", 0.98)))


# ---------------------------------------------------------------- a medium in a dielectric box, environment map
def test_medium_in_a_dielectric_box_under_an_envmap_matches_mitsuba(device):
    # Refraction into and out of the box, total internal reflection, the medium's multiple scattering; the
    # environment map is the only light and reaches the medium only by phase sampling.
    _check("glass_box_env", *_render("glass_box_env", device))


@pytest.mark.parametrize("f", [0.98, 1.02])
def test_glass_box_comparison_rejects_a_wrong_albedo(f, device):
    _rejected("glass_box_env", *_render("glass_box_env", device, edit=_scaled_albedo("glass", f)))


# ---------------------------------------------------------------- a medium in a null cube in a closed room
def test_medium_in_a_room_matches_mitsuba_without_medium_nee(device):
    # Multiple scattering between the medium and the walls, NEE from medium vertices through the null cube
    # to the light above it. Mitsuba's own NEE from medium vertices is 5-24% dark in this scene while
    # hybridgi's volpath and BDPT agree within 1%, so the reference samples medium vertices' light by
    # phase sampling only (sample_emitters false; nullbox_room.xml's comment).
    _check("nullbox_room", *_render("nullbox_room", device))


def test_nullbox_room_comparison_rejects_a_wrong_albedo(device):
    # 5%, as for `nested`: in this multiply scattering medium 2% moves the summed z by only about 3 at these
    # sample counts (measured -3.0 at 1024 spp, -3.4 at 4096: the 8192-spp reference's noise dominates)
    _rejected("nullbox_room", *_render("nullbox_room", device, edit=_scaled_albedo("smoke-box", 0.95)))


# ---------------------------------------------------------------- nested media
def test_nested_media_match_mitsuba(device):
    # A null sphere of dense HG medium inside a null box of haze (the sphere's exterior): rays and shadow
    # rays cross haze, core, haze; the last boundary crossed gives the medium (no stack needed).
    _check("nested", *_render("nested", device))


def _inner_exterior_vacuum(sc):
    b = sc.find("ball")
    sc.set_media(b, interior=b.interior, exterior=None)


@pytest.mark.parametrize("edit", [_scaled_albedo("ball", 0.95), _inner_exterior_vacuum],
                         ids=["core_albedo_0.95", "exterior_vacuum"])
def test_nested_comparison_rejects_wrong_media(edit, device):
    # the sphere's exterior vacuum (rays leaving it would skip the haze), or the inner medium's albedo 5% low:
    # at 1024 spp a 2% albedo error moves the sphere's summed z by only 3-5 sigma here, and a 2% sigma_t error
    # by less than 1 (more extinction both dims what is seen through the core and adds in-scattering)
    _rejected("nested", *_render("nested", device, edit=edit))


# ---------------------------------------------------------------- emissive media (exact references)
LE = np.array([1.5, 1.0, 0.5])


def _emissive_ball(kind, emission, env=LE, camera_inside=False, width=16):
    """A unit sphere (null boundary) of scattering, absorbing, emitting medium (albedo 0.6, HG g = 0.5,
    chromatic sigma_t) under a constant environment."""
    ph = Phase("henyey_greenstein", g=0.5)
    if kind == "homogeneous":
        m = Medium("homogeneous", sigma_t=(1.0, 2.0, 4.0), albedo=0.6, emission=tuple(emission), phase=ph)
    else:  # a random density grid: null collisions gather the emission too (pbrt-v4 §14.2.2)
        dens = np.random.default_rng(3).random((12, 12, 12)).astype(np.float32) ** 2
        to_world = np.diag([2.0, 2.0, 2.0, 1.0])
        to_world[:3, 3] = -1.0
        m = Medium("heterogeneous", density=dens, sigma_t=(6.0, 12.0, 24.0), albedo=0.6, emission=tuple(emission),
                   to_world=to_world, phase=ph)
    root = hg.Node("root")
    root.add_child(hg.Node("ball", kernel=SphereKernel(), material=hg.Material("null", type="bsdf", components=[
        {"type": "null"}]), interior=m))
    root.add_child(hg.Node("env", kernel=hg.ConstantLightKernel(tuple(env))))
    if camera_inside:
        cam = hg.Camera.look_at([0.1, 0.2, 0.3], [1, 0.2, -0.5], [0, 1, 0], fov=70, width=width, height=width,
                                medium=m)
    else:
        cam = hg.Camera.look_at([0, 0, 3], [0, 0, 0], [0, 1, 0], fov=40, width=width, height=width)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type="volpath", max_depth=-1))


def _pixel_z(sc, device, spp=128, seed=11):
    s = hg.Session(iid(sc), seed=seed, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(spp)
    img, var = s.image().astype(np.float64), s.variance().astype(np.float64)
    return (img - LE) / np.sqrt(var + 1e-12), img, var


@pytest.mark.parametrize("kind", ["homogeneous", "heterogeneous"])
@pytest.mark.parametrize("inside", [False, True], ids=["outside", "camera_in_medium"])
def test_emissive_scattering_medium_in_equilibrium(kind, inside, device):
    # The RTE dL/ds = -sigma_t L + sigma_a Le + sigma_s int p L has the solution L = Le everywhere when the
    # boundary radiance is Le too: an emitting medium of any extinction, albedo and phase function under an
    # environment of radiance Le is invisible. Emission at absorption and at (null) collisions, scattering
    # and the environment through NEE must all balance.
    sc = _emissive_ball(kind, LE, camera_inside=inside)
    z, img, var = _pixel_z(sc, device)
    noisy = (var > 0).any(axis=-1)  # the pixels that see some medium; the others see the environment exactly
    assert np.all(img[~noisy] == LE)
    assert noisy.sum() > 0.3 * noisy.size
    zs = z[noisy]
    # 4x4-pixel block sums (near-Gaussian where single pixels have heavy tails), Bonferroni over the blocks
    blk = lambda x: x.reshape(4, 4, 4, 4, 3).sum(axis=(1, 3))
    zb = blk(img - LE) / np.sqrt(blk(var) + 1e-12)
    assert (2 * stats.norm.sf(np.abs(zb))).min() > 0.01 / zb.size, np.abs(zb).max()
    assert np.all(np.abs(zs.sum(axis=0) / np.sqrt(len(zs))) < 4)
    # negative control: 2% less emission darkens the medium
    zw, _, _ = _pixel_z(_emissive_ball(kind, LE * 0.98, camera_inside=inside), device)
    assert np.abs(zw[noisy].sum(axis=0) / np.sqrt(len(zs))).max() > 5


def _marched_emission(cam, dens, sigma, le, sub=8, steps=512):
    """float64 reference: pixel means (box filter, sub x sub points per pixel) of the radiance of a purely
    absorbing grid medium filling [-1, 1]^3 with an emission grid, L = int sigma(x) Le(x) T(0, x) dt, by
    `steps` midpoint steps per ray (each step's T factor exact for its midpoint sigma). Grids as hybridgi's
    (and Mitsuba's gridvolume): cell-centred, trilinear, clamped at the faces, zero outside the box."""
    from scipy import ndimage
    from hybridgi.render import camera_tangents
    tx, ty = camera_tangents(cam)
    w, h = cam.width, cam.height
    u = (np.arange(w * sub) + 0.5) / (w * sub) * 2 - 1
    v = (np.arange(h * sub) + 0.5) / (h * sub) * 2 - 1
    m = cam.to_world
    x, y = np.meshgrid(-u * tx, -v * ty)
    d = x[..., None] * m[:3, 0] + y[..., None] * m[:3, 1] + m[:3, 2]
    d = (d / np.linalg.norm(d, axis=-1, keepdims=True)).reshape(-1, 3)
    o = m[:3, 3]
    with np.errstate(divide="ignore"):
        t0, t1 = (-1 - o) / d, (1 - o) / d
    tn = np.maximum(np.minimum(t0, t1).max(-1), 0.0)
    tf = np.maximum(np.maximum(t0, t1).min(-1), tn)
    n = dens.shape[0]
    L, T = np.zeros((len(d), 3)), np.ones((len(d), 3))
    dt = (tf - tn) / steps
    for k in range(steps):
        p = o + (tn + (k + 0.5) * dt)[:, None] * d
        idx = ((p + 1) / 2 * n - 0.5)[:, ::-1].T  # (z, y, x) voxel coordinates
        rho = ndimage.map_coordinates(dens, idx, order=1, mode="nearest")
        e = np.stack([ndimage.map_coordinates(le[..., c], idx, order=1, mode="nearest") for c in range(3)], -1)
        st = rho[:, None] * sigma
        a = 1 - np.exp(-st * dt[:, None])
        L += T * a * e
        T *= 1 - a
    return L.reshape(h, sub, w, sub, 3).mean(axis=(1, 3))


def test_emission_grid_matches_a_marched_reference(device):
    # An absorbing-only heterogeneous medium with an RGB emission grid (Le(x), not a constant): every camera
    # ray's radiance is the emission gathered along it, attenuated by the grid's transmittance.
    rng = np.random.default_rng(8)
    dens = (rng.random((8, 8, 8)) ** 2).astype(np.float32)
    le = rng.uniform(0.0, 2.0, (8, 8, 8, 3)).astype(np.float32)
    sigma = np.array([1.0, 2.0, 4.0])
    to_world = np.diag([2.0, 2.0, 2.0, 1.0])
    to_world[:3, 3] = -1.0
    med = Medium("heterogeneous", density=dens, sigma_t=tuple(sigma), albedo=0.0, emission=le, to_world=to_world)
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=SphereKernel(radius=2.0), material=hg.Material(
        "null", type="bsdf", components=[{"type": "null"}]), interior=med))  # a sphere around the grid's box
    cam = hg.Camera.look_at([0.3, 0.2, 4], [0, 0, 0], [0, 1, 0], fov=32, width=16, height=16)
    sc = hg.Scene(root, camera=cam, integrator=hg.Integrator(type="volpath", max_depth=-1))
    s = hg.Session(iid(sc), seed=13, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(256)
    img, var = s.image().astype(np.float64), s.variance().astype(np.float64)
    ref = _marched_emission(cam, dens.astype(np.float64), sigma, le.astype(np.float64))
    lit = (var > 0).all(axis=-1)
    assert lit.sum() > 0.5 * lit.size

    def zsum(r):
        return ((img - r)[lit] / np.sqrt(var[lit])).sum(axis=0) / np.sqrt(lit.sum())

    z = (img - ref)[lit] / np.sqrt(var[lit])
    assert np.abs(z).max() < 5.5, np.abs(z).max()
    assert np.all(np.abs(zsum(ref)) < 4), zsum(ref)
    # negative control: the reference of 2% more emission (L is linear in Le)
    assert np.abs(zsum(1.02 * ref)).max() > 5, zsum(1.02 * ref)
