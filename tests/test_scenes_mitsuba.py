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


def test_veach_mis_matches_mitsuba():
    meta = json.loads(str(np.load(REF / "scene_veach_mis.npz")["metadata"]))
    assert meta["scene"] == "tests/data/mitsuba/veach_mis/veach_mis.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every element of the file is supported exactly
        scene = hg.load_file(DATA / "veach_mis" / "veach_mis.xml")
    assert (scene.camera.width, scene.camera.height) == (768, 512)
    scene.camera.width, scene.camera.height = meta["width"], meta["height"]
    lamps = [n for n in scene.nodes() if n.emitter is not None]
    assert len(lamps) == 5 and all(type(n.kernel).__name__ == "SphereKernel" for n in lamps)
    plates = [n for n in scene.nodes() if n.name.startswith("plate")]
    assert len(plates) == 4 and all(n.material.components[0].type.startswith("rough_plastic") or
                                    any(c.type == "rough_plastic" for c in n.material.components) for n in plates)
    spp = 128
    s = hg.Session(scene, seed=5)
    s.render_pass(spp)
    img = s.image()
    ref, ratio, z, p_min = compare_to_reference(img, s.variance(), "scene_veach_mis.npz", spp, block=8)
    assert ratio < 1.25, f"squared error is {ratio:.3f}x what the noise explains"
    assert p_min > 0.01 / z.size, f"block z-test failed: max |z| = {np.abs(z).max():.2f}"
    np.testing.assert_allclose(img.mean((0, 1)), ref.mean((0, 1)), rtol=0.02)
