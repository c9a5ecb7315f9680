"""Display transforms (hybridgi.codecs.display): the tone curves, exposure, 8-bit files through them, EXR left
linear, and `hybridgi render --tonemap/--exposure`."""
from __future__ import annotations

import io
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hybridgi
from hybridgi.codecs.display import TONEMAPS, display8, png_bytes, srgb_oetf, tone_curve
from hybridgi.codecs.image import read_image, write_image
from hybridgi.errors import SceneError

GREY = np.concatenate([[0.0], np.geomspace(1e-6, 1e6, 4001)]).astype(np.float32)


def _grey(v):
    return np.repeat(np.asarray(v, np.float32)[:, None], 3, axis=1)


# ---------------------------------------------------------------- an independent AgX, in the GLSL's own order
def _mat3(a, b, c):
    """GLSL mat3(a, b, c): columns a, b, c; returns v -> M v."""
    return lambda v: [a[i] * v[0] + b[i] * v[1] + c[i] * v[2] for i in range(3)]


_S2R = _mat3((0.6274, 0.0691, 0.0164), (0.3293, 0.9195, 0.0880), (0.0433, 0.0113, 0.8956))
_R2S = _mat3((1.6605, -0.1246, -0.0182), (-0.5876, 1.1329, -0.1006), (-0.0728, -0.0083, 1.1187))
_INSET = ((0.856627153315983, 0.137318972929847, 0.11189821299995),
          (0.0951212405381588, 0.761241990602591, 0.0767994186031903),
          (0.0482516061458583, 0.101439036467562, 0.811302368396859))
_OUTSET = _mat3((1.1271005818144368, -0.1413297634984383, -0.14132976349843826),
                (-0.11060664309660323, 1.157823702216272, -0.11060664309660294),
                (-0.016493938717834573, -0.016493938717834257, 1.2519364065950405))


def agx_reference(rgb, inset=_mat3(*_INSET)):
    """three.js's AgXToneMapping line by line, in double precision scalars."""
    c = inset(_S2R(list(rgb)))
    out = []
    for v in c:
        v = (math.log2(max(v, 1e-10)) + 12.47393) / (4.026069 + 12.47393)
        x = min(max(v, 0.0), 1.0)
        out.append(15.5 * x**6 - 40.14 * x**5 + 31.96 * x**4 - 6.868 * x**3 + 0.4298 * x**2 + 0.1191 * x - 0.00232)
    c = [max(v, 0.0) ** 2.2 for v in _OUTSET(out)]
    return [min(max(v, 0.0), 1.0) for v in _R2S(c)]


def test_agx_is_three_js_agx():
    rng = np.random.default_rng(3)
    cols = np.concatenate([rng.random((200, 3)) ** 3 * 20, [[100, 0, 0], [0, 5, 0], [0, 0, 0.2], [1, 1, 1],
                                                            [0.18, 0.18, 0.18], [1e-4, 0.5, 2.0]]]).astype(np.float32)
    ours = tone_curve(cols, "agx")
    ref = np.array([agx_reference(c) for c in cols.astype(np.float64)])
    np.testing.assert_allclose(ours, ref, atol=2e-5)
    # negative control: the inset matrix read the other way round (rows for columns) is caught
    wrong = np.array([agx_reference(c, _mat3(*zip(*_INSET))) for c in cols.astype(np.float64)])
    assert np.abs(ours - wrong).max() > 0.02
    # AgX's look: bright saturated red goes towards white, never clips to pure red
    r = tone_curve(np.array([[100.0, 0, 0]], np.float32), "agx")[0]
    assert r[0] > 0.99 and r[1] > 0.9 and r[2] > 0.85 and r[0] > r[1] > r[2]


@pytest.mark.parametrize("op", TONEMAPS)
def test_tone_curves_are_monotone_and_map_zero_to_zero(op):
    y = tone_curve(_grey(GREY), op)
    assert y.dtype == np.float32 and y.shape == (len(GREY), 3)
    # grey stays grey; AgX to 3e-4 (the 4-digit BT.2407 matrices of three.js; a tenth of an 8-bit code)
    assert np.ptp(y, axis=1).max() < 3e-4
    g = y[:, 0].astype(np.float64)
    assert g[0] == 0.0 and np.all(g >= 0) and np.all(g <= 1)
    assert np.all(np.diff(g) >= 0), np.flatnonzero(np.diff(g) < 0)[:5]
    # strictly increasing where the curve has not clipped yet (a flat curve must not pass)
    hi = {"srgb": 0.9, "aces": 7.0}.get(op, 8.0)  # srgb clips at 1, aces at x = 7.24
    sel = (GREY > 0.01) & (GREY < hi)
    assert np.all(np.diff(g[sel]) > 0)
    one, big = tone_curve(_grey([1.0, 1e6, np.inf]), op)[:, 0][[0, 1]], tone_curve(_grey([np.inf]), op)[0, 0]
    expect_one = {"srgb": 1.0, "reinhard": 0.5, "aces": 2.54 / 3.16, "agx": agx_reference([1.0] * 3)[0]}[op]
    expect_big = {"srgb": 1.0, "reinhard": 1e6 / (1e6 + 1), "aces": 1.0, "agx": agx_reference([1e6] * 3)[0]}[op]
    assert one[0] == pytest.approx(expect_one, abs=2e-5)
    assert one[1] == pytest.approx(expect_big, abs=2e-5) and big == pytest.approx(expect_big, abs=2e-5)
    assert expect_big > 0.99  # every curve reaches (nearly) white
    # NaN and negatives show black
    bad = tone_curve(np.array([[np.nan, -1.0, -np.inf]], np.float32), op)
    assert np.all(bad == 0)


