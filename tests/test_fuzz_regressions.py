"""Every finding of the fuzzers (tests/fuzz, scripts/fuzz.sh; docs/reliability.md, "Fuzzing"), minimized,
as a regression test: each input must now end in a one-line HybridGIError (or render a finite image).
Inputs that crashed the core run in a subprocess, so a regression fails this test instead of the suite."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hybridgi
from hybridgi.errors import SceneError
from hybridgi.render import SerializedScene, Session, check_scene_arrays

HERE = Path(__file__).resolve().parent
FUZZ = HERE / "fuzz"
sys.path.insert(0, str(FUZZ))
import targets  # noqa: E402

REGRESSIONS = sorted(p for p in (FUZZ / "regressions").iterdir() if "segfault" not in p.name)


@pytest.mark.parametrize("path", REGRESSIONS, ids=[p.name for p in REGRESSIONS])
def test_fuzz_finding_is_a_one_line_error(path):
    # before the fixes: OverflowError (OBJ index of 51 digits), SyntaxError (Pillow, broken PNG chunk),
    # ValueError (OpenEXR, a header with 0 parts), TokenError (NumPy's .npy header parser, .npy and .npz),
    # multi-line messages (pynrrd's bad magic line, nibabel's truncated data, names with line breaks), bytes for
    # a non-.npy .npz member; and one input that is valid but was slow: a 669-byte JPEG of 65282x250 uniform
    # pixels (10 s past libFuzzer's timeout, texel-by-texel sRGB conversion; now by table), which must load
    expect = "ok" if path.name.startswith("image_jpeg-65282x250") else "error"
    assert targets.run(path.name.split("-")[0], path.read_bytes()) == expect


def _run(code: str):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(hybridgi.__file__).parent.parent), str(FUZZ)]))
    return subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True, env=env,
                          timeout=300)


ONE_TRIANGLE = {"kernels": {"m": {"type": "mesh", "positions": [[-1, 1e20, 1e20], [0, 0, 0], [1, 1, 0]],
                                  "indices": [[0, 1, 2]]},
                            "lamp": {"type": "point", "intensity": 5}},
                "nodes": [{"kernel": "m"}, {"kernel": "lamp", "transform": [{"translate": [0, 0, 4]}]}],
                "integrator": {"type": "path", "max_depth": 2}, "camera": targets.CAMERA}


def test_core_rays_with_nan_or_inf_hit_nothing():
    """The wide BVH's slab test let a ray with a NaN (or infinite) origin through every lane, empty ones
    included, whose count read as a leaf of 65535 blocks: a segfault (found by fuzzing PLY: a triangle with
    1e20-1e31 coordinates gives an overflowed normal, and the bounce ray from it a NaN origin). Such rays now hit nothing, with either
    traversal; finite rays still hit (the control)."""
    code = f"""
import json, numpy as np, hybridgi
s = hybridgi.load_dict(json.loads({json.dumps(json.dumps(dict(ONE_TRIANGLE, kernels=dict(ONE_TRIANGLE["kernels"], m={"type": "mesh",
    "positions": [[-1, -1, 0], [1, -1, 0], [0, 1, 0]], "indices": [[0, 1, 2]]}))))}))
nan, inf = float("nan"), float("inf")
o = np.array([[nan] * 3, [inf] * 3, [nan, 0, 3], [0, 0, 3], [0, 0, 3], [0, 0, 3], [0, 0, 3]], np.float32)
d = np.array([[0, 0, -1], [0, 0, -1], [0, 0, -1], [nan] * 3, [inf, 0, -1], [0, 0, -inf], [0, 0, -1]], np.float32)
for trav in ("wide", "cwbvh"):
    sess = hybridgi.Session(s, threads=1, bvh_traversal=trav)
    h = sess.ray_intersect(o, d)
    assert list(h["prim"][:6]) == [-1] * 6 and h["prim"][6] == 0, h
    assert list(sess.ray_test(o, d)) == [False] * 6 + [True]
