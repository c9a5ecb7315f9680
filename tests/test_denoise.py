"""Denoising with Intel Open Image Denoise (hybridgi.denoising, Session.denoised, hybridgi render --denoise;
docs/denoise.md).

- Denoising the 16-spp Cornell box (the default scene) and Mitsuba's material preview (its XML over the
  stand-in meshes of tests/matpreview_standin.py) lowers the relative MSE against a 1024-spp render of the
  same scene (made here, module-scoped: about 15 s each on 2 cores) by at least 4x, and keeps the image's
  mean (displayed range) within 1%, colour only and guided by the path tracer's AOVs (Session(aovs=True));
  measured factors are printed (-s) and recorded in docs/denoise.md. Negative controls: an
  identity "denoiser" fails the factor, a reference 2% too bright fails the mean.
- The API's input checks, OIDN's failures as HybridGIError, the missing-extra message (pyoidn's import
  blocked), Session.denoised, and the CLI flags end to end.
"""
from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi import denoising
from hybridgi.codecs.image import read_image
from hybridgi.errors import HybridGIError, MissingExtraError, SceneError, SceneWarning

needs_oidn = pytest.mark.skipif(not denoising.available(), reason="pyoidn (the denoise extra) is not installed")
SRC = str(Path(hg.__file__).resolve().parent.parent)
REF_SPP, SPP = 1024, 16


def rel_mse(img, ref) -> float:
    """Relative MSE, (x - r)^2 / (r^2 + 0.01) averaged over pixels and channels (Rousselle et al. 2011, the
    usual error of denoising papers): scale-free, so the HDR light source does not swamp the dark walls."""
    img, ref = np.asarray(img, np.float64), np.asarray(ref, np.float64)
    return float(((img - ref) ** 2 / (ref ** 2 + 1e-2)).mean())


def denoising_gain(noisy, denoised, ref, factor=4.0, bias=0.01) -> float:
    """Check that the denoised image is `factor` times closer to the reference than the noisy one (relative
    MSE) and that its mean stays within `bias` of the reference's (a denoiser must not darken or brighten):
    the mean of the displayed range, values clipped at 1, as the lamp's own pixels (radiance ~18) saturate
    on screen, and OIDN reshapes their HDR edge (+1% of the linear mean of the Cornell box). Returns the
    factor."""
    gain = rel_mse(noisy, ref) / rel_mse(denoised, ref)
    assert gain >= factor, f"denoising lowered the relative MSE by {gain:.2f}x only (need {factor}x)"
    m = float(np.minimum(denoised, 1).mean(dtype=np.float64) / np.minimum(ref, 1).mean(dtype=np.float64))
    assert abs(m - 1.0) <= bias, f"the denoised image's mean is {m:.4f} x the reference's (allowed: 1 +- {bias})"
    return gain


def _cbox(w=128, h=128):
    sc = hg.cornell_box()  # the CLI's default scene: path tracing, depth 8, the sobol sampler
    sc.camera.width, sc.camera.height = w, h
    return sc


