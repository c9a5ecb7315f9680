"""Shared helpers for the test suite: small scenes built through the public API, and the
`device` fixture.

Backends: every test that renders, runs ray queries or otherwise drives a `Session` takes the
`device` fixture and passes it on (`hg.Session(..., device=device)`, `hg.render(..., device=device)`,
the helpers in test_render.py and friends). The fixture is parametrized over "cpu" and "cuda", so each
such test runs once per backend (ids `[cpu]`, `[cuda]`, carrying the `cuda` marker). Where CUDA is not
usable (the module was built without it, or no device is present) the cuda cases skip in their setup
with one reason string, before any scene is built; `_core.cuda_available()` is checked first, so a CPU
build never touches the CUDA runtime. Tests that are CPU-only by nature (thread counts, CPU hooks,
bit-exact CPU values) do not take the fixture and say why in a comment. scripts/gpu_check.sh runs the
cuda cases on a GPU machine (`-m cuda`).
"""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
from hybridgi.scene import shapes


def _cuda_skip_reason():
    """None where the CUDA backend is usable, else why not (one string for every skipped case)."""
    if not _core.cuda_available():
        return "cuda backend: hybridgi was built without CUDA"
    n, err = _core.cuda_device_count()
    return None if n > 0 else f"cuda backend: no usable CUDA device ({err or 'none found'})"


CUDA_SKIP_REASON = _cuda_skip_reason()
DEVICES = [pytest.param("cpu", id="cpu"), pytest.param("cuda", id="cuda", marks=pytest.mark.cuda)]


def pytest_configure(config):
    # registered here, not in pyproject.toml: scripts/gpu_check.sh runs pytest from tests/
    config.addinivalue_line("markers", "cuda: a case on the CUDA backend (the cuda parameter of the device fixture)")


@pytest.fixture(scope="module", params=DEVICES)
def device(request):
    """The backend a rendering test runs on: "cpu", and "cuda" where a GPU is usable (else skipped).
    Module scope so that module-scoped renders can take it too."""
    if request.param == "cuda" and CUDA_SKIP_REASON:
        _skip_cuda()
    return request.param


def _skip_cuda():
    pytest.skip(CUDA_SKIP_REASON)


_SKIP_LINE = _skip_cuda.__code__.co_firstlineno + 1


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Report every skipped cuda case at this file's fixture, not at its test, so that `pytest -rs`
    folds them into one line (pytest would otherwise list each test function's location)."""
    outcome = yield
    rep = outcome.get_result()
    if rep.skipped and isinstance(rep.longrepr, tuple) and rep.longrepr[2] == f"Skipped: {CUDA_SKIP_REASON}":
        rep.longrepr = (__file__, _SKIP_LINE, rep.longrepr[2])


def assert_same_samples(a, b, device):
    """Two images of the same samples computed by different code (two integrators' kernels, two
    scene descriptions of one scene). CPU: bit-identical (the passes' library is built with
    -ffp-contract=fast, and g++ contracts the same expressions into the same FMAs in each pass).
    CUDA: nvcc contracts multiply-adds per kernel, so the two differ
    by rounding, and now and then a rounding flips a path's discrete choice (a hit at an edge, a
    Russian-roulette draw): 99% of the pixels agree to 1e-4 and the image means to 1e-3."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    if device == "cpu":
        assert a.tobytes() == b.tobytes()
        return
    close = np.isclose(a, b, rtol=1e-4, atol=1e-6).all(axis=-1)
    assert close.mean() >= 0.99, f"{(~close).sum()} of {close.size} pixels differ"
    np.testing.assert_allclose(a.mean(axis=(0, 1)), b.mean(axis=(0, 1)), rtol=1e-3, atol=1e-7)


def iid(scene):
    """`scene` with the independent sampler (PCG32) pinned. For tests whose statistic needs i.i.d. samples:
    z-tests and error ratios from hybridgi's own Session.variance() and their negative controls. With sobol
    (the default) the samples of a pixel are stratified, so that variance over-estimates the error and such
    a test loses its power; tests of sobol use the spread over seeds (test_sampler.py, test_sobol_default.py)."""
    scene.integrator.sampler = "independent"
    return scene


def mesh_scene(positions, indices, width=8, height=8):
    """A scene with one mesh node (for ray-query tests)."""
    root = hg.Node("root")
    root.add_child(hg.Node("mesh", kernel=hg.MeshKernel(positions, indices)))
    return hg.Scene(root, camera=hg.Camera(width=width, height=height))


def inward_cube(albedo, radiance, size=1.0):
    """A closed cube whose faces point inwards (reversed winding and normals), diffuse and emitting."""
    c = shapes.cube()
    k = hg.MeshKernel(c.positions * size, c.indices[:, ::-1], normals=-c.normals, source="<inward cube>")
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=k, material=hg.Material("wall", reflectance=albedo),
                           emitter=hg.AreaEmitter(radiance=radiance)))
    return root


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