print("ok")
"""
    r = _run(code)
    assert r.returncode == 0 and r.stdout.strip() == "ok", (r.returncode, r.stdout, r.stderr[-2000:])


def test_far_vertex_scenes_render_finite_images():
    """The fuzzers' crashing inputs of this kind: the PLY files (both render or fail cleanly), the triangle reduced from one,
    and a vertex moved to 1e9 in core_arrays' base scene (positions row 15)."""
    code = f"""
import json, copy, numpy as np, hybridgi, targets
from hybridgi.render import SerializedScene, Session
import glob
print(*sorted({{targets.run("ply", open(f, "rb").read()) for f in glob.glob({str(FUZZ / "regressions" / "ply-*segfault*.ply")!r})}}))
s = hybridgi.load_dict(json.loads({json.dumps(json.dumps(ONE_TRIANGLE))}))
targets.render_check(s, "one triangle")
base, cam, integ = targets.base_arrays()
a = {{k: (None if v is None else v.copy()) for k, v in base.items()}}
a["positions"][15] = 1e9
cam = copy.deepcopy(cam)
sess = Session(SerializedScene(a, cam, integ), threads=1, max_depth=4)
sess.render_pass(1)
assert np.isfinite(sess.image()).all()
print("ok")
"""
    r = _run(code)
    assert r.returncode == 0 and r.stdout.split() == ["ok", "ok"], (r.returncode, r.stdout, r.stderr[-2000:])


# --------------------------------------------------------------------------- the arrays a Session hands the core
def _base():
    base, cam, integ = targets.base_arrays()
    return {k: (None if v is None else v.copy()) for k, v in base.items()}, cam, integ


@pytest.mark.parametrize("change, fragment", [
    (lambda a: a.pop("materials"), "scene array 'materials' is missing"),
    (lambda a: a.update(lights=None), "scene array 'lights' is missing"),
    (lambda a: a.update(camera_medium=None), None),  # optional: no camera medium
    (lambda a: a.update(camera_medium=np.array(0.5)), "'camera_medium' must be an integer scalar"),
    (lambda a: a.update(positions=a["positions"].tolist()), "'positions' must be a NumPy array, got list"),
    (lambda a: a.update(positions=a["positions"].astype(np.float64)), "'positions' must be 2-D float32, got float64"),
    (lambda a: a.update(indices=a["indices"].reshape(-1)), "'indices' must be 2-D uint32, got uint32 of shape (36,)"),
    (lambda a: a.update(materials=a["materials"].view(np.uint8)), "'materials' must be 1-D MaterialRecord records"),
    (lambda a: a.update(tri_light=a["tri_light"].astype(np.complex64)), "'tri_light' must be 1-D int32"),
    (lambda a: a.update(bogus=np.zeros(3)), "unknown scene array(s) 'bogus'"),
])
def test_serialized_arrays_are_checked_by_name(change, fragment):
    """Found by core_arrays: None, lists, other dtypes and shapes reached render.py's .view() and int() calls
    (AttributeError, TypeError) or nanobind's argument check (TypeError) as tracebacks."""
    a, cam, integ = _base()
    change(a)
    if fragment is None:
        check_scene_arrays(a, "x")
        return
    with pytest.raises(SceneError) as e:
        Session(SerializedScene(a, cam, integ, name="hostile"), threads=1)
    assert str(e.value).startswith("scene 'hostile': ") and fragment in str(e.value), str(e.value)


def test_serialized_base_arrays_render_and_core_checks_still_apply():
    a, cam, integ = _base()
    s = Session(SerializedScene(a, cam, integ), threads=1, max_depth=4)  # control: the unchanged arrays
    s.render_pass(1)
    assert np.isfinite(s.image()).all()
    a["indices"][0] = [0, 1, 2**32 - 1]
    with pytest.raises(SceneError, match="triangle 0: vertex index out of range"):
        Session(SerializedScene(a, cam, integ), threads=1)


