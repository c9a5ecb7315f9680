"""The core's named-structure arguments (set_scene arrays, render_pass settings):
a missing, mistyped or unknown field is an error that names it. CPU only: host checks."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core


def _arrays():
    s = hg.Session(hg.cornell_box())
    a = s._storages.arrays()
    named = {k: a.get(k) for k in ("positions", "normals", "uvs", "indices", "tri_material", "tri_light", "texels",
                                   "light_tris", "shape_data")}
    named.update({k: a[k].view(np.uint8) for k in ("materials", "components", "textures", "lights")})
    return named


def test_set_scene_names_missing_field():
    a = _arrays()
    del a["indices"]
    with pytest.raises(ValueError, match="missing field 'indices'"):
        _core.Renderer().set_scene(a)


def test_set_scene_names_mistyped_field():
    a = _arrays()
    a["positions"] = "not an array"
    with pytest.raises(ValueError, match="field 'positions' must be a C-contiguous float32 array"):
        _core.Renderer().set_scene(a)


def test_set_scene_names_unknown_field():
    a = _arrays()
    a["positons"] = a["positions"]
    with pytest.raises(ValueError, match="unknown field 'positons'"):
        _core.Renderer().set_scene(a)


def test_render_pass_settings_checked_by_name():
    r = hg.Session(hg.cornell_box())._core
    with pytest.raises(ValueError, match="missing field 'rr_depth'"):
        r.render_pass(dict(spp=1, seed=0, max_depth=2))
    with pytest.raises(ValueError, match="unknown field 'sampel'"):
        r.render_pass(dict(spp=1, seed=0, max_depth=2, rr_depth=5, sampel="sobol"))
    with pytest.raises(ValueError, match="field 'integrator' must be a string"):
        r.render_pass(dict(spp=1, seed=0, max_depth=2, rr_depth=5, integrator=3))


def test_unknown_integrator_is_an_error_in_the_core():
    # Python validates the type first (graph.Integrator); the core refuses one that slips past, never falling back.
    r = hg.Session(hg.cornell_box())._core
    with pytest.raises(ValueError, match="integrator must be one of 'raycast', 'whitted', 'path', 'bdpt', got 'nope'"):
        r.render_pass(dict(spp=1, seed=0, max_depth=2, rr_depth=5, integrator="nope"))
    assert list(_core.record_layouts()["integrators"]) == list(hg.scene.graph.INTEGRATORS)
