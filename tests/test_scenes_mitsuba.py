"""Whole Mitsuba test scenes loaded unchanged by the importer and compared with Mitsuba 3
renders of the same files (scripts/make_scene_references.py), at a reduced film size:

- veach_mis.xml: Veach's multiple-importance-sampling scene (four roughplastic plates of
  rising roughness lit by five spherical lights of equal power, gaussian rfilter, no
  integrator: Mitsuba's default path tracer)."""
import json
import warnings
from pathlib import Path

import numpy as np

import hybridgi as hg

from test_render import REF, compare_to_reference

DATA = Path(__file__).parent / "data" / "mitsuba"


def test_veach_mis_matches_mitsuba(device):
    meta = json.loads(str(np.load(REF / "scene_veach_mis.npz")["metadata"]))
    assert meta["scene"] == "tests/data/mitsuba/veach_mis/veach_mis.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every element of the file is supported exactly
        warnings.filterwarnings("ignore", ".*the scene has no integrator")  # the file has none: Mitsuba's default
        scene = hg.load_file(DATA / "veach_mis" / "veach_mis.xml")
    assert (scene.camera.width, scene.camera.height) == (768, 512)
    scene.camera.width, scene.camera.height = meta["width"], meta["height"]
    lamps = [n for n in scene.nodes() if n.emitter is not None]
    assert len(lamps) == 5 and all(type(n.kernel).__name__ == "SphereKernel" for n in lamps)
    plates = [n for n in scene.nodes() if n.name.startswith("plate")]
    assert len(plates) == 4 and all(n.material.components[0].type.startswith("rough_plastic") or
                                    any(c.type == "rough_plastic" for c in n.material.components) for n in plates)
    spp = 128
    s = hg.Session(scene, seed=5, device=device)
    s.render_pass(spp)
    img = s.image()
    ref, ratio, z, p_min = compare_to_reference(img, s.variance(), "scene_veach_mis.npz", spp, block=8)
    # Small, very bright lamps (radiance up to 900) make rare, bright paths: at 128 spp a block's
    # variance estimate can miss them (seeds 5-7 give max |z| 4.5-8.8 in one block each, all
    # other blocks normal), so the test bounds the squared error by the noise and the share of
    # outlying blocks instead of the single largest z.
    assert ratio < 1.25, f"squared error is {ratio:.3f}x what the noise explains"
    assert np.mean(np.abs(z) > 4) < 0.01, f"{np.mean(np.abs(z) > 4):.3f} of the blocks have |z| > 4"
    # The image mean within 4 of its standard errors: at 128 spp that error is ~0.85% (the lamps'
    # rare bright paths), so a fixed 1% bound held or failed by the seed (seeds 5-8: -1.7..+1.5%).
    n = img.shape[0] * img.shape[1]
    se = np.sqrt(s.variance().astype(np.float64).sum((0, 1))) / n
    d = img.mean((0, 1)) - ref.mean((0, 1))
    assert np.all(np.abs(d) < 4 * se), f"image mean off by {d / se} standard errors"


def test_veach_comparison_catches_a_wrong_roughness(device):
    # The same comparison fails when the plates are a little rougher than the file says.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = hg.load_file(DATA / "veach_mis" / "veach_mis.xml")
    meta = json.loads(str(np.load(REF / "scene_veach_mis.npz")["metadata"]))
    scene.camera.width, scene.camera.height = meta["width"], meta["height"]
    for n in scene.nodes():
        if n.name.startswith("plate"):
            c = n.material.components[0]
            c.params["alpha"] = c.params["alpha"] * 1.5
    s = hg.Session(scene, seed=5, device=device)
    s.render_pass(128)
    ref, ratio, z, p_min = compare_to_reference(s.image(), s.variance(), "scene_veach_mis.npz", 128, block=8)
    assert ratio > 1.25 or np.mean(np.abs(z) > 4) >= 0.01, ratio
