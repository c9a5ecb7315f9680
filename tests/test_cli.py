"""The `hybridgi` command line, run as `python -m hybridgi` in subprocesses at tiny sizes.

User errors must give exit code 2 and one line `hybridgi: error: ...` on stderr, never a
traceback; bugs exit 1 with one line (the traceback only with --debug).
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import hybridgi
from hybridgi import cli
from hybridgi.codecs.image import read_image

SRC = str(Path(hybridgi.__file__).resolve().parent.parent)  # the hybridgi this test imported
SMALL = ["--width", "32", "--height", "32", "--spp", "2"]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("OPENBLAS_NUM_THREADS", None)
    return env


def run(*args, cwd, timeout=60):
    return subprocess.run([sys.executable, "-m", "hybridgi", *map(str, args)], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=timeout)


def lines(text):
    return [ln for ln in text.splitlines() if ln.strip()]


def assert_user_error(r, *fragments):
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr
    err = lines(r.stderr)
    assert len(err) == 1, r.stderr
    assert err[0].startswith("hybridgi: error: "), err[0]
    for f in fragments:
        assert f in err[0], err[0]
    return err[0]


def _cuda_usable():
    from hybridgi import _core
    return _core.cuda_available() and _core.cuda_device_count()[0] > 0


# --------------------------------------------------------------------------- render
@pytest.mark.parametrize("ext", [".png", ".exr"])
def test_render_default_scene(tmp_path, ext, device):
    out = tmp_path / f"out{ext}"
    r = run("render", *SMALL, "--device", device, "-o", out.name, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    img = read_image(out)
    assert img.shape == (32, 32, 3) and np.all(np.isfinite(img)) and img.mean() > 0.01
    for key in ("time", "spp", "samples/s", "MRays/s", "primitives", "BVH build", "SAH cost", "output"):
        assert f"  {key} " in r.stdout, (key, r.stdout)
    assert str(out) in r.stdout and "primitives  30" in r.stdout  # 24 cube triangles + 6 rectangles
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary files left behind


def test_render_default_output_name_and_overrides(tmp_path):
    # 4 spp, not 1: the light covers 4 pixels of this film, 0.8 of each, and at 1 spp their luck (each
    # 18.4 / 960 of the image mean) decided the comparison below
    r = run("render", "--width", "40", "--height", "24", "--spp", "4", "--max-depth", "1", "--seed", "3",
            "--threads", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    direct = read_image(tmp_path / "cornell_box.exr")  # default name: the scene's, .exr, here
    assert direct.shape == (24, 40, 3)
    r = run("render", "--width", "40", "--height", "24", "--spp", "4", "-o", "full.exr", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    # max depth 1 sees only the emitter; full transport is much brighter (converged: 0.044 against 0.087,
    # so the old bound of 0.5x held only by the luck of independent samples at 1 spp)
    assert direct.mean() < 0.7 * read_image(tmp_path / "full.exr").mean()
    # --sampler (the default is sobol): the same image in expectation, different samples
    r = run("render", "--width", "40", "--height", "24", "--spp", "4", "--sampler", "independent", "-o", "ind.exr",
            cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    ind = read_image(tmp_path / "ind.exr")
    assert not np.array_equal(ind, read_image(tmp_path / "full.exr"))
    assert abs(ind.mean() / read_image(tmp_path / "full.exr").mean() - 1) < 0.2


OBJ_NO_MTL = "mtllib gone.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nusemtl red\nf 1 4 3 2\n"


def write_scene(d: Path) -> Path:
    (d / "floor.obj").write_text(OBJ_NO_MTL)  # names an MTL that does not exist: a warning
    scene = {
        "camera": {"fov": 45, "width": 32, "height": 32,
                   "to_world": [{"look_at": {"origin": [0, 1, 4], "target": [0, 0.5, 0], "up": [0, 1, 0]}}]},
        "integrator": {"max_depth": 4},
        "materials": {"grey": {"reflectance": 0.6}},
        "kernels": {"floor": {"type": "mesh", "file": "floor.obj"}, "box": {"type": "cube"},
                    "lamp": {"type": "point", "intensity": 20}, "sky": {"type": "rectangle"}},
        "nodes": [{"name": "floor", "kernel": "floor", "material": "grey"},
                  {"name": "box", "kernel": "box", "material": "grey", "transform": [{"scale": 0.4}]},
                  {"name": "lamp", "kernel": "lamp", "transform": [{"translate": [1, 2, 2]}]},
                  {"name": "sky", "kernel": "sky", "material": "grey", "emitter": {"type": "area", "radiance": 2},
                   "transform": [{"translate": [0, 3, 0]}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}]}],
    }
    p = d / "scene.json"
    p.write_text(json.dumps(scene))
    return p


def test_render_json_scene_with_warning(tmp_path):
    scene = write_scene(tmp_path)
    r = run("render", scene, "--spp", "2", "-o", "s.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    warn = [ln for ln in lines(r.stderr) if "warning" in ln]
    assert len(warn) == 1 and warn[0].startswith("hybridgi: warning: ") and "floor.obj: line 1:" in warn[0]
    assert "gone.mtl" in warn[0] and "Traceback" not in r.stderr
    img = read_image(tmp_path / "s.png")
    assert img.shape == (32, 32, 3) and img.mean() > 0.01


def test_convert_render_info_npz(tmp_path):
    scene = write_scene(tmp_path)
    r = run("convert", scene, "scene.npz", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "scene.npz").is_file()
    r = run("render", "scene.npz", "--spp", "2", "--width", "16", "-o", "n.exr", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    img = read_image(tmp_path / "n.exr")
    assert img.shape == (32, 16, 3) and np.all(np.isfinite(img)) and img.mean() > 0.01
    # info: the same counts from the graph and from the arrays
    a, b = run("info", scene, cwd=tmp_path), run("info", "scene.npz", cwd=tmp_path)
    assert a.returncode == 0 and b.returncode == 0, (a.stderr, b.stderr)
    for out in (a.stdout, b.stdout):
        assert "triangles    14" in out  # quad 2 + cube 12
        assert "shapes       1 (1 rectangle)" in out
        assert "lights       2 (0 area lights with 0 triangles, 1 shape light, 1 point light, 0 spot lights, 0 directional lights, 0 environments)" in out
        assert "camera       32x32" in out
    assert "nodes        4 (2 mesh nodes using 2 mesh kernels, 1 shape node)" in a.stdout


def test_ctrl_c_writes_partial_image(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "hybridgi", "render", "--width", "32", "--height", "32",
                          "--spp", "1000000", "--device", "cpu", "-o", "int.exr"],
                         cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = p.stderr.readline()  # printed once the scene is loaded, right before the first pass
        assert "rendering" in first, first
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 130, err
    assert "Traceback" not in err
    assert "interrupted: wrote the image after" in err
    img = read_image(tmp_path / "int.exr")
    assert img.shape == (32, 32, 3) and np.all(np.isfinite(img)) and img.mean() > 0.01
    assert "of 1000000" in out


# --------------------------------------------------------------------------- user errors
BAD_JSON = '{"camera": {"fov": 40,}}'


@pytest.mark.parametrize("args, fragments", [
    (["render", "missing.json"], ["missing.json: scene file not found"]),
    (["render", "bad.json"], ["bad.json: line 1, column 23: invalid JSON"]),
    (["render", "scene.obj"], ["scene.obj: unsupported scene file extension '.obj'"]),
    (["render", "-o", "x.bmp"], ["x.bmp: unsupported image extension '.bmp'"]),
    (["render", "-o", "nodir/x.png"], ["output folder 'nodir' does not exist"]),
    (["render", "-o", "bad.json/x.png"], ["output folder 'bad.json' is not a folder"]),
    (["render", "-o", "."], ["unsupported image extension"]),
    (["render", "--spp", "0"], ["--spp", "0 is not in the range"]),
    (["render", "--spp", "many"], ["--spp", "'many' is not a valid integer"]),
    (["render", "--max-depth", "0"], ["--max-depth", "-1 (unbounded) or an integer >= 1"]),
    (["render", "--width", "0"], ["--width"]),
    (["render", "--threads", "0"], ["--threads"]),
    (["render", "--device", "gpu"], ["--device", "'gpu' is not one of"]),
    # the named options' choices are the core's tables (scene.graph), checked before anything renders
    (["render", "--bvh-builder", "sah"], ["--bvh-builder", "'sah' is not one of 'binned', 'ploc'"]),
    (["render", "--sampler", "halton"], ["--sampler", "'halton' is not one of 'independent', 'sobol'"]),
    (["render", "--light-selection", "area"], ["--light-selection", "'area' is not one of 'uniform', 'power'"]),
    (["render", "--seed", str(2**64)], ["seed must be an integer"]),
    (["render", "a.json", "b.json"], ["unexpected extra argument"]),
    (["bogus"], ["No such command 'bogus'"]),
    (["convert", "bad.json", "out.json"], ["bad.json: line 1"]),
    (["convert", "bad.json", "out.txt"], ["out.txt: unsupported scene extension '.txt'"]),
    (["convert", "missing.json", "out.npz"], ["missing.json: scene file not found"]),
    (["convert", "bad.json", "out.npz"], ["bad.json: line 1"]),
    (["info", "missing.npz"], ["missing.npz: no such file"]),
    (["info", "bad.json"], ["invalid JSON"]),
    (["info"], ["Missing argument 'SCENE'"]),
])
def test_user_errors(tmp_path, args, fragments):
    (tmp_path / "bad.json").write_text(BAD_JSON)
    (tmp_path / "scene.obj").write_text("v 0 0 0\n")
    r = run(*args, *([] if args[0] != "render" or "--width" in args else SMALL[:4]), cwd=tmp_path)
    assert_user_error(r, *fragments)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", "scene.obj"]  # nothing written


def test_malformed_scene_content_names_field(tmp_path):
    (tmp_path / "s.json").write_text(json.dumps({"camera": {"fov": 500}}))
    assert_user_error(run("render", "s.json", cwd=tmp_path), "s.json: $.camera.fov: expected a number of degrees")


def test_unwritable_output_folder(tmp_path):
    if os.geteuid() != 0:
        d = tmp_path / "ro"
        d.mkdir()
        d.chmod(0o555)
    elif Path("/proc/self").is_dir():  # root may write anywhere, but not create files in /proc
        d = Path("/proc")
    else:
        pytest.skip("no folder this user cannot write to")
    try:
        for cmd in (["render", *SMALL, "-o", d / "x.png"], ["convert", "-", d / "x.npz"]):
            assert_user_error(run(*cmd, cwd=tmp_path), "cannot write to output folder")
        assert not (d / "x.png").exists()
    finally:
        if d != Path("/proc"):
            d.chmod(0o755)


@pytest.mark.skipif(_cuda_usable(), reason="a CUDA device is usable here")
def test_device_cuda_without_gpu(tmp_path):
    msg = assert_user_error(run("render", *SMALL, "--device", "cuda", "-o", "x.png", cwd=tmp_path),
                            "--device cuda: CUDA is not usable")
    assert "--device cpu" in msg
    assert not (tmp_path / "x.png").exists()
    # auto falls back to the CPU
    r = run("render", *SMALL, "--device", "auto", "-o", "x.png", cwd=tmp_path)
    assert r.returncode == 0 and "device      cpu" in r.stdout, r.stderr


# --------------------------------------------------------------------------- internal errors, in-process bits
BOOM = ("import sys, hybridgi.cli as c, hybridgi.cli.common as common\n"
        "def boom(p): raise ZeroDivisionError('boom')\n"
        "common._load_scene = boom\n"
        "sys.exit(c.main(sys.argv[1:]))\n")


def test_internal_error_one_line_exit_1(tmp_path):
    r = subprocess.run([sys.executable, "-c", BOOM, "info", "x.json"], cwd=tmp_path, env=_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert lines(r.stderr) == ["hybridgi: internal error: ZeroDivisionError: boom (run with --debug for the traceback)"]
    r = subprocess.run([sys.executable, "-c", BOOM, "--debug", "info", "x.json"], cwd=tmp_path, env=_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "Traceback" in r.stderr and "ZeroDivisionError: boom" in r.stderr


def test_help_and_version(tmp_path):
    r = run(cwd=tmp_path)
    assert r.returncode == 0 and "render" in r.stdout and "convert" in r.stdout and "info" in r.stdout
    r = run("render", "--help", cwd=tmp_path)
    assert r.returncode == 0 and "--spp" in r.stdout and "--device" in r.stdout
    r = run("--version", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == f"hybridgi {hybridgi.__version__}"


def test_openblas_threads_env(monkeypatch, capsys):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    assert cli.main(["--version"]) == 0
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")  # the user's choice is kept
    assert cli.main(["--version"]) == 0
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3"


class _FakeSession:
    """A session whose passes take seconds_per_spp x spp on its own clock (no sleeping, so the
    schedule does not depend on the machine's load)."""
    def __init__(self, seconds_per_spp):
        self.per, self.passes, self.t = seconds_per_spp, [], 0.0

    def clock(self):
        return self.t

    def render_pass(self, n):
        self.passes.append(n)
        self.t += self.per * n


def test_pass_schedule():
    stop = cli._StopFlag()
    s = _FakeSession(0.0)  # very fast: doubles every pass, never past the total
    assert cli.render_passes(s, 100, stop, clock=s.clock) == 100
    assert s.passes == [1, 2, 4, 8, 16, 32, 37]
    s = _FakeSession(1 / 256)  # ~4 ms/spp and a 10x target (binary fractions: exact): grows to 10 spp per pass
    assert cli.render_passes(s, 60, stop, pass_seconds=10 / 256, clock=s.clock) == 60
    assert s.passes == [1, 2, 4, 8, 10, 10, 10, 10, 5]

    class Stop(_FakeSession):
        def render_pass(self, n):
            super().render_pass(n)
            stop.requested = len(self.passes) == 3  # "Ctrl-C" during the third pass
    s = Stop(0.0)
    assert cli.render_passes(s, 1000, stop) == 7 and s.passes == [1, 2, 4]


@pytest.mark.parametrize("args,fragments", [
    (["view", "--workers", "2", "--no-browser"], ["--workers applies to a viewer on a cluster", "--cluster"]),
    (["view", "--cluster=not an address", "--no-browser"], ["--cluster 'not an address'", "ray://HOST:PORT"]),
])
def test_view_cluster_flag_errors(tmp_path, args, fragments):
    assert_user_error(run(*args, cwd=tmp_path), *fragments)
