"""Mitsuba 3 XML importer (hybridgi.loaders.mitsuba), the .serialized mesh reader, the JSON
writer behind `hybridgi convert IN OUT.json`, and the comparison with a Mitsuba 3 render of the
same XML file (tests/data/references/mitsuba_cbox_rgb.npz, scripts/make_xml_references.py)."""
import json
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from hybridgi._core import testing
from hybridgi.errors import SceneError, SceneWarning
from hybridgi.codecs.mitsuba_vol import write_vol
from hybridgi.io.serialized import load_serialized, mesh_count, write_serialized
from hybridgi.loaders import json_scene
from hybridgi.loaders.json_writer import scene_to_dict, write_file
from hybridgi.loaders.mitsuba import UnsupportedError

from test_render import assert_matches_reference, block_z, compare_to_reference, load_reference, noise_variance

DATA = Path(__file__).parent / "data" / "mitsuba"
CBOX = DATA / "cbox" / "cbox-rgb.xml"
SRC = str(Path(hg.__file__).resolve().parent.parent)


def scene_file(tmp_path, body, name="scene.xml"):
    """Write `<scene version="3.0.0">` + body + `</scene>`; line 1 is the scene tag."""
    p = tmp_path / name
    p.write_text('<scene version="3.0.0">\n' + body.strip("\n") + "\n</scene>\n")
    return p


def line_of(path, needle, nth=0):
    return [i for i, ln in enumerate(Path(path).read_text().splitlines(), 1) if needle in ln][nth]


def load_quiet(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing to warn about in a supported scene
        return hg.load_file(path, **kw)


RECT = '<shape type="rectangle"/>'
CAMERA = ('<sensor type="perspective"><float name="fov" value="40"/><film type="hdrfilm">'
          '<integer name="width" value="16"/><integer name="height" value="16"/><rfilter type="box"/></film></sensor>')
SENSOR = CAMERA + '<integrator type="path"/>'  # a sensor and an integrator: nothing to warn about


# --------------------------------------------------------------------------- the Cornell box
def test_cbox_rgb_loads_as_mitsuba_defines_it():
    s = load_quiet(CBOX)
    names = [n.name for n in s.root.children]
    assert names == ["cbox_luminaire", "cbox_floor", "cbox_ceiling", "cbox_back", "cbox_greenwall",
                     "cbox_redwall", "cbox_smallbox", "cbox_largebox"]
    lum = s.find("cbox_luminaire")
    assert lum.emitter.radiance == (18.387, 10.9873, 2.75357)
    assert lum.material.name == "light" and lum.material.reflectance == (0.936461, 0.740433, 0.705267)
    np.testing.assert_array_equal(lum.transform[:3, 3], [0, -0.5, 0])
    assert s.find("cbox_floor").material is s.find("cbox_back").material  # one bsdf, one Material
    assert s.find("cbox_smallbox").material.reflectance == (0.45, 0.3, 0.9)
    cam = s.camera
    assert (cam.fov, cam.fov_axis, cam.width, cam.height) == (39.3077, "smaller", 256, 256)
    np.testing.assert_allclose(cam.to_world, [[1, 0, 0, 278], [0, 1, 0, 273], [0, 0, 1, -800], [0, 0, 0, 1]])
    assert (s.integrator.max_depth, s.integrator.rr_depth) == (6, 5)
    assert s.find("cbox_smallbox").kernel.normals is not None  # smooth normals, as Mitsuba computes them


def test_cbox_params_override_defaults():
    s = load_quiet(CBOX, params={"res": 32, "max_depth": 3})
    assert (s.camera.width, s.camera.height, s.integrator.max_depth) == (32, 32, 3)


def _cbox_render(scene, spp, device):
    s = hg.Session(scene, seed=11, device=device)
    s.render_pass(spp)
    return s.image(), s.variance()


def test_cbox_rgb_matches_mitsuba(device):
    spp = 128
    img, var = _cbox_render(load_quiet(CBOX), spp, device)
    assert_matches_reference(img, var, "mitsuba_cbox_rgb.npz", spp)


def test_a_wrong_xml_scene_fails_the_mitsuba_comparison(device):
    # The comparison must be able to fail: the same file with a 3% darker light is caught.
    ref_mean, ref_se, ref_spp = load_reference("mitsuba_cbox_rgb.npz")
    scene = load_quiet(CBOX)
    lum = scene.find("cbox_luminaire")
    lum.emitter = hg.AreaEmitter(radiance=tuple(0.97 * np.array(lum.emitter.radiance)))
    img, var = _cbox_render(scene, 64, device)  # half the samples of the real comparison: still caught
    z = block_z(img, ref_mean, noise_variance(var, ref_se, ref_spp, 64))
    assert (2 * stats.norm.sf(np.abs(z))).min() < 0.01 / z.size



# --------------------------------------------------------------------------- an emitter without a bsdf
AREA_NO_BSDF = DATA / "emitters" / "area_no_bsdf.xml"


def _area_no_bsdf(device, seed, spp=512, light_material=None):
    scene = load_quiet(AREA_NO_BSDF)
    if light_material is not None:  # for the negative controls
        scene.find("light").material = light_material
    s = hg.Session(scene, seed=seed, device=device)
    s.render_pass(spp)
    return s.image(), s.variance()


def _mean_z(img, var, name):
    """z-scores of the per-channel image means against the reference's (both noises)."""
    ref_mean, ref_se, _ = load_reference(name)
    n = img.shape[0] * img.shape[1]
    se = np.sqrt(var.sum(axis=(0, 1)) + (ref_se.astype(np.float64) ** 2).sum(axis=(0, 1))) / n
    return (img.mean(axis=(0, 1)) - ref_mean.mean(axis=(0, 1))) / se


def test_an_emitter_without_bsdf_is_black_as_in_mitsuba(device):
    # Mitsuba 3 gives a shape with an emitter and no bsdf a black diffuse BSDF (reflectance 0), and its
    # default diffuse 0.5 only to shapes without an emitter: with 0.5 the light reflects the room's light.
    s = load_quiet(AREA_NO_BSDF)
    assert s.find("light").material.reflectance == (0.0, 0.0, 0.0)
    assert s.find("floor").material.reflectance == (0.8, 0.8, 0.8)
    img, var = _area_no_bsdf(device, seed=21)
    assert_matches_reference(img, var, "mitsuba_area_no_bsdf.npz", 512)
    z = _mean_z(img, var, "mitsuba_area_no_bsdf.npz")
    assert np.abs(z).max() < 4, z


@pytest.mark.parametrize("reflectance", [0.5, 0.12])
def test_a_reflecting_emitter_fails_the_comparison(device, reflectance):
    # Negative controls: the old default (diffuse 0.5 on the light: the image 6-7% too bright) and a
    # faint 0.12 (about 1.5% too bright) are both rejected by the test above's statistics.
    img, var = _area_no_bsdf(device, seed=22, light_material=hg.Material("grey", reflectance=(reflectance,) * 3))
    ref_mean, ratio, z, p_min = compare_to_reference(img, var, "mitsuba_area_no_bsdf.npz", 512)
    mean_z = _mean_z(img, var, "mitsuba_area_no_bsdf.npz")
    assert ratio > 1.15 or p_min < 0.01 / z.size or np.abs(mean_z).max() >= 4, (ratio, np.abs(z).max(), mean_z)

# --------------------------------------------------------------------------- sdfgrid
def _sphere_vol(path, n=24, r=0.3):
    """A sphere's signed distance sampled at Mitsuba's sdfgrid positions (i, j, k) / (n - 1)."""
    g = np.arange(n) / (n - 1)
    z, y, x = np.meshgrid(g, g, g, indexing="ij")
    write_vol(path, np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2) - r,
              bbox=((5, 5, 5), (6, 6, 6)))  # the box in the file is ignored, as in Mitsuba