def _matpreview(tmp):
    from matpreview_standin import write_standin
    p = write_standin(Path(tmp), box=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        return hg.load_file(p, params={"width": 128, "height": 96})  # its path tracer, unbounded depth


def _render(sc, spp, seed, device, **kw):
    s = hg.Session(sc, seed=seed, device=device, **kw)
    s.render_pass(spp)
    return s


@pytest.fixture(scope="module")
def cbox_ref(device):
    return _render(_cbox(), REF_SPP, 1, device).image()


@pytest.fixture(scope="module")
def matpreview(device, tmp_path_factory):
    sc = _matpreview(tmp_path_factory.mktemp("matpreview"))
    return sc, _render(sc, REF_SPP, 1, device).image()


# ------------------------------------------------------------------------------------------ image quality
@needs_oidn
def test_denoising_the_16spp_cornell_box_lowers_the_error_4x(device, cbox_ref):
    s = _render(_cbox(), SPP, 7, device)
    gain = denoising_gain(s.image(), s.denoised(), cbox_ref)
    print(f"\nCornell box 128x128, {SPP} spp, colour only: relative MSE / {gain:.1f}")


@needs_oidn
def test_denoising_the_16spp_matpreview_lowers_the_error_4x(device, matpreview):
    sc, ref = matpreview
    s = _render(sc, SPP, 7, device)
    gain = denoising_gain(s.image(), s.denoised(), ref)
    print(f"\nmatpreview 128x96, {SPP} spp, colour only: relative MSE / {gain:.1f}")


@needs_oidn
def test_denoising_with_the_path_tracers_aovs(device, cbox_ref, matpreview):
    # the albedo and normal of the first non-specular hit guide the filter (prefiltered: noisy at 16 spp)
    for name, sc, ref in (("Cornell box", _cbox(), cbox_ref), ("matpreview", *matpreview)):
        s = _render(sc, SPP, 7, device, aovs=True)
        guided = denoising_gain(s.image(), s.denoised(aux=True), ref)
        alone = rel_mse(s.image(), ref) / rel_mse(s.denoised(aux=False), ref)
        print(f"\n{name}, {SPP} spp: relative MSE / {guided:.1f} with albedo + normal, / {alone:.1f} colour only")


@needs_oidn
def test_denoising_with_the_raycast_aovs(device):
    # raycast (direct light) records its AOVs without aovs=True: the albedo + normal path, on a really noisy
    # image (1 spp, independent samples; at 4+ spp sobol the direct light is nearly clean, and what is left
    # is the filter's own bias on the hard-edged shadows, so the factor is about 2 there)
    sc = _cbox()
    sc.integrator.type, sc.integrator.sampler = "raycast", "independent"
    ref = _render(sc, REF_SPP, 1, device).image()  # raycast is cheap
    s = _render(sc, 1, 7, device)
    guided, alone, noisy = s.denoised(aux=True), s.denoised(aux=False), s.image()
    assert not np.array_equal(guided, alone)  # the AOVs reached the filter
    gains = [denoising_gain(noisy, d, ref, factor=2.0) for d in (guided, alone)]
    print(f"\nCornell box raycast, 1 spp independent: relative MSE / {gains[0]:.1f} with albedo + normal "
          f"prefiltered, / {gains[1]:.1f} colour only")


@needs_oidn
def test_the_check_rejects_an_identity_denoiser_and_a_biased_reference(device, cbox_ref):
    s = _render(_cbox(), SPP, 7, device)
    noisy, den = s.image(), s.denoised()
    with pytest.raises(AssertionError, match="lowered the relative MSE by 1.00x"):
        denoising_gain(noisy, noisy.copy(), cbox_ref)  # a "denoiser" that returns its input
    with pytest.raises(AssertionError, match="mean is 0.98"):
        denoising_gain(noisy, den, cbox_ref * 1.02)  # the reference 2% too bright
    with pytest.raises(AssertionError, match="mean is"):
        denoising_gain(noisy, den * 0.98, cbox_ref)  # a denoiser that darkens by 2%


# ------------------------------------------------------------------------------------------ the API
@needs_oidn
def test_denoise_accepts_host_arrays_and_leaves_them_alone():
    rng = np.random.default_rng(1)
    img = rng.random((40, 56, 3)).astype(np.float32)
    alb = rng.random((40, 56, 3)).astype(np.float32)
    nrm = (rng.random((40, 56, 3)) * 2 - 1).astype(np.float32)
    keep = [a.copy() for a in (img, alb, nrm)]
    a = hg.denoise(img, alb, nrm, device="cpu")
    assert a.shape == img.shape and a.dtype == np.float32 and np.isfinite(a).all()
    assert all(np.array_equal(x, y) for x, y in zip((img, alb, nrm), keep))  # the prefilter works on copies
    assert np.array_equal(hg.denoise(img.astype(np.float64), alb, nrm, device="cpu"), a)  # float64 -> float32
    assert np.array_equal(hg.denoise(hg.Image(img), alb, nrm, device="cpu"), a)  # the ndarray view
    assert np.array_equal(hg.denoise(img, alb, nrm, device="auto"), a)  # no CUDA device here: the CPU
    assert hg.denoise(img[:, ::2], device="cpu").shape == (40, 28, 3)  # a strided view is copied
    # the albedo above 1 and normals outside [-1, 1] are clipped as OIDN's ranges ask
    assert np.array_equal(hg.denoise(img, alb * 1.5, nrm, device="cpu"),
                          hg.denoise(img, np.clip(alb * 1.5, 0, 1), nrm, device="cpu"))
    ldr = hg.denoise(img, hdr=False, device="cpu")
    assert ldr.shape == img.shape and not np.array_equal(ldr, hg.denoise(img, device="cpu"))


@needs_oidn
@pytest.mark.parametrize("call, words", [
    (lambda img: hg.denoise(img[..., 0]), "image must have shape (H, W, 3), got (8, 8)"),
    (lambda img: hg.denoise(np.zeros((8, 8, 4), np.float32)), "image must have shape (H, W, 3), got (8, 8, 4)"),
    (lambda img: hg.denoise((img * 255).astype(np.uint8)), "must be floating point (linear RGB"),
    (lambda img: hg.denoise("image.exr"), "image must be floating point"),
    (lambda img: hg.denoise(np.where(np.arange(64).reshape(8, 8, 1) == 19, np.nan, img)),
     "image has NaN or infinite values (1 value(s), the first at pixel (x=3, y=2))"),
    (lambda img: hg.denoise(np.full((8, 8, 3), np.inf, np.float32)), "NaN or infinite"),
    (lambda img: hg.denoise(img - 0.5), "negative values"),
    (lambda img: hg.denoise(img * 3, hdr=False), "has values outside [0, 1]"),
    (lambda img: hg.denoise(img, img[:4]), "albedo has shape (4, 8, 3), the image (8, 8, 3)"),
    (lambda img: hg.denoise(img, img, img * np.nan), "normal has NaN or infinite values"),
    (lambda img: hg.denoise(img, normal=img), "a normal buffer needs an albedo buffer too"),
    (lambda img: hg.denoise(img, device="gpu"), "device must be one of 'cpu', 'cuda', 'auto', got 'gpu'"),
    (lambda img: hg.denoise(img, quality="best"), "quality must be one of 'high', 'balanced', 'fast'"),
    (lambda img: hg.denoise(img, hdr=1), "hdr must be True or False, got 1"),
    (lambda img: hg.denoise(img, img, clean_aux=True, prefilter=True), "give one of them"),
    (lambda img: hg.denoise(img, clean_aux=True), "clean_aux=True without aux buffers"),
])
def test_denoise_input_errors_name_the_argument(call, words):
    img = np.random.default_rng(2).random((8, 8, 3)).astype(np.float32)
    with pytest.raises(SceneError) as e:
        call(img)
    assert words in str(e.value) and str(e.value).startswith("denoise: ") and "\n" not in str(e.value)


@needs_oidn
def test_cuda_without_a_supported_device_is_one_clear_error():
    if denoising.cuda_supported():
        pytest.skip("OIDN finds a CUDA device here")
    with pytest.raises(HybridGIError, match="device 'cuda': OIDN finds no supported CUDA device here"):
        hg.denoise(np.ones((8, 8, 3), np.float32), device="cuda")


def test_a_cuda_resident_input_is_recognised_by_its_dlpack_device(monkeypatch):
    # what a CUDA tensor reports (DLPack's kDLCUDA = 2); without PyTorch it cannot be handed to OIDN there
    class OnGpu:
        def __dlpack_device__(self):
            return (2, 0)

        def __dlpack__(self, stream=None):
            raise AssertionError("not to be read here")

    class OnHost(OnGpu):
        def __dlpack_device__(self):
            return (1, 0)  # kDLCPU

    assert denoising._on_cuda(OnGpu()) and not denoising._on_cuda(OnHost())
    assert not denoising._on_cuda(np.zeros((2, 2, 3), np.float32))
    monkeypatch.setitem(sys.modules, "torch", None)
    for device in ("auto", "cuda", "cpu"):
        with pytest.raises(HybridGIError, match="lives on a CUDA device .DLPack.; PyTorch is needed"):
            hg.denoise(OnGpu(), device=device)


@needs_oidn
def test_oidn_failures_become_hybridgi_errors():
    # a real OIDN error (an unknown filter type) through the wrapper's check
    oidn = denoising._oidn()
    with denoising._lock:
        dev = denoising._device(oidn, ("cpu",))
        oidn.Filter(dev.dev, "NoSuchFilter")
        with pytest.raises(HybridGIError, match="denoise: OIDN failed creating a test filter: .+"):
            dev.check("creating a test filter")
        dev.check("the next call")  # the error was read: the device goes on
    assert hg.denoise(np.ones((8, 8, 3), np.float32), device="cpu").shape == (8, 8, 3)


def test_a_missing_pyoidn_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyoidn", None)  # import pyoidn now raises ImportError
    monkeypatch.setattr(denoising, "_cuda_ok", None)
    with pytest.raises(MissingExtraError, match=r"pyoidn, an optional dependency: pip install hybridgi\[denoise\]"):
        hg.denoise(np.ones((8, 8, 3), np.float32))
    assert not denoising.available() and not denoising.cuda_supported()
    assert issubclass(MissingExtraError, ImportError) and issubclass(MissingExtraError, HybridGIError)


@needs_oidn
def test_session_denoised(device):
    sc = _cbox(24, 16)
    s = hg.Session(sc, device=device)
    with pytest.raises(HybridGIError, match="the film is empty; render a pass first"):
        s.denoised()
    s.render_pass(2)
    d = s.denoised()
    assert d.shape == (16, 24, 3) and d.dtype == np.float32 and np.isfinite(d).all()
    assert np.array_equal(d, s.denoised(aux=False))  # a path tracer without aovs=True: the colour alone
    with pytest.raises(SceneError, match="aux must be None, True or False"):
        s.denoised(aux="yes")
    with pytest.raises(HybridGIError, match="aux=True needs the session's AOVs"):
        s.denoised(aux=True)


# ------------------------------------------------------------------------------------------ the CLI
def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _cli(*args, cwd, pre=""):
    code = pre + "import sys, hybridgi.cli as c; sys.exit(c.main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], cwd=cwd, env=_env(), capture_output=True,
                          text=True, timeout=120)


