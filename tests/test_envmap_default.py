"""--envmap FILE|studio|none and the default environment of glTF files without lights (issue #21, item 2;
hybridgi/scenes/environment.py, docs/lights.md "Default environment"). Scenes are generated here: a white
diffuse quad facing a camera, as glTF (data: URI buffer) or as a JSON scene. The CLI runs in this process
(cli.main), its stderr read by capsys."""
import base64
import json
from pathlib import Path
import warnings

import numpy as np
import pytest

import hybridgi as hg
from hybridgi import cli
from hybridgi.codecs.image import read_image, write_image
from hybridgi.errors import SceneError, SceneWarning
from hybridgi.scenes.environment import studio_envmap, studio_irradiance

W = H = 24


def _gltf(tmp_path, name="quad", light=False, emissive=False):
    """A 2x2 quad in z = 0 facing +z, white diffuse (base colour 0.8, metallic 0), seen by a camera at z = 3;
    light: a KHR_lights_punctual point light at the camera; emissive: the quad glows (emissiveFactor)."""
    p = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    i = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    blob = p.tobytes() + i.tobytes()
    mat = {"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0.0,
                                    "roughnessFactor": 1.0}}
    if emissive:
        mat["emissiveFactor"] = [0.5, 0.5, 0.5]
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
           "nodes": [{"mesh": 0, "name": "quad"}, {"camera": 0, "translation": [0, 0, 3]}],
           "cameras": [{"type": "perspective", "perspective": {"yfov": 0.9, "znear": 0.01, "aspectRatio": 1.0}}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
           "materials": [mat],
           "accessors": [{"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 4,
                          "min": [-1, -1, 0], "max": [1, 1, 0]},
                         {"bufferView": 1, "componentType": 5123, "type": "SCALAR", "count": 6}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                           {"buffer": 0, "byteOffset": 48, "byteLength": 12}],
           "buffers": [{"byteLength": len(blob),
                        "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}]}
    if light:
        doc["extensionsUsed"] = ["KHR_lights_punctual"]
        doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 20}]}}
        doc["nodes"][1]["extensions"] = {"KHR_lights_punctual": {"light": 0}}
    path = tmp_path / f"{name}.gltf"
    path.write_text(json.dumps(doc))
    return path


