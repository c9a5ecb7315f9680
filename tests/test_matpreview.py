"""Mitsuba's material-preview scene (issues #3 and #4): tests/data/mitsuba/matpreview/matpreview.xml as it
is, with the stand-in meshes and environment map of tests/matpreview_standin.py, rendered small.

- with each material type on the preview object: finite, non-negative and within the light's range;
- as a white furnace (a constant environment of radiance 1, the object made of the material, the rest
  white Lambert): the image is 1 for the lossless materials and at most 1 for the others (energy
  conservation over whole light paths, with the scene's unbounded depth and Russian roulette);
- with the file's own material (plastic, int_ior 1.9) against a Mitsuba 3 render of the same stand-in
  scene with the rfilter set to box (scripts/make_matpreview_reference.py), within the noise."""
import json
import warnings

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.errors import SceneWarning

from matpreview_standin import envmap, write_standin
from test_render import REF, assert_matches_reference

ETA, K = [0.2, 0.92, 1.1], [3.9, 2.45, 2.14]
# name -> (components, lossless: the furnace image is exactly 1)
MATERIALS = {
    "lambert": ([{"type": "lambert", "weight": 1.0}], True),
    "oren_nayar": ([{"type": "oren_nayar", "weight": 0.8, "sigma": 30}], False),
    "ward": ([{"type": "ward", "weight": 0.5, "alpha_x": 0.3, "alpha_y": 0.1}, {"type": "lambert", "weight": 0.4}],
             False),
    "blinn": ([{"type": "blinn", "weight": 0.5, "exponent": 60}, {"type": "lambert", "weight": 0.5}], False),
    "rough_conductor": ([{"type": "rough_conductor", "eta": ETA, "k": K, "alpha_x": 0.2}], False),
    "rough_conductor_beckmann": ([{"type": "rough_conductor", "eta": ETA, "k": K, "alpha_x": 0.3, "alpha_y": 0.1,
                                   "distribution": "beckmann"}], False),
    "rough_dielectric": ([{"type": "rough_dielectric", "eta": 1.5, "alpha_x": 0.15}], False),
    "rough_dielectric_beckmann": ([{"type": "rough_dielectric", "eta": 1.33, "alpha_x": 0.2,
                                    "distribution": "beckmann"}], False),
    "mirror": ([{"type": "mirror"}], True),
    "dielectric": ([{"type": "dielectric", "eta": 1.5}], True),
    "conductor": ([{"type": "conductor", "eta": ETA, "k": K}], False),
    "plastic": ([{"type": "plastic", "diffuse_reflectance": [0.94, 0.271, 0.361], "eta": 1.9}], False),
    "rough_plastic": ([{"type": "rough_plastic", "diffuse_reflectance": [0.2, 0.6, 0.3], "alpha": 0.2,
                        "nonlinear": True}], False),
    "rough_plastic_beckmann": ([{"type": "rough_plastic", "alpha": 0.3, "distribution": "beckmann"}], False),
    "thin_dielectric": ([{"type": "thin_dielectric", "eta": 1.5}], True),
}
W, H = 64, 48


def _scene(tmp_path, box=False, face_normals=False):
    p = write_standin(tmp_path, box=box, face_normals=face_normals)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)  # the gaussian rfilter (box=False)
        return hg.load_file(p, params={"width": W, "height": H})


def _material(name):
    comps, _ = MATERIALS[name]
    return hg.Material(name, type="bsdf", components=comps)


@pytest.mark.parametrize("name", list(MATERIALS))
def test_matpreview_renders_with_each_material(tmp_path, name, device):
    scene = _scene(tmp_path)
    scene.set_material("shape-matpreview-exterior", _material(name))
    img = hg.render(scene, spp=8, seed=3, device=device)
    assert img.shape == (H, W, 3) and np.all(np.isfinite(img)) and np.all(img >= 0)
    # The object fills the image centre; no material can make it brighter on average than the
    # brightest light it reflects (the sun patch, times the file's scale 3), and it is not black.
    centre = img[H // 4: 3 * H // 4, W // 3: 2 * W // 3]
    assert 0.02 < centre.mean() < 3 * envmap().max(), centre.mean()


@pytest.mark.parametrize("name", list(MATERIALS))
def test_matpreview_white_furnace(tmp_path, name, device):
    # flat shading: with interpolated normals a mirror's reflection can point into the surface and
    # be lost there (in Mitsuba too), so only true normals make the lossless furnace exact
    scene = _scene(tmp_path, face_normals=True)
    env = [n for n in scene.root.children if isinstance(n.kernel, hg.EnvmapKernel)][0]
    scene.remove_node(env)
    scene.add_node(hg.Node("sky", hg.ConstantLightKernel((1.0, 1.0, 1.0))))
    # The object of the material; the plane and the interior (inside the object) white Lambert, lossless
    # too. (A dielectric plane would be an open interface and an interior of the same glass a nested
    # one: both break the eta^2 bookkeeping of refraction, in any renderer.)
    white = hg.Material("white", reflectance=1.0)
    scene.set_material("shape-plane", white)
    scene.set_material("shape-matpreview-interior", white)
    scene.set_material("shape-matpreview-exterior", _material(name))
    s = hg.Session(scene, seed=11, device=device)
    s.render_pass(16)
    img, var = s.image().astype(np.float64), s.variance()
    assert np.all(np.isfinite(img))
    mean, se = img.mean(), np.sqrt(var.sum()) / img.size
    if MATERIALS[name][1]:
        assert abs(mean - 1.0) < 5 * se + 1e-4, (mean, se)
    else:
        assert mean < 1.0 + 5 * se and mean > 0.2, (mean, se)


def test_matpreview_plastic_matches_mitsuba(tmp_path, device):
    meta = json.loads(str(np.load(REF / "matpreview_plastic.npz")["metadata"]))
    assert (meta["width"], meta["height"], meta["rfilter"], meta["max_depth"]) == (W, H, "box", -1)
    scene = _scene(tmp_path, box=True)
    assert scene.find("shape-matpreview-exterior").material.components[0].type == "plastic"  # the file's own
    s = hg.Session(scene, seed=5, device=device)
    spp = 512
    s.render_pass(spp)
    assert_matches_reference(s.image(), s.variance(), "matpreview_plastic.npz", spp, block=8)
