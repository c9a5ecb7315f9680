"""Area emitters on shapes without area sampling (quadrics, SDFs, fractals, Bezier patches,
isosurfaces): their light is found only by rays that hit them. They get light-selection weight
0, so their light-sampling density is 0 and MIS gives every BSDF-sampled hit (and BDPT's s = 0
strategy) full weight. The same lamp as an analytic sphere (area/cone sampled, NEE) must give the
same image in expectation, with the path tracer and with BDPT, alone and next to a sampled light."""
import warnings

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.scene import shapes
from hybridgi.scene.analytic import sdf
from hybridgi.scene.analytic.quadric import EllipsoidKernel
from hybridgi.scene.analytic.sphere import SphereKernel

from integrator_scenes import quad, _rot, _scale, _tr
from test_integrators import assert_same_image, render, two_sample

R, C, LE = 0.35, (-0.35, 0.75, 0.25), (5.0, 4.0, 3.0)


def lamp_scene(lamp, with_point=False, light_selection="uniform", direct="one"):
    root = hg.Node("root")
    root.add_child(quad("floor", _rot("x", -90) @ _scale(3), hg.Material("floor", reflectance=0.6)))
    root.add_child(hg.Node("box", kernel=shapes.cube(), transform=_tr(0.35, 0.3, -0.1) @ _rot("y", 30) @ _scale(0.3),
                           material=hg.Material("box", reflectance=(0.7, 0.4, 0.2))))
    black = hg.Material("lamp", reflectance=0.0)
    e = hg.AreaEmitter(radiance=LE)
    if lamp == "sphere":  # the reference: analytic, sampled by its cone
        node = hg.Node("lamp", kernel=SphereKernel(), transform=_tr(*C) @ _scale(R), material=black, emitter=e)
    elif lamp == "sdf":
        node = hg.Node("lamp", kernel=hg.SdfKernel(sdf.sphere(R)), transform=_tr(*C), material=black, emitter=e)
    elif lamp == "ellipsoid":  # a quadric with equal radii
        node = hg.Node("lamp", kernel=EllipsoidKernel(C, (R, R, R)), material=black, emitter=e)
    root.add_child(node)
    if with_point:
        root.add_child(hg.Node("p", kernel=hg.PointLightKernel(3.0), transform=_tr(0.8, 1.6, 0.9)))
    cam = hg.Camera.look_at([0, 1.4, 3.0], [0, 0.3, 0], [0, 1, 0], fov=45, width=24, height=24)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=4, light_selection=light_selection,
                                                               direct=direct))


def quiet_render(scene, spp, **kw):  # kw: render()'s, device included
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hg.SceneWarning)
        return render(scene, spp, **kw)


@pytest.mark.parametrize("lamp", ["sdf", "ellipsoid"])
def test_hit_only_lamp_matches_the_sampled_sphere_lamp(lamp, device):
    ref = render(lamp_scene("sphere"), 512, device=device, seed=1, type="path")
    pt = quiet_render(lamp_scene(lamp), 2048, device=device, seed=2, type="path")
    assert_same_image(ref, pt)
    bd = quiet_render(lamp_scene(lamp), 512, device=device, seed=3, type="bdpt")
    assert_same_image(ref, bd)


@pytest.mark.parametrize("sel,direct", [("uniform", "one"), ("power", "one"), ("uniform", "all")])
def test_hit_only_lamp_next_to_a_sampled_light(sel, direct, device):
    ref = render(lamp_scene("sphere", True, sel, direct), 512, device=device, seed=4, type="path")
    img = quiet_render(lamp_scene("sdf", True, sel, direct), 2048, device=device, seed=5, type="path")
    assert_same_image(ref, img)
    if direct == "one":
        bd = quiet_render(lamp_scene("sdf", True, sel, direct), 512, device=device, seed=6, type="bdpt")
        assert_same_image(ref, bd)


def test_the_comparison_sees_a_missing_lamp(device):
    # The hit-only lamp must really contribute: one that emits 20% less is caught.
    ref = render(lamp_scene("sphere"), 512, device=device, seed=1, type="path")
    s = lamp_scene("sdf")
    s.find("lamp").emitter = hg.AreaEmitter(radiance=tuple(0.8 * np.array(LE)))
    img = quiet_render(s, 2048, device=device, seed=2, type="path")
    z = two_sample(ref, img)
    assert np.abs(z).max() > 5


def test_hit_only_lamps_warn_and_are_not_light_sampled(device):
    with pytest.warns(hg.SceneWarning, match="sdf has no area sampling"):
        hg.Session(lamp_scene("sdf", with_point=True, light_selection="power"), device=device).render_pass(1)
    # Ray casting lights the first hit by light sampling alone: the hit-only lamp lights nothing
    # (the floor stays black) but is seen itself; the sampled sphere lamp lights the floor.
    ref = render(lamp_scene("sphere"), 64, device=device, seed=7, type="raycast")[0]
    img = quiet_render(lamp_scene("sdf"), 64, device=device, seed=8, type="raycast")[0]
    floor = np.s_[-4:, :]
    assert ref[floor].min() > 0 and np.all(img[floor] == 0)
    assert img.max() == pytest.approx(max(LE), rel=1e-6)