SDFGRID = ('<shape type="sdfgrid" id="ball"><string name="filename" value="sphere.vol"/>'
           '<string name="normals" value="analytic"/>'
           '<transform name="to_world"><translate value="-0.5"/><scale value="2"/></transform></shape>')


def test_sdfgrid_hits_match_the_analytic_sphere(tmp_path, device):
    # The grid spans [0, 1]^3 before to_world: the sphere (centre 0.5, radius 0.3) becomes radius 0.6 at 0.
    from hybridgi.scene.analytic.isosurface import IsosurfaceKernel
    _sphere_vol(tmp_path / "sphere.vol")
    s = load_quiet(scene_file(tmp_path, SDFGRID + SENSOR))
    ball = s.find("ball")
    assert isinstance(ball.kernel, IsosurfaceKernel) and ball.kernel.iso == 0.0
    rng = np.random.default_rng(8)
    xy = rng.uniform(-0.8, 0.8, (4000, 2))
    o = np.concatenate([xy, np.full((4000, 1), 3.0)], axis=1).astype(np.float32)
    d = np.tile(np.array([[0, 0, -1]], np.float32), (4000, 1))
    session = hg.Session(s, device=device)
    t = session.ray_intersect(o, d)["t"]
    rho = np.linalg.norm(xy, axis=1)
    inside, outside = rho < 0.58, rho > 0.62  # the silhouette, within the interpolation error
    assert inside.sum() > 1500 and outside.sum() > 1500
    assert np.isfinite(t[inside]).all() and not np.isfinite(t[outside]).any()
    hit = o[inside] + t[inside, None] * d[inside]
    r = np.linalg.norm(hit, axis=1)
    # The trilinear interpolant of a sphere's distance on 24^3 samples lies within 0.0032 of it (placed half a voxel
    # off: 0.074); it is convex, so the surface is slightly inside.
    assert np.abs(r - 0.6).max() < 0.005 and np.median(r) < 0.6
    _, _, p, ng, _ = testing.surfaces(session._core, o[inside], d[inside], np.full(inside.sum(), np.inf, np.float32))
    outward = np.sum(ng * p / np.linalg.norm(p, axis=1, keepdims=True), axis=1)
    assert outward.min() > 0.99  # negative inside: the normal points out


def test_sdfgrid_bad_vol_files_name_the_file(tmp_path):
    vol = tmp_path / "sphere.vol"
    p = scene_file(tmp_path, SDFGRID + SENSOR)
    line = line_of(p, "sdfgrid")
    _sphere_vol(vol, n=4)
    good = vol.read_bytes()
    cases = [(good[:40], "the file has 40 bytes; the header alone needs 48"),
             (good[:-8], "need 64 float32 values (256 bytes after the header), the file has 248 bytes (truncated?)"),
             (b"XOL" + good[3:], "expected the magic bytes 'VOL'"),
             (good[:3] + bytes([2]) + good[4:], "version 2; expected 3"),
             (good[:4] + (3).to_bytes(4, "little") + good[8:], "encoding 3; expected 1 (float32")]
    for data, msg in cases:
        vol.write_bytes(data)
        with pytest.raises(SceneError, match=re.escape(f"{p}:{line}: shape type 'sdfgrid' (id 'ball'): {vol}: ")
                           + ".*" + re.escape(msg)):
            hg.load_file(p, lenient=True)
    write_vol(vol, np.zeros((4, 4, 4, 3)))
    with pytest.raises(SceneError, match=re.escape(f"{vol}: the grid has 3 channels; an sdfgrid takes 1")):
        hg.load_file(p)
    vol.unlink()
    with pytest.raises(SceneError, match=re.escape("<string name=\"filename\">: file 'sphere.vol' not found")):
        hg.load_file(p)
    p.write_text(p.read_text().replace("analytic", "flat"))
    with pytest.raises(SceneError, match="normals must be 'smooth' or 'analytic', got 'flat'"):
        hg.load_file(p)


def test_sdfgrid_default_normals_warn(tmp_path):
    _sphere_vol(tmp_path / "sphere.vol", n=4)
    p = scene_file(tmp_path, SDFGRID.replace('<string name="normals" value="analytic"/>', "") + SENSOR)
    with pytest.warns(SceneWarning, match="Mitsuba's default 'smooth' normals"):
        hg.load_file(p)


# --------------------------------------------------------------------------- convert to JSON
@pytest.mark.parametrize("which", ["xml-cbox", "cornell_box"])
def test_json_round_trip_renders_identically(tmp_path, which, device):
    scene = load_quiet(CBOX) if which == "xml-cbox" else hg.cornell_box()
    out = tmp_path / "sub" / "scene.json"
    out.parent.mkdir()
    write_file(scene, out)
    d = json.loads(out.read_text())
    json_scene.validate(d, str(out))  # the schema accepts it
    if which == "xml-cbox":  # mesh files are referenced, relative to OUT's folder
        files = [k["file"] for k in d["kernels"].values()]
        assert len(files) == 8 and all(not Path(f).is_absolute() for f in files)
        assert all((out.parent / f).resolve() == (DATA / "cbox" / "meshes" / Path(f).name).resolve() for f in files)
    else:
        assert d["kernels"] == {"rectangle": {"type": "rectangle"}, "cube": {"type": "cube"}}
    back = hg.load_file(out)
    assert [n.name for n in back.nodes()[1:]] == [n.name for n in scene.nodes()[1:]]
    for s in (scene, back):
        s.camera.width, s.camera.height = 24, 20
    a, b = hg.render(scene, device=device, spp=4, seed=9), hg.render(back, device=device, spp=4, seed=9)
    assert a.tobytes() == b.tobytes()


