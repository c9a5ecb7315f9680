"""Cluster rendering on Ray (hybridgi.cluster, issue #18; docs/cluster.md): the merged film equals the
single-process Session's bit for bit for any number of workers and any split, survives a killed worker
and a killed client (checkpoint + resume), refuses mismatched checkpoints and unreachable addresses.

Network rules: Ray listens on every interface whatever it is asked, so these tests run in a private network
namespace holding only loopback. Run normally, this file holds one test that re-runs the file under
`unshare -n` (where it finds only `lo`, it runs the real tests); one of those asserts with `ss -ltnp` that
everything listening is on loopback. The multi-node tests use ray.cluster_utils.Cluster with two nodes of
one CPU each. Without Ray (the `cluster` extra) the Ray tests skip.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.errors import HybridGIError, SceneError
from hybridgi.film import FilmSums, read_checkpoint
from hybridgi.job import Batch, RenderJob
from integrator_scenes import small_cornell_box
from netns import in_private_netns, rerun_in_private_netns

HERE = Path(__file__).resolve().parent
SEED = 5


IN_NETNS = in_private_netns()


def scene(kind="path", res=16, depth=4):
    sc = small_cornell_box(res, res, max_depth=depth)
    sc.integrator.type = kind
    if kind == "raycast":
        sc.integrator.max_depth = 1
    return sc


def reference(sc, spp, device="cpu", seed=SEED) -> hg.Session:
    s = hg.Session(sc, seed=seed, device=device)
    s.render_pass(spp)
    return s


def identical(sums: FilmSums, ref: hg.Session) -> bool:
    """The bit-identity check: exact sums, counts and the image's bytes."""
    return sums.digest() == ref.film_sums().digest() and sums.image().tobytes() == ref.image().tobytes()


# the killed client's render (tests/cluster_client.py)
KILL_RENDER = dict(spp=40, batch_spp=1, seed=SEED, in_flight=1)


def kill_scene():
    return scene("path")


# the render tests/cluster_attach.py makes on a `ray start` cluster
ATTACH_RENDER = dict(spp=8, workers=2, seed=SEED, batch_spp=2)


