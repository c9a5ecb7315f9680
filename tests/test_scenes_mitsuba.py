"""Whole Mitsuba test scenes loaded unchanged by the importer and compared with Mitsuba 3
renders of the same files (scripts/make_scene_references.py), at a reduced film size:

- veach_mis.xml: Veach's multiple-importance-sampling scene (four roughplastic plates of
  rising roughness lit by five spherical lights of equal power, gaussian rfilter, no
  integrator: Mitsuba's default path tracer)."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg

from conftest import iid
from test_render import REF, assert_matches_reference, emitter_pixels

DATA = Path(__file__).parent / "data" / "mitsuba"


def _veach_render(device, seed=5, spp=128, alpha_scale=1.0):
    meta = json.loads(str(np.load(REF / "scene_veach_mis.npz")["metadata"]))
    assert meta["scene"] == "tests/data/mitsuba/veach_mis/veach_mis.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every element of the file is supported exactly
        warnings.filterwarnings("ignore", ".*the scene has no integrator")  # the file has none: Mitsuba's default
        scene = hg.load_file(DATA / "veach_mis" / "veach_mis.xml")
    assert (scene.camera.width, scene.camera.height) == (768, 512)
    scene.camera.width, scene.camera.height = meta["width"], meta["height"]
    for n in scene.nodes():
        if n.name.startswith("plate"):
            c = n.material.components[0]
            c.params["alpha"] = c.params["alpha"] * alpha_scale
    # i.i.d. samples: the statistics use Session.variance()
    s = hg.Session(iid(scene), seed=seed, device=device)
    s.render_pass(spp)
    return scene, s.image(), s.variance(), emitter_pixels(scene, device)


def test_veach_mis_matches_mitsuba(device):
    spp = 128
    scene, img, var, lamps = _veach_render(device, spp=spp)
    lit = [n for n in scene.nodes() if n.emitter is not None]
    assert len(lit) == 5 and all(type(n.kernel).__name__ == "SphereKernel" for n in lit)
    plates = [n for n in scene.nodes() if n.name.startswith("plate")]
    assert len(plates) == 4 and all(n.material.components[0].type.startswith("rough_plastic") or
                                    any(c.type == "rough_plastic" for c in n.material.components) for n in plates)
    assert 0.03 < lamps.mean() < 0.08  # the five lamps seen directly (the largest, of radiance 1.2, covers 3%), edges
    # The shared checks: block chi-square, the worst block (Bonferroni), the mean of the reflected
    # light within 1%. 16x16 blocks: small, very bright lamps (radiance up to 900) make rare bright
    # paths (wall -> smooth plate -> lamp), and at 128 spp a single 8x8 block's variance estimate can
    # miss them (seeds 5-7: max |z| 3.0-8.8 in 8x8 blocks, 2.5-3.2 in 16x16 ones). The lamps' pixels
    # (their coverage noise: the whole image's mean is 1.3-1.6% off at 128 spp, the reflected light's
    # 0.1-0.25%) stay in the block tests and out of the mean.
    assert_matches_reference(img, var, "scene_veach_mis.npz", spp, block=16, emitters=lamps)
    # Negative control: the reflected light 2% low fails (measured: worst 16x16 block |z| ~21, mean -1.8%).
    with pytest.raises(AssertionError):
        assert_matches_reference(np.where(lamps[..., None], img, 0.98 * img), var, "scene_veach_mis.npz", spp,
                                 block=16, emitters=lamps)


def test_veach_comparison_catches_a_wrong_roughness(device):
    # The same comparison fails when the plates are a little rougher than the file says.
    _scene, img, var, lamps = _veach_render(device, alpha_scale=1.5)
    with pytest.raises(AssertionError):
        assert_matches_reference(img, var, "scene_veach_mis.npz", 128, block=16, emitters=lamps)
