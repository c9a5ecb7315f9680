"""Issue #20, the core's part: invalid samples are counted and dropped (never a NaN or Inf in the film), memory is
budgeted before it is allocated (Session(max_memory=), --max-memory), and Sessions render correctly in threads
with the GIL released during passes. docs/reliability.md has the figures."""
from __future__ import annotations

import resource
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
from hybridgi.scene import shapes
from hybridgi.scene.analytic.sphere import SphereKernel
from hybridgi.scene.media import Medium

from integrator_scenes import _rot, _scale, _tr, quad, small_cornell_box

SURFACE_INTEGRATORS = ("raycast", "whitted", "path", "volpath", "bdpt")


# ----------------------------------------------------------------------------- degenerate scenes
def _degenerate_mesh(s: float) -> hg.MeshKernel:
    """Triangles that are valid input but numerically hostile, at scale s: zero-area (collinear corners),
    coincident vertices (all three the same point), a needle (1e-6 wide, 1 long), zero-length vertex normals
    on an otherwise fine quad, and a sliver a ray meets edge-on."""
    p = s * np.array([
        [0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0],            # collinear
        [0.2, 0.3, 0.1], [0.2, 0.3, 0.1], [0.2, 0.3, 0.1],            # coincident
        [-0.5, -0.2, 0.0], [0.5, -0.2, 0.0], [0.5, -0.2 + 1e-6, 0.0],  # needle
        [-0.4, -0.4, 0.2], [0.4, -0.4, 0.2], [0.4, 0.4, 0.2], [-0.4, 0.4, 0.2],  # quad with zero normals
        [-0.3, 0.1, -0.2], [0.3, 0.1, -0.2], [0.0, 0.1, 0.4],        # horizontal sliver: edge-on to a level ray
    ], np.float32)
    i = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11], [9, 11, 12], [13, 14, 15]])
    n = np.zeros_like(p)
    n[:9] = (0.0, 0.0, 1.0)
    n[13:] = (0.0, 1.0, 0.0)  # (vertices 9-12: zero-length normals)
    return hg.MeshKernel(p, i, normals=n, source="<degenerate>")


MATERIALS = {
    "diffuse": lambda: hg.Material("d", reflectance=0.6),
    "glass_ior1": lambda: hg.Material("g1", type="bsdf", components=[hg.Component("dielectric", params={"eta": 1.0})]),
    "rough_glass_ior1": lambda: hg.Material("rg1", type="bsdf", components=[
        hg.Component("rough_dielectric", params={"eta": 1.0, "alpha_x": 1.0})]),
    "mirror": lambda: hg.Material("m", type="bsdf", components=[hg.Component("mirror", (0.9, 0.9, 0.9))]),
    "rough_metal_0": lambda: hg.Material("r0", type="bsdf", components=[
        hg.Component("rough_conductor", (0.8, 0.8, 0.8), {"alpha_x": 1e-4})]),
    "rough_metal_1": lambda: hg.Material("r1", type="bsdf", components=[
        hg.Component("rough_conductor", (0.8, 0.8, 0.8), {"alpha_x": 1.0})]),
    "rough_glass_0": lambda: hg.Material("rg0", type="bsdf", components=[
        hg.Component("rough_dielectric", params={"eta": 1.5, "alpha_x": 1e-4})]),
}


def degenerate_scene(s: float = 1.0, material: str = "diffuse", integrator: str = "path", res: int = 12) -> hg.Scene:
    """The degenerate mesh and a sphere in `material` on a floor, under an area light and a constant environment;
    the camera sits 1e-4 (relative) above the floor and looks along it (grazing rays), at scale s."""
    root = hg.Node("root")
    m = MATERIALS[material]()
    root.add_child(hg.Node("degenerate", kernel=_degenerate_mesh(s), material=m))
    root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=_tr(0.6 * s, 0.3 * s, 0.0) @ _scale(0.25 * s),
                           material=m))
    root.add_child(quad("floor", _tr(0.0, -0.5 * s, 0.0) @ _rot("x", -90) @ _scale(3.0 * s), hg.Material("f", reflectance=0.5)))
    root.add_child(quad("light", _tr(0.0, 1.5 * s, 0.0) @ _rot("x", 90) @ _scale(0.4 * s), hg.Material("l", reflectance=0.0),
                        hg.AreaEmitter(radiance=(8.0, 8.0, 8.0))))
    root.add_child(hg.Node("env", kernel=hg.ConstantLightKernel(0.3)))
    cam = hg.Camera.look_at([0.0, (-0.5 + 1e-4) * s, 2.5 * s], [0.0, 0.0, 0.0], [0, 1, 0], fov=60, width=res, height=res)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type=integrator, max_depth=6), name="degenerate")


