"""Checkpoints, resume and time budgets of `hybridgi render` (issue #18, items 5 and 6; docs/checkpoints.md),
and the CLI's cluster flags against a test double of hybridgi.cluster.

The film's sums are exact (hybridgi.film), so a render killed at any moment (kill -9) and resumed from its
checkpoint must write the pixels of the uninterrupted render bit for bit; the negative control resumes a
checkpoint with one sample changed and must get other pixels. Films are 16x16 so that renders take seconds.
"""
import os
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

import hybridgi
from hybridgi import cli
from hybridgi.codecs.image import read_image
from hybridgi.film import read_checkpoint, write_checkpoint
from hybridgi.job import RenderJob, render_local

SRC = str(Path(hybridgi.__file__).resolve().parent.parent)
BASE = ["--width", "16", "--height", "16", "--max-depth", "4"]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("OPENBLAS_NUM_THREADS", None)
    return env


def _popen(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "hybridgi", "render", *map(str, args)], cwd=cwd, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _run(args, cwd, timeout=120):
    return subprocess.run([sys.executable, "-m", "hybridgi", "render", *map(str, args)], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=timeout)


def _main(capsys, *args):
    """hybridgi render ARGS in this process: (exit code, stdout, stderr)."""
    rc = cli.main(["render", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def _user_error(capsys, *args):
    rc, out, err = _main(capsys, *args)
    assert rc == 2, (rc, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("hybridgi: error: ") and "Traceback" not in err, err
    return lines[0]


def _pixels(path):
    return read_image(path).tobytes()


def _done(path) -> int:
    """Batches in the checkpoint at `path` (0 if it is not there yet)."""
    try:
        return len(read_checkpoint(path)[1]["done"])
    except hybridgi.HybridGIError:
        return -1


def _kill_when(p, ck, batches, sig=signal.SIGKILL, timeout=90):
    """Send `sig` to render `p` once checkpoint `ck` holds at least `batches` batches; the render must still
    be running then (else the kill point was not reached)."""
    t0 = time.monotonic()
    while _done(ck) < batches:
        assert p.poll() is None, f"the render ended before {batches} batches were checkpointed: {p.stderr.read()}"
        assert time.monotonic() - t0 < timeout
        time.sleep(0.005)
    assert p.poll() is None, "the render finished before the kill"
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    return p.returncode, out, err


# --------------------------------------------------------------------------- kill -9 and resume
SPP, BATCH = 8000, 16  # 500 batches: a few seconds on one thread


def test_kill_9_at_any_point_then_resume_is_bit_identical(tmp_path, device, capsys):
    common = [*BASE, "--spp", SPP, "--seed", 5, "--device", device, "--threads", 1]
    # the uninterrupted reference: a plain render (adaptive passes) and a job render with a checkpoint
    assert _main(capsys, *common, "-o", tmp_path / "ref.exr")[0] == 0
    assert _main(capsys, *common, "--batch-spp", BATCH, "--checkpoint", tmp_path / "full.npz",
                 "-o", tmp_path / "full.exr")[0] == 0
    ref = _pixels(tmp_path / "ref.exr")
    assert _pixels(tmp_path / "full.exr") == ref
    full_sums = read_checkpoint(tmp_path / "full.npz")[0]

    ck, out = tmp_path / "ck.npz", tmp_path / "out.exr"
    # kill 1: right after the first checkpoint file appears (written before the first batch)
    p = _popen([*common, "--batch-spp", BATCH, "--checkpoint", ck, "--checkpoint-every", 0.05, "-o", out], tmp_path)
    rc, _, _ = _kill_when(p, ck, 0)
    assert rc == -signal.SIGKILL and not out.exists()
    # kill 2, during the resumed render: after ~1/5 of the batches
    p = _popen(["--resume", ck, "--checkpoint-every", 0.05, "--device", device, "--threads", 1, *BASE, "--seed", 5,
                "-o", out], tmp_path)
    rc, _, _ = _kill_when(p, ck, SPP // BATCH // 5)
    assert rc == -signal.SIGKILL
    mid = tmp_path / "mid.npz"
    mid.write_bytes(ck.read_bytes())
    # Ctrl-C: stops after the current batch and writes a final checkpoint (the interval is too long to write one)
    n_before = _done(ck)
    killed = (ck.stat().st_ino, ck.stat().st_mtime_ns)  # kill 2's last checkpoint
    p = _popen(["--resume", ck, "--checkpoint-every", 1000, "--device", device, "--threads", 1, *BASE, "--seed", 5,
                "-o", out], tmp_path)
    # the resumed job writes its start checkpoint (a new file renamed over the old one) before its first batch;
    # no periodic one follows. Waiting for that rename, not a fixed sleep: the rest of the render can take
    # under a second on a quiet machine.
    t0 = time.monotonic()
    while (ck.stat().st_ino, ck.stat().st_mtime_ns) == killed:
        assert p.poll() is None, f"the render ended before its start checkpoint: {p.stderr.read()}"
        assert time.monotonic() - t0 < 90
        time.sleep(0.002)
    version = (ck.stat().st_ino, ck.stat().st_mtime_ns)  # the start's checkpoint
    rc, _, err = _kill_when(p, ck, 0, sig=signal.SIGINT)
    assert rc == 130 and "Traceback" not in err and f"continue with --resume {ck}" in err, err
    # the final checkpoint (a new file renamed over the old one), and the image so far
    assert (ck.stat().st_ino, ck.stat().st_mtime_ns) != version and _done(ck) >= n_before and out.exists()
    # kill 3: after half of the batches
    p = _popen(["--resume", ck, "--checkpoint-every", 0.05, "--device", device, "--threads", 1, *BASE, "--seed", 5,
                "-o", out], tmp_path)
    _kill_when(p, ck, SPP // BATCH // 2)
    # finish: spp and batch size come from the checkpoint
    r = _run(["--resume", ck, "--device", device, *BASE, "--seed", 5, "-o", out], tmp_path)
    assert r.returncode == 0, r.stderr
    assert _pixels(out) == ref and out.read_bytes() == (tmp_path / "full.exr").read_bytes()
    sums, meta = read_checkpoint(ck)
    assert sums.digest() == full_sums.digest() and len(meta["done"]) == SPP // BATCH
    assert not list(tmp_path.glob("*.tmp"))  # a kill during a write leaves a temporary file; resume removes it

    # negative control: the checkpoint of kill 2 with one more (zero) sample in one lit pixel resumes to other pixels
    sums, meta = read_checkpoint(mid)
    y, x = np.argwhere(sums.sum_hi[..., 0] > 0)[0]
    sums.count[y, x] += 1
    bad = tmp_path / "bad.npz"
    write_checkpoint(bad, sums, meta)
    r = _run(["--resume", bad, "--device", device, *BASE, "--seed", 5, "-o", tmp_path / "bad.exr"], tmp_path)
    assert r.returncode == 0, r.stderr
    diff = read_image(tmp_path / "bad.exr") != read_image(out)
    assert diff.any() and np.argwhere(diff.any(axis=-1)).tolist() == [[y, x]]


# --------------------------------------------------------------------------- refused checkpoints
@pytest.fixture
def made(tmp_path, capsys):
    """A finished checkpoint of the Cornell box at 8 spp in batches of 4."""
    ck = tmp_path / "ck.npz"
    rc, out, err = _main(capsys, *BASE, "--spp", 8, "--batch-spp", 4, "--checkpoint", ck, "-o", tmp_path / "a.exr")
    assert rc == 0, err
    return ck


SCENE_JSON = """{"camera": {"fov": 45, "width": 16, "height": 16,
  "to_world": [{"look_at": {"origin": [0, 1, 4], "target": [0, 0.5, 0], "up": [0, 1, 0]}}]},
 "integrator": {"max_depth": 4}, "materials": {"grey": {"reflectance": 0.6}},
 "kernels": {"box": {"type": "cube"}, "lamp": {"type": "point", "intensity": 20}},
 "nodes": [{"name": "box", "kernel": "box", "material": "grey"},
           {"name": "lamp", "kernel": "lamp", "transform": [{"translate": [1, 2, 2]}]}]}"""


@pytest.mark.parametrize("args, fragment", [
    (["--seed", 1], "seed: checkpoint 0, this render 1"),
    (["--integrator", "whitted"], "integrator.type: checkpoint 'path', this render 'whitted'"),
    (["--max-depth", 3], "integrator.max_depth: checkpoint 4, this render 3"),
    # the samples depend on the sampler: a checkpoint of the old default is refused by the new one, and back
    (["--sampler", "independent"], "integrator.sampler: checkpoint 'sobol', this render 'independent'"),
    (["--width", 17], "camera.width: checkpoint 16, this render 17"),
    (["--spp", 16], "--spp 16: checkpoint {ck} was made with --spp 8"),
    (["--batch-spp", 2], "--batch-spp 2: checkpoint {ck} was made with --batch-spp 4"),
    (["scene.json"], "the scene differs"),
])
def test_mismatched_checkpoint_is_refused_naming_the_difference(tmp_path, capsys, made, args, fragment):
    (tmp_path / "scene.json").write_text(SCENE_JSON)
    args = [tmp_path / a if a == "scene.json" else a for a in args]
    before = sorted(p.name for p in tmp_path.iterdir())
    line = _user_error(capsys, *BASE, *args, "--resume", made, "-o", tmp_path / "b.exr")  # the last value wins
    assert str(made) in line and fragment.format(ck=made) in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written, the checkpoint untouched
    # the control: the same settings resume (the render is done: the image is written again)
    rc, out, err = _main(capsys, *BASE, "--resume", made, "-o", tmp_path / "c.exr")
    assert rc == 0 and "8 spp" in out, err
    assert _pixels(tmp_path / "c.exr") == _pixels(tmp_path / "a.exr")


def _damaged(tmp_path, made):
    raw = made.read_bytes()
    (tmp_path / "truncated.npz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "random.npz").write_bytes(np.random.default_rng(1).bytes(4096))
    (tmp_path / "empty.npz").write_bytes(b"")
    np.savez(tmp_path / "foreign.npz", x=np.arange(3))
    sums, meta = read_checkpoint(made)
    np.savez(tmp_path / "badmeta.npz", sum_hi=sums.sum_hi, sum_lo=sums.sum_lo, sumsq=sums.sumsq, count=sums.count,
             meta=np.frombuffer(b"{not json", np.uint8))
    np.savez(tmp_path / "badshape.npz", sum_hi=sums.sum_hi[:3], sum_lo=sums.sum_lo, sumsq=sums.sumsq,
             count=sums.count, meta=np.frombuffer(__import__("json").dumps(meta).encode(), np.uint8))
    hybridgi.save_scene_arrays(hybridgi.cornell_box(), tmp_path / "scene_arrays.npz")  # a hybridgi file, not a checkpoint


@pytest.mark.parametrize("name, fragment", [
    ("truncated.npz", "not a readable hybridgi checkpoint"), ("random.npz", "not a readable hybridgi checkpoint"),
    ("empty.npz", "not a readable hybridgi checkpoint"), ("foreign.npz", "not a hybridgi checkpoint (missing"),
    ("badmeta.npz", "not a readable hybridgi checkpoint"), ("badshape.npz", "'sum_hi' must be int64 of shape"),
    ("scene_arrays.npz", "not a hybridgi checkpoint (missing"), ("missing.npz", "checkpoint file not found"),
])
def test_damaged_or_foreign_checkpoint_is_refused_naming_the_file(tmp_path, capsys, made, name, fragment):
    _damaged(tmp_path, made)
    line = _user_error(capsys, *BASE, "--resume", tmp_path / name, "-o", tmp_path / "b.exr")
    assert f"{tmp_path / name}: " in line and fragment in line, line
    assert not (tmp_path / "b.exr").exists()


def test_job_flag_errors(tmp_path, capsys, made):
    o = ["-o", tmp_path / "x.exr"]
    assert "the file exists" in _user_error(capsys, *BASE, "--checkpoint", made, *o)
    assert "--checkpoint-every needs --checkpoint" in _user_error(capsys, *BASE, "--checkpoint-every", 5, *o)
    assert "--workers applies to cluster renders" in _user_error(capsys, *BASE, "--workers", 2, *o)
    assert "--tile applies to cluster renders" in _user_error(capsys, *BASE, "--tile", 8, *o)
    assert "cannot be combined with --frames" in _user_error(capsys, "--frames", "0:2", "--checkpoint", "c.npz",
                                                             "-o", tmp_path / "f_%02d.exr")
    assert "folder" in _user_error(capsys, *BASE, "--checkpoint", tmp_path / "nodir" / "c.npz", *o)
    assert "AOVs are not kept in checkpoints" in _user_error(capsys, *BASE, "--integrator", "raycast", "--aov",
                                                             tmp_path / "a.exr", "--resume", made, *o)
    assert "--checkpoint-every" in _user_error(capsys, *BASE, "--checkpoint", "c.npz", "--checkpoint-every", 0, *o)
    # an open-ended (--time) checkpoint needs a time budget to continue
    ck = tmp_path / "open.npz"
    rc, out, err = _main(capsys, *BASE, "--time", 0.05, "--checkpoint", ck, *o)
    assert rc == 0, err
    assert "open-ended --time render; give --time" in _user_error(capsys, *BASE, "--resume", ck, *o)
    # the temporary file of a writer killed mid-write is removed on resume
    stale = tmp_path / f"{made.name}.k1ll3d.tmp"
    stale.write_bytes(b"half a checkpoint")
    assert _main(capsys, *BASE, "--resume", made, *o)[0] == 0
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


# --------------------------------------------------------------------------- time budgets
def _spp_of(out: str) -> int:
    line = next(ln for ln in out.splitlines() if ln.startswith("hybridgi: rendered "))
    return int(line.split(", ")[1].split()[0])


def test_time_budget_renders_whole_batches(tmp_path, capsys, device):
    dev = ["--device", device, "--threads", 1]
    # open-ended: as many batches of 3 as fit in 0.4 s
    rc, out, err = _main(capsys, *BASE, *dev, "--time", 0.4, "--batch-spp", 3, "--checkpoint", tmp_path / "t.npz",
                         "-o", tmp_path / "t.exr")
    assert rc == 0 and "time budget of 0.4 s: stopped after" in err, err
    assert "  worker      local: " in out and " samples/s" in out  # the final stats: per-worker samples/s
    n = _spp_of(out)
    assert n >= 3 and n % 3 == 0
    # the same pixels as a plain render of that many spp
    assert _main(capsys, *BASE, *dev, "--spp", n, "-o", tmp_path / "r.exr")[0] == 0
    assert _pixels(tmp_path / "t.exr") == _pixels(tmp_path / "r.exr")
    # resumed with another budget: continues after the last batch
    rc, out, err = _main(capsys, *BASE, *dev, "--time", 0.3, "--resume", tmp_path / "t.npz", "-o", tmp_path / "t2.exr")
    assert rc == 0, err
    n2 = _spp_of(out)
    assert n2 > n and n2 % 3 == 0
    assert _main(capsys, *BASE, *dev, "--spp", n2, "-o", tmp_path / "r2.exr")[0] == 0
    assert _pixels(tmp_path / "t2.exr") == _pixels(tmp_path / "r2.exr")
    assert _pixels(tmp_path / "t2.exr") != _pixels(tmp_path / "r.exr")  # control: more samples, other pixels
    # with --spp: stops at the budget or at spp, whichever comes first (the last batch may be smaller)
    rc, out, err = _main(capsys, *BASE, *dev, "--time", 0.3, "--spp", 10**6, "--batch-spp", 5, "-o", tmp_path / "u.exr")
    assert rc == 0 and 5 <= _spp_of(out) < 10**6 and _spp_of(out) % 5 == 0
    rc, out, err = _main(capsys, *BASE, *dev, "--time", 600, "--spp", 7, "--batch-spp", 4, "-o", tmp_path / "v.exr")
    assert rc == 0 and _spp_of(out) == 7 and "stopped after" not in err
    assert _main(capsys, *BASE, *dev, "--spp", 7, "-o", tmp_path / "w.exr")[0] == 0
    assert _pixels(tmp_path / "v.exr") == _pixels(tmp_path / "w.exr")


# --------------------------------------------------------------------------- checkpoint interval
class _Clock:
    """job.py's clock, advanced 0.25 s by every render pass (binary fractions: the interval tests are exact)."""
    def __init__(self):
        self.t = 0.0

    def monotonic(self):
        return self.t


def _clocked(monkeypatch):
    import hybridgi.job as job_mod
    clock, writes = _Clock(), []
    monkeypatch.setattr(job_mod, "time", clock)
    real_pass, real_write = hybridgi.Session.render_pass, job_mod.write_checkpoint

    def render_pass(self, *a, **k):
        clock.t += 0.25
        return real_pass(self, *a, **k)

    def write(path, sums, meta):
        writes.append((clock.t, len(meta["done"])))
        real_write(path, sums, meta)
    monkeypatch.setattr(hybridgi.Session, "render_pass", render_pass)
    monkeypatch.setattr(job_mod, "write_checkpoint", write)
    return writes


@pytest.mark.parametrize("every, want", [
    (1, [(0, 0), (1, 4), (2, 8), (3, 12), (4, 16), (5, 20), (5, 20)]),  # start, every 4 batches, the end
    (2, [(0, 0), (2, 8), (4, 16), (5, 20)]),
    (1000, [(0, 0), (5, 20)]),  # control: the interval changes what is written
])
def test_checkpoint_every_is_respected(tmp_path, capsys, monkeypatch, every, want):
    writes = _clocked(monkeypatch)
    rc, out, err = _main(capsys, *BASE, "--spp", 40, "--batch-spp", 2, "--checkpoint", tmp_path / "c.npz",
                         "--checkpoint-every", every, "-o", tmp_path / "c.exr")
    assert rc == 0, err
    assert writes == want
    assert read_checkpoint(tmp_path / "c.npz")[0].spp == 40


def test_time_budget_on_a_simulated_clock_and_moments_through_a_resume(tmp_path, capsys, monkeypatch):
    # passes of 0.25 s against a 1 s budget: batches start while elapsed + the median batch time <= 1 s, so
    # exactly 4; the resumed render's EXR, moment channels included, is the uninterrupted one byte for byte
    _clocked(monkeypatch)
    scene = tmp_path / "m.json"
    scene.write_text(SCENE_JSON.replace('"max_depth": 4', '"max_depth": 4, "moment": true'))
    args = [scene, "--spp", 16, "--batch-spp", 2, "--seed", 7]
    rc, out, err = _main(capsys, *args, "--time", 1, "--checkpoint", tmp_path / "ck.npz", "-o", tmp_path / "a.exr")
    assert rc == 0 and _spp_of(out) == 8 and "time budget of 1 s: stopped after 8 spp" in err, err
    rc, out, err = _main(capsys, scene, "--seed", 7, "--resume", tmp_path / "ck.npz", "-o", tmp_path / "b.exr")
    assert rc == 0 and _spp_of(out) == 16, err
    assert _main(capsys, *args, "--checkpoint", tmp_path / "full.npz", "-o", tmp_path / "full.exr")[0] == 0
    assert (tmp_path / "b.exr").read_bytes() == (tmp_path / "full.exr").read_bytes()
    import OpenEXR
    chans = OpenEXR.File(str(tmp_path / "b.exr")).channels()
    assert sorted(chans) == ["RGB", "m2", "variance"] and chans["variance"].pixels.max() > 0
    # control: the 8-spp image of the interrupted run is another file
    assert (tmp_path / "a.exr").read_bytes() != (tmp_path / "full.exr").read_bytes()


# --------------------------------------------------------------------------- the cluster flags (a test double)
class _FakeResult:
    def __init__(self, job, stats):
        self.job, self.sums, self.stats = job, job.sums, stats

    def image(self):
        return self.sums.image()


def _fake_cluster(calls):
    """A stand-in for hybridgi.cluster that records its arguments and renders the job's batches in this
    process the way workers do (a fresh film per batch, cropped to its tile, merged by the job), naming two
    workers; the real cluster is tested in tests/test_cluster.py."""
    mod = types.ModuleType("hybridgi.cluster")

    def render_cluster(scene, **kw):
        calls.append(("render_cluster", kw))
        s = hybridgi.Session(scene, seed=kw["seed"], device=kw["device"], max_depth=kw["max_depth"],
                             threads=kw.get("worker_cpus"), **kw["session_options"])
        cam = scene.camera
        job = RenderJob(s.fingerprint(), cam.width, cam.height, kw["spp"], kw["batch_spp"] or 2, kw["tile"],
                        kw["time_budget"], kw["checkpoint"], kw["checkpoint_every"], kw["resume"])
        i = 0
        while not kw["stop"]():
            b = job.take()
            if b is None:
                break
            s.reset()
            s.render_pass(b.spp, sample_offset=b.offset, crop=b.crop)
            sums = s.film_sums()
            job.complete(b, sums.crop(*b.crop) if b.crop else sums, 0.01, worker=f"w{i % 2}")
            kw["progress"](job.samples_done, job.samples_total)
            i += 1
        job.maybe_checkpoint(force=True)
        per = dict(job.stats(), w2={"batches": 0, "samples": 0, "seconds": 0.0, "samples_per_s": 0.0})
        return _FakeResult(job, {"wall_s": 0.5, "ship_s": 0.01, "merge_s": 0.002, "samples_per_s": 1e6,
                                 "per_worker": per, "resubmitted": 1, "lost_workers": 0})

    def render_frames_cluster(scene, frames, **kw):
        calls.append(("render_frames_cluster", dict(kw, frames=list(frames))))
        for f in reversed(frames):  # out of order, as frames arrive from workers
            s = hybridgi.Session(scene, seed=kw["seed"], device=kw["device"], max_depth=kw["max_depth"])
            s.set_time(f / kw["fps"])
            s.render_pass(kw["spp"])
            kw["on_frame"](f, s.image())

    mod.render_cluster, mod.render_frames_cluster = render_cluster, render_frames_cluster
    return mod


def test_cluster_flags_reach_render_cluster(tmp_path, capsys, monkeypatch):
    calls = []
    monkeypatch.setitem(sys.modules, "hybridgi.cluster", _fake_cluster(calls))
    assert _main(capsys, *BASE, "--spp", 6, "--seed", 2, "--device", "cpu", "-o", tmp_path / "ref.exr")[0] == 0
    # bare --cluster: the embedded cluster (address None), the cluster's batch size and all workers
    rc, out, err = _main(capsys, *BASE, "--spp", 6, "--seed", 2, "--device", "cpu", "--cluster", "-o", tmp_path / "a.exr")
    assert rc == 0, err
    (name, kw), = calls
    assert name == "render_cluster" and kw["address"] is None and kw["workers"] is None and kw["device"] == "cpu"
    assert kw["spp"] == 6 and kw["seed"] == 2 and kw["max_depth"] == 4 and kw["batch_spp"] is None
    assert kw["tile"] is None and kw["checkpoint"] is None and kw["resume"] is None and kw["time_budget"] is None
    assert callable(kw["progress"]) and kw["stop"]() is False and kw["session_options"] == {}
    assert "worker_cpus" not in kw
    assert _pixels(tmp_path / "a.exr") == _pixels(tmp_path / "ref.exr")
    assert "  worker      w0: " in out and "  worker      w1: " in out and "ship scene" in out
    assert "  worker      w2: 0 batches" in out and "  faults      1 batches resubmitted" in out  # the cluster's stats
    # every flag, tiles of uneven size, an attached cluster
    calls.clear()
    rc, out, err = _main(capsys, *BASE, "--spp", 6, "--seed", 2, "--cluster", "auto", "--workers", 3, "--device", "cpu",
                         "--batch-spp", 4, "--tile", 7, "--threads", 1, "--bvh-builder", "binned", "--max-memory", "64M",
                         "--checkpoint", tmp_path / "ck.npz", "--checkpoint-every", 9, "-o", tmp_path / "b.exr")
    assert rc == 0, err
    kw = calls[0][1]
    assert (kw["address"], kw["workers"], kw["device"], kw["batch_spp"], kw["tile"]) == ("auto", 3, "cpu", 4, 7)
    assert kw["session_options"] == {"bvh_builder": "binned", "max_memory": 64 << 20} and kw["worker_cpus"] == 1
    assert kw["checkpoint"] == str(tmp_path / "ck.npz") and kw["checkpoint_every"] == 9
    assert _pixels(tmp_path / "b.exr") == _pixels(tmp_path / "ref.exr")
    # --resume on the cluster takes the checkpoint's batch size and tiles; --time with an address
    calls.clear()
    rc, out, err = _main(capsys, *BASE, "--seed", 2, "--cluster=ray://127.0.0.1:10001", "--device", "cpu",
                         "--resume", tmp_path / "ck.npz", "-o", tmp_path / "c.exr")
    assert rc == 0, err
    kw = calls[0][1]
    assert (kw["address"], kw["spp"], kw["batch_spp"], kw["tile"]) == ("ray://127.0.0.1:10001", 6, 4, 7)
    assert kw["resume"] == kw["checkpoint"] == str(tmp_path / "ck.npz")
    assert _pixels(tmp_path / "c.exr") == _pixels(tmp_path / "ref.exr")
    calls.clear()
    rc, out, err = _main(capsys, *BASE, "--cluster", "127.0.0.1:6379", "--time", 0.2, "-o", tmp_path / "d.exr")
    assert rc == 0, err
    kw = calls[0][1]
    assert kw["time_budget"] == 0.2 and kw["spp"] is None
    assert kw["device"] == "cpu"  # --device auto on an attached cluster: the workers' CPUs
    # control: another seed through the same wiring gives other pixels
    calls.clear()
    assert _main(capsys, *BASE, "--spp", 6, "--seed", 3, "--cluster", "--device", "cpu", "-o", tmp_path / "e.exr")[0] == 0
    assert _pixels(tmp_path / "e.exr") != _pixels(tmp_path / "ref.exr")


def test_cluster_frames_one_file_per_frame(tmp_path, capsys, monkeypatch):
    calls = []
    monkeypatch.setitem(sys.modules, "hybridgi.cluster", _fake_cluster(calls))
    frames = ["--frames", "0:3", "--spp", 2, "--device", "cpu", "--fps", 12]
    assert _main(capsys, *BASE, *frames, "-o", tmp_path / "ref_%02d.exr")[0] == 0
    rc, out, err = _main(capsys, *BASE, *frames, "--cluster", "--workers", 2, "-o", tmp_path / "c_%02d.exr")
    assert rc == 0, err
    (name, kw), = calls
    assert name == "render_frames_cluster" and kw["frames"] == [0, 1, 2] and kw["fps"] == 12 and kw["spp"] == 2
    assert kw["workers"] == 2 and kw["address"] is None and kw["device"] == "cpu" and kw["stop"]() is False
    for f in range(3):
        assert _pixels(tmp_path / f"c_{f:02d}.exr") == _pixels(tmp_path / f"ref_{f:02d}.exr")


def test_cluster_errors(tmp_path, capsys, monkeypatch):
    (tmp_path / "s.json").write_text(SCENE_JSON)
    monkeypatch.setitem(sys.modules, "hybridgi.cluster", None)  # what a missing module looks like to import
    line = _user_error(capsys, *BASE, "--cluster", "-o", tmp_path / "x.exr")
    assert "pip install hybridgi[cluster]" in line
    line = _user_error(capsys, "--cluster", str(tmp_path / "s.json"), "-o", tmp_path / "x.exr")
    assert "put SCENE before --cluster" in line
    assert "expected no value" in _user_error(capsys, *BASE, "--cluster", "http://x", "-o", tmp_path / "x.exr")
    assert not (tmp_path / "x.exr").exists()


def test_render_local_stop_writes_the_final_checkpoint(tmp_path):
    # job.render_local's stop(): the job ends after the current batch and still checkpoints
    sc = hybridgi.cornell_box()
    sc.camera.width = sc.camera.height = 8
    s = hybridgi.Session(sc)
    job = RenderJob(s.fingerprint(), 8, 8, 40, 2, checkpoint=tmp_path / "s.npz")
    calls = []
    render_local(s, job, progress=lambda d, t: calls.append(d), stop=lambda: len(calls) >= 3)
    sums, meta = read_checkpoint(tmp_path / "s.npz")
    assert len(meta["done"]) == 3 and sums.spp == 6 and s.spp == 6
