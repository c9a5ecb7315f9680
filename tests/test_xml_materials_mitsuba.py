"""Material comparisons with Mitsuba 3 through one XML file rendered by both renderers:
tests/data/mitsuba/materials/*.xml (mi.cornell_box() with specular, glossy, blended and
textured materials; plastics, textured rough plastics, Beckmann microfacets, a thin
dielectric, bump, normal and mask maps) is loaded here with hybridgi.load_file and by
scripts/make_xml_material_references.py with mi.load_file
(tests/data/references/xml_materials_*.npz). Same statistics as
tests/test_materials_mitsuba.py (squared-error ratio over the pixels that do not see the
light, 16x16 block z-test with a Bonferroni bound, per-channel image means within 1%)."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.errors import SceneWarning

from test_materials_mitsuba import LIFT, RES, SPP
from test_render import REF, assert_block_chi2, compare_to_reference

XML = Path(__file__).parent / "data" / "mitsuba" / "materials"
SCENES = {  # file -> (node, material name, component types) it is about
    "smooth": {"small-box": ["dielectric"], "large-box": ["conductor"]},
    "rough_blend": {"large-box": ["rough_conductor"], "small-box": ["lambert", "rough_conductor"]},
    "textured_rough_glass": {"back": ["lambert"], "small-box": ["rough_dielectric"]},
    "plastic": {"large-box": ["plastic"], "small-box": ["rough_plastic"]},
    "beckmann": {"large-box": ["rough_conductor"], "small-box": ["rough_plastic"]},
    "maps": {"small-box": ["thin_dielectric"], "back": ["lambert"], "floor": ["rough_plastic"],
             "screen": ["lambert"]},
    "textured_plastic": {"back": ["rough_plastic"], "large-box": ["rough_plastic"], "small-box": ["rough_plastic"]},
}
# 96x96 scenes (the newer references): image size and spp of the hybridgi render.
SIZE = {"plastic": 96, "beckmann": 96, "maps": 96, "textured_plastic": 96}
SPP_OF = {"plastic": 512, "beckmann": 512, "maps": 512, "textured_plastic": 512}
DEPTH = {"maps": -1}


def _load(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every element of these files is supported exactly
        # (maps.xml's checkerboard mask: the documented Mitsuba eval_1 colour swap, followed on purpose)
        warnings.filterwarnings("ignore", message=".*a checkerboard opacity", category=SceneWarning)
        return hg.load_file(XML / f"{name}.xml")


@pytest.mark.parametrize("name", list(SCENES))
def test_xml_is_the_cornell_box(name):
    # The XML's shapes sit where hybridgi's (and Mitsuba's) cornell_box() puts them,
    # the small box lifted as in the dict-built references.
    scene, stock = _load(name), hg.cornell_box()
    for node in stock.root.children:
        m = np.array(node.world_transform(), dtype=np.float64)
        if node.name == "small-box":
            m[1, 3] += LIFT
        np.testing.assert_allclose(scene.find(node.name).world_transform(), m, atol=1e-6, err_msg=node.name)
    np.testing.assert_allclose(scene.camera.to_world, stock.camera.to_world, atol=1e-6)
    size = SIZE.get(name, RES)
    assert (scene.camera.width, scene.camera.height, scene.integrator.max_depth) == (size, size, DEPTH.get(name, 8))
    for node, kinds in SCENES[name].items():
        assert [c.type for c in scene.find(node).material.components] == kinds, node


def _compare(name, seed, device, scene=None):
    meta = json.loads(str(np.load(REF / f"xml_materials_{name}.npz")["metadata"]))
    assert meta["scene"] == f"tests/data/mitsuba/materials/{name}.xml"
    assert meta["small_box_lift"] == LIFT and meta["width"] == SIZE.get(name, RES)
    assert meta["max_depth"] == DEPTH.get(name, 8)
    spp = SPP_OF.get(name, SPP)
    s = hg.Session(scene or _load(name), seed=seed, device=device)
    s.render_pass(spp)
    img = s.image()
    return (img, *compare_to_reference(img, s.variance(), f"xml_materials_{name}.npz", spp, block=16,
                                       unlit_only=True))


@pytest.mark.parametrize("name", list(SCENES))
def test_xml_materials_match_mitsuba(name, device):
    img, ref_mean, ratio, z, p_min = _compare(name, 51 + list(SCENES).index(name), device)
    assert ratio < 1.15, f"squared error is {ratio:.3f}x what the noise explains"
    assert_block_chi2(z)  # (issue #20: measured 0.59-1.02 against a bound of 1.41-1.54 at two seeds each)
    assert p_min > 0.01 / z.size, f"block z-test failed: max |z| = {np.abs(z).max():.2f}"
    np.testing.assert_allclose(img.mean(axis=(0, 1)), ref_mean.mean(axis=(0, 1)), rtol=0.01)


def test_textured_plastic_with_textures_2_percent_off_fails(device):
    # Negative control for textured_plastic.xml: every texture-bound reflectance 2% low (scale 0.98 on
    # the bitmaps) must fail the comparison the test above passes.
    import copy
    scene = _load("textured_plastic")
    for node in ("back", "large-box", "small-box"):
        n = scene.find(node)
        m = copy.copy(n.material)
        m.components = []
        for c in n.material.components:
            p = {k: hg.TexturedParam(v.texture, v.channel, scale=0.98 * v.scale, offset=v.offset)
                 if isinstance(v, hg.TexturedParam) else v for k, v in c.params.items()}
            m.components.append(hg.Component(c.type, c.weight, p))
        scene.set_material(n, m)
    img, ref_mean, ratio, z, p_min = _compare("textured_plastic", 51 + list(SCENES).index("textured_plastic"),
                                              device, scene)
    assert ratio >= 1.15 or p_min <= 0.01 / z.size, (ratio, np.abs(z).max())
