"""BDPT with participating media (issue #17, "BDPT with media"; integrators/bdpt.h, docs/media.md "BDPT").

BDPT and the volumetric path tracer are independent estimators of the same image: light subpaths
with medium vertices, connections weighted by transmittance, phase functions at medium vertices,
spectral MIS. For each media configuration the two must agree by per-block z-tests
(test_integrators.assert_same_image), and the same test must reject volpath's image of a slightly
wrong scene (the negative control: extinction or albedo a few percent off). No image may hold a NaN
or an infinity."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi.scene.analytic.sphere import SphereKernel
from hybridgi.scene.media import Medium
from hybridgi.scene.phases import Phase
from hybridgi.scene import shapes

from test_integrators import assert_same_image, render
from conftest import iid

NULL = hg.Material("boundary", type="bsdf", components=[{"type": "null"}])
GLASS = hg.Material("glass", type="bsdf", components=[{"type": "dielectric", "eta": 1.5}])
RES = 16
MAX_DEPTH = 5


def _box(res=RES):
    sc = hg.cornell_box()
    sc.camera.width = sc.camera.height = res
    sc.integrator.max_depth = MAX_DEPTH
    return sc


def _place(center, scale):
    m = np.diag([scale, scale, scale, 1.0])
    m[:3, 3] = center
    return m


def _fog(sigma_t=1.0, albedo=0.8, g=0.3, **kw):
    return Medium("homogeneous", sigma_t=sigma_t, albedo=albedo, phase=Phase("henyey_greenstein", g=g), **kw)


# ---- the scenes: each builder takes a factor k that scales the quantity its negative control changes
def fog_box(k=1.0):
    """The Cornell box's lower part (y < 0.42, the light 0.57 above it) filled with homogeneous fog
    behind a null cube, its top face 0.57 below the light (the grazing shadow rays past a null face
    right under the light are the slab tests' case, below)."""
    sc = _box()
    m = np.diag([0.98, 0.7, 0.98, 1.0])
    m[1, 3] = -0.28
    sc.root.add_child(hg.Node("fog", kernel=shapes.cube(), transform=m, material=NULL,
                              interior=_fog(sigma_t=1.0, albedo=0.85 * k)))
    return sc


def null_sphere(k=1.0):
    """A dense grey HG medium in a null-bounded sphere on the floor."""
    sc = _box()
    sc.root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=_place([0.0, -0.5, 0.2], 0.45), material=NULL,
                              interior=_fog(sigma_t=3.0, albedo=0.9 * k, g=0.5)))
    return sc


def glass_sphere(k=1.0):
    """A scattering medium inside a dielectric sphere (the medium switched by refraction)."""
    sc = _box()
    sc.root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=_place([0.0, -0.5, 0.2], 0.45), material=GLASS,
                              interior=_fog(sigma_t=2.0 * k, albedo=0.6, g=0.3)))
    return sc


def grid_medium(k=1.0):
    """A random 8^3 density grid (delta tracking with null collisions, ratio-tracked connections)."""
    sc = _box()
    dens = np.random.default_rng(3).random((8, 8, 8)).astype(np.float32) ** 2
    to_world = _place([-0.7, -0.7, -0.7], 1.4)
    sc.root.add_child(hg.Node("smoke", kernel=shapes.cube(), transform=_place([0.0, 0.0, 0.0], 0.7), material=NULL,
                              interior=Medium("heterogeneous", density=dens, sigma_t=4.0, albedo=0.9 * k,
                                              to_world=to_world, phase=Phase("henyey_greenstein", g=0.4))))
    return sc


def camera_in_fog(k=1.0):
    """Fog everywhere (the camera's medium; walls without interfaces): light and eye subpaths in it."""
    sc = _box()
    sc.camera.medium = _fog(sigma_t=0.25 * k, albedo=0.9, g=0.0)
    return sc


def emissive_medium(k=1.0):
    """A scattering, emitting sphere in the lit box: emission reaches the image through s = 0 only."""
    sc = _box()
    sc.root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=_place([0.0, -0.3, 0.0], 0.5), material=NULL,
                              interior=_fog(sigma_t=2.0, albedo=0.5, g=0.0, emission=(1.5 * k, 0.8 * k, 0.3 * k))))
    return sc