def _render(sc, spp=4, device="cpu", passes=1, **kw):
    ses = hg.Session(sc, device=device, **kw)
    for _ in range(passes):
        ses.render_pass(spp)
    return ses


@pytest.mark.parametrize("scale", [1e-5, 1.0, 1e6])
@pytest.mark.parametrize("integrator", SURFACE_INTEGRATORS)
def test_degenerate_geometry_gives_no_invalid_sample(integrator, scale, device):
    for material in MATERIALS:
        ses = _render(degenerate_scene(scale, material, integrator), device=device)
        img = ses.image()
        assert np.isfinite(img).all() and (img >= 0).all()
        assert ses.stats["invalid_samples"] == 0, (material, ses.stats["invalid_samples"])
        assert np.isfinite(ses.variance()).all()
    assert img.max() > 0  # (the scene is lit: a black render would pass vacuously)


def _dvr_scene(scale, step):
    rng = np.random.default_rng(3)
    med = Medium("dvr", name="vol", scalars=rng.random((5, 4, 3)).astype(np.float32),
                 transfer_function="bone", to_world=_scale(scale) @ _tr(-0.5, -0.5, -0.5))
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=shapes.cube(), transform=_scale(0.5 * scale), material=hg.Material(
        "null", type="bsdf", components=[{"type": "null"}]), interior=med))
    # the camera on the box's face plane: rays start on the boundary, some graze it
    cam = hg.Camera.look_at([0.0, 0.0, 0.5 * scale], [0.3 * scale, 0.2 * scale, -1.0 * scale], [0, 1, 0], fov=80,
                            width=10, height=10)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type="dvr", step=step, max_depth=-1))


# (1e-3, not 1e-5: a dvr medium's to_world must have a determinant above 1e-12, media/dvr.py)
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e6])
def test_dvr_on_boundaries_and_scales_gives_no_invalid_sample(scale, device):
    for step in (1e-3, 0.5, 1e3):
        ses = _render(_dvr_scene(scale, step), device=device)
        assert np.isfinite(ses.image()).all()
        assert ses.stats["invalid_samples"] == 0


# ----------------------------------------------------------------------------- the counter's negative control
def _expected_injected(w, h, spp, period, offset=0):
    k = np.arange(w * h)[:, None] + (offset + np.arange(spp))[None, :]
    return int((k % period == 0).sum()), (k % period == 0).any(axis=1).reshape(h, w)


@pytest.mark.parametrize("integrator", ["raycast", "path", "bdpt"])
def test_injected_invalid_samples_are_counted_and_dropped(integrator, device):
    sc = small_cornell_box(12, 10, 4)
    sc.integrator.type = integrator
    clean = _render(sc, spp=6, device=device)
    assert clean.stats["invalid_samples"] == 0
    ses = hg.Session(sc, device=device)
    _core.testing.inject_invalid(ses._core, 5)
    ses.render_pass(6)
    n, touched = _expected_injected(12, 10, 6, 5)
    assert ses.stats["invalid_samples"] == ses.stats["invalid_samples_pass"] == n
    img = ses.image()
    assert np.isfinite(img).all() and np.isfinite(ses.variance()).all()
    a, b = ses.film_sums(), clean.film_sums()
    # dropped whole: the pixels with no injected sample are the clean film's, bit for bit; the others lost
    # exactly what the injected samples would have added (their sums are smaller or equal)
    same = ~touched
    if integrator != "bdpt":  # (BDPT's splats cross pixels, and its splat film may round per thread)
        assert np.array_equal(a.sum_hi[same], b.sum_hi[same]) and np.array_equal(a.sum_lo[same], b.sum_lo[same])
    assert (img[touched] <= clean.image()[touched] * (1 + 1e-6) + 1e-6).all() or integrator == "bdpt"
    # every sample invalid: nothing in the film, every one counted
    _core.testing.inject_invalid(ses._core, 1)
    ses.reset()
    ses.render_pass(3)
    assert ses.stats["invalid_samples"] == 12 * 10 * 3
    assert not ses.image().any()