def test_scene_array_file_with_damaged_metadata(tmp_path):
    s = hybridgi.load_dict({"kernels": {"r": {"type": "rectangle"}}, "nodes": [{"kernel": "r"}]})
    hybridgi.save_scene_arrays(s, tmp_path / "ok.npz")
    with np.load(tmp_path / "ok.npz") as z:
        d = {k: z[k] for k in z.files}
    meta = json.loads(bytes(d["__meta__"]).decode())
    for name, m, fragment in (("list", [1], "not a hybridgi scene-array file"),
                              ("nocam", {k: v for k, v in meta.items() if k != "camera"}, "metadata: missing field 'camera'"),
                              ("badint", dict(meta, integrator=[1]), "metadata: camera and integrator must be objects"),
                              ("badwidth", dict(meta, camera=dict(meta["camera"], width="8")), "metadata: ")):
        np.savez(tmp_path / f"{name}.npz", **dict(d, __meta__=np.frombuffer(json.dumps(m).encode(), np.uint8)))
        with pytest.raises(SceneError, match=fragment):
            hybridgi.load_scene_arrays(tmp_path / f"{name}.npz")
    np.savez(tmp_path / "rec.npz", **dict(d, materials=d["materials"][:-3]))
    with pytest.raises(SceneError, match=r"rec\.npz: array 'materials': expected the bytes of MaterialRecords"):
        hybridgi.load_scene_arrays(tmp_path / "rec.npz")
    assert hybridgi.load_scene_arrays(tmp_path / "ok.npz").camera.width == s.camera.width  # control


def test_triangle_light_must_be_an_area_light_listing_it():
    """core_arrays: tri_light of a box triangle set to the point light's index passed the core's range check,
    and a hit on that triangle read the point light's record as an area light's (SIGSEGV). Now set_scene
    refuses it; a triangle given the area light that does not list it is refused too; the control renders."""
    code = """
import copy, numpy as np, hybridgi, targets
from hybridgi.errors import SceneError
from hybridgi.render import SerializedScene, Session
from hybridgi.scene.storage import SceneStorages
s = hybridgi.load_dict({"kernels": {"c": {"type": "cube"}, "lamp": {"type": "point", "intensity": 2}},
                        "nodes": [{"kernel": "c", "emitter": {"type": "area", "radiance": 1},
                                   "transform": [{"translate": [0, 2, 0]}, {"scale": 0.3}]},
                                  {"kernel": "c"}, {"kernel": "lamp", "transform": [{"translate": [1, 1, 3]}]}],
                        "camera": targets.CAMERA})
base = {k: (None if v is None else np.array(v)) for k, v in SceneStorages(s).arrays().items()}
light_of = sorted(set(base["tri_light"][base["tri_light"] >= 0].tolist()))
assert len(light_of) == 1 and len(base["lights"]) == 2, (light_of, len(base["lights"]))
area, point = light_of[0], 1 - light_of[0]
for light in (point, area):  # the point light's record; the area light that does not list this triangle
    a = {k: (None if v is None else v.copy()) for k, v in base.items()}
    t = int(np.flatnonzero(a["tri_light"] < 0)[0])
    a["tri_light"][t] = light
    try:
        Session(SerializedScene(a, copy.deepcopy(s.camera), s.integrator), threads=1)
        raise SystemExit("accepted")
    except SceneError as e:
        assert f"triangle {t}: its light is not an area light listing this triangle" in str(e), e
sess = Session(SerializedScene(base, copy.deepcopy(s.camera), s.integrator), threads=1, max_depth=4)  # control
sess.render_pass(4)
assert np.isfinite(sess.image()).all() and sess.image().max() > 0
print("ok")
"""
    r = _run(code)
    assert r.returncode == 0 and r.stdout.strip() == "ok", (r.returncode, r.stdout, r.stderr[-2000:])


def test_line_breaks_from_the_input_are_escaped_in_errors(tmp_path):
    """Fuzzing found names with line breaks quoted in messages (an EXR channel, an .npz member); the
    error class now escapes them, so every message stays one line whatever the input quotes."""
    p = tmp_path / "nl.xml"
    p.write_text('<scene version="3.0.0"><shape type="rectangle"><bsdf type="dif&#10;fuse"/></shape></scene>')
    with pytest.raises(SceneError) as e:
        hybridgi.load_file(p)
    assert "\n" not in str(e.value) and "unknown bsdf type 'dif\\nfuse'" in str(e.value), str(e.value)
    assert str(SceneError("a\r\nb")) == "a\\r\\nb" and str(SceneError("plain")) == "plain"