def chromatic_medium(k=1.0):
    """RGB extinction (1, 2, 4) and albedo: the hero channel's spectral MIS."""
    sc = _box()
    sc.root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=_place([0.0, -0.4, 0.1], 0.55), material=NULL,
                              interior=_fog(sigma_t=(1.0, 2.0, 4.0), albedo=tuple(np.array([0.9, 0.7, 0.95]) * k),
                                            g=0.5)))
    return sc


# name: (builder, volpath spp, bdpt spp, wrong factor of the negative control)
CASES = {
    "fog_box": (fog_box, 512, 256, 0.85),
    "null_sphere": (null_sphere, 512, 256, 0.9),
    "glass_sphere": (glass_sphere, 512, 256, 0.8),
    "grid_medium": (grid_medium, 512, 256, 0.9),
    "camera_in_fog": (camera_in_fog, 1024, 512, 0.9),
    "emissive_medium": (emissive_medium, 512, 256, 0.9),
    "chromatic_medium": (chromatic_medium, 512, 256, 0.85),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bdpt_agrees_with_volpath_on_media(name, device):
    make, vp_spp, bd_spp, wrong = CASES[name]
    vp = render(make(), vp_spp, seed=11, device=device, type="volpath")
    bd = render(make(), bd_spp, seed=12, device=device, type="bdpt")
    for img, var in (vp, bd):
        assert np.isfinite(img).all() and np.isfinite(var).all()
    assert bd[0].mean() > 0
    assert_same_image(vp, bd)
    # negative control: volpath's image of the scene with its extinction or albedo a few percent off
    bad = render(make(wrong), vp_spp, seed=13, device=device, type="volpath")
    with pytest.raises(AssertionError):
        assert_same_image(bad, bd)


# ---- shadow rays through null boundaries aimed at their target
def _slab_box(dim=1.0):
    """The Cornell box (max_depth 2) with an empty null slab just below its light (y in [0.85, 0.95]):
    wall points near the ceiling reach the light by grazing shadow rays through the slab."""
    sc = _box(32)
    sc.integrator.type = "bdpt"
    sc.integrator.max_depth = 2
    m = np.diag([0.98, 0.05, 0.98, 1.0])
    m[1, 3] = 0.9
    sc.root.add_child(hg.Node("slab", kernel=shapes.cube(), transform=m, material=NULL))
    if dim != 1.0:
        light = sc.find("light")
        light.emitter = hg.AreaEmitter(radiance=tuple(dim * np.array(light.emitter.radiance)))
    return sc


def _strategy(sc, st, seed, device):
    s = hg.Session(iid(sc), seed=seed, device=device)  # the z-tests use Session.variance(): i.i.d. samples
    s.set_strategy(*st)
    s.render_pass(64)
    return s.image().astype(np.float64), s.variance().astype(np.float64)


def test_null_boundaries_do_not_block_grazing_shadow_rays(device):
    # Direct light alone by next-event estimation, s = 1 (shadow rays from the walls through the slab
    # to the light) and by light tracing, t = 1 (light paths through the slab, shadow rays to the
    # camera): the same image. A shadow ray that kept its direction past the slab's offset origin ended
    # 1.8e-4 higher, beyond the light's plane when grazing: about 12% of the s = 1 image went missing.
    s1 = _strategy(_slab_box(), (1, 2), 1, device)
    t1 = _strategy(_slab_box(), (2, 1), 2, device)
    assert_same_image(s1, t1)
    # negative control: light tracing of a 2% dimmer light
    with pytest.raises(AssertionError):
        assert_same_image(s1, _strategy(_slab_box(0.98), (2, 1), 2, device))


def test_volpath_next_event_estimation_passes_the_slab_like_light_tracing(device):
    # The same scene under volpath (NEE with MIS against BSDF sampling, max_depth 2) against BDPT's
    # light tracing alone: volpath's shadow rays are re-aimed past null boundaries too (volpath.h
    # shadow_transmittance), so the slab must not dim the direct light near the ceiling.
    sc = _slab_box()
    sc.integrator.type = "volpath"
    sc.integrator.hide_emitters = True  # light tracing (2, 1) has no paths that see the light itself
    s = hg.Session(iid(sc), seed=3, device=device)  # the z-tests use Session.variance(): i.i.d. samples
    s.render_pass(64)
    vp = s.image().astype(np.float64), s.variance().astype(np.float64)
    t1 = _strategy(_slab_box(), (2, 1), 2, device)
    assert_same_image(vp, t1)
    with pytest.raises(AssertionError):  # negative control: a 2% dimmer light
        assert_same_image(vp, _strategy(_slab_box(0.98), (2, 1), 2, device))