def test_invalid_samples_keep_passes_exact_and_are_counted_per_pass(device):
    sc = small_cornell_box(10, 8, 4)
    one = hg.Session(sc, device=device)
    _core.testing.inject_invalid(one._core, 3)
    one.render_pass(6)
    split = hg.Session(sc, device=device)
    _core.testing.inject_invalid(split._core, 3)
    split.render_pass(2)
    first = split.stats["invalid_samples_pass"]
    split.render_pass(4)
    assert first == _expected_injected(10, 8, 2, 3)[0]
    assert split.stats["invalid_samples_pass"] == _expected_injected(10, 8, 4, 3, offset=2)[0]
    assert split.stats["invalid_samples"] == one.stats["invalid_samples"] == _expected_injected(10, 8, 6, 3)[0]
    assert one.image().tobytes() == split.image().tobytes()
    # a film restart (reset) restarts the total too
    split.reset()
    split.render_pass(1)
    assert split.stats["invalid_samples"] == split.stats["invalid_samples_pass"]


def test_raycast_aovs_drop_the_same_samples(device):
    sc = small_cornell_box(8, 8, 2)
    sc.integrator.type = "raycast"
    ses = hg.Session(sc, device=device)
    _core.testing.inject_invalid(ses._core, 1)
    ses.render_pass(2)
    a = ses.aovs()
    assert not a["depth"].any() and not a["albedo"].any()  # every sample dropped: AOVs too
    assert np.isfinite(a["normal"]).all()


# ----------------------------------------------------------------------------- memory budget
GiB = 1 << 30


def test_a_16k_film_is_refused_under_a_limit_without_allocating():
    sc = small_cornell_box(16, 16, 2)
    sc.camera.width = sc.camera.height = 16384
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(hg.MemoryLimitError) as e:
        hg.Session(sc, max_memory="4G")
    msg = str(e.value)
    assert "16384x16384 film" in msg and "over the limit of 4.00 GiB" in msg and "film 21." in msg, msg
    assert "\n" not in msg and isinstance(e.value, MemoryError)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0 < 200 * 1024  # KiB: nothing was allocated


def test_free_memory_bounds_what_is_allocated():
    sc = small_cornell_box(16, 16, 2)
    ses = hg.Session(sc)
    _core.testing.set_available_memory(ses._core, 64 << 20)
    sc.camera.width = sc.camera.height = 2048  # 4 M pixels: about 430 MiB of film and readouts
    with pytest.raises(hg.MemoryLimitError, match=r"a 2048x2048 film needs 4\d\d\.\d MiB more host memory, "
                                                  r"64\.0 MiB available .*the largest part: film 33\d\.\d MiB"):
        ses.render_pass(1)
    _core.testing.set_available_memory(ses._core, -1)
    sc.camera.width = sc.camera.height = 16
    ses.render_pass(1)  # the refused camera left the renderer usable
    assert np.isfinite(ses.image()).all()
    avail = _core.testing.host_memory_available()
    assert avail is None or (avail[0] > 0 and avail[1])


def test_bdpt_with_huge_queues_is_refused():
    sc = small_cornell_box(16, 16, 64)
    sc.integrator.type = "bdpt"
    # 1024 threads x 256 paths in flight (the wave, 65536), 65 vertices per subpath: about 2 GiB of queues
    ses = hg.Session(sc, threads=1024, max_memory="512M")
    with pytest.raises(hg.MemoryLimitError, match=r"a bdpt pass on a 16x16 film needs .* GiB of host memory in all, "
                                                  r"over the limit of 512\.0 MiB .*the largest part: BDPT pipeline"):
        ses.render_pass(1)
    assert ses.memory()["host"].get("BDPT pipeline", 0) == 0  # not kept: nothing was allocated
    small = hg.Session(sc, threads=1, max_memory="512M")  # 256 paths in flight fit
    small.render_pass(1)
    assert 0 < small.memory()["host"]["BDPT pipeline"] < 512 << 20