def test_json_writer_inlines_generated_and_changed_meshes(tmp_path, device):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 0.25\nf 1/1 2/2 3/3\n")
    p = scene_file(tmp_path, '''
<shape type="obj" id="plain"><string name="filename" value="tri.obj"/></shape>
<shape type="obj" id="flipped"><string name="filename" value="tri.obj"/><boolean name="flip_normals" value="true"/></shape>
<shape type="obj" id="faceted"><string name="filename" value="tri.obj"/><boolean name="face_normals" value="true"/></shape>
<shape type="obj" id="raw-uv"><string name="filename" value="tri.obj"/><boolean name="flip_tex_coords" value="false"/></shape>
<shape type="rectangle" id="r"><boolean name="flip_normals" value="true"/></shape>
<emitter type="point"><point name="position" x="0" y="0" z="1"/></emitter>
''' + SENSOR)
    scene = load_quiet(p)
    d = scene_to_dict(scene, tmp_path)
    k = d["kernels"]
    assert k["tri"] == {"type": "mesh", "file": "tri.obj"}
    assert k["tri-3"] == {"type": "mesh", "file": "tri.obj", "face_normals": True}
    assert "positions" in k["tri-2"] and k["tri-2"]["indices"] == [[2, 1, 0]]  # flipped: written inline
    assert k["tri-4"]["uvs"] == [[0, 0], [1, 0], [0, 0.25]]  # the file's own v, unlike the JSON loader's
    assert k["rectangle"] == {"type": "rectangle", "flip_normals": True}  # analytic, flipped
    assert k["point"] == {"type": "point", "intensity": [1.0, 1.0, 1.0]}
    write_file(scene, tmp_path / "out.json")
    back = hg.load_file(tmp_path / "out.json")
    assert hg.render(scene, device=device, spp=2, seed=1).tobytes() == hg.render(back, device=device, spp=2, seed=1).tobytes()


# --------------------------------------------------------------------------- not supported
UNSUPPORTED = [
    ("bsdf", "principled", "blendbsdf"), ("bsdf", "measured", "diffuse"), ("bsdf", "hair", "plastic"),
    ("emitter", "timed_sunsky", "sunsky"), ("emitter", "projector", "spot"),
    ("shape", "ellipsoids", "sphere"), ("shape", "bsplinecurve", "cylinder"),
    ("integrator", "prbvolpath", "volpath"), ("integrator", "ptracer", "path"), ("texture", "mesh_attribute", "bitmap"),
]



def test_supported_types_come_from_the_registry(tmp_path, monkeypatch):
    from hybridgi.loaders.mitsuba import PLUGINS, TRANSLATORS, supported, translator
    assert supported("integrator") == ["bdpt", "direct", "moment", "path", "volpath", "volpathmis"]
    assert all(t in PLUGINS[k] for k, t in TRANSLATORS)
    p = scene_file(tmp_path, f'{RECT}\n{CAMERA}\n<integrator type="depth"/>')
    with pytest.raises(UnsupportedError, match=re.escape("integrator type 'depth' is not supported (hybridgi supports: "
                                                         "bdpt, direct, moment, path, volpath, volpathmis)")):
        hg.load_file(p)
    monkeypatch.setitem(TRANSLATORS, ("integrator", "depth"), lambda b, obj, u: hg.Integrator(type="raycast"))
    assert "depth" in supported("integrator") and hg.load_file(p).integrator.type == "raycast"
    with pytest.raises(ValueError, match="is no Mitsuba 3 plugin"):
        translator("integrator", "dpeth")(lambda b, obj, u: None)

@pytest.mark.parametrize("tag,type_,listed", UNSUPPORTED)
def test_unsupported_types_name_file_line_and_what_is_supported(tmp_path, tag, type_, listed):
    elem = f'<{tag} type="{type_}"/>'
    if tag == "bsdf":
        elem = f'<shape type="rectangle">\n  <bsdf type="{type_}"/>\n</shape>'
    p = scene_file(tmp_path, f"{RECT}\n{CAMERA if tag == 'integrator' else SENSOR}\n{elem}")
    line = line_of(p, f'type="{type_}"')
    with pytest.raises(UnsupportedError, match=re.escape(
            f"{p}:{line}: {tag} type '{type_}' is not supported (hybridgi supports: ")) as e:
        hg.load_file(p)
    assert listed in str(e.value)
    with pytest.warns(SceneWarning, match=re.escape(f"{p}:{line}: {tag} type '{type_}' is not supported")):
        s = hg.load_file(p, lenient=True)
    kept = [n.name for n in s.root.children]
    if tag == "shape":
        assert kept == ["rectangle"]  # the unsupported shape is dropped
    elif tag == "bsdf":
        assert kept == ["rectangle", "rectangle-2"] and s.root.children[1].material.name == "default"
    elif tag == "integrator":
        assert s.integrator.max_depth == -1  # Mitsuba's default path tracer


def test_textured_and_spectral_values_are_reported(tmp_path):
    p = scene_file(tmp_path, f'''
<texture type="mesh_attribute" id="checks"/>
<shape type="rectangle"><bsdf type="diffuse"><ref name="reflectance" id="checks"/></bsdf></shape>
<shape type="cube"><bsdf type="diffuse"><spectrum name="reflectance" value="400:0.1, 700:0.5"/></bsdf>
  <emitter type="area"><spectrum name="radiance" value="2"/></emitter></shape>
{SENSOR}''')
    with pytest.raises(UnsupportedError, match=rf"scene.xml:{line_of(p, 'mesh_attribute')}: texture type "
                                               r"'mesh_attribute' is not supported \(hybridgi supports: bitmap"):
        hg.load_file(p)
    with pytest.warns(SceneWarning) as rec:
        s = hg.load_file(p, lenient=True)
    msgs = [str(w.message) for w in rec]
    assert any(f"scene.xml:{line_of(p, '400:0.1')}:" in m and "spectral values" in m for m in msgs)
    assert any("texture type 'mesh_attribute' is not supported (hybridgi supports:" in m for m in msgs)
    assert [n.material.name for n in s.root.children] == ["default", "default"]
    assert s.find("cube").emitter.radiance == (2.0, 2.0, 2.0)  # a one-number spectrum is grey


@pytest.mark.parametrize("name", ["cbox.xml", "cbox-spectral.xml"])
def test_spectral_cbox_is_refused_clearly(name):
    p = DATA / "cbox" / name
    with pytest.raises(UnsupportedError, match=r"cbox.*\.xml:\d+: bsdf type 'diffuse' \(id '\w+'\): reflectance: "
                                               r"spectral values .* hybridgi renders in RGB"), warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        hg.load_file(p)
    with pytest.warns(SceneWarning) as rec:
        s = hg.load_file(p, lenient=True)
    assert any("spectral values" in str(w.message) for w in rec)
    assert len(s.root.children) == 8 and all(n.material.name == "default" for n in s.root.children)