@pytest.mark.parametrize("op", TONEMAPS)
def test_exposure_doubles_per_stop(op):
    x = _grey(np.geomspace(1e-3, 50, 200))
    for stops in (1.0, 2.5, -3.0):
        np.testing.assert_allclose(tone_curve(x, op, stops), tone_curve(x * np.float32(2.0**stops), op),
                                   rtol=1e-5, atol=1e-7)
    assert not np.allclose(tone_curve(x, op, 1.0), tone_curve(x, op))  # exposure does something
    if op == "srgb":  # below the clip the curve is the identity: one stop doubles the value itself
        np.testing.assert_allclose(tone_curve(_grey([0.1, 0.2]), op, 1.0)[:, 0], [0.2, 0.4], rtol=1e-6)


@pytest.mark.parametrize("op", TONEMAPS)
def test_png_of_a_known_value_goes_through_the_curve(op, tmp_path):
    from PIL import Image
    v = np.float32(0.3)
    img = np.full((4, 5, 3), v, np.float32)
    for stops in (0.0, 1.5):
        path = tmp_path / f"{op}{stops}.png"
        write_image(path, img, tonemap=op, exposure=stops)
        got = np.asarray(Image.open(path))
        y = tone_curve(_grey([v]), op, stops)[0].astype(np.float64)
        expect = np.round(255 * srgb_oetf(y))  # per channel: AgX's grey is neutral to 3e-4, not exactly
        assert got.shape == (4, 5, 3) and np.all(got == expect), (got[0, 0], expect)
    if op != "srgb":  # and the curve differs from the plain clip
        plain = round(255 * float(srgb_oetf(np.float64(v) * 2**1.5)))
        assert np.all(np.abs(expect - plain) > 3)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(png_bytes(img, op, 1.5)))), got)  # the notebooks' PNG


def test_srgb_png_is_the_old_clip_bit_for_bit(tmp_path):
    from PIL import Image
    rng = np.random.default_rng(0)
    a = (rng.random((16, 16, 3)) * 1.5 - 0.1).astype(np.float32)
    a[0, 0] = [np.nan, np.inf, -np.inf]
    old = np.round(srgb_oetf(np.nan_to_num(a, nan=0.0, posinf=1.0)) * 255.0).astype(np.uint8)  # before the curves
    write_image(tmp_path / "a.png", a)
    assert np.array_equal(np.asarray(Image.open(tmp_path / "a.png")), old)
    # the viewer's table is within one code of the exact curve, for every curve
    for op in TONEMAPS:
        d = display8(a, op, 0.5, exact=False).astype(int) - display8(a, op, 0.5).astype(int)
        assert np.abs(d).max() <= 1


def test_exr_and_pfm_stay_linear(tmp_path):
    a = np.random.default_rng(1).random((6, 7, 3)).astype(np.float32) * 10
    for ext in (".exr", ".pfm"):
        write_image(tmp_path / f"a{ext}", a, tonemap="agx", exposure=3.0)
        assert np.array_equal(read_image(tmp_path / f"a{ext}"), a)


def test_bad_display_settings_are_named():
    a = np.zeros((2, 2, 3), np.float32)
    with pytest.raises(SceneError, match="tonemap must be one of srgb, reinhard, aces, agx; got 'filmic'"):
        hybridgi.write_image("x.png", a, tonemap="filmic")
    for e in (float("nan"), 21.0, "1"):
        with pytest.raises(SceneError, match="exposure must be a number of stops in"):
            hybridgi.write_image("x.png", a, exposure=e)


# ---------------------------------------------------------------- the CLI
SRC = str(Path(hybridgi.__file__).resolve().parent.parent)


def _run(*args, cwd):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "hybridgi", "render", "--width", "24", "--height", "16", "--spp",
                           "2", "--device", "cpu", *map(str, args)], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def test_cli_tonemap_and_exposure(tmp_path):
    from PIL import Image
    r = _run("-o", "lin.exr", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = _run("-o", "agx.exr", "--tonemap", "agx", "--exposure", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "the EXR agx.exr stays linear" in r.stderr
    lin = read_image(tmp_path / "lin.exr")
    assert lin.mean() > 0.01 and np.array_equal(read_image(tmp_path / "agx.exr"), lin)  # EXR unchanged
    r = _run("-o", "agx.png", "--tonemap", "agx", "--exposure", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    png = np.asarray(Image.open(tmp_path / "agx.png"))
    assert np.array_equal(png, display8(lin, "agx", 1.0))  # the same samples through the chosen curve
    assert not np.array_equal(png, display8(lin, "srgb", 0.0))
    # the job path (fixed batches) writes through the same transform
    r = _run("-o", "job.png", "--tonemap", "aces", "--batch-spp", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert np.array_equal(np.asarray(Image.open(tmp_path / "job.png")), display8(lin, "aces"))
    r = _run("-o", "x.png", "--tonemap", "hdr10", cwd=tmp_path)
    assert r.returncode == 2 and "'hdr10' is not one of 'srgb', 'reinhard', 'aces', 'agx'" in r.stderr
    r = _run("-o", "x.png", "--exposure", "30", cwd=tmp_path)
    assert r.returncode == 2 and "--exposure" in r.stderr and "Traceback" not in r.stderr
