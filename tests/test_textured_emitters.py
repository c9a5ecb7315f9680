"""Textured area emitters (Mitsuba 3's `area` with a textured `radiance`): radiance x texture(uv) at the
emitting point, on triangle meshes (lights/area.h: the vertex uvs interpolated at the sampled barycentrics)
and on analytic shapes (lights/shape_area.h: the kind's uv_at at the sampled point), looked up both where a
ray hits the emitter and where next-event estimation samples it (docs/lights.md).

- tests/data/mitsuba/emitters/textured_area.xml (an OBJ quad, a rectangle and a sphere emitting a bitmap)
  against Mitsuba 3's render of the same file (scripts/make_xml_references.py), with negative controls:
  the texture scaled by 0.98, and the texture replaced by its mean, must fail the comparison.
- MIS consistency without Mitsuba: the path tracer (NEE + BSDF-sampled hits, MIS) and BDPT's light
  tracing alone (emission sampling only: neither NEE nor the hit lookup) agree; an emitter 10% dimmer in
  one of them is caught.
- The loaders: glTF emissiveTexture x emissiveFactor, JSON radiance_texture (round trip)."""
import warnings
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.scene.analytic.sphere import SphereKernel

from integrator_scenes import quad, _rot, _scale, _tr
from test_integrators import assert_same_image, render, two_sample
from test_render import assert_matches_reference, compare_to_reference

XML = Path(__file__).parent / "data" / "mitsuba" / "emitters" / "textured_area.xml"
REF = "mitsuba_textured_emitters.npz"
SPP = 512


def _load():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every element of the file is supported exactly
        return hg.load_file(XML)


def _emitters(scene):
    return [n for n in scene.nodes() if n.emitter is not None]


def _session(scene, seed, device):
    s = hg.Session(scene, seed=seed, device=device)
    s.render_pass(SPP)
    return s.image(), s.variance()


def test_the_scene_has_textured_emitters_on_a_mesh_and_on_shapes():
    kinds = {type(n.kernel).__name__ for n in _emitters(_load())}
    assert kinds == {"MeshKernel", "RectangleKernel", "SphereKernel"}
    assert all(n.emitter.texture is not None and n.emitter.radiance == (1.0, 1.0, 1.0) for n in _emitters(_load()))


def test_textured_emitters_match_mitsuba(device):
    img, var = _session(_load(), 71, device)
    assert_matches_reference(img, var, REF, SPP)


def _rejected(img, var):
    ref_mean, ratio, z, p_min = compare_to_reference(img, var, REF, SPP)
    mean_off = np.abs(img.mean(axis=(0, 1)) / ref_mean.mean(axis=(0, 1)) - 1).max()
    return ratio > 1.15 or p_min < 0.01 / z.size or mean_off > 0.01, (ratio, float(np.abs(z).max()), mean_off)


def test_a_texture_scaled_by_098_fails_the_comparison(device):
    scene = _load()
    for n in _emitters(scene):
        n.emitter = hg.AreaEmitter(radiance=(0.98, 0.98, 0.98), texture=n.emitter.texture)
    ok, info = _rejected(*_session(scene, 72, device))
    assert ok, info


def test_the_texture_replaced_by_its_mean_fails_the_comparison(device):
    # The lookup at the surface point matters, not only the texture's mean.
    scene = _load()
    for n in _emitters(scene):
        t = n.emitter.texture
        mean = t.texels[..., :3].reshape(-1, 3).mean(axis=0) * np.asarray(t.scale)
        n.emitter = hg.AreaEmitter(radiance=tuple(float(x) for x in mean))
    ok, info = _rejected(*_session(scene, 73, device))
    assert ok, info


# ---------------------------------------------------------------- MIS consistency, no Mitsuba
def _pattern():
    rng = np.random.default_rng(5)
    return hg.Texture(rng.uniform(0.05, 1.0, (4, 6, 3)).astype(np.float32), filter="nearest", name="pattern")


def lamp_scene(scale=1.0):
    """A floor lit by a textured mesh quad and a textured sphere, both seen by the camera."""
    tex = _pattern()
    root = hg.Node("root")
    root.add_child(quad("floor", _rot("x", -90) @ _scale(3), hg.Material("floor", reflectance=0.6)))
    black = hg.Material("lamp", reflectance=0.0)
    panel = quad("panel", _tr(-0.4, 0.7, -0.6) @ _scale(0.6), black)
    panel.emitter = hg.AreaEmitter(radiance=(4.0 * scale, 3.5 * scale, 3.0 * scale), texture=tex)
    root.add_child(panel)
    root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=_tr(0.5, 0.65, 0.2) @ _scale(0.3), material=black,
                           emitter=hg.AreaEmitter(radiance=(3.0, 3.0, 3.0), texture=tex)))
    cam = hg.Camera.look_at([0, 1.2, 3.0], [0, 0.4, 0], [0, 1, 0], fov=45, width=24, height=24)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=3))


def test_light_sampling_and_hits_agree_on_textured_emitters(device):
    # The path tracer weighs NEE against BSDF-sampled hits (MIS); BDPT's light tracing (eye_length 1)
    # uses neither, only points sampled on the emitters and their lookup there. Same expected image.
    pt = render(lamp_scene(), 512, device=device, seed=1, type="path")
    lt = render(lamp_scene(), 1024, device=device, seed=2, type="bdpt", eye_length=1)
    assert_same_image(pt, lt)
    bd = render(lamp_scene(), 256, device=device, seed=3, type="bdpt")
    assert_same_image(pt, bd)


def test_the_consistency_check_sees_a_dimmer_emitter(device):
    pt = render(lamp_scene(), 512, device=device, seed=1, type="path")
    lt = render(lamp_scene(0.9), 1024, device=device, seed=2, type="bdpt", eye_length=1)
    assert np.abs(two_sample(pt, lt)).max() > 5


def test_power_selection_uses_the_textures_mean():
    # CPU only: reads the core's light powers. A textured emitter's power is that of its factor times
    # the texture's mean texel (the panel is a 1.2 x 1.2 one-sided quad: pi A sum(L)).
    s = hg.Session(lamp_scene(), device="cpu")
    mean = _pattern().texels[..., :3].reshape(-1, 3).mean(axis=0).astype(np.float64)
    want = np.pi * 1.2 * 1.2 * float(np.dot(mean, (4.0, 3.5, 3.0)))
    assert np.isclose(s.stats["light_power"][0], want, rtol=1e-5), (s.stats["light_power"], want)


# ---------------------------------------------------------------- loaders
def test_json_round_trip_keeps_the_radiance_texture(tmp_path):
    from hybridgi.loaders.json_writer import write_file
    scene = lamp_scene()
    write_file(scene, tmp_path / "s.json")
    back = hg.load_file(tmp_path / "s.json")
    e = back.find("panel").emitter
    assert e.texture is not None and e.radiance == (4.0, 3.5, 3.0)
    np.testing.assert_allclose(e.texture.texels, _pattern().texels, rtol=1e-6)


def test_json_unknown_radiance_texture_is_refused():
    d = {"kernels": {"q": {"type": "rectangle"}},
         "nodes": [{"name": "q", "kernel": "q", "emitter": {"type": "area", "radiance": [1, 1, 1],
                                                            "radiance_texture": "nope"}}]}
    with pytest.raises(hg.SceneError, match=r"radiance_texture.*unknown texture 'nope'"):
        hg.load_dict(d)