def test_matpreview_loads(tmp_path):
    src = DATA / "matpreview" / "matpreview.xml"
    # Stand-ins for its 857 kB matpreview.serialized (three meshes) and its envmap.exr.
    p = tmp_path / "matpreview.xml"
    p.write_text(src.read_text())
    tri = {"positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "indices": [[0, 1, 2]], "uvs": [[0, 0], [1, 0], [0, 1]]}
    write_serialized(tmp_path / "matpreview.serialized", [tri, dict(tri, normals=[[0, 0, 1]] * 3), tri])
    hg.write_image(tmp_path / "envmap.exr", np.ones((8, 16, 3), np.float32))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every element is supported now (the gaussian rfilter too)
        s = hg.load_file(p)
    assert (s.camera.filter, s.camera.filter_stddev, s.camera.filter_radius) == ("gaussian", 0.5, 2.0)
    assert any(isinstance(n.kernel, hg.EnvmapKernel) for n in s.nodes())
    mats = {n.name: n.material for n in s.root.children if n.material is not None}
    assert {k: m.name for k, m in mats.items()} == {"shape-plane": "bsdf-plane", "shape-matpreview-interior":
                                                    "bsdf-diffuse", "shape-matpreview-exterior": "bsdf-matpreview"}
    plastic = mats["shape-matpreview-exterior"].components[0]
    assert plastic.type == "plastic" and plastic.params["diffuse_reflectance"] == (0.94, 0.271, 0.361)
    assert abs(plastic.params["eta"] - 1.9 / 1.000277) < 1e-9 and plastic.params["nonlinear"] is False
    checks = mats["shape-plane"].components[0].weight_texture
    np.testing.assert_allclose(checks.uv_transform, [[8, 0, 0], [0, 8, 0]])
    np.testing.assert_allclose(checks.texels[..., 0], [[0.4, 0.2], [0.2, 0.4]])
    assert (s.camera.width, s.camera.height, s.integrator.max_depth) == (683, 512, -1)


def test_veach_mis_loads():
    p = DATA / "veach_mis" / "veach_mis.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # spheres, roughplastic and the gaussian rfilter are all supported
        warnings.filterwarnings("ignore", ".*the scene has no integrator")  # the file has none: Mitsuba's default
        s = hg.load_file(p)
    names = [n.name for n in s.root.children]
    assert names[5:] == ["plate1", "plate2", "plate3", "plate4", "floor"] and len(names) == 10, names
    radii = sorted(n.kernel.radius for n in s.root.children[:5])
    np.testing.assert_allclose(radii, [0.03333, 0.1, 0.3, 0.5, 0.9])
    plate = s.find("plate1").material.components[0]
    assert plate.type == "rough_plastic" and plate.params["distribution"] == "beckmann"  # Mitsuba's default
    assert (plate.params["alpha"], plate.params["eta"]) == (0.005, 2 / 1.000277)
    assert s.find("floor").material.reflectance == (0.4, 0.4, 0.4)
    assert (s.camera.width, s.camera.height, s.camera.fov, s.camera.fov_axis) == (768, 512, 28.0, "smaller")
    np.testing.assert_allclose(s.camera.to_world[:3, 3], [0, 2, 15])  # the two scale x=-1 cancel


# --------------------------------------------------------------------------- the XML language
def test_include_default_and_params(tmp_path):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "inner.xml").write_text(
        '<scene version="3.0.0"><default name="w" value="24"/>'
        '<bsdf type="diffuse" id="grey"><float name="reflectance" value="$refl"/></bsdf></scene>')
    (tmp_path / "parts" / "outer.xml").write_text(  # relative to the including file: parts/inner.xml
        '<scene version="3.0.0"><include filename="inner.xml"/></scene>')
    p = scene_file(tmp_path, '''
<default name="refl" value="0.25"/>
<include filename="parts/outer.xml"/>
<shape type="rectangle"><ref id="grey"/></shape>
<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="$w"/>
  <integer name="height" value="\\$w"/></film></sensor>
<integrator type="path"/>''')
    with pytest.raises(SceneError, match=r"scene.xml:6: <integer> attribute value=\"\\\$w\": expected an integer|"
                                         r"expected an integer, got '\$w'"):
        hg.load_file(p)  # \$ escapes the dollar sign: "$w" is no integer
    p.write_text(p.read_text().replace("\\$w", "$w"))
    s = hg.load_file(p)  # no rfilter: Mitsuba's default gaussian
    assert s.camera.filter == "gaussian"
    assert s.root.children[0].material.reflectance == (0.25, 0.25, 0.25)
    assert (s.camera.width, s.camera.height) == (24, 24)
    s = hg.load_file(p, params={"refl": 0.5, "w": "8"})
    assert s.root.children[0].material.reflectance == (0.5,) * 3 and s.camera.width == 8
    with pytest.warns(SceneWarning, match="parameter 'nope' is not used"):
        hg.load_file(p, params={"nope": 1})


def test_undefined_param_and_include_errors(tmp_path):
    p = scene_file(tmp_path, '<shape type="rectangle"><float name="x" value="$missing_one"/></shape>')
    with pytest.raises(SceneError, match=r"scene.xml:2: <float> attribute value=\"\$missing_one\": "
                                         r"undefined parameter \$missing_one"):
        hg.load_file(p)
    (tmp_path / "a.xml").write_text('<scene version="3.0.0">\n<include filename="b.xml"/></scene>')
    (tmp_path / "b.xml").write_text('<scene version="3.0.0">\n\n<include filename="a.xml"/></scene>')
    with pytest.raises(SceneError, match=r"b.xml:3: <include filename=\"a.xml\">: include cycle "
                                         r"\(a.xml -> b.xml -> a.xml\)"):
        hg.load_file(tmp_path / "a.xml")
    p = scene_file(tmp_path, '<include filename="nothere.xml"/>')
    with pytest.raises(SceneError, match=r"scene.xml:2: <include filename=\"nothere.xml\">: file not found"):
        hg.load_file(p)


@pytest.mark.parametrize("body,fragment", [
    ('<shape type="rectangle">\n<float name="x" value="1"</shape>',
     ":3:26: malformed XML: not well-formed (invalid token)"),
    ('<shape type="rectangle"/>\n<shape>', ":4:3: malformed XML: mismatched tag"),
    ('<foo/>', ":2: unknown element <foo>"),
    ('<shape type="rectangle" colour="red"/>', ":2: shape type 'rectangle': unexpected attribute 'colour'"),
    ('<shape/>', ":2: <shape>: missing attribute 'type'"),
    ('<shape type="rectangle"><rgb name="c" value="1, 2"/></shape>',
     ':2: <rgb name="c">: expected 1 or 3 numbers, got \'1, 2\''),
    ('<sensor type="perspective"><float name="fov" value="wide"/></sensor>',
     ':2: <float name="fov">: value: expected a number, got \'wide\''),
    ('<shape type="rectangle"><ref id="nobody"/></shape>', ":2: <ref id=\"nobody\">: no object with id 'nobody'"),
    ('<bsdf type="diffuse" id="a"/>\n<bsdf type="diffuse" id="a"/>',
     ":3: bsdf type 'diffuse' (id 'a'): duplicate id 'a'"),
    ('<shape type="obj"/>', ":2: shape type 'obj': missing <string name=\"filename\""),
    ('<shape type="obj"><string name="filename" value="none.obj"/></shape>', ":2: <string name=\"filename\">: file "
                                                                            "'none.obj' not found"),
    ('<shape type="rectangle"><bsdf type="diffuse"/><bsdf type="diffuse"/></shape>', ":2: shape type 'rectangle': "
                                                                                    "a shape takes one bsdf"),
    ('<translate x="1"/>', ":2: <translate> may only appear inside a <transform>"),
    ('<shape type="rectangle"><transform name="to_world"><rotate angle="3"/></transform></shape>',
     ":2: <rotate>: the rotation axis is zero"),
    ('<shape type="rectangle"><transform name="to_world"><scale x="0"/></transform></shape>',
     ":2: shape type 'rectangle': to_world is singular"),
    ('<shape type="rectangle"><float name="radius" value="1"/></shape>',
     ":2: shape type 'rectangle': parameter 'radius' is not supported"),
    ('<emitter type="area"><rgb name="radiance" value="1"/></emitter>',
     ":2: emitter type 'area': an area emitter must be inside a <shape>"),
    ('<integrator type="path"><integer name="max_depth" value="0"/></integrator>',
     ":2: integrator type 'path': integrator max_depth must be -1 or an integer >= 1"),
    ('<shape type="rectangle"><bsdf type="difuse"/></shape>', ":2: unknown bsdf type 'difuse' (not a Mitsuba 3 plugin"),
])
def test_errors_name_file_line_and_element(tmp_path, body, fragment):
    p = scene_file(tmp_path, body)
    with pytest.raises(SceneError) as e:
        hg.load_file(p)
    assert str(e.value).startswith(str(p) + ":"), str(e.value)
    assert fragment in str(e.value), str(e.value)