def _json_scene(tmp_path, name="dark"):
    """The same quad as a hybridgi JSON scene, without any light."""
    doc = {"version": 1,
           "camera": {"type": "perspective", "fov": 50, "width": W, "height": H,
                      "to_world": [{"look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}}]},
           "integrator": {"type": "path", "max_depth": 4},
           "materials": {"white": {"type": "diffuse", "reflectance": [0.8, 0.8, 0.8]}},
           "kernels": {"rectangle": {"type": "rectangle"}},
           "nodes": [{"name": "quad", "kernel": "rectangle", "material": "white"}]}
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(doc))
    return path


def _render_cli(capsys, scene, out, *extra, spp=4):
    rc = cli.main(["render", str(scene), "-o", str(out), "--spp", str(spp), "--width", str(W), "--height", str(H),
                   "--device", "cpu", "--threads", "2", *map(str, extra)])
    err = capsys.readouterr().err
    return rc, err, (read_image(out) if rc == 0 else None)


def _warnings(err):
    return [ln for ln in err.splitlines() if ln.startswith("hybridgi: warning:")]


# --------------------------------------------------------------------------- the studio map
def test_studio_map_is_finite_neutral_and_brighter_above():
    m = studio_envmap().astype(np.float64)
    assert m.shape == (128, 256, 3)
    assert np.all(np.isfinite(m)) and m.min() >= 0
    assert np.array_equal(m[..., 0], m[..., 1]) and np.array_equal(m[..., 1], m[..., 2])  # neutral: R = G = B
    h = m.shape[0]
    sin_t = np.sin(np.pi * (np.arange(h) + 0.5) / h)[:, None]  # rows by solid angle
    upper = (m[: h // 2, :, 0] * sin_t[: h // 2]).sum() / (sin_t[: h // 2].sum() * m.shape[1])
    lower = (m[h // 2:, :, 0] * sin_t[h // 2:]).sum() / (sin_t[h // 2:].sum() * m.shape[1])
    assert upper > 2 * lower > 0
    e = studio_irradiance()
    assert e["up"] == pytest.approx(np.pi, rel=1e-6)  # its normalisation
    assert 0 < e["down"] < e["+x"] < e["up"]


# --------------------------------------------------------------------------- the default policy
def test_gltf_without_lights_gets_studio_and_warns(tmp_path):
    p = _gltf(tmp_path)
    with pytest.warns(SceneWarning, match=r"no lights; rendering it under the default studio .*--envmap none"):
        sc = hg.load_file(p, envmap="auto", width=W, height=H)
    envs = [n for n in sc.nodes() if isinstance(n.kernel, hg.EnvmapKernel)]
    assert len(envs) == 1 and envs[0].kernel.texture.name == "studio"
    img = hg.render(sc, spp=4, threads=2)
    quad = img[H // 3: 2 * H // 3, W // 3: 2 * W // 3]
    assert np.all(np.isfinite(img)) and quad.mean() > 0.1  # lit: the quad faces +z, the studio's key light
    # load_file's default (envmap=None) is unchanged: the file as it is, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneWarning)
        plain = hg.load_file(p, width=W, height=H)
    assert not any(isinstance(n.kernel, hg.EnvmapKernel) for n in plain.nodes())


def test_cli_gltf_default_and_envmap_none(tmp_path, capsys):
    p = _gltf(tmp_path)
    rc, err, img = _render_cli(capsys, p, tmp_path / "a.exr")
    assert rc == 0, err
    w = _warnings(err)
    assert len(w) == 1 and "default studio environment" in w[0] and "--envmap none" in w[0] and str(p) in w[0]
    assert img.mean() > 0.1
    rc, err, img = _render_cli(capsys, p, tmp_path / "b.exr", "--envmap", "none")
    assert rc == 0, err
    w = _warnings(err)
    assert len(w) == 1 and "has no light" in w[0] and "render black" in w[0] and str(p) in w[0], err
    assert "studio" not in err
    assert np.all(img == 0)


def test_gltf_emissive_only_still_gets_studio(tmp_path):
    """The Damaged Helmet's case: the asset glows (an emissive texture) but has no light of its own."""
    p = _gltf(tmp_path, emissive=True)
    with pytest.warns(SceneWarning, match="its emissive surfaces are kept"):
        sc = hg.load_file(p, envmap="auto")
    assert any(isinstance(n.kernel, hg.EnvmapKernel) for n in sc.nodes())
    with warnings.catch_warnings():  # with --envmap none it is lit by its own glow: no warning
        warnings.simplefilter("error", SceneWarning)
        hg.load_file(p, envmap="none")


def test_json_scene_without_light_warns_and_stays_black(tmp_path, capsys):
    p = _json_scene(tmp_path)
    rc, err, img = _render_cli(capsys, p, tmp_path / "j.exr")
    assert rc == 0, err
    w = _warnings(err)
    assert len(w) == 1 and str(p) in w[0] and "render black" in w[0], err
    assert "studio" not in err
    assert np.all(img == 0)


@pytest.mark.parametrize("kind", ["gltf", "json"])
def test_scene_with_lights_is_unchanged(tmp_path, capsys, kind):
    if kind == "gltf":
        p = _gltf(tmp_path, light=True)
    else:
        doc = json.loads(_json_scene(tmp_path).read_text())
        doc["kernels"]["lamp"] = {"type": "point", "intensity": [5, 5, 5]}
        doc["nodes"].append({"name": "lamp", "kernel": "lamp", "transform": [{"translate": [0, 0, 2]}]})
        p = tmp_path / "lit.json"
        p.write_text(json.dumps(doc))
    rc, err, auto = _render_cli(capsys, p, tmp_path / "auto.exr")
    assert rc == 0 and not _warnings(err), err
    rc, err, none = _render_cli(capsys, p, tmp_path / "none.exr", "--envmap", "none")
    assert rc == 0 and not _warnings(err), err
    assert auto.mean() > 0.01
    assert np.array_equal(auto, none)  # the default added nothing: bit-identical


# --------------------------------------------------------------------------- --envmap FILE
def _z(a, b):
    """Per channel: the mean of the pixel differences a - b over its standard error (pixels are independent
    estimates; the image's own structure cancels in the differences)."""
    d = (a.astype(np.float64) - b.astype(np.float64)).reshape(-1, 3)
    return np.abs(d.mean(0)) / (d.std(0, ddof=1) / np.sqrt(len(d)) + 1e-12)


def test_envmap_file_lights_like_a_constant_light(tmp_path, capsys):
    c = np.array([0.3, 0.5, 0.7], np.float32)
    env = tmp_path / "const.exr"
    write_image(env, np.broadcast_to(c, (4, 8, 3)).copy())  # an 8x4 lat-long map of one colour
    p = _json_scene(tmp_path)
    rc, err, img = _render_cli(capsys, p, tmp_path / "env.exr", "--envmap", env, spp=32)
    assert rc == 0 and not _warnings(err), err
    base = hg.load_file(p)
    base.add_node(hg.Node("sky", hg.ConstantLightKernel(c)))
    ref = hg.render(base, spp=32, threads=2)
    bad = hg.load_file(p)
    bad.add_node(hg.Node("sky", hg.ConstantLightKernel(1.02 * c)))  # negative control: 2% brighter
    ctl = hg.render(bad, spp=32, threads=2)
    z_ok, z_bad = _z(img, ref), _z(img, ctl)
    assert np.all(z_ok < 4), (img.mean((0, 1)), ref.mean((0, 1)), z_ok)
    assert np.all(z_bad > 4), (img.mean((0, 1)), ctl.mean((0, 1)), z_bad)


def test_envmap_replaces_the_scenes_environment(tmp_path):
    env = tmp_path / "white.exr"
    write_image(env, np.ones((4, 8, 3), np.float32))
    sc = hg.load_file(_json_scene(tmp_path))
    sc.add_node(hg.Node("sky", hg.ConstantLightKernel((1, 0, 0))))
    hg.with_environment(sc, str(env))
    envs = [n.kernel for n in sc.nodes() if getattr(n.kernel, "environment", False)]
    assert len(envs) == 1 and isinstance(envs[0], hg.EnvmapKernel)


@pytest.mark.parametrize("what", ["missing", "garbage"])
def test_bad_envmap_file_is_one_line_error(tmp_path, capsys, what):
    bad = tmp_path / ("nope.exr" if what == "missing" else "broken.exr")
    if what == "garbage":
        bad.write_bytes(b"this is not an EXR file")
    rc, err, _ = _render_cli(capsys, _gltf(tmp_path), tmp_path / "x.exr", "--envmap", bad)
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("hybridgi: error: --envmap ") and str(bad) in lines[0], err
    assert "Traceback" not in err
    with pytest.raises(SceneError, match="--envmap"):
        hg.load_file(_gltf(tmp_path), envmap=str(bad))


# --------------------------------------------------------------------------- the viewer
@pytest.mark.parametrize("envmap", [None, "none", "studio"])
def test_view_sets_the_environment_before_the_engine(tmp_path, capsys, monkeypatch, envmap):
    """`hybridgi view --envmap`: the scene handed to the server (which starts the engine) already has it."""
    import hybridgi.viewer.server as server
    got = {}
    monkeypatch.setattr(server, "serve", lambda sc, **kw: got.setdefault("scene", sc))
    p = _json_scene(tmp_path) if envmap == "studio" else _gltf(tmp_path)
    args = ["view", str(p), "--no-browser", "--device", "cpu"] + (["--envmap", envmap] if envmap else [])
    assert cli.main(args) == 0
    err = capsys.readouterr().err
    studio = [n for n in got["scene"].nodes() if isinstance(n.kernel, hg.EnvmapKernel)]
    assert len(studio) == (0 if envmap == "none" else 1)
    assert ("default studio environment" in err) == (envmap is None)


HELMET = (Path(__file__).resolve().parents[1] / ".." / "shared" / "scenes" / "gltf-damaged-helmet" / "glTF" /
          "DamagedHelmet.gltf").resolve()


@pytest.mark.skipif(not HELMET.is_file(), reason="the Damaged Helmet is in ../shared only (CC BY-NC: never copied)")
def test_damaged_helmet_is_lit_by_default():
    """The issue's case: the helmet rendered black without a warning; now it gets the studio environment."""
    with pytest.warns(SceneWarning) as rec:
        sc = hg.load_file(HELMET, envmap="auto", width=16, height=16)
    assert any("default studio environment" in str(w.message) for w in rec)
    assert hg.render(sc, spp=2, threads=2).mean() > 0.05


def test_npz_scene_without_light_warns(tmp_path, capsys):
    arr = tmp_path / "dark.npz"
    hg.save_scene_arrays(hg.load_file(_json_scene(tmp_path)), arr)
    rc, err, img = _render_cli(capsys, arr, tmp_path / "n.exr")
    assert rc == 0, err
    w = _warnings(err)
    assert len(w) == 1 and str(arr) in w[0] and "render black" in w[0], err
    assert np.all(img == 0)
    rc, err, _ = _render_cli(capsys, arr, tmp_path / "m.exr", "--envmap", "studio")  # no graph to add it to
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "scene arrays (.npz)" in err, err


@pytest.mark.parametrize("emission", [0.0, 2.0])
def test_emissive_medium_counts_as_a_light(tmp_path, emission):
    """storage.emitters: an emissive medium (MEDIUM_EMISSIVE) is a light; the same medium without emission
    is not (the control)."""
    from hybridgi.scene.storage import scene_emitters
    doc = json.loads(_json_scene(tmp_path).read_text())
    doc["media"] = {"glow": {"type": "homogeneous", "sigma_t": 1, "albedo": 0.5, "emission": emission}}
    doc["materials"]["null"] = {"type": "bsdf", "components": [{"type": "null"}]}
    doc["kernels"]["cube"] = {"type": "cube"}
    doc["nodes"].append({"name": "box", "kernel": "cube", "material": "null", "interior": "glow",
                         "transform": [{"translate": [0, 0, 1]}, {"scale": 0.3}]})
    p = tmp_path / "glow.json"
    p.write_text(json.dumps(doc))
    sc = hg.load_file(p)
    assert scene_emitters(sc) == ({"medium": 1} if emission else {})
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        hg.with_environment(sc, "none", source=p)
    assert [str(w.message) for w in rec if "render black" in str(w.message)] == ([] if emission else [
        f"{p}: the scene has no light (no emitter, light or emissive medium): it will render black"])
