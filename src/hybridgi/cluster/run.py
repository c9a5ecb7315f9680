"""The scheduler: a RenderJob's batches handed out to idle Ray workers, merged exactly as they arrive
(docs/cluster.md).

Workers are asked for batches dynamically (`ray.wait` on the replies; `in_flight` batches queued per
worker so that none idles while its next batch travels). Each reply is merged into the job's exact
sums (hybridgi.film), so the order of arrival does not matter: the film is the single-process film
bit for bit. Faults: a worker process that dies is restarted by Ray (actor max_restarts) and the
batches queued on it run again there (max_task_retries); a batch that still fails goes back to the
queue and runs on another worker. A batch that ends up done twice is merged once (RenderJob.complete),
and its invalid-sample count (the samples the kernels dropped as NaN, Inf or negative) counted once.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import DeviceMemoryError, HybridGIError, MemoryLimitError, SceneError
from ..film import FilmSums
from ..job import RenderJob, default_batch_spp
from ..render import SerializedScene
from ..scene.graph import Scene
from .connect import CONNECT_TIMEOUT, connect, import_ray
from .workers import RenderWorker, remote_class, scene_payload, session_kwargs, worker_resources

MAX_RESTARTS = 4       # per worker process: restarts of a killed actor before it counts as lost
MAX_TASK_RETRIES = 4   # per batch on a restarted actor; after that the scheduler resubmits it elsewhere
START_TIMEOUT = 600.0  # workers waiting for resources (a cluster without enough CPUs/GPUs) give up after this


def worker_error(e, who: str) -> HybridGIError:
    """A worker's exception as the user's error: a HybridGIError raised on the worker keeps its type
    and message; anything else names the worker and what happened there."""
    cause = getattr(e, "cause", None)
    if isinstance(cause, HybridGIError):
        return type(cause)(str(cause))
    text = str(e).strip().splitlines()
    kinds = {"SceneError": SceneError, "DeviceMemoryError": DeviceMemoryError, "MemoryLimitError": MemoryLimitError,
             "HybridGIError": HybridGIError}
    for line in reversed(text):  # an actor that died in its constructor carries the traceback as text
        for name, cls in kinds.items():
            if line.startswith(name + ":") or f".{name}:" in line:
                return cls(f"{who}: {line.split(':', 1)[1].strip()}")
    return HybridGIError(f"{who}: {type(e).__name__}: {text[-1] if text else e}")


class WorkerPool:
    """`n` actors of `cls`, each built from `args` (ObjectRefs are resolved by Ray on the worker's node)."""

    def __init__(self, cls, n: int, args: tuple, *, cpus: float, gpus: float, max_restarts: int = MAX_RESTARTS,
                 max_task_retries: int = MAX_TASK_RETRIES):
        self.ray = import_ray()
        actor = remote_class(cls, cpus=cpus, gpus=gpus, max_restarts=max_restarts, max_task_retries=max_task_retries)
        self.args = args  # holds the shipped ObjectRef: a restarted worker fetches it again
        self.names = [f"worker-{i}" for i in range(n)]
        self.handles = [actor.remote(*args) for _ in range(n)]
        self.cpus, self.gpus = cpus, gpus

    def infos(self, timeout: float = START_TIMEOUT) -> list[dict]:
        """Each worker's info once its constructor has run (scene received, BVH built)."""
        ray = self.ray
        refs = [h.info.remote() for h in self.handles]
        ready, _ = ray.wait(refs, num_returns=len(refs), timeout=timeout)
        if len(ready) < len(refs):
            raise HybridGIError(f"{len(refs) - len(ready)} of {len(refs)} workers did not start within {timeout:g} s "
                                f"(each needs {self.cpus:g} CPU{'s' if self.cpus != 1 else ''}"
                                f"{f' and {self.gpus:g} GPU' if self.gpus else ''}; the cluster has "
                                f"{ray.cluster_resources()})")
        out = []
        for name, r in zip(self.names, refs):
            try:
                out.append(ray.get(r))
            except ray.exceptions.RayError as e:
                raise worker_error(e, f"{name} could not start") from None
        return out

    def pid(self, i: int) -> int:
        """The process id of worker i now (after a restart, the new process)."""
        return self.ray.get(self.handles[i].info.remote())["pid"]

    def close(self) -> None:
        for h in self.handles:
            try:
                self.ray.kill(h, no_restart=True)
            except Exception:  # already gone
                pass


def run_job(pool: WorkerPool, job: RenderJob, progress=None, stop=None, in_flight: int = 2) -> dict:
    """Render `job` on the pool's workers until it is finished, stopped (`stop()` True: no new batches;
    the ones in flight are merged) or interrupted; the checkpoint is written on every way out. Returns the
    scheduler's own numbers (merge_s, get_s, resubmitted batches, lost workers, restarts) and the invalid
    samples of the merged batches (invalid_samples)."""
    ray = pool.ray
    # a dead worker (restarts and retries used up) or a reply lost with its node: render the batch again
    lost = (ray.exceptions.RayActorError, ray.exceptions.ObjectLostError)
    alive = list(range(len(pool.handles)))
    failures = {i: 0 for i in alive}
    queued = {i: 0 for i in alive}
    pending: dict = {}          # ObjectRef -> (batch, worker index, submit time)
    pids: dict[str, set] = {name: set() for name in pool.names}
    merge_s = get_s = cpu_s = 0.0
    resubmitted = invalid = 0
    stopping = False
    t0 = time.perf_counter()
    try:
        while True:
            if stop is not None and not stopping and stop():
                stopping = True
            # keep every live worker `in_flight` batches deep, the least loaded first
            while not stopping and alive:
                i = min(alive, key=lambda k: queued[k])
                if queued[i] >= in_flight:
                    break
                b = job.take()
                if b is None:
                    break
                pending[pool.handles[i].render_batch.remote(b.key())] = (b, i)
                queued[i] += 1
            if not pending:
                break
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
            for ref in ready:
                b, i = pending.pop(ref)
                queued[i] -= 1
                name = pool.names[i]
                tg = time.perf_counter()
                try:
                    key, sums, seconds, pid, cpu, bad = ray.get(ref)
                except lost:
                    # the worker died and Ray's restarts and retries are used up (or it is unreachable), or the
                    # reply was stored on a node that is gone: the batch runs again (on another worker, if this
                    # one keeps failing it is dropped)
                    job.give_back(b)
                    resubmitted += 1
                    failures[i] += 1
                    if failures[i] > MAX_RESTARTS and i in alive:
                        alive.remove(i)
                    if not alive:
                        raise HybridGIError(f"all {len(pool.handles)} workers were lost"
                                            + (f"; the batches done are in {job.checkpoint}" if job.checkpoint else ""))
                    continue
                except ray.exceptions.RayError as e:
                    raise worker_error(e, name) from None
                get_s += time.perf_counter() - tg
                cpu_s += cpu
                failures[i] = 0
                pids[name].add(pid)
                sums.check(f"{name}'s reply")
                tm = time.perf_counter()
                if b.key() not in job.done:  # (a batch done twice is merged once)
                    invalid += bad
                job.complete(b, sums, seconds, worker=name)
                merge_s += time.perf_counter() - tm
                job.maybe_checkpoint()
                if progress is not None:
                    progress(job.samples_done, job.samples_total)
    finally:
        job.maybe_checkpoint(force=True)
    return {"merge_s": merge_s, "get_s": get_s, "cpu_s": cpu_s, "loop_s": time.perf_counter() - t0, "resubmitted": resubmitted,
            "lost_workers": len(pool.handles) - len(alive), "pids": {k: sorted(v) for k, v in pids.items()},
            "stopped": stopping, "invalid_samples": invalid}


@dataclass
class ClusterResult:
    """A cluster render: the merged exact sums, the job (plan, done set) and the stats."""
    sums: FilmSums
    job: RenderJob
    stats: dict = field(default_factory=dict)

    def image(self) -> np.ndarray:
        """(H, W, 3) float32: what Session.image() gives for the same samples, bit for bit."""
        return self.sums.image()

    def variance(self) -> np.ndarray:
        return self.sums.variance()


def _check_options(scene, spp, time_budget, batch_spp, tile, device):
    if not isinstance(scene, (Scene, SerializedScene)):
        raise SceneError(f"expected a hybridgi Scene or SerializedScene, got {type(scene).__name__}")
    for name, v in (("spp", spp), ("batch_spp", batch_spp), ("tile", tile)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1):
            raise SceneError(f"{name} must be an integer >= 1, got {v!r}")
    if spp is None and time_budget is None:
        raise SceneError("render_cluster needs spp, time_budget or both")
    if device not in ("cpu", "cuda"):
        raise SceneError(f"device must be 'cpu' or 'cuda' (each worker uses its node's), got {device!r}")
    if tile is not None and scene.integrator.type == "bdpt":
        raise SceneError("tile: bdpt renders the whole film (its light paths reach any pixel); split it by samples")


def render_cluster(scene, *, spp=None, time_budget=None, address=None, workers=None, device="cpu", seed=0,
                   max_depth=None, batch_spp=None, tile=None, checkpoint=None, checkpoint_every=60.0, resume=None,
                   progress=None, stop=None, session_options=None, worker_cpus=None,
                   connect_timeout=CONNECT_TIMEOUT, in_flight=2) -> ClusterResult:
    """Render `scene` on Ray workers; the image is the single-process Session's for the same seed, bit for bit
    (raycast, whitted, path, volpath; bdpt to double rounding). docs/cluster.md has every argument; in short:
    spp and/or time_budget (seconds: whole batches while they fit); address None starts an embedded cluster
    on loopback with `workers` CPUs and shuts it down after, else 'auto' / 'host:port' / 'ray://host:port'
    (left running); batch_spp samples per batch (default: about four batches per worker), tile: square tiles
    of that size per batch; checkpoint/checkpoint_every/resume as RenderJob; progress(done, total) and stop()
    on the client; session_options: extra Session arguments; worker_cpus: CPUs (and threads) per worker."""
    _check_options(scene, spp, time_budget, batch_spp, tile, device)
    t_start = time.perf_counter()
    cpus_hint = None
    if address is None and workers is not None:
        cpus_hint = workers * (worker_cpus or 1.0)
    conn = connect(address, cpus=cpus_hint, timeout=connect_timeout)
    ray = conn.ray
    pool = None
    try:
        n, cpus, gpus, threads = worker_resources(conn.resources, workers, device, worker_cpus)
        t = time.perf_counter()
        payload = scene_payload(scene)
        kwargs = session_kwargs(payload, seed, device, max_depth, threads, session_options)
        arrays_s = time.perf_counter() - t
        t = time.perf_counter()
        ref = ray.put(payload)  # once: every worker's constructor reads this object
        ship_s = time.perf_counter() - t
        t = time.perf_counter()
        pool = WorkerPool(RenderWorker, n, ([ref], kwargs), cpus=cpus, gpus=gpus)
        infos = pool.infos()
        start_s = time.perf_counter() - t
        fps = {repr(sorted(i["fingerprint"].items())) for i in infos}
        if len(fps) != 1:  # every worker must render the same samples (same arrays, same settings)
            raise HybridGIError(f"the workers disagree on the render's fingerprint ({len(fps)} different ones): "
                                "mixed hybridgi versions or devices on the cluster's nodes?")
        cam = scene.camera
        bs = batch_spp or default_batch_spp(spp, n)
        job = RenderJob(infos[0]["fingerprint"], cam.width, cam.height, spp, bs, tile=tile, time_budget=time_budget,
                        checkpoint=checkpoint, checkpoint_every=checkpoint_every, resume=resume)
        run = run_job(pool, job, progress=progress, stop=stop, in_flight=in_flight)
    finally:
        if pool is not None:
            pool.close()
        conn.close()
    wall = time.perf_counter() - t_start
    per = job.stats()
    for name, info in zip(pool.names, infos):
        per.setdefault(name, {"batches": 0, "samples": 0, "seconds": 0.0, "samples_per_s": 0.0})
        per[name].update(node=info["node"], setup_s=info["setup_s"], pids=run["pids"].get(name, []),
                         restarts=max(0, len(run["pids"].get(name, [])) - 1))
    samples = sum(w["samples"] for w in per.values())
    stats = {"workers": n, "per_worker": per, "arrays_s": arrays_s, "ship_s": ship_s,
             "scene_bytes": sum(v.nbytes for v in payload["arrays"].values() if isinstance(v, np.ndarray)),
             "start_s": start_s, "merge_s": run["merge_s"],
             "get_s": run["get_s"], "cpu_s": run["cpu_s"], "render_s": sum(w["seconds"] for w in per.values()), "wall_s": wall,
             "loop_s": run["loop_s"], "batches": len(job.done), "batch_spp": bs, "samples": samples,
             "samples_per_s": samples / run["loop_s"] if run["loop_s"] > 0 else 0.0,
             "resubmitted": run["resubmitted"], "lost_workers": run["lost_workers"],
             "restarts": sum(w["restarts"] for w in per.values()), "stopped": run["stopped"],
             "invalid_samples": run["invalid_samples"],
             "resumed_spp": job.resumed_spp, "cpus_per_worker": cpus, "gpus_per_worker": gpus,
             "threads_per_worker": threads, "device": device, "address": address or "embedded"}
    return ClusterResult(job.sums, job, stats)