SMALL = ["render", "--width", "48", "--height", "32", "--spp", "4", "--device", "cpu"]


@needs_oidn
def test_cli_render_denoise_and_keep_noisy(tmp_path):
    r = _cli(*SMALL, "--denoise", "--keep-noisy", "-o", "out.exr", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "(denoised; raw image out.noisy.exr)" in r.stdout and "albedo + normal, prefiltered" in r.stdout
    den, noisy = read_image(tmp_path / "out.exr"), read_image(tmp_path / "out.noisy.exr")
    r = _cli(*SMALL, "-o", "plain.exr", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert np.array_equal(noisy, read_image(tmp_path / "plain.exr"))  # the raw image is the plain render's
    assert np.abs(den - noisy).mean() > 1e-3
    assert not np.allclose(den, hg.denoise(noisy, device="cpu"), atol=1e-4)  # guided by the AOVs
    # PNG output, the raw frames of an animation kept beside the denoised ones
    r = _cli(*SMALL, "--denoise", "--keep-noisy", "--frames", "0:2", "-o", "f_%02d.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert all((tmp_path / n).is_file() for n in ("f_00.png", "f_00.noisy.png", "f_01.png", "f_01.noisy.png"))
    # with a local render job (--time), and the aux buffers written too
    r = _cli(*SMALL, "--denoise", "--time", "30", "--aov", "aov.exr", "-o", "job.exr", cwd=tmp_path)
    assert r.returncode == 0 and "albedo + normal, prefiltered" in r.stdout, r.stdout + r.stderr
    assert (tmp_path / "aov.exr").is_file() and not (tmp_path / "job.noisy.exr").exists()


@pytest.mark.parametrize("args, words", [
    (["--keep-noisy"], "--keep-noisy keeps the raw image beside the denoised one: add --denoise"),
    (["--denoise", "--cluster"], "--denoise: cluster workers and checkpoints do not carry the AOVs"),
    (["--denoise", "--resume", "x.ckpt"], "--denoise: cluster workers and checkpoints do not carry the AOVs"),
])
def test_cli_denoise_combinations_that_cannot_work(tmp_path, args, words):
    (tmp_path / "x.ckpt").write_bytes(b"")  # refused before it is read
    r = _cli(*SMALL, "-o", "o.exr", *args, cwd=tmp_path)
    out = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(out) == 1 and out[0].startswith(f"hybridgi: error: {words}"), r.stderr
    assert not (tmp_path / "o.exr").exists()


def test_cli_denoise_without_pyoidn_is_one_line_before_rendering(tmp_path):
    r = _cli(*SMALL, "--denoise", "-o", "o.exr", cwd=tmp_path, pre="import sys; sys.modules['pyoidn'] = None; ")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "pip install hybridgi[denoise]" in r.stderr, r.stderr
    assert not (tmp_path / "o.exr").exists()
