"""Light comparisons with Mitsuba 3 through one XML file rendered by both renderers:
tests/data/mitsuba/lights/<light>.xml (a floor and two diffuse boxes lit by one emitter:
point, spot, directional, constant, envmap or sunsky) is loaded here with hybridgi.load_file
and by scripts/make_light_references.py with mi.load_file (tests/data/references/light_*.npz).
Same statistics as every Mitsuba comparison (test_render.assert_matches_reference:
squared-error ratio bounded by the noise, 8x8 block z-test with a Bonferroni bound,
per-channel image means within 1%)."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg

from test_render import REF, assert_matches_reference, compare_to_reference

XML = Path(__file__).parent / "data" / "mitsuba" / "lights"
KERNEL = {"point": hg.PointLightKernel, "spot": hg.SpotLightKernel, "directional": hg.DirectionalLightKernel,
          "constant": hg.ConstantLightKernel, "envmap": hg.EnvmapKernel, "sunsky": hg.SunskyKernel}
SPP = {"point": 512, "spot": 512, "directional": 512, "constant": 512, "envmap": 512, "sunsky": 512}


def _load(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every element of these files is supported exactly
        return hg.load_file(XML / f"{name}.xml")


def _render(name, seed, device, **edit):
    meta = json.loads(str(np.load(REF / f"light_{name}.npz")["metadata"]))
    assert meta["scene"] == f"tests/data/mitsuba/lights/{name}.xml" and meta["max_depth"] == 3
    scene = _load(name)
    lights = [n for n in scene.nodes() if isinstance(n.kernel, KERNEL[name])]
    assert len(lights) == 1
    for k, v in edit.items():  # for the negative control
        setattr(lights[0].kernel, k, v)
    s = hg.Session(scene, seed=seed, device=device)
    s.render_pass(SPP[name])
    return s


@pytest.mark.parametrize("name", list(KERNEL))
def test_light_matches_mitsuba(name, device):
    s = _render(name, 61 + list(KERNEL).index(name), device)
    assert_matches_reference(s.image(), s.variance(), f"light_{name}.npz", SPP[name])


@pytest.mark.parametrize("name, edit", [("spot", {"beam_width": 14.0}), ("sunsky", {"turbidity": 2.8}),
                                        ("envmap", {"scale": 0.78}), ("directional", {"irradiance": (2, 1.9, 1.5)})])
def test_a_slightly_wrong_light_fails_the_comparison(name, edit, device):
    # The comparison has the power to see small changes of each light's parameters.
    s = _render(name, 5, device, **edit)
    ref_mean, ratio, z, p_min = compare_to_reference(s.image(), s.variance(), f"light_{name}.npz", SPP[name])
    mean_off = np.abs(s.image().mean(axis=(0, 1)) / ref_mean.mean(axis=(0, 1)) - 1).max()
    assert ratio > 1.15 or p_min < 0.01 / z.size or mean_off > 0.01, (ratio, np.abs(z).max(), mean_off)
