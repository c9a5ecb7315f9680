"""Phase functions of media (issue #17; cpp/include/hybridgi/phase/, scene/phases/): every type's
sampling against an independent float64 formula of its density by chi-square (tests/chi2.py),
with a negative control per type (a 1-2% wrong density the test must reject); eval = pdf =
the formula; parameter checks. CPU-only: host hooks (_core.testing)."""
from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

from hybridgi import _core
from hybridgi.errors import SceneError
from hybridgi.scene.media import record_dtype
from hybridgi.scene.phases import PHASE_TYPES, Phase
from hybridgi.scene.registry import core_tables

if os.path.dirname(os.path.abspath(__file__)) not in sys.path:
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chi2 import ChiSquareTest, SphericalDomain

T = _core.testing
N = 2_000_000
RES = (16, 32)  # coarse enough that a 2% error in the density is decisive at N samples
WO = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])  # not on an axis: the frame is exercised


def hg(mu, g):
    return (1 - g * g) / (4 * math.pi * (1 + g * g + 2 * g * mu) ** 1.5)


# Independent float64 densities of wi given wo, as functions of mu = dot(wo, wi) (phase/phase.h).
FORMULAS = {
    "isotropic": lambda mu, p: np.full_like(mu, 1 / (4 * math.pi)),
    "henyey_greenstein": lambda mu, p: hg(mu, p["g"]),
    "rayleigh": lambda mu, p: 3 / (16 * math.pi) * (1 + mu * mu),
    "two_lobe_hg": lambda mu, p: p["weight"] * hg(mu, p["g1"]) + (1 - p["weight"]) * hg(mu, p["g2"]),
}
CASES = [("isotropic", {}), ("henyey_greenstein", {"g": 0.0}), ("henyey_greenstein", {"g": 0.5}),
         ("henyey_greenstein", {"g": -0.7}), ("henyey_greenstein", {"g": 0.9}), ("rayleigh", {}),
         ("two_lobe_hg", {"g1": 0.8, "g2": -0.4, "weight": 0.7}), ("two_lobe_hg", {"g1": 0.3, "g2": 0.3, "weight": 0.0})]
# per type: (formula, the parameters sampled, the parameters of a 1-2% wrong density to reject)
WRONG = {
    "isotropic": (lambda mu, p: (1 + 0.02 * mu) / (4 * math.pi), {}, {}),
    "henyey_greenstein": (FORMULAS["henyey_greenstein"], {"g": 0.5}, {"g": 0.5 * 1.02}),
    "rayleigh": (lambda mu, p: 3 / (16 * math.pi) * (1 + mu * mu) * (1 + 0.02 * mu), {}, {}),
    "two_lobe_hg": (FORMULAS["two_lobe_hg"], {"g1": 0.8, "g2": -0.4, "weight": 0.7},
                    {"g1": 0.8, "g2": -0.4, "weight": 0.7 * 1.02}),
}
ALPHA = 0.01 / len(CASES)


def record(ph: Phase) -> np.ndarray:
    return ph.record(record_dtype("PhaseRecord")).tobytes()


def bytes_of(ph):
    return np.frombuffer(record(ph), np.uint8)


def chi2(ph: Phase, formula, params):
    rec = bytes_of(ph)

    def sample(u):
        wi, w, pdf, valid = T.phase_sample(rec, WO.astype(np.float32), np.ascontiguousarray(u))
        return wi, valid.astype(bool)

    return ChiSquareTest(SphericalDomain(), sample, lambda wi: formula(wi @ WO, params), 2, sample_count=N,
                         res=RES).run(ALPHA)


def test_every_type_has_a_case_and_a_negative_control():
    assert {c[0] for c in CASES} == set(PHASE_TYPES) == set(WRONG) == set(FORMULAS)
    assert list(PHASE_TYPES) == sorted(core_tables()["phases"], key=core_tables()["phases"].get)


@pytest.mark.parametrize("name, params", CASES, ids=[f"{n}-{i}" for i, (n, _p) in enumerate(CASES)])
def test_phase_sampling_matches_its_density(name, params):
    r = chi2(Phase(name, **params), FORMULAS[name], params)
    assert r.passed, r.summary()


@pytest.mark.parametrize("name", sorted(WRONG))
def test_phase_chi2_rejects_a_slightly_wrong_density(name):
    formula, right, wrong = WRONG[name]
    r = chi2(Phase(name, **right), formula, wrong)
    assert not r.passed and r.p_value < ALPHA * 1e-3, r.summary()


@pytest.mark.parametrize("name, params", CASES, ids=[f"{n}-{i}" for i, (n, _p) in enumerate(CASES)])
def test_eval_pdf_and_sample_agree_with_the_formula(name, params):
    rec = bytes_of(Phase(name, **params))
    u = np.random.default_rng(1).random((4000, 2), dtype=np.float32)
    wi, w, pdf, valid = T.phase_sample(rec, WO.astype(np.float32), u)
    assert valid.all() and np.allclose(w, 1.0)
    assert np.allclose(np.linalg.norm(wi, axis=1), 1.0, atol=1e-5)
    f, pdf2 = T.phase_eval(rec, WO.astype(np.float32), np.ascontiguousarray(wi))
    ref = FORMULAS[name](wi.astype(np.float64) @ WO, params)
    np.testing.assert_allclose(f, ref, rtol=2e-4)
    np.testing.assert_allclose(pdf2, f, rtol=1e-6)
    np.testing.assert_allclose(pdf, f, rtol=2e-3)  # the sample's pdf from its own mu (rounding of wi)


def test_forward_scattering_means_wi_opposite_wo():
    """The convention (phase/phase.h): wo points back to where light goes, so g > 0 favours wi = -wo."""
    rec = bytes_of(Phase("henyey_greenstein", g=0.8))
    u = np.random.default_rng(2).random((20000, 2), dtype=np.float32)
    wi = T.phase_sample(rec, WO.astype(np.float32), u)[0]
    assert np.mean(wi @ WO) == pytest.approx(-0.8, abs=0.02)  # the mean cosine of HG is g


@pytest.mark.parametrize("kw, msg", [
    (dict(type="henyey_greenstein", g=1.0), r"g: must be in \(-1, 1\)"),
    (dict(type="henyey_greenstein", g=-1.0), r"g: must be in \(-1, 1\)"),
    (dict(type="henyey_greenstein", g=float("nan")), "g: expected a finite number"),
    (dict(type="henyey_greenstein", g="0.3"), "g: expected a finite number"),
    (dict(type="henyey_greenstein", h=0.3), r"unknown parameter\(s\) \['h'\]"),
    (dict(type="two_lobe_hg", weight=1.5), r"weight: must be in \[0, 1\]"),
    (dict(type="rayleigh", g=0.2), "rayleigh phase function: unknown parameter"),
    (dict(type="mie"), "phase function type must be one of isotropic, henyey_greenstein"),
])
def test_bad_phase_parameters_are_clear_scene_errors(kw, msg):
    with pytest.raises(SceneError, match=msg):
        Phase(**kw)
