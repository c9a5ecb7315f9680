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

# Per scene: samples per pixel of our render (the references have 4096), and the pixels whose summed z is
# tested: those that see the medium, and for the spot light the medium's shadow on the floor too.
SPP = {"spot_absorb": 1024, "mitsuba_grid": 2048, "glass_box_env": 512, "nested": 1024}
MASKS = {"spot_absorb": lambda sc: node_mask(sc.camera, sc.find("slab"))
         | shadow_mask(sc.camera, sc.find("slab"), (0.5, 3.2, 0.6)),  # spot_absorb.xml's spot position
         "mitsuba_grid": lambda sc: node_mask(sc.camera, sc.find("box")),
         "glass_box_env": lambda sc: node_mask(sc.camera, sc.find("glass")),
         "nested": lambda sc: node_mask(sc.camera, sc.find("ball"))}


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
    s = hg.Session(sc, seed=seed, device=device)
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
