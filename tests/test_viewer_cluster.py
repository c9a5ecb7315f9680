"""`hybridgi view --cluster` (hybridgi.cluster.view.PassFarm + viewer/engine.py): the viewer's progressive
passes farmed out to Ray workers merge into its film; the film equals a single-process render of the same
samples bit for bit; a camera move drops the passes in flight; a worker lost mid-view costs nothing.
Ray runs only inside a private network namespace (netns.py)."""
import os
import signal
import time

import numpy as np
import pytest

import hybridgi as hg
from integrator_scenes import small_cornell_box

ray = pytest.importorskip("ray", reason="the cluster extra (ray) is not installed")
from netns import in_private_netns, rerun_in_private_netns  # noqa: E402

if not in_private_netns():
    # the whole module again, in a namespace that holds only loopback (Ray listens on every interface)
    def test_in_private_netns():
        rerun_in_private_netns(__file__)
else:
    from hybridgi.cluster.view import PassFarm
    from hybridgi.viewer.engine import RenderEngine

    @pytest.fixture(scope="module")
    def farm():
        f = PassFarm(workers=2, seed=5)
        yield f
        f.close()

    def _scene():
        sc = small_cornell_box(24, 24, max_depth=4)
        sc.integrator.type = "path"
        return sc

    def _reference(scene, spp, seed=5):
        s = hg.Session(scene, seed=seed, threads=1)
        s.render_pass(spp)
        return s.image()

    def _wait(engine, spp, timeout=120.0):
        t_end = time.time() + timeout
        while time.time() < t_end:
            snap = engine.snapshot()
            if snap is not None and snap[1] >= spp and engine.farm.in_flight() == 0:
                return snap[0]
            time.sleep(0.05)
        raise AssertionError(f"the viewer did not reach {spp} spp in {timeout} s (at {engine.snapshot() and engine.snapshot()[1]})")

    def _view(farm, sc, spp, during=None, budget=0.01, timeout=120.0):
        """Run the viewer's render thread with `farm` to max_spp = spp; `during(engine)` acts meanwhile.
        Returns (the engine, its final image)."""
        engine = RenderEngine(sc, threads=1, seed=5, farm=farm, pass_budget_s=budget)
        engine.settings["max_spp"] = spp
        engine.attach()
        engine.start()
        try:
            if during is not None:
                during(engine)
            return engine, _wait(engine, spp, timeout)
        finally:
            engine.stop()

    def test_farmed_passes_merge_to_the_single_process_film(farm):
        sc = _scene()
        spp = 48
        engine, img = _view(farm, sc, spp)
        assert farm.passes > 0, "no pass was farmed out"
        assert engine.passes > 0, "the viewer's own session rendered nothing"
        assert img.tobytes() == _reference(sc, spp).tobytes()
        # negative control: one sample fewer is another image
        assert _reference(sc, spp - 1).tobytes() != img.tobytes()

    def test_camera_move_drops_passes_in_flight_and_renders_the_new_view(farm):
        sc = _scene()
        spp = 40

        def move(engine):
            time.sleep(0.3)  # passes in flight for the first view
            for _ in range(3):
                engine.submit({"type": "orbit", "dx": 0.05, "dy": 0.0})
                time.sleep(0.05)

        _, img = _view(farm, sc, spp, move)
        ref_scene = _scene()
        ref_scene.camera.to_world = sc.camera.to_world.copy()
        assert img.tobytes() == _reference(ref_scene, spp).tobytes()
        # negative control: the view before the move is another image
        assert img.tobytes() != _reference(_scene(), spp).tobytes()

    def test_a_worker_killed_mid_view_costs_no_samples(farm):
        sc = _scene()
        spp = 64

        def kill(engine):
            pid = ray.get(farm.workers[0].info.remote())["pid"]
            time.sleep(0.2)
            os.kill(pid, signal.SIGKILL)

        _, img = _view(farm, sc, spp, kill, budget=0.02, timeout=180.0)
        assert img.tobytes() == _reference(sc, spp).tobytes()

    def test_max_memory_is_each_view_workers_limit(monkeypatch):
        """`view --cluster --max-memory`: the limit is each worker's Session limit, and a worker's refusal is raised
        by PassFarm.poll (the engine then drops the cluster with that message) instead of being resubmitted as if
        the worker had died. Ray is replaced by a stand-in here: what is tested is the worker and poll's triage."""
        import hybridgi.cluster.view as cv
        from hybridgi.errors import MemoryLimitError
        sc = _scene()
        version, arrays = hg.Session(sc, seed=5, threads=1).scene_arrays()

        class Box:  # ray.get of the payload box
            def get(self, box):
                return box
        monkeypatch.setattr(cv, "import_ray", lambda: Box())
        args = ((0, version), [{"arrays": arrays, "name": "x"}], sc.camera, sc.integrator, 0, 2, 7)
        with pytest.raises(MemoryLimitError, match="over the limit of 64.0 KiB"):
            cv.ViewWorker(5, "cpu", 1, max_memory=64 * 1024).render(*args)
        assert cv.ViewWorker(5, "cpu", 1, max_memory=None).render(*args)[:3] == (7, 0, 2)  # control: no limit

        class TaskError(Exception):  # what ray.get raises for a task that raised: the exception as .cause
            def __init__(self, cause):
                super().__init__(str(cause))
                self.cause = cause

        class FakeRay:
            def __init__(self, exc):
                self.exc = exc

            def wait(self, refs, num_returns, timeout):
                return list(refs), []

            def get(self, ref):
                raise self.exc

        def poll_with(exc):
            f = object.__new__(PassFarm)
            f.ray, f._inflight, f._busy, f._epoch = FakeRay(exc), {"ref": (0, 3, 0, 2)}, {0}, 3
            f.dropped = f.passes = f.invalid_samples = 0
            return f.poll(3)

        with pytest.raises(MemoryLimitError, match="a cluster worker: memory: too big"):
            poll_with(TaskError(MemoryLimitError("memory: too big")))
        assert poll_with(TaskError(RuntimeError("worker died"))) == ([], [(0, 2)])  # control: lost, rendered again

    def test_cli_view_cluster_starts_serves_and_stops(tmp_path):
        import re
        import subprocess
        import sys
        import urllib.request
        p = subprocess.Popen([sys.executable, "-m", "hybridgi", "view", "--no-browser", "--port", "0", "--width", "16",
                              "--height", "16", "--threads", "1", "--cluster", "--workers", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
        try:
            url = None
            t0 = time.monotonic()
            while url is None and time.monotonic() - t0 < 120:
                line = p.stdout.readline()
                if not line:
                    break
                m = re.search(r"at (http://\S+)", line)
                url = m.group(1) if m else None
            assert url is not None, p.stderr.read()
            assert urllib.request.urlopen(url, timeout=30).status == 200
        finally:
            p.send_signal(signal.SIGINT)
            out, err = p.communicate(timeout=120)
        assert p.returncode == 0 and "1 worker ready" in err and "viewer stopped" in err, err
        assert "Traceback" not in err