def test_bad_version_and_root(tmp_path):
    (tmp_path / "v.xml").write_text('<scene version="0.6.0"/>')
    with pytest.raises(SceneError, match=r"v.xml:1: <scene>: version 0.6.0 is not supported"):
        hg.load_file(tmp_path / "v.xml")
    (tmp_path / "r.xml").write_text('<bsdf type="diffuse"/>')
    with pytest.raises(SceneError, match=r"r.xml:1: root element is <bsdf>"):
        hg.load_file(tmp_path / "r.xml")
    (tmp_path / "e.xml").write_text('<!DOCTYPE s [<!ENTITY a "aaaa">]><scene version="3.0.0"/>')
    with pytest.raises(SceneError, match=r"e.xml:1:\d+: XML entity declarations are not allowed"):
        hg.load_file(tmp_path / "e.xml")
    with pytest.raises(SceneError, match="missing.xml: scene file not found"):
        hg.load_file(tmp_path / "missing.xml")


def test_transforms_compose_like_mitsuba(tmp_path):
    # expected values read from Mitsuba 3.9.1 (scalar_rgb) for this very XML
    p = scene_file(tmp_path, '''
<shape type="rectangle"><transform name="to_world">
  <translate x="1" y="2" z="3"/><rotate value="0, 1, 1" angle="30"/><scale x="2" y="0.5"/>
  <matrix value="1 0.5 0  0 1 0  0 0 1"/><rotate x="1" angle="-90"/><scale value="3"/>
  <translate value="0.25"/>
</transform></shape>
<sensor type="perspective"><string name="focal_length" value="35mm"/>
  <transform name="to_world"><lookat origin="1, 2, 3" target="2, 0, -1"/></transform>
  <film type="hdrfilm"><integer name="width" value="300"/><integer name="height" value="200"/>
  <rfilter type="box"/></film></sensor><integrator type="path"/>''')
    with pytest.warns(SceneWarning, match=r"scene.xml:3: <rotate>: the axis \(0.0, 1.0, 1.0\) is not of unit length"):
        s = hg.load_file(p)
    n = s.root.children[0]
    corners = np.array([[-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0]], np.float64)  # the rectangle's
    world = corners @ n.transform[:3, :3].T + n.transform[:3, 3]
    mitsuba = [[7.301442623138428, 9.651923179626465, -1.8528857231140137],
               [18.44374656677246, 6.651923656463623, -3.3528857231140137],
               [2.8014426231384277, 10.455771446228027, -4.852885723114014],
               [13.943746566772461, 7.455770969390869, -6.352885723114014]]
    np.testing.assert_allclose(world, mitsuba, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(s.camera.to_world, [  # <lookat> without up: Mitsuba's coordinate_system
        [0.05085137486457825, 0.9745743274688721, 0.2182178944349289, 1.0],
        [0.8982972502708435, 0.05085137486457825, -0.4364357888698578, 2.0],
        [-0.4364357888698578, 0.2182178944349289, -0.8728715777397156, 3.0], [0, 0, 0, 1]], atol=1e-6)
    from hybridgi.render import camera_tangents
    tx, _ = camera_tangents(s.camera)
    assert np.degrees(2 * np.arctan(tx)) == pytest.approx(54.43222427368164, rel=1e-6)  # Mitsuba's x_fov


def test_mitsuba_defaults(tmp_path):
    p = scene_file(tmp_path, '<shape type="cube"/>\n<sensor type="perspective"/>')
    with pytest.warns(SceneWarning) as rec:
        s = hg.load_file(p)
    msgs = " | ".join(str(w.message) for w in rec)
    assert "has no film; using Mitsuba's default 768x576" in msgs and "the scene has no integrator" in msgs
    assert (s.camera.width, s.camera.height, s.camera.fov_axis) == (768, 576, "diagonal")  # 50mm lens
    assert (s.integrator.max_depth, s.integrator.rr_depth) == (-1, 5)
    p = scene_file(tmp_path, '<shape type="cube"/>\n<integrator type="path"/>')
    with pytest.warns(SceneWarning, match="no sensor; using a default camera"):
        s = hg.load_file(p)
    assert (s.camera.fov, s.camera.fov_axis) == (45.0, "x")
    np.testing.assert_allclose(s.camera.to_world[:3, 3], [0, 0, -1 - 1 / np.tan(np.radians(22.5))])
    p = scene_file(tmp_path, '<sensor type="perspective"><float name="fov" value="30"/>'
                             '<film type="hdrfilm"><rfilter type="gaussian"><float name="stddev" value="0.3"/>'
                             '</rfilter></film></sensor><integrator type="path"/>')
    s = hg.load_file(p)
    assert s.camera.fov_axis == "x"  # Mitsuba's default axis
    assert (s.camera.filter, s.camera.filter_stddev, s.camera.filter_radius) == ("gaussian", 0.3, 1.2)
    p.write_text(p.read_text().replace('<rfilter type="gaussian"><float name="stddev" value="0.3"/></rfilter>',
                                       '<rfilter type="mitchell"/>'))
    with pytest.warns(SceneWarning, match="rfilter type 'mitchell': hybridgi has box, tent and gaussian"):
        s = hg.load_file(p)
    assert s.camera.filter == "gaussian"


@pytest.mark.parametrize("old,new", [('<rfilter type="box"/>', '<rfilter type="gausian"/>'),
                                     ('<film type="hdrfilm">', '<sampler type="indepedent"/><film type="hdrfilm">')])
def test_misspelt_sampler_and_rfilter_types_are_errors(tmp_path, old, new):
    # Mitsuba refuses an unknown plugin name; hybridgi used to take any sampler and filter name.
    p = scene_file(tmp_path, f"{RECT}\n{SENSOR.replace(old, new)}")
    kind, t = ("rfilter", "gausian") if "gausian" in new else ("sampler", "indepedent")
    with pytest.raises(SceneError, match=re.escape(f"{p}:{line_of(p, t)}: unknown {kind} type '{t}' (not a Mitsuba 3 plugin; "
                                                   f"hybridgi supports: ")):
        hg.load_file(p)


def test_shapegroup_instances_share_kernels(tmp_path, device):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    p = scene_file(tmp_path, f'''
<shape type="shapegroup" id="group">
  <shape type="obj"><string name="filename" value="tri.obj"/>
    <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.2, 0.3"/></bsdf></bsdf></shape>
  <shape type="cube"><transform name="to_world"><scale value="0.5"/></transform></shape>
</shape>
<shape type="instance" id="left"><ref id="group"/><transform name="to_world"><translate x="-2"/></transform></shape>
<shape type="instance" id="right"><ref id="group"/><transform name="to_world"><translate x="2"/></transform></shape>
{SENSOR}''')
    s = load_quiet(p)
    left, right = s.find("left"), s.find("right")
    assert [c.name for c in left.children] == ["left/tri", "left/cube"]
    for a, b in zip(left.children, right.children):
        assert a is not b and a.kernel is b.kernel and a.material is b.material
        np.testing.assert_array_equal(a.transform, b.transform)
    assert left.transform[0, 3] == -2 and right.transform[0, 3] == 2
    assert left.children[1].transform[0, 0] == 0.5
    m = left.children[0].material
    assert m.two_sided and m.reflectance == (0.1, 0.2, 0.3)
    assert len({id(n.kernel) for n in s.nodes() if n.kernel is not None}) == 2
    d = scene_to_dict(s, tmp_path)  # converted to JSON, the kernels stay shared
    assert len(d["kernels"]) == 2 and d["kernels"]["tri"] == {"type": "mesh", "file": "tri.obj"}
    write_file(s, tmp_path / "groups.json")
    back = hg.load_file(tmp_path / "groups.json")
    assert back.find("left/tri").kernel is back.find("right/tri").kernel
    assert hg.render(s, device=device, spp=1).tobytes() == hg.render(back, device=device, spp=1).tobytes()
    bad = scene_file(tmp_path, '''<shape type="shapegroup" id="g"><shape type="rectangle">
<emitter type="area"/></shape></shape>''', name="bad.xml")
    with pytest.raises(UnsupportedError, match=r"bad.xml:3: emitter type 'area': an emitter inside a shapegroup"):
        hg.load_file(bad)


def test_point_light_and_area_emitter_by_ref(tmp_path):
    p = scene_file(tmp_path, f'''
<emitter type="point" id="lamp"><rgb name="intensity" value="5, 4, 3"/><point name="position" value="1, 2, 3"/></emitter>
<emitter type="point"><transform name="to_world"><translate y="7"/></transform></emitter>
<shape type="rectangle"><ref id="glow"/></shape>
<emitter type="area" id="glow"><float name="radiance" value="3"/></emitter>
{SENSOR}''')
    s = load_quiet(p)
    lamp = s.find("lamp")
    assert lamp.kernel.intensity == (5.0, 4.0, 3.0)
    np.testing.assert_array_equal(lamp.transform[:3, 3], [1, 2, 3])
    assert s.find("point").kernel.intensity == (1.0, 1.0, 1.0) and s.find("point").transform[1, 3] == 7
    assert s.find("rectangle").emitter.radiance == (3.0, 3.0, 3.0)
    p = scene_file(tmp_path, '<emitter type="point"><point name="position" value="0"/><transform name="to_world">'
                             '<translate x="1"/></transform></emitter>')
    with pytest.raises(SceneError, match="scene.xml:2: emitter type 'point': give either 'position' or 'to_world'"):
        hg.load_file(p)


def test_mesh_options(tmp_path):
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 0.25\n"
                                       "f 1/1 2/2 3/3 4/4\n")
    (tmp_path / "tri.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                      "property float z\nproperty float u\nproperty float v\nelement face 1\n"
                                      "property list uchar int vertex_indices\nend_header\n"
                                      "0 0 0 0 0\n1 0 0 1 0.25\n0 1 0 0 1\n3 0 1 2\n")
    p = scene_file(tmp_path, f'''
<shape type="obj" id="smooth"><string name="filename" value="quad.obj"/></shape>
<shape type="obj" id="faceted"><string name="filename" value="quad.obj"/><boolean name="face_normals" value="true"/></shape>
<shape type="obj" id="flipped"><string name="filename" value="quad.obj"/><boolean name="flip_normals" value="true"/></shape>
<shape type="ply" id="ply"><string name="filename" value="tri.ply"/></shape>
<shape type="cube" id="inside-out"><boolean name="flip_normals" value="true"/></shape>
{SENSOR}''')
    s = load_quiet(p)
    smooth, faceted, flipped = s.find("smooth").kernel, s.find("faceted").kernel, s.find("flipped").kernel
    np.testing.assert_allclose(smooth.normals, [[0, 0, 1]] * 4)
    assert faceted.normals is None
    np.testing.assert_array_equal(flipped.indices, smooth.indices[:, ::-1])
    np.testing.assert_allclose(flipped.normals, -smooth.normals)
    np.testing.assert_allclose(smooth.uvs[:, 1], [1, 1, 0, 0.75])  # OBJ: v -> 1 - v (flip_tex_coords)
    np.testing.assert_allclose(s.find("ply").kernel.uvs[:, 1], [0, 0.25, 1])  # PLY: as in the file
    cube = hg.scene.shapes.cube()
    np.testing.assert_array_equal(s.find("inside-out").kernel.normals, -cube.normals)