def test_max_memory_argument_is_checked():
    sc = small_cornell_box(8, 8, 2)
    for bad in ("lots", "-1G", 0, 1.5, "1Q"):
        with pytest.raises(hg.SceneError, match="max_memory must be"):
            hg.Session(sc, max_memory=bad)
    assert hg.Session(sc, max_memory="1.5GiB").memory()["limit"] == int(1.5 * GiB)
    assert hg.Session(sc, max_memory=12345678).memory()["limit"] == 12345678


_RSS_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    import hybridgi as hg
    sys.path.insert(0, sys.argv[1])
    from integrator_scenes import sphere_kernel

    def hwm():  # this process's peak RSS. Not getrusage's ru_maxrss: Linux carries that over fork and exec,
        # so under a large parent (a pytest worker) the child's peak read as the parent's, and grew by 0
        return next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmHWM:"))

    before = hwm()
    root = hg.Node("root")
    root.add_child(hg.Node("ball", kernel=sphere_kernel((0, 0, 0), 1.0, rings=300, segments=600),
                           material=hg.Material("m", reflectance=0.5)))
    root.add_child(hg.Node("env", kernel=hg.ConstantLightKernel(1.0)))
    cam = hg.Camera.look_at([0, 0, 4], [0, 0, 0], [0, 1, 0], fov=40, width=1024, height=1024)
    ses = hg.Session(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=3)), threads=2)
    ses.render_pass(1)
    img = ses.image(); var = ses.variance()
    peak = hwm()
    print(json.dumps({"measured": peak - before, "estimate": ses.memory()["host_total"],
                      "parts": ses.memory()["host"]}))
""")


def test_the_estimate_is_within_a_sane_factor_of_the_measured_peak(tmp_path):
    # A fresh process: a 360k-triangle sphere and a 1024x1024 film; the peak resident memory it adds
    # (scene arrays, BVH build, film, readouts) against the renderer's estimate of the same.
    import json
    from pathlib import Path
    script = tmp_path / "rss.py"
    script.write_text(_RSS_SCRIPT)
    out = subprocess.run([sys.executable, str(script), str(Path(__file__).parent)], capture_output=True, text=True,
                         timeout=600, check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    ratio = r["estimate"] / r["measured"]
    assert 0.7 < ratio < 4.0, r


# ----------------------------------------------------------------------------- concurrency
def _session_renders(kind):
    """Three different renders (scene, integrator, thread count): the image after three passes."""
    # (different thread counts on purpose: it was one process-wide setting, and a BDPT pass sized for one
    # thread then ran with two: a segfault on main)
    if kind == "path":
        sc, threads = small_cornell_box(24, 20, 5), 2
    elif kind == "bdpt":
        sc, threads = small_cornell_box(20, 16, 4), 1
        sc.integrator.type = "bdpt"
    else:
        sc, threads = degenerate_scene(1.0, "rough_metal_1", "volpath", res=16), None
    ses = hg.Session(sc, threads=threads)
    for spp in (1, 2, 3):
        ses.render_pass(spp)
    o = np.random.default_rng(1).uniform(-1, 1, (5000, 3))
    d = -o + np.random.default_rng(2).normal(0, 0.2, (5000, 3))
    hits = ses.ray_intersect(o, d)
    return ses.image().tobytes(), ses.film_sums().sum_lo.tobytes(), hits["t"].tobytes(), ses.stats["invalid_samples"]


def test_sessions_in_threads_match_sequential_renders():
    kinds = ["path", "bdpt", "volpath", "path", "bdpt", "volpath"]
    sequential = {k: _session_renders(k) for k in set(kinds)}
    results, errors = [None] * len(kinds), []

    def work(i, k):
        try:
            results[i] = _session_renders(k)
        except Exception as e:  # reported below, with the thread's kind
            errors.append((k, e))

    threads = [threading.Thread(target=work, args=(i, k)) for i, k in enumerate(kinds)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=600)
    assert not errors, errors
    for k, r in zip(kinds, results):
        assert r == sequential[k], k


def _ticks_during(call):
    """Run call() while a Python thread counts; the counter's ticks in the middle half of the call."""
    ticks, stop, running = [], threading.Event(), threading.Event()

    def count():
        n = 0
        running.set()
        while not stop.is_set():
            n += 1
            if n % 2000 == 0:
                ticks.append(time.perf_counter())

    t = threading.Thread(target=count)
    t.start()
    running.wait(60)
    try:
        t0 = time.perf_counter()
        call()
        t1 = time.perf_counter()
    finally:
        stop.set()
        t.join()
    return [x for x in ticks if t0 + 0.25 * (t1 - t0) < x < t1 - 0.25 * (t1 - t0)], t1 - t0


