"""The built-in media examples of the paper's §1 (`smoke-room`, `aquarium`; src/hybridgi/scenes/): they load,
render small finite non-negative images in which the medium is visibly there (far beyond the noise; a
medium thinned 1000-fold must not pass), the CLI renders them, and their Mitsuba XML exports in
bench/scenes/media/ (what bench/bench_volpath.py renders with both renderers) are current and render the
same image as the JSON."""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.loaders.json_scene import load_dict
from hybridgi.scenes import BUILTIN
from conftest import iid

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "src/hybridgi/scenes"
MEDIA_XML = ROOT / "bench/scenes/media"
# name -> (JSON file, the node bounding the medium, the medium)
EXAMPLES = {"smoke-room": ("smoke_room.json", "smoke-box", "smoke"),
            "aquarium": ("aquarium.json", "tank-water", "water")}
RES, SPP, BLOCK = 32, 64, 8


def _variant(name, remove=False, thin=None):
    """The example's JSON, optionally without its medium (the boundary stays: null box / water-glass
    interface) or with the medium's scale multiplied by `thin`."""
    file, node, medium = EXAMPLES[name]
    d = json.loads((SCENES / file).read_text())
    if remove:
        del next(n for n in d["nodes"] if n["name"] == node)["interior"]
    if thin is not None:
        d["media"][medium]["scale"] = d["media"][medium].get("scale", 1.0) * thin
    return load_dict(d, base_dir=SCENES, source=file)


def _render(scene, device, seed, res=RES, spp=SPP):
    scene.camera.width = scene.camera.height = res
    s = hg.Session(iid(scene), seed=seed, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(spp=spp)
    return s.image()[..., :3].astype(np.float64), s.variance()[..., :3].astype(np.float64)


def _block_z2(a, b):
    """Mean over BLOCK x BLOCK blocks and channels of z^2, z = the blocks' mean difference over its standard
    error from the per-pixel variances of the means (about 1 for two renders of one scene)."""
    (ia, va), (ib, vb) = a, b
    h, w, _ = ia.shape

    def blocks(x):
        return x.reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, 3)

    d = blocks(ia - ib).mean((1, 3))
    var = blocks(va + vb).sum((1, 3)) / BLOCK ** 4
    return float(np.mean(d ** 2 / np.maximum(var, 1e-30)))


def test_builtin_examples_load():
    for name, (_, node, medium) in EXAMPLES.items():
        scene = BUILTIN[name]()
        assert scene.name == name and scene.integrator.type == "volpath"
        n = scene.find(node)
        assert n.interior is not None and n.interior.name == medium and n.exterior is None
    assert scene.find("ball") is not None and scene.find("cow") is not None  # the aquarium's sphere and mesh


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_medium_is_visible(device, name):
    full = _render(BUILTIN[name](), device, seed=1)
    img = full[0]
    assert np.all(np.isfinite(img)) and img.min() >= 0.0 and img.mean() > 0.02
    without = _render(_variant(name, remove=True), device, seed=3)
    thinned = _render(_variant(name, thin=1e-3), device, seed=4)  # negative control: practically no medium
    visible, control = _block_z2(full, without), _block_z2(thinned, without)
    # 16 blocks x 3 channels: about 1 +- 0.2 where two renders differ only by noise (measured on the CPU:
    # smoke-room 74 and 1.25, aquarium 5.8 and 0.94)
    assert visible > 3.0, (visible, control)  # the medium changes the image by far more than the noise
    assert control < 2.0, (visible, control)  # a medium 1000x thinner is not seen (and the variances are right)


def _exporter():
    spec = importlib.util.spec_from_file_location("export_mitsuba_xml", ROOT / "scripts/export_mitsuba_xml.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_mitsuba_exports_are_current():
    ex = _exporter()
    for name, src in ex.EXPORTS.items():
        committed = (MEDIA_XML / f"{name}.xml").read_text()
        assert committed == ex.json_to_xml(src, MEDIA_XML), \
            f"bench/scenes/media/{name}.xml is stale: run scripts/export_mitsuba_xml.py"
    d = json.loads((SCENES / "aquarium.json").read_text())
    d["kernels"]["ball"]["type"] = "disk"
    with pytest.raises(ValueError, match=r"\$\.nodes\[\d+\]\.kernel: 'disk' is not exported"):
        ex.json_to_xml_dict(d, SCENES / "aquarium.json", MEDIA_XML)


@pytest.mark.parametrize("name", EXAMPLES)
def test_mitsuba_export_renders_as_the_json(device, name):
    """The XML that Mitsuba renders in the benchmark is the same scene for hybridgi: same image (the
    loaders build the same records in the same order, so the same samples), and a 10% denser medium in
    the JSON is not."""
    file = EXAMPLES[name][0].replace(".json", ".xml")
    xml = _render(hg.load_file(MEDIA_XML / file), device, seed=5, res=16, spp=8)
    js = _render(BUILTIN[name](), device, seed=5, res=16, spp=8)
    np.testing.assert_allclose(xml[0], js[0], rtol=1e-5, atol=1e-6)
    denser = _render(_variant(name, thin=1.1), device, seed=5, res=16, spp=8)
    assert np.abs(denser[0] - js[0]).max() > 1e-3


def test_fog_room_loads_and_renders(device):
    scene = hg.load_file(MEDIA_XML / "fog_room.xml")
    assert scene.camera.medium is not None and scene.integrator.type == "volpath"
    img, var = _render(scene, device, seed=1, res=16, spp=4)
    assert np.all(np.isfinite(img)) and img.min() >= 0.0 and img.mean() > 0.02


@pytest.mark.parametrize("name", EXAMPLES)
def test_cli_renders_the_example(tmp_path, monkeypatch, name):
    # CPU only: the CLI's path, not the kernels (those are the tests above, per device)
    from hybridgi.cli import main
    from hybridgi.codecs.image import read_image
    monkeypatch.chdir(tmp_path)
    assert main(["render", name, "--spp", "2", "--width", "12", "--height", "12", "--device", "cpu"]) == 0
    img = read_image(tmp_path / f"{name}.exr")  # default output: the built-in scene's name
    assert img.shape[:2] == (12, 12) and np.all(np.isfinite(img)) and img.min() >= 0.0