def test_serialized_reader(tmp_path):
    rng = np.random.default_rng(3)
    a = {"positions": rng.normal(size=(5, 3)), "indices": [[0, 1, 2], [2, 3, 4]], "name": "first"}
    b = {"positions": rng.normal(size=(3, 3)), "indices": [[0, 1, 2]], "normals": [[0, 0, 1]] * 3,
         "uvs": [[0, 0], [1, 0], [0, 1]], "face_normals": True}
    for double in (False, True):
        f = tmp_path / f"m{int(double)}.serialized"
        write_serialized(f, [a, b], double=double)
        assert mesh_count(f) == 2
        ka, kb = load_serialized(f, 0), load_serialized(f, 1)
        np.testing.assert_array_equal(ka.positions, np.asarray(a["positions"], np.float32))
        np.testing.assert_array_equal(ka.indices, a["indices"])
        assert ka.normals is None and ka.uvs is None and ka.name == "first" and not ka.face_normals
        np.testing.assert_array_equal(kb.uvs, b["uvs"])
        assert kb.normals is not None and kb.face_normals
    p = scene_file(tmp_path, f'''
<shape type="serialized"><string name="filename" value="m0.serialized"/></shape>
<shape type="serialized"><string name="filename" value="m0.serialized"/><integer name="shape_index" value="1"/></shape>
{SENSOR}''')
    s = load_quiet(p)
    k0, k1 = s.root.children[0].kernel, s.root.children[1].kernel
    assert k0.num_triangles == 2 and k0.normals is not None  # smooth normals computed
    assert k1.num_triangles == 1 and k1.normals is None      # the file's face-normals flag
    with pytest.raises(SceneError, match=r"m0.serialized: shape_index 2 is out of range \(the file has 2 meshes"):
        load_serialized(tmp_path / "m0.serialized", 2)
    raw = (tmp_path / "m0.serialized").read_bytes()
    (tmp_path / "bad.serialized").write_bytes(b"\x00\x00" + raw[2:])
    with pytest.raises(SceneError, match="not a Mitsuba .serialized file"):
        load_serialized(tmp_path / "bad.serialized")
    (tmp_path / "cut.serialized").write_bytes(raw[:30] + raw[-20:])
    with pytest.raises(SceneError, match="cut.serialized"):
        load_serialized(tmp_path / "cut.serialized")


