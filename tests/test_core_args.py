"""The core's named-structure arguments (set_scene arrays, render_pass settings):
a missing, mistyped or unknown field is an error that names it. CPU only: host checks."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
import hybridgi.scene.shapes as shapes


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
    with pytest.raises(ValueError, match="integrator must be one of 'raycast', 'whitted', 'path', 'bdpt', 'volpath', 'dvr', got 'nope'"):
        r.render_pass(dict(spp=1, seed=0, max_depth=2, rr_depth=5, integrator="nope"))
    assert list(_core.record_layouts()["integrators"]) == list(hg.scene.graph.INTEGRATORS)


# The core's own checks after "one validator" (docs/contributing.md, "Where input is checked"): Python
# reports every user-level value first (test_validation.py); what stays here are the name lookups (an
# unknown name is an error, never a fallback) and the guards that protect memory or numerical safety.
def _settings(**kw):
    return {**dict(spp=1, seed=0, max_depth=2, rr_depth=5), **kw}


def _camera(r, **kw):
    args = dict(to_world=np.eye(4), tan_half_x=0.5, tan_half_y=0.5, width=8, height=8, filter="box", radius=0.5,
                stddev=0.5)
    args.update(kw)
    r.set_camera(**args)


def test_named_options_are_looked_up_in_the_cores_tables():
    opts = _core.record_layouts()["options"]
    r = hg.Session(hg.cornell_box())._core

    def names(key):
        return ", ".join(f"'{n}'" for n in opts[key])

    with pytest.raises(ValueError, match=f"mis must be one of {names('mis')}, got 'veach'"):
        r.render_pass(_settings(integrator="bdpt", mis="veach"))
    with pytest.raises(ValueError, match=f"sampler must be one of {names('sampler')}, got 'halton'"):
        r.render_pass(_settings(sampler="halton"))
    with pytest.raises(ValueError, match=f"filter must be one of {names('filter')}, got 'mitchell'"):
        _camera(r, filter="mitchell")
    with pytest.raises(ValueError, match=f"bvh_builder must be one of {names('bvh_builder')}, got 'sah'"):
        r.set_bvh_options("sah")
    with pytest.raises(ValueError, match=f"bvh_update must be one of {names('bvh_update')}, got 'never'"):
        r.set_bvh_options("binned", "never")
    with pytest.raises(ValueError, match=f"bvh_traversal must be one of {names('bvh_traversal')}, got 'bvh4'"):
        r.set_traversal("bvh4")
    a = _arrays()
    shapes = hg.Session(hg.cornell_box())._storages.arrays().get("shapes")
    a["shapes"] = None if shapes is None or len(shapes) == 0 else shapes.view(np.uint8)
    r.set_scene(a, "power")
    with pytest.raises(ValueError, match=f"light_selection must be one of {names('light_selection')}, got 'area'"):
        r.set_scene(a, "area")
    with pytest.raises(ValueError, match="the GPU builder is 'ploc'"):
        r.set_bvh_options("binned", "auto", 1.3, "cuda")  # no silent switch to another builder


@pytest.mark.parametrize("kw, message", [
    (dict(width=0), "camera size out of range"),
    (dict(height=16385), "camera size out of range"),
    (dict(filter="tent", radius=float("nan")), r"filter radius must be in \(0, 16\] pixels"),
    (dict(filter="tent", radius=17.0), r"filter radius must be in \(0, 16\] pixels"),
    (dict(filter="gaussian", radius=2.0, stddev=0.0), "gaussian filter stddev must be positive"),
    (dict(to_world=np.eye(3)), "camera to_world: expected 4x4"),
])
def test_camera_memory_guards_stay(kw, message):
    r = _core.Renderer()
    with pytest.raises(ValueError, match=message):
        _camera(r, **kw)


def test_render_pass_memory_guards_stay():
    s = hg.Session(hg.cornell_box())
    r = s._core
    with pytest.raises(ValueError, match=r"bdpt needs a finite max_depth in 1\.\.64"):
        r.render_pass(_settings(integrator="bdpt", max_depth=65))
    with pytest.raises(ValueError, match=r"bdpt needs a finite max_depth in 1\.\.64"):
        r.render_pass(_settings(integrator="bdpt", max_depth=-1))
    with pytest.raises(ValueError, match="bdpt eye_length must be -1 or >= 1"):
        r.render_pass(_settings(integrator="bdpt", eye_length=0))
    _camera(r, to_world=np.diag([2.0, 2.0, 2.0, 1.0]))
    with pytest.raises(ValueError, match="bdpt needs a camera to_world without scale or shear"):
        r.render_pass(_settings(integrator="bdpt"))
    with pytest.raises(ValueError, match="no camera set"):
        _core.Renderer().render_pass(_settings())


def _light_arrays(kernel):
    """The arrays of a small scene whose only light is `kernel`, the lights as a writable record copy."""
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=shapes.rectangle(), material=hg.Material("g", reflectance=0.5)))
    root.add_child(hg.Node("light", kernel=kernel, transform=hg.look_at([0, 0, 2], [0, 0, 0], [0, 1, 0])))
    cam = hg.Camera.look_at([0, 0, 2], [0, 0, 0], [0, 1, 0], fov=60, width=8, height=8)
    st = hg.Session(hg.Scene(root, camera=cam))._storages
    a = st.arrays()
    named = {k: a.get(k) for k in ("positions", "normals", "uvs", "indices", "tri_material", "tri_light", "texels",
                                   "light_tris", "shape_data")}
    named.update({k: a[k].view(np.uint8) for k in ("materials", "components", "textures")})
    return named, a["lights"].copy()


@pytest.mark.parametrize("kernel, name, field, value, message", [
    (lambda: hg.SpotLightKernel((2.0, 3.0, 2.0), 30, 20), "spot", "beam", 1.0, "spot angles out of range"),
    (lambda: hg.SpotLightKernel((2.0, 3.0, 2.0), 30, 20), "spot", "cutoff", 0.0, "spot angles out of range"),
    (lambda: hg.SunskyKernel((0, 1, 0.5)), "sky", "turbidity", 11.0, r"turbidity must be in \[1, 10\]"),
    (lambda: hg.SunskyKernel((0, 1, 0.5)), "sky", "sky_scale", -1.0, "sky_scale and sun_scale must be finite"),
    (lambda: hg.SunskyKernel((0, 1, 0.5)), "sky", "sun_half_aperture", 0.0, r"sun half aperture must be in \(0, 45\)"),
])
def test_light_setup_guards_stay(kernel, name, field, value, message):
    from hybridgi.scene.storage import light_view
    a, lights = _light_arrays(kernel())
    a["lights"] = lights.view(np.uint8)
    r = _core.Renderer()
    r.set_scene(a, "power")  # the records as Python wrote them pass
    light_view(lights, name)[field][0] = value
    a["lights"] = lights.view(np.uint8)
    with pytest.raises(ValueError, match=message):
        r.set_scene(a, "power")
