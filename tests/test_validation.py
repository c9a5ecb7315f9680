"""User input is checked once, on the Python side (docs/contributing.md, "Where input is checked"):
each option a user sets through the API gets a SceneError that names the option and what it must
be, raised before the C++ core is reached; the named options' lists are the core's own tables.
The core's remaining checks (name lookups, memory guards) are in test_core_args.py.
CPU only: the checks run before any pass."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
from hybridgi.errors import SceneError
from hybridgi.loaders.schema import SCHEMA_PATH
from hybridgi.scene import graph


class _Unreached:
    """Stands in for the core: any use of it means a check was left to C++."""

    def __init__(self, *args, **kw):
        pass

    def __getattr__(self, name):
        raise AssertionError(f"the C++ core was reached ({name}) before Python checked the input")


def _scene(integrator="path", **kw):
    sc = hg.cornell_box()
    sc.camera.width = sc.camera.height = 8
    sc.integrator.type = integrator
    for k, v in kw.items():
        setattr(sc.integrator, k, v)
    return sc


def _session(sc=None, **kw):
    """A ready session whose core then stands in as _Unreached."""
    s = hg.Session(sc if sc is not None else _scene(), **kw)
    s._core = _Unreached()
    return s


# --------------------------------------------------------------------------- one list
def test_option_lists_are_the_cores():
    opts = _core.record_layouts()["options"]
    assert graph.FILTERS == tuple(opts["filter"]) == ("box", "tent", "gaussian")
    assert graph.MIS_HEURISTICS == tuple(opts["mis"]) == ("power", "balance")
    assert graph.SAMPLERS == tuple(opts["sampler"]) == ("independent", "sobol")
    assert graph.LIGHT_SELECTIONS == tuple(opts["light_selection"]) == ("uniform", "power")
    assert graph.BVH_BUILDERS == tuple(opts["bvh_builder"]) == ("binned", "ploc", "sbvh")
    assert graph.BVH_UPDATES == tuple(opts["bvh_update"]) == ("auto", "refit", "rebuild")
    from hybridgi.render import TRAVERSALS
    assert TRAVERSALS == tuple(opts["bvh_traversal"]) == ("wide", "cwbvh")
    from hybridgi.scene.integrators.bdpt import MAX_DEPTH
    assert MAX_DEPTH == _core.record_layouts()["constants"]["BDPT_MAX_DEPTH"] == 64


def test_schema_enums_are_the_cores():
    import json
    d = json.loads(SCHEMA_PATH.read_text())["$defs"]
    assert d["camera"]["properties"]["filter"]["enum"] == list(graph.FILTERS)
    for k, names in (("mis", graph.MIS_HEURISTICS), ("sampler", graph.SAMPLERS),
                     ("light_selection", graph.LIGHT_SELECTIONS)):
        assert d["integrator"]["properties"][k]["enum"] == list(names)
    assert d["bvh"]["properties"]["builder"]["enum"] == list(graph.BVH_BUILDERS)
    assert d["bvh"]["properties"]["update"]["enum"] == list(graph.BVH_UPDATES)


# --------------------------------------------------------------------------- Session arguments
@pytest.mark.parametrize("kw, message", [
    (dict(light_selection="nope"), "light_selection must be 'uniform' or 'power', got 'nope'"),
    (dict(bvh_builder="sah"), "bvh_builder must be 'binned', 'ploc' or 'sbvh', got 'sah'"),
    (dict(bvh_update="never"), "bvh_update must be 'auto', 'refit' or 'rebuild', got 'never'"),
    (dict(bvh_traversal="bvh4"), "bvh_traversal must be 'wide' or 'cwbvh', got 'bvh4'"),
    (dict(max_depth=0), "max_depth must be -1 or an integer >= 1, got 0"),
    (dict(seed=-1), "seed must be an integer in 0..9223372036854775807, got -1"),
    (dict(threads=0), "threads must be an integer in 1..1024, got 0"),
])
def test_session_arguments_checked_before_the_core(monkeypatch, kw, message):
    monkeypatch.setattr(_core, "Renderer", _Unreached)
    with pytest.raises(SceneError, match=message):
        hg.Session(_scene(), **kw)


@pytest.mark.parametrize("field, value, message", [
    ("refit_limit", 0.5, "bvh refit_limit must be a number >= 1, got 0.5"),
    ("refit_limit", float("nan"), "bvh refit_limit must be a number >= 1, got nan"),
    ("update", "sometimes", "bvh update must be 'auto', 'refit' or 'rebuild', got 'sometimes'"),
    ("builder", "lbvh", "bvh builder must be 'binned', 'ploc' or 'sbvh', got 'lbvh'"),
])
def test_scene_bvh_settings_set_after_construction_are_checked(monkeypatch, field, value, message):
    sc = _scene()
    setattr(sc.bvh, field, value)  # a plain dataclass field: checked again when a Session reads it
    monkeypatch.setattr(_core, "Renderer", _Unreached)
    with pytest.raises(SceneError, match=message):
        hg.Session(sc)


# --------------------------------------------------------------------------- passes
def test_spp_checked_before_the_core():
    s = _session()
    with pytest.raises(SceneError, match=r"spp must be an integer in 1\.\.1048576, got 0"):
        s.render_pass(0)
    with pytest.raises(SceneError, match="spp must be an integer >= 1, got 0"):
        hg.render(_scene(), spp=0)
    with pytest.raises(SceneError, match=r"passes must be an integer in 1\.\.4, got 5"):
        hg.render(_scene(), spp=4, passes=5)


@pytest.mark.parametrize("field, value, message", [
    ("max_depth", 0, "integrator max_depth must be -1 or an integer >= 1, got 0"),
    ("rr_depth", 0, "integrator rr_depth must be an integer >= 1, got 0"),
    ("light_length", -2, "integrator light_length must be -1 .max_depth only., 0 .light stage off. or an integer >= 1, got -2"),
    ("eye_length", 0, "integrator eye_length must be -1 .max_depth only. or an integer >= 1, got 0"),
    ("eye_length", -2, "integrator eye_length must be -1 .max_depth only. or an integer >= 1, got -2"),
    ("mis", "veach", "integrator mis must be 'power' or 'balance', got 'veach'"),
    ("light_selection", "area", "integrator light_selection must be 'uniform' or 'power', got 'area'"),
    ("sampler", "halton", "integrator sampler must be one of independent, sobol, got 'halton'"),
    ("type", "photon", "integrator type must be one of raycast, whitted, path, bdpt, volpath, dvr, got 'photon'"),
])
def test_integrator_fields_checked_when_set(field, value, message):
    s = _session(_scene("bdpt", max_depth=5))
    before = getattr(s.scene.integrator, field)
    with pytest.raises(SceneError, match=message):
        setattr(s.scene.integrator, field, value)
    assert getattr(s.scene.integrator, field) == before  # refused, not stored
    with pytest.raises(AssertionError, match="core was reached"):
        s.render_pass(1)  # the valid settings go on to the core


@pytest.mark.parametrize("depth", [-1, 65])
def test_bdpt_depth_checked_before_the_core(depth):
    s = _session(_scene("bdpt", max_depth=5), max_depth=depth)  # a Session's max_depth overrides the scene's
    with pytest.raises(SceneError, match=rf"integrator bdpt needs a finite max_depth in 1\.\.64 .*got {depth}"):
        s.render_pass(1)


def test_bdpt_camera_rule_checked_before_the_core():
    sc = _scene("bdpt", max_depth=5)
    sc.camera.to_world = sc.camera.to_world @ np.diag([2.0, 2.0, 2.0, 1.0])
    s = _session(sc)
    with pytest.raises(SceneError, match="integrator bdpt needs a camera to_world without scale or shear"):
        s.render_pass(1)
    sc.camera.to_world = sc.camera.to_world @ np.diag([0.5, -0.5, 0.5, 1.0])  # mirrored: allowed
    with pytest.raises(AssertionError, match="core was reached"):
        s.render_pass(1)


def test_strategy_needs_bdpt_checked_before_the_core():
    s = hg.Session(_scene("path"))
    s.set_strategy(1, 2)
    s._core = _Unreached()
    with pytest.raises(SceneError, match="set_strategy: a single strategy .s, t. needs the bdpt integrator, "
                                         "the scene's is 'path'"):
        s.render_pass(1)
    with pytest.raises(SceneError, match="t must be an integer >= 1, got 0"):
        s.set_strategy(1, 0)


@pytest.mark.parametrize("field, value, message", [
    ("width", 0, "camera width must be an integer in 1..16384, got 0"),
    ("height", 20000, "camera height must be an integer in 1..16384, got 20000"),
    ("width", 7.5, "camera width must be an integer in 1..16384, got 7.5"),
    ("filter", "mitchell", "camera filter must be 'box', 'tent' or 'gaussian', got 'mitchell'"),
    ("filter_radius", 100.0, r"camera filter_radius must be a number in \(0, 16\] pixels, got 100.0"),
    ("filter_radius", float("nan"), r"camera filter_radius must be a number in \(0, 16\] pixels, got nan"),
    ("filter_stddev", 0.0, r"camera filter_stddev must be a number in \(0, 4\] pixels, got 0.0"),
    ("fov", 180.0, r"camera fov must be in \(0, 180\) degrees, got 180.0"),
    ("fov_axis", "z", "camera fov_axis must be x, y, smaller, larger or diagonal, got 'z'"),
    ("to_world", np.full((4, 4), np.nan), "node 'camera': transform must be a finite 4x4 matrix"),
])
def test_camera_fields_set_after_construction_checked_before_the_core(field, value, message):
    sc = _scene()
    sc.camera.filter, sc.camera.filter_radius = "tent", 1.0
    s = _session(sc)
    setattr(sc.camera, field, value)  # the viewer and scripts set camera fields directly
    with pytest.raises(SceneError, match=message):
        s.render_pass(1)
    with pytest.raises(SceneError, match=message):
        s.ray_test(np.zeros((1, 3)), np.ones((1, 3)))  # every path to the core checks the camera


def test_camera_constructor_checks():
    with pytest.raises(SceneError, match="camera filter must be 'box', 'tent' or 'gaussian', got 'lanczos'"):
        hg.Camera(filter="lanczos")
    with pytest.raises(SceneError, match=r"camera filter_stddev must be a number in \(0, 4\] pixels, got True"):
        hg.Camera(filter="gaussian", filter_stddev=True)
    assert hg.Camera(filter="gaussian", filter_stddev=0.25).filter_radius == 1.0  # 4 stddev