# --------------------------------------------------------------------------- command line
def _cli(*args, cwd):
    os_ = __import__("os")
    env = {**os_.environ, "PYTHONPATH": SRC + os_.pathsep + os_.environ.get("PYTHONPATH", "")}  # keep e.g. /tmp/site
    return subprocess.run([sys.executable, "-m", "hybridgi", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_cli_render_convert_and_lenient(tmp_path):
    r = _cli("render", CBOX, "-o", tmp_path / "cbox.png", "--width", "16", "--height", "16", "--spp", "1",
             cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "cbox.png").is_file(), r.stderr
    r = _cli("convert", CBOX, tmp_path / "cbox.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert hg.load_file(tmp_path / "cbox.json").find("cbox_luminaire").emitter is not None
    veach = DATA / "veach_mis" / "veach_mis.xml"
    r = _cli("info", veach, cwd=tmp_path)
    assert r.returncode == 0 and "nodes        10" in r.stdout and "5 shape lights" in r.stdout, (r.stdout, r.stderr)



def test_new_materials_and_lights_map_onto_components(tmp_path, device):
    # Mitsuba's dielectric/conductor/roughconductor/roughdielectric/blendbsdf and spot/directional.
    body = f"""{SENSOR}
<shape type="rectangle"><bsdf type="dielectric"><string name="int_ior" value="water"/></bsdf></shape>
<shape type="rectangle"><bsdf type="conductor"/></shape>
<shape type="rectangle"><bsdf type="roughconductor"><string name="distribution" value="ggx"/>
  <float name="alpha_u" value="0.3"/><float name="alpha_v" value="0.1"/>
  <rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/></bsdf></shape>
<shape type="rectangle"><bsdf type="roughdielectric"><string name="distribution" value="ggx"/>
  <float name="alpha" value="0.2"/><float name="int_ior" value="1.33"/></bsdf></shape>
<shape type="rectangle"><bsdf type="blendbsdf"><float name="weight" value="0.25"/>
  <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf>
  <bsdf type="conductor"/></bsdf></shape>
<emitter type="spot"><float name="cutoff_angle" value="30"/><rgb name="intensity" value="5, 5, 5"/></emitter>
<emitter type="directional"><vector name="direction" value="0, 0, -1"/><rgb name="irradiance" value="2, 2, 2"/></emitter>
"""
    scene = hg.load_file(scene_file(tmp_path, body))
    mats = [n.material for n in scene.nodes() if n.material is not None]
    kinds = [[c.type for c in m.components] for m in mats]
    assert kinds == [["dielectric"], ["mirror"], ["rough_conductor"], ["rough_dielectric"], ["lambert", "mirror"]]
    assert abs(mats[0].components[0].params["eta"] - 1.3330 / 1.000277) < 1e-6
    assert mats[2].components[0].params["alpha_x"] == 0.3 and mats[2].components[0].params["alpha_y"] == 0.1
    np.testing.assert_allclose([c.weight[0] for c in mats[4].components], [0.75 * 0.8, 0.25])
    spot = [n for n in scene.nodes() if isinstance(n.kernel, hg.SpotLightKernel)][0]
    assert spot.kernel.cutoff_angle == 30 and spot.kernel.beam_width == 22.5
    sun = [n for n in scene.nodes() if isinstance(n.kernel, hg.DirectionalLightKernel)][0]
    np.testing.assert_allclose(sun.world_transform()[:3, 2], [0, 0, -1], atol=1e-12)
    img = hg.render(scene, device=device, spp=1)
    assert np.all(np.isfinite(img))
    assert mats[2].components[0].params["distribution"] == "ggx"
    # Mitsuba's default distribution is beckmann, alpha 0.1.
    dflt = hg.load_file(scene_file(tmp_path, f'{SENSOR}<shape type="rectangle"><bsdf type="roughconductor"/></shape>'))
    c = [n.material for n in dflt.nodes() if n.material is not None][0].components[0]
    assert (c.params["distribution"], c.params["alpha_x"], c.params["alpha_y"]) == ("beckmann", 0.1, 0.1)
    for bad, msg in [('<string name="distribution" value="phong"/>', "distribution must be 'beckmann' or 'ggx'"),
                     ('<float name="alpha_u" value="0.2"/>', "give both 'alpha_u' and 'alpha_v'"),
                     ('<float name="alpha" value="0.2"/><float name="alpha_u" value="0.2"/><float name="alpha_v" '
                      'value="0.2"/>', "either 'alpha' or 'alpha_u' and 'alpha_v'")]:
        p = scene_file(tmp_path, f'{SENSOR}<shape type="rectangle"><bsdf type="roughconductor">{bad}</bsdf></shape>')
        with pytest.raises(SceneError, match=re.escape(msg)):
            hg.load_file(p)


def test_bitmap_texture_on_diffuse(tmp_path, device):
    import shutil
    shutil.copy(Path(__file__).parent / "data" / "textures" / "patches.png", tmp_path / "patches.png")
    body = f"""{SENSOR}
<shape type="rectangle"><bsdf type="diffuse"><texture type="bitmap" name="reflectance">
  <string name="filename" value="patches.png"/><string name="filter_type" value="nearest"/>
  <string name="wrap_mode" value="clamp"/></texture></bsdf></shape>"""
    scene = hg.load_file(scene_file(tmp_path, body))
    m = [n.material for n in scene.nodes() if n.material is not None][0]
    t = m.components[0].weight_texture
    assert t is not None and t.filter == "nearest" and t.wrap == "clamp" and t.texels.shape == (8, 8, 4)
    assert np.all(np.isfinite(hg.render(scene, device=device, spp=1)))
    bad = body.replace('value="clamp"', 'value="mirror"')
    with pytest.raises(UnsupportedError, match="wrap_mode 'mirror' is not supported"):
        hg.load_file(scene_file(tmp_path, bad))


def test_constant_emitter(tmp_path, device):
    p = scene_file(tmp_path, f'{SENSOR}<emitter type="constant"><rgb name="radiance" value="0.5, 1, 2"/></emitter>')
    s = hg.load_file(p)
    env = [n for n in s.nodes() if isinstance(n.kernel, hg.ConstantLightKernel)]
    assert len(env) == 1 and env[0].kernel.radiance == (0.5, 1.0, 2.0)
    np.testing.assert_allclose(hg.render(s, device=device, spp=1).mean(axis=(0, 1)), [0.5, 1.0, 2.0], rtol=1e-6)  # seen directly


def test_plastics_thin_dielectric_and_adapters(tmp_path, device):
    import shutil
    from PIL import Image
    Image.fromarray((np.random.default_rng(0).random((4, 4, 3)) * 255).astype(np.uint8)).save(tmp_path / "n.png")
    shutil.copy(tmp_path / "n.png", tmp_path / "h.png")
    body = f"""{SENSOR}
<shape type="rectangle" id="a"><bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.1, 0.27, 0.36"/>
  <float name="int_ior" value="1.9"/><boolean name="nonlinear" value="true"/></bsdf></shape>
<shape type="rectangle" id="b"><bsdf type="roughplastic"><float name="alpha" value="0.3"/></bsdf></shape>
<shape type="rectangle" id="c"><bsdf type="thindielectric"><string name="int_ior" value="water"/></bsdf></shape>
<shape type="rectangle" id="d"><bsdf type="twosided"><bsdf type="bumpmap"><float name="scale" value="0.5"/>
  <texture type="bitmap" name="arbitrary"><string name="filename" value="h.png"/><boolean name="raw" value="true"/>
   <transform name="to_uv"><scale x="2" y="3"/></transform></texture>
  <bsdf type="roughplastic"><string name="distribution" value="ggx"/></bsdf></bsdf></bsdf></shape>
<shape type="rectangle" id="e"><bsdf type="normalmap"><boolean name="use_shadowing_function" value="false"/>
  <texture type="bitmap" name="normalmap"><string name="filename" value="n.png"/><boolean name="raw" value="true"/>
  </texture><bsdf type="diffuse"/></bsdf></shape>
<shape type="rectangle" id="f"><bsdf type="mask"><float name="opacity" value="0.25"/>
  <bsdf type="diffuse"><texture type="checkerboard" name="reflectance"><rgb name="color0" value="0.9"/>
  <transform name="to_uv"><scale x="4" y="4"/><translate x="0.5"/></transform></texture></bsdf></bsdf></shape>
<shape type="rectangle" id="g"><bsdf type="mask"><texture type="bitmap" name="opacity">
  <string name="filename" value="h.png"/></texture><bsdf type="conductor"/></bsdf></shape>
"""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = hg.load_file(scene_file(tmp_path, body))
    m = {n.name: n.material for n in s.root.children}
    a = m["a"].components[0]
    assert a.type == "plastic" and a.params["nonlinear"] and abs(a.params["eta"] - 1.9 / 1.000277) < 1e-9
    b = m["b"].components[0]
    assert (b.type, b.params["alpha"], b.params["distribution"]) == ("rough_plastic", 0.3, "beckmann")
    assert abs(b.params["eta"] - 1.49 / 1.000277) < 1e-9 and b.params["diffuse_reflectance"] == (0.5, 0.5, 0.5)
    c = m["c"].components[0]
    assert c.type == "thin_dielectric" and abs(c.params["eta"] - 1.333 / 1.000277) < 1e-9
    d = m["d"]
    assert d.two_sided and d.bump_map is not None and d.bump_scale == 0.5 and d.flip_invalid_normals
    assert d.shadow_terminator and d.components[0].params["distribution"] == "ggx"
    np.testing.assert_allclose(d.bump_map.uv_transform, [[2, 0, 0], [0, 3, 0]])
    raw = np.asarray(Image.open(tmp_path / "h.png"), np.float32) / 255
    np.testing.assert_allclose(d.bump_map.texels[..., 0], raw @ [0.212671, 0.715160, 0.072169], atol=1e-5)
    e = m["e"]
    assert e.normal_map is not None and e.flip_invalid_normals and not e.shadow_terminator
    np.testing.assert_allclose(e.normal_map.texels[..., :3], raw, atol=1e-6)  # raw: no sRGB decoding (n = h)
    f = m["f"]
    np.testing.assert_allclose(f.alpha.texels, [[[1, 1, 1, 0.25]]])
    ck = f.components[0].weight_texture
    np.testing.assert_allclose(ck.uv_transform, [[4, 0, 0.5], [0, 4, 0]])  # scale, then translate
    np.testing.assert_allclose(ck.texels[..., 0], [[0.9, 0.2], [0.2, 0.9]])
    g = m["g"]
    assert g.components[0].type == "mirror" and g.alpha.texels.shape == (4, 4, 4)
    assert np.all(np.isfinite(hg.render(s, device=device, spp=2)))
    # errors, each naming the element
    bad = {
        '<bsdf type="roughplastic"><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.2"/></bsdf>':
            (SceneError, "takes an isotropic 'alpha' only"),
        '<bsdf type="bumpmap"><bsdf type="diffuse"/></bsdf>': (SceneError, "expected one nested texture"),
        '<bsdf type="normalmap"><bsdf type="diffuse"/></bsdf>': (SceneError, "missing the texture 'normalmap'"),
        '<bsdf type="mask"><float name="opacity" value="1.5"/><bsdf type="diffuse"/></bsdf>':
            (SceneError, "opacity must be in [0, 1]"),
        '<bsdf type="mask"><bsdf type="mask"><bsdf type="diffuse"/></bsdf></bsdf>':
            (SceneError, "a mask bsdf cannot wrap another mask bsdf"),
        '<bsdf type="thindielectric"><rgb name="specular_transmittance" value="0.5"/></bsdf>':
            (UnsupportedError, "specular_transmittance other than 1"),
        '<bsdf type="blendbsdf"><float name="weight" value="0.5"/><bsdf type="mask"><bsdf type="diffuse"/></bsdf>'
        '<bsdf type="diffuse"/></bsdf>': (UnsupportedError, "put the mask around the blendbsdf"),
        # Mitsuba 3 requires the weight (it has no default)
        '<bsdf type="blendbsdf"><bsdf type="diffuse"/><bsdf type="diffuse"/></bsdf>':
            (SceneError, "bsdf type 'blendbsdf': missing <float name=\"weight\" value=\"...\"/> (Mitsuba has no "
                         "default for it)"),
    }
    for xml, (err, msg) in bad.items():
        p = scene_file(tmp_path, f'{SENSOR}<shape type="rectangle">{xml}</shape>')
        with pytest.raises(err, match=re.escape(msg)):
            hg.load_file(p)
    # a texture on either plastic's reflectance is a textured parameter (tests/test_textured_params.py)
    p = scene_file(tmp_path, f'{SENSOR}<shape type="rectangle"><bsdf type="roughplastic"><texture '
                             f'type="checkerboard" name="diffuse_reflectance"/></bsdf></shape>')
    c = hg.load_file(p).root.children[0].material.components[0]
    assert c.type == "rough_plastic" and isinstance(c.params["diffuse_reflectance"], hg.TexturedParam)