def test_the_gil_is_released_during_a_pass():
    ses = hg.Session(small_cornell_box(64, 64, 6), threads=1)  # one core renders, the other counts
    ses.render_pass(1)
    spp = 8
    while True:  # a pass long enough to look inside (the machine may be fast or loaded)
        mid, secs = _ticks_during(lambda: ses.render_pass(spp))
        if secs > 0.3 or spp >= 1 << 12:
            break
        spp *= 4
    # with the GIL held through the pass the counting thread could not run at all in its middle half
    assert len(mid) >= 3, (len(mid), secs)
    # the detector's negative control: a core call that keeps the GIL (the serial BDPT MIS test hook) lets it
    # tick never in its middle half, once it is long enough for the GIL hand-overs around it to stay outside
    n = 2000
    while True:
        mid, secs = _ticks_during(lambda: _core.testing.bdpt_mis_check(ses._core, n, 5))
        if secs > 0.3 or n >= 1 << 22:
            break
        n *= 4
    assert mid == [], (len(mid), secs)


# ----------------------------------------------------------------------------- the CLI
def test_cli_max_memory_refuses_with_one_line(tmp_path):
    from test_cli import assert_user_error, run
    r = run("render", "--width", "16384", "--height", "16384", "--spp", "1", "--max-memory", "2G", "-o",
            tmp_path / "big.exr", "--device", "cpu", cwd=tmp_path, timeout=120)
    assert_user_error(r, "memory: a 16384x16384 film needs", "over the limit of 2.00 GiB")
    assert not (tmp_path / "big.exr").exists()
    r = run("render", "--max-memory", "lots", cwd=tmp_path)
    assert r.returncode == 2 and "--max-memory" in r.stderr and "Traceback" not in r.stderr
    r = run("view", "--max-memory", "1Q", "--no-browser", cwd=tmp_path)
    assert r.returncode == 2 and "--max-memory" in r.stderr and "Traceback" not in r.stderr
    r = run("render", "--width", "8", "--height", "8", "--spp", "1", "--max-memory", "1G", "-o", tmp_path / "ok.exr",
            "--device", "cpu", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "invalid sample" not in r.stderr


def test_cli_warns_of_invalid_samples(capsys):
    from hybridgi.cli.common import warn_invalid_samples
    warn_invalid_samples({"invalid_samples": 0})
    assert capsys.readouterr().err == ""
    warn_invalid_samples({"invalid_samples": 7})
    err = capsys.readouterr().err
    assert err.startswith("hybridgi: warning: 7 invalid samples (NaN, infinite or negative) were dropped")
    assert err.count("\n") == 1


def test_bdpt_with_more_threads_than_wave_chunks():
    # Regression: threads > 256 gave BDPT's CPU wave more thread slots than its path buffers hold (a segfault
    # at threads=1024); now at most one thread per chunk runs. (CPU-only: the thread count.)
    sc = small_cornell_box(64, 64, 4)
    sc.integrator.type = "bdpt"
    one, many = hg.Session(sc, threads=1), hg.Session(sc, threads=1024)
    one.render_pass(2)
    many.render_pass(2)
    a, b = one.image(), many.image()
    assert np.isfinite(b).all() and many.stats["invalid_samples"] == 0
    # (the splat film's atomic double adds may round differently with more than one thread)
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