# ---------------------------------------------------------------------- no Ray needed
def test_missing_ray_is_a_clear_error():
    code = ("import sys; sys.modules['ray'] = None\n"
            "import hybridgi as hg\n"
            "from hybridgi.cluster import render_cluster\n"
            "try:\n    render_cluster(hg.cornell_box(), spp=1)\n"
            "except hg.HybridGIError as e:\n    print('ERR', e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert "ERR cluster rendering needs Ray" in out.stdout and "hybridgi[cluster]" in out.stdout, out.stderr


ray = pytest.importorskip("ray", reason="the cluster extra (ray[default]) is not installed")


if not IN_NETNS:
    def test_cluster_tests_in_a_private_network_namespace():
        """Re-run this file under `unshare -n` (loopback only), where the Ray tests below run."""
        rerun_in_private_netns(__file__)

else:
    from hybridgi.cluster import WorkerPool, RenderWorker, render_cluster, render_frames_cluster, run_job
    from hybridgi.cluster.workers import scene_payload, session_kwargs

    def _listening() -> list[tuple[str, str]]:
        out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True).stdout
        rows = []
        for line in out.splitlines():
            f = line.split()
            rows.append((f[3], " ".join(f[5:])))
        return rows

    def _is_loopback(addr: str) -> bool:
        host = addr.rsplit(":", 1)[0].strip("[]")
        return host.startswith("127.") or host in ("::1", "localhost") or host.startswith("::ffff:127.")

    # ------------------------------------------------------------------ the embedded cluster (first: no
    # ray.init in this process yet)
    def test_embedded_cluster_listens_on_loopback_only_and_is_exact():
        # CPU only (no device fixture): this test is about the network, the renders are checked below
        sc = scene("path")
        seen = []

        def progress(done, total):
            if not seen:
                seen.extend(_listening())

        res = render_cluster(sc, spp=8, workers=2, seed=SEED, batch_spp=2, progress=progress)
        assert identical(res.sums, reference(sc, 8))
        assert not ray.is_initialized()  # the embedded cluster is shut down after
        procs = " ".join(p for _, p in seen)
        assert "gcs_server" in procs and "raylet" in procs, seen
        wrong = [(a, p) for a, p in seen if not _is_loopback(a)]
        assert not wrong, f"listening beyond loopback: {wrong}"
        assert res.stats["workers"] == 2 and set(res.stats["per_worker"]) == {"worker-0", "worker-1"}
        for w in res.stats["per_worker"].values():
            assert w["batches"] >= 1 and w["samples_per_s"] > 0
        # the negative control of the listening check: a wildcard or outside address is not loopback
        assert not _is_loopback("0.0.0.0:6379") and not _is_loopback("*:6379") and not _is_loopback("10.0.0.2:6379")

    # ------------------------------------------------------------------ two nodes of one CPU each
    @pytest.fixture(scope="module")
    def cluster():
        from ray.cluster_utils import Cluster
        c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
        c.add_node(num_cpus=1)
        ray.init(address=c.address, log_to_driver=False)
        c.wait_for_nodes()
        yield c
        ray.shutdown()
        c.shutdown()

    SPLITS = [  # (workers, batch_spp, tile): even, uneven, more workers than CPUs, tiles of uneven size
        (1, None, None), (2, 5, 7), (3, 3, None)]

    @pytest.mark.parametrize("kind", ["raycast", "whitted", "path"])
    def test_bit_identical_to_one_process_for_any_workers_and_split(cluster, device, kind):
        sc = scene(kind)
        ref = reference(sc, 12, device)
        for workers, bs, tile in SPLITS:
            res = render_cluster(sc, spp=12, address=cluster.address, workers=workers, device=device, seed=SEED,
                                 batch_spp=bs, tile=tile)
            assert identical(res.sums, ref), (workers, bs, tile)
            assert res.stats["workers"] == workers and res.sums.spp == 12
            assert len(res.stats["per_worker"]) == workers
        assert len({n for w in res.stats["per_worker"].values() for n in [w["node"]]}) == 2  # both nodes worked

    def test_bdpt_agrees_to_rounding(cluster, device):
        sc = scene("bdpt")
        ref = reference(sc, 8, device)
        res = render_cluster(sc, spp=8, address=cluster.address, workers=2, device=device, seed=SEED, batch_spp=3)
        assert res.sums.spp == 8
        np.testing.assert_allclose(res.image(), ref.image(), rtol=1e-6, atol=1e-7)

    def test_negative_controls_a_wrong_merge_is_caught(cluster, device):
        """The bit-identity check rejects a batch merged twice and a plan shifted by one sample."""
        sc = scene("path")
        ref = reference(sc, 6, device)
        payload = scene_payload(sc)
        kw = session_kwargs(payload, SEED, device, None, 1, None)
        pool = WorkerPool(RenderWorker, 2, ([ray.put(payload)], kw), cpus=0.5, gpus=0)
        try:
            fp = pool.infos()[0]["fingerprint"]

            class TwiceJob(RenderJob):  # merges batch 0 a second time
                def complete(self, b, sums, seconds, worker="local"):
                    super().complete(b, sums, seconds, worker)
                    if b.offset == 0:
                        self.sums.add(sums)

            good = RenderJob(fp, 16, 16, 6, 2)
            run_job(pool, good)
            assert identical(good.sums, ref)
            twice = TwiceJob(fp, 16, 16, 6, 2)
            run_job(pool, twice)
            assert not identical(twice.sums, ref)
            shifted = RenderJob(fp, 16, 16, 6, 2)
            shifted._queue = [Batch(b.offset + 1, b.spp, b.crop) for b in shifted._queue]
            run_job(pool, shifted)
            assert shifted.sums.spp == 6 and not identical(shifted.sums, ref)
        finally:
            pool.close()

    def test_a_worker_killed_mid_job_costs_only_its_batch(cluster, device):
        sc = scene("path")
        ref = reference(sc, 24, device)
        payload = scene_payload(sc)
        pool = WorkerPool(RenderWorker, 2, ([ray.put(payload)], session_kwargs(payload, SEED, device, None, 1, None)),
                          cpus=0.5, gpus=0)
        try:
            infos = pool.infos()
            job = RenderJob(infos[0]["fingerprint"], 16, 16, 24, 1)
            killed = []

            def progress(done, total):
                if not killed and done >= 3 * 256:  # three batches merged, 21 to go
                    os.kill(infos[0]["pid"], signal.SIGKILL)
                    killed.append(done)

            run_job(pool, job, progress=progress)
            assert killed and killed[0] < job.samples_total
            assert identical(job.sums, ref)
            # worker-0 came back as a new process (Ray's actor restart); whether it rendered again before
            # worker-1 finished the job depends on the machine's load, so only the restart is asserted
            assert infos[0]["pid"] != pool.pid(0)
        finally:
            pool.close()

    def test_a_node_lost_mid_job_costs_only_its_batches(cluster, device):
        """The second node goes away mid-job (its raylet and workers stop): its worker restarts on the head
        node, the batches it had run again, the film is the same. The node is added back after."""
        sc = scene("path", res=32)  # 32x32: replies of 76 kB live in the object store of the worker's node
        # 96 spp: after the removal (at 4 of 96 batches) the job runs long enough that the lost worker is
        # sent batches or restarted; at 24 spp a loaded machine sometimes finished on the head node first
        ref = reference(sc, 96, device)
        payload = scene_payload(sc)
        shipped = [ray.put(payload)]
        pool = WorkerPool(RenderWorker, 2, (shipped, session_kwargs(payload, SEED, device, None, 1, None)),
                          cpus=0.5, gpus=0)
        try:
            infos = pool.infos()
            other = cluster.worker_nodes and next(iter(cluster.worker_nodes))
            assert other and other.node_id in {i["node"] for i in infos}, "SPREAD put a worker on each node"
            job = RenderJob(infos[0]["fingerprint"], 32, 32, 96, 1)
            removed = []

            def progress(done, total):
                if not removed and done >= 4 * 1024:
                    cluster.remove_node(other)
                    removed.append(done)

            run = run_job(pool, job, progress=progress)
            assert removed and removed[0] < job.samples_total
            assert identical(job.sums, ref)
            # the lost node's worker: its batches either failed back to the scheduler (resubmitted) or were
            # retried by Ray on its restarted process (a new pid, on the head node). Which one depends on the
            # machine's load, and the restarted worker may not reply again before the job is done, so its
            # restart is asserted directly, not through the job's replies.
            if run["resubmitted"] == 0:
                k = next(j for j, i in enumerate(infos) if i["node"] == other.node_id)
                now = ray.get(pool.handles[k].info.remote(), timeout=120)
                assert now["pid"] != infos[k]["pid"] and now["node"] != other.node_id, (run, infos[k], now)
        finally:
            pool.close()
            if not cluster.worker_nodes:
                cluster.add_node(num_cpus=1)
                cluster.wait_for_nodes()

    def test_client_killed_mid_job_then_resume_is_identical(cluster, device, tmp_path):
        if device != "cpu":
            pytest.skip("the client script renders on the CPU")  # one case: it is the client that dies
        ckpt = tmp_path / "render.ckpt"
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        proc = subprocess.Popen([sys.executable, str(HERE / "cluster_client.py"), cluster.address, str(ckpt)],
                                cwd=HERE, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            t0 = time.monotonic()
            while time.monotonic() - t0 < 120:
                if ckpt.exists():
                    try:
                        _, meta = read_checkpoint(ckpt)
                        if len(meta["done"]) >= 2:
                            break
                    except HybridGIError:  # not yet there: only renames make it appear, so this is unexpected
                        raise
                assert proc.poll() is None, proc.communicate()
                time.sleep(0.05)
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == -signal.SIGKILL
        sums, meta = read_checkpoint(ckpt)
        n_done = len(meta["done"])
        assert 2 <= n_done < KILL_RENDER["spp"], "the kill must land mid-job"
        res = render_cluster(kill_scene(), address=cluster.address, workers=2, resume=ckpt, checkpoint=ckpt,
                             **{k: v for k, v in KILL_RENDER.items() if k != "in_flight"})
        ref = reference(kill_scene(), KILL_RENDER["spp"])
        assert identical(res.sums, ref)
        assert res.stats["resumed_spp"] >= n_done and res.stats["batches"] == KILL_RENDER["spp"]
        # a checkpoint of another render is refused, naming what differs; a damaged one too
        with pytest.raises(HybridGIError, match="different render.*seed: checkpoint 5, this render 6"):
            render_cluster(kill_scene(), address=cluster.address, workers=1, resume=ckpt,
                           **dict(KILL_RENDER, seed=6, in_flight=2))
        bad = tmp_path / "damaged.ckpt"
        bad.write_bytes(ckpt.read_bytes()[: 200])
        with pytest.raises(HybridGIError, match="damaged.ckpt: not a readable hybridgi checkpoint"):
            render_cluster(kill_scene(), address=cluster.address, workers=1, resume=bad, spp=40, batch_spp=1,
                           seed=SEED)

    def test_stop_and_time_budget(cluster, device):
        sc = scene("whitted")
        calls = []
        res = render_cluster(sc, spp=40, address=cluster.address, workers=2, seed=SEED, batch_spp=1, in_flight=1,
                             device=device, stop=lambda: len(calls) >= 1, progress=lambda d, t: calls.append((d, t)))
        assert res.stats["stopped"] and 1 <= res.stats["batches"] < 40
        # the batches done are the first ones (sample-major plan): the film of that many samples
        k = res.stats["batches"]
        assert res.job.done == {(i, 1) for i in range(k)}
        assert identical(res.sums, reference(sc, k, device))
        assert calls[-1] == (k * 256, 40 * 256)
        timed = render_cluster(sc, time_budget=1.0, address=cluster.address, workers=2, seed=SEED, batch_spp=2,
                               device=device)
        n = timed.sums.spp
        assert n is not None and n >= 2 and n % 2 == 0 and timed.job.samples_total is None
        assert identical(timed.sums, reference(sc, n, device))

    def test_checkpoints_move_between_cluster_and_local_renders(cluster, device, tmp_path):
        """A cluster checkpoint resumes in one process (render_local) and the reverse: one fingerprint."""
        from hybridgi.job import render_local
        sc = scene("path")
        ref = reference(sc, 12, device)
        ckpt = tmp_path / "a.ckpt"
        calls = []
        part = render_cluster(sc, spp=12, batch_spp=3, address=cluster.address, workers=1, device=device, seed=SEED,
                              in_flight=1, checkpoint=ckpt, progress=lambda d, t: calls.append(d),
                              stop=lambda: bool(calls))  # stops after the first batch
        assert part.stats["stopped"] and len(part.job.done) == 1
        s = hg.Session(sc, seed=SEED, device=device)
        job = RenderJob(s.fingerprint(), 16, 16, 12, 3, resume=ckpt)
        assert job.resumed_spp == 3 * len(part.job.done)
        assert identical(render_local(s, job), ref) and identical(s.film_sums(), ref)
        # local -> cluster: a finished local checkpoint leaves the cluster nothing to render
        local = tmp_path / "b.ckpt"
        s2 = hg.Session(sc, seed=SEED, device=device)
        render_local(s2, RenderJob(s2.fingerprint(), 16, 16, 12, 3, checkpoint=local))
        res = render_cluster(sc, spp=12, batch_spp=3, address=cluster.address, workers=1, device=device, seed=SEED,
                             resume=local)
        assert identical(res.sums, ref) and sum(w["batches"] for w in res.stats["per_worker"].values()) == 0

    def _animated():
        sc = scene("path", res=12, depth=3)
        node = next(c for c in sc.root.children if c.name == "small-box")
        node.animation = hg.Animation([0, 1], translate=[[0, 0, 0], [0, 0.3, 0]])
        return sc

    def test_frames_in_parallel_match_one_process(cluster, device):
        sc = _animated()
        got = []
        res = render_frames_cluster(sc, [0, 1, 2, 3], fps=3, spp=4, address=cluster.address, workers=2,
                                    device=device, seed=SEED, on_frame=lambda f, img: got.append(f))
        assert sorted(got) == [0, 1, 2, 3] and set(res.images) == {0, 1, 2, 3}
        s = hg.Session(_animated(), seed=SEED, device=device)
        imgs = []
        for f in range(4):
            s.set_time(f / 3)
            s.reset()
            s.render_pass(4, sample_offset=0)
            assert res.images[f].tobytes() == s.image().tobytes(), f
            assert res.sums[f].digest() == s.film_sums().digest(), f
            imgs.append(s.image())
        assert imgs[0].tobytes() != imgs[3].tobytes()  # control: the frames differ, the box moves
        assert len(res.stats["per_worker"]) == 2
        with pytest.raises(SceneError, match="scene graph"):
            render_frames_cluster(hg.SerializedScene(scene_payload(sc)["arrays"], sc.camera, sc.integrator),
                                  [0], fps=1, spp=1, address=cluster.address)

    def test_facade_render_on_the_cluster(cluster, device):
        sc = scene("path")
        a = hg.render(sc, spp=6, seed=SEED, device=device, cluster=cluster.address, workers=2)
        assert a.tobytes() == hg.render(sc, spp=6, seed=SEED, device=device).tobytes()

    def test_bad_addresses_and_options_are_clear_errors(cluster):
        import socket
        with socket.socket() as s:  # a port that was free a moment ago: nothing listens there
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        for addr in (f"127.0.0.1:{port}", f"ray://127.0.0.1:{port}"):
            t0 = time.monotonic()
            with pytest.raises(HybridGIError, match=f"nothing answers at 127.0.0.1:{port} within 2 s"):
                render_cluster(scene(), spp=1, address=addr, connect_timeout=2.0)
            assert time.monotonic() - t0 < 10
        with pytest.raises(HybridGIError, match="expected 'auto', 'host:port'"):
            render_cluster(scene(), spp=1, address="head-without-port")
        with pytest.raises(SceneError, match="tile: bdpt renders the whole film"):
            render_cluster(scene("bdpt"), spp=1, address=cluster.address, tile=8)
        with pytest.raises(SceneError, match="needs spp, time_budget"):
            render_cluster(scene(), address=cluster.address)
        with pytest.raises(HybridGIError, match="workers must be an integer >= 1"):
            render_cluster(scene(), spp=1, address=cluster.address, workers=0)
        with pytest.raises(HybridGIError, match="device 'cuda': the Ray cluster has no GPUs"):
            render_cluster(scene(), spp=1, address=cluster.address, device="cuda")
        # an error on the workers (a bad Session option) reaches the client as the same error
        with pytest.raises(SceneError, match="light_selection"):
            render_cluster(scene(), spp=1, address=cluster.address, workers=1,
                           session_options={"light_selection": "nonsense"})

    # ------------------------------------------------------------------ invalid samples and memory limits on the workers
    def _injected(sc, spp, period, device, seed=SEED, frames=None):
        """A local Session's count of the samples _core.testing.inject_invalid(period) spoils (the workers'
        counts must add up to it), and the Session, whose film the merged one must equal."""
        from hybridgi import _core
        s = hg.Session(sc, seed=seed, device=device)
        _core.testing.inject_invalid(s._core, period)
        s.render_pass(spp)
        return s.stats["invalid_samples"], s

    def test_workers_send_back_their_invalid_sample_counts(cluster, device):
        """Each batch's dropped NaN/Inf/negative samples reach ClusterResult.stats and FramesResult.stats. The
        counter's control: the injection hook on every worker (cluster.workers.INJECT_INVALID) against the same
        hook on a local Session, and 0 without it."""
        from hybridgi.cluster.workers import INJECT_INVALID
        sc = scene("path")
        clean = render_cluster(sc, spp=6, address=cluster.address, workers=2, device=device, seed=SEED, batch_spp=2)
        assert clean.stats["invalid_samples"] == 0 and identical(clean.sums, reference(sc, 6, device))
        n, local = _injected(sc, 6, 5, device)
        assert n > 0
        for workers, bs, tile in ((2, 2, None), (3, 3, 7), (1, None, None)):
            res = render_cluster(sc, spp=6, address=cluster.address, workers=workers, device=device, seed=SEED,
                                 batch_spp=bs, tile=tile, session_options={INJECT_INVALID: 5})
            assert res.stats["invalid_samples"] == n, (workers, bs, tile)
            assert identical(res.sums, local), (workers, bs, tile)  # the same samples were dropped
        # frames: the sum over every frame
        fr = render_frames_cluster(_animated(), [0, 1, 2], fps=3, spp=4, address=cluster.address, workers=2,
                                   device=device, seed=SEED, session_options={INJECT_INVALID: 3})
        s = hg.Session(_animated(), seed=SEED, device=device)
        from hybridgi import _core
        _core.testing.inject_invalid(s._core, 3)
        want = 0
        for f in range(3):
            s.set_time(f / 3)
            s.reset()
            s.render_pass(4, sample_offset=0)
            want += s.stats["invalid_samples"]
        assert want > 0 and fr.stats["invalid_samples"] == want
        assert render_frames_cluster(_animated(), [0, 1], fps=3, spp=2, address=cluster.address, workers=2,
                                     device=device, seed=SEED).stats["invalid_samples"] == 0

    def _cli(capsys, *args):
        from hybridgi import cli
        rc = cli.main(["render", *map(str, args)])
        out, err = capsys.readouterr()
        return rc, out, err

    def test_cli_cluster_render_warns_of_the_workers_invalid_samples(cluster, capsys, monkeypatch, tmp_path):
        import hybridgi.cli.jobs as jobs
        from hybridgi.cluster.workers import INJECT_INVALID
        args = ["cornell-box", "--width", 16, "--height", 12, "--spp", 4, "--seed", SEED, "--device", "cpu",
                "--cluster", cluster.address, "--workers", 2]
        rc, out, err = _cli(capsys, *args, "-o", tmp_path / "a.exr")
        assert rc == 0, err
        assert "invalid sample" not in err  # the control: nothing to warn of
        plain = jobs._cluster_kwargs

        def injecting(*a, **k):  # what the workers' Sessions get: the test hook on top of the CLI's options
            kw = plain(*a, **k)
            kw["session_options"] = dict(kw["session_options"], **{INJECT_INVALID: 7})
            return kw

        monkeypatch.setattr(jobs, "_cluster_kwargs", injecting)
        rc, out, err = _cli(capsys, *args, "-o", tmp_path / "b.exr")
        assert rc == 0, err
        sc = hg.cornell_box()
        sc.camera.width, sc.camera.height = 16, 12
        n, _ = _injected(sc, 4, 7, "cpu")
        assert n > 0 and f"hybridgi: warning: {n} invalid samples (NaN, infinite or negative) were dropped" in err, err
        # --frames --cluster too
        rc, out, err = _cli(capsys, *args, "--frames", "0:2", "-o", tmp_path / "f_%02d.exr")
        assert rc == 0, err
        assert f"hybridgi: warning: {2 * n} invalid samples" in err, err  # the Cornell box does not move

    def test_max_memory_is_each_workers_limit(cluster, device, capsys, tmp_path):
        """Session(max_memory=) on every worker (session_options; the CLI's --max-memory): a pass past it fails
        there with the MemoryLimitError a local Session gives, one line in the CLI; a limit that holds renders
        the same film."""
        from hybridgi.errors import MemoryLimitError
        sc = scene("bdpt")
        local = hg.Session(sc, seed=SEED, device=device, threads=1, max_memory="1M")  # scene and film fit
        with pytest.raises(MemoryLimitError) as want:
            local.render_pass(2)  # a BDPT pass's path buffers do not
        assert "a bdpt pass" in str(want.value)
        with pytest.raises(MemoryLimitError) as got:
            render_cluster(sc, spp=4, address=cluster.address, workers=2, device=device, seed=SEED,
                           session_options={"max_memory": "1M"})
        assert str(got.value) == str(want.value)
        # past it already with the scene and film: the workers do not start, with the same error
        with pytest.raises(MemoryLimitError, match=r"memory: a 16x16 film needs .* over the limit of 20\.0 KiB"):
            render_cluster(scene("path"), spp=4, address=cluster.address, workers=2, device=device, seed=SEED,
                           session_options={"max_memory": "20K"})
        # the control: a limit that holds
        ok = render_cluster(scene("path"), spp=4, address=cluster.address, workers=2, device=device, seed=SEED,
                            session_options={"max_memory": "64M"})
        assert identical(ok.sums, reference(scene("path"), 4, device))
        # the CLI: one line, nothing written; and a limit that holds renders
        if device == "cpu":
            args = ["cornell-box", "--width", 16, "--height", 16, "--spp", 2, "--integrator", "bdpt", "--device", "cpu",
                    "--cluster", cluster.address, "--workers", 2]
            rc, out, err = _cli(capsys, *args, "--max-memory", "1M", "-o", tmp_path / "x.exr")
            lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("hybridgi: rendering")
                     and "spp" not in ln]
            assert rc == 2 and len(lines) == 1, err
            assert lines[0].startswith("hybridgi: error: memory: a bdpt pass on a 16x16 film needs") and \
                "over the limit of 1.0 MiB (max_memory)" in lines[0], err
            assert "Traceback" not in err and not (tmp_path / "x.exr").exists()
            rc, out, err = _cli(capsys, *args, "--max-memory", "1G", "-o", tmp_path / "y.exr")
            assert rc == 0 and (tmp_path / "y.exr").exists(), err

    # ------------------------------------------------------------------ a `ray start` cluster, as docs/cluster.md
    # sets one up: pinned ports, both address forms
    HEAD_PORTS = {"--port": 16379, "--ray-client-server-port": 16001, "--node-manager-port": 16380,
                  "--object-manager-port": 16381, "--dashboard-agent-listen-port": 16390,
                  "--dashboard-agent-grpc-port": 16382, "--metrics-export-port": 16383, "--runtime-env-agent-port": 16384}
    NODE_PORTS = {"--node-manager-port": 16480, "--object-manager-port": 16481, "--dashboard-agent-listen-port": 16490,
                  "--dashboard-agent-grpc-port": 16482, "--metrics-export-port": 16483, "--runtime-env-agent-port": 16484}
    # Ray's own fixed ports on the head (ray 2.61: autoscaler/_private/constants.py AUTOSCALER_METRIC_PORT,
    # dashboard/consts.py DASHBOARD_METRIC_PORT, util/client/server/proxier.py MIN_SPECIFIC_SERVER_PORT)
    FIXED = {44217, 44227} | set(range(23000, 23100))

    def _descendants(pids) -> set[int]:
        kids: dict[int, list[int]] = {}
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                except (OSError, IndexError, ValueError):
                    continue
                kids.setdefault(ppid, []).append(int(d.name))
        out, todo = set(), list(pids)
        while todo:
            p = todo.pop()
            if p not in out:
                out.add(p)
                todo.extend(kids.get(p, []))
        return out

    def test_ray_start_cluster_with_pinned_ports_and_both_address_forms(tmp_path):
        # CPU only (no device fixture): this test is about `ray start` and its ports
        import socket
        ray_cli = str(Path(sys.executable).parent / "ray")
        common = ["--block", "--node-ip-address=127.0.0.1", "--disable-usage-stats", "--num-cpus=1"]
        env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        args = lambda ports: [f"{k}={v}" for k, v in ports.items()]  # noqa: E731
        procs = []
        try:
            procs.append(subprocess.Popen([ray_cli, "start", "--head", "--include-dashboard=false",
                                           "--min-worker-port=16400", "--max-worker-port=16479"] + common
                                          + args(HEAD_PORTS), env=env, stdout=open(tmp_path / "head.log", "w"),
                                          stderr=subprocess.STDOUT))
            t0 = time.monotonic()
            while True:
                try:
                    socket.create_connection(("127.0.0.1", 16379), timeout=1).close()
                    break
                except OSError:
                    assert time.monotonic() - t0 < 120 and procs[0].poll() is None, (tmp_path / "head.log").read_text()
                    time.sleep(0.5)
            procs.append(subprocess.Popen([ray_cli, "start", "--address=127.0.0.1:16379", "--min-worker-port=16500",
                                           "--max-worker-port=16579"] + common + args(NODE_PORTS), env=env,
                                          stdout=open(tmp_path / "node.log", "w"), stderr=subprocess.STDOUT))
            out = subprocess.run([sys.executable, str(HERE / "cluster_attach.py"), "127.0.0.1:16379",
                                  "ray://127.0.0.1:16001"], cwd=HERE, env=env, capture_output=True, text=True,
                                 timeout=300)
            assert out.returncode == 0, out.stderr[-4000:]
            got = __import__("json").loads(out.stdout.strip().splitlines()[-1])
            want = reference(scene("path"), ATTACH_RENDER["spp"]).film_sums().digest()
            for addr in ("127.0.0.1:16379", "ray://127.0.0.1:16001"):
                assert got[addr]["digest"] == want, addr
                assert got[addr]["nodes"] == 2, got  # the second node joined and rendered
            # everything the two nodes listen on is loopback, and a port the firewall table names
            mine = _descendants([p.pid for p in procs])
            allowed = set(HEAD_PORTS.values()) | set(NODE_PORTS.values()) | FIXED | set(range(16400, 16480)) \
                | set(range(16500, 16580))
            seen = [(a, p) for a, p in _listening() if any(f"pid={q}," in p for q in mine)]
            assert any(":16379" in a for a, _ in seen), seen
            for a, p in seen:
                assert _is_loopback(a), (a, p)
                assert int(a.rsplit(":", 1)[1]) in allowed, f"unexpected port {a} ({p})"
        finally:
            for p in reversed(procs):  # SIGTERM: `ray start --block` stops its own processes
                p.terminate()
            for p in procs:
                try:
                    p.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    p.kill()
            # `ray start` records its address for plain ray.init() calls on this machine; `ray stop` would
            # remove it, SIGTERM does not: remove it when it is this test's
            current = Path(os.environ.get("RAY_TMPDIR", "/tmp")) / "ray" / "ray_current_cluster"
            try:
                if current.read_text().strip() == "127.0.0.1:16379":
                    current.unlink()
            except OSError:
                pass
