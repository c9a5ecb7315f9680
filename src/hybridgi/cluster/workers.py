"""Ray actors that render: one `RenderWorker` per worker keeps a Session between batches (docs/cluster.md).

The scene reaches a worker once, through the object store: `ship_scene` puts the storages' flat arrays
(geometry, records, texels: textures and media grids are rows of `texels` / `media_data`), the camera
and the integrator; the actor's constructor receives them (zero-copy from the node's shared memory),
builds its BVH there and never reads a client file. `render_batch` resets the film, renders one batch
(sample offset, spp, crop) and returns its exact FilmSums, cropped to the tile, and the batch's count of
invalid samples (NaN, Inf or negative: dropped by the kernels, Session.stats), which the client adds up.
A Session's `max_memory` (session_options, the CLI's --max-memory) is each worker's own limit.

Frames (render_frames_cluster) need the scene graph, because `set_time` poses the nodes' animations
and rewrites the storages: `FrameWorker` receives the pickled `Scene` instead (its kernels carry their
arrays, its textures their texels; nothing is read from files on the worker either).
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from ..errors import HybridGIError, SceneError
from ..job import Batch
from ..render import SerializedScene, Session
from ..scene.graph import Scene
from ..scene.storage import SceneStorages
from .connect import import_ray


def scene_payload(scene) -> dict:
    """What travels to the workers for one render: the flat arrays plus camera, integrator, BVH settings."""
    if isinstance(scene, Scene):
        arrays = SceneStorages(scene).arrays()
    elif isinstance(scene, SerializedScene):
        arrays = scene.arrays()
    else:
        raise SceneError(f"expected a hybridgi Scene or SerializedScene, got {type(scene).__name__}")
    # contiguous copies: the storages hand out views of their column buffers
    arrays = {k: (np.ascontiguousarray(v) if isinstance(v, np.ndarray) else v) for k, v in arrays.items()}
    bvh = getattr(scene, "bvh", None)
    return {"arrays": arrays, "camera": scene.camera, "integrator": scene.integrator, "name": scene.name,
            "bvh_builder": getattr(bvh, "builder", None), "bvh_update": getattr(bvh, "update", None)}


def session_kwargs(payload_or_scene, seed, device, max_depth, threads, session_options) -> dict:
    kw = dict(session_options or {})
    for k in ("scene", "seed", "device", "max_depth", "threads"):
        if k in kw:
            raise HybridGIError(f"session_options: '{k}' is a render_cluster argument of its own")
    if isinstance(payload_or_scene, dict):  # the scene's own BVH settings, as a local Session would use them
        for k in ("bvh_builder", "bvh_update"):
            if payload_or_scene.get(k) is not None:
                kw.setdefault(k, payload_or_scene[k])
    return dict(kw, seed=seed, device=device, max_depth=max_depth, threads=threads)


# session_options key for tests only: every worker's Session gets _core.testing.inject_invalid(period), the
# negative control of the invalid-sample counts the workers send back (tests/test_cluster.py)
INJECT_INVALID = "_inject_invalid"


def make_session(scene, kwargs: dict) -> Session:
    """A worker's Session from session_kwargs' dict (INJECT_INVALID taken out of it)."""
    kw = dict(kwargs)
    period = kw.pop(INJECT_INVALID, 0)
    session = Session(scene, **kw)
    if period:
        from .._core import testing  # (the module's name: `from .. import _core` reads as the facade)
        testing.inject_invalid(session._core, int(period))
    return session


def _resolve(arg):
    """The shipped object: `[ref]` (an ObjectRef wrapped in a list, so that Ray passes the reference and the
    actor fetches it; a restarted actor fetches it again while the client holds it) or the object itself."""
    if isinstance(arg, list) and len(arg) == 1:
        import ray
        return ray.get(arg[0])
    return arg


def _node() -> str:
    try:
        import ray
        return ray.get_runtime_context().get_node_id()
    except Exception:  # not inside Ray (the classes are plain Python too)
        return "local"


class RenderWorker:
    """One worker's Session over the shipped arrays (a Ray actor through `remote_class`)."""

    def __init__(self, payload, kwargs: dict):
        t0 = time.perf_counter()
        payload = _resolve(payload)
        scene = SerializedScene(payload["arrays"], payload["camera"], payload["integrator"], payload["name"])
        self.session = make_session(scene, kwargs)  # uploads the arrays and builds the BVH here
        self.fp = self.session.fingerprint()
        self.setup_s = time.perf_counter() - t0

    def info(self) -> dict:
        return {"pid": os.getpid(), "node": _node(), "fingerprint": self.fp, "setup_s": self.setup_s,
                "primitives": self.session.stats.get("primitives"), "threads": self.session.threads}

    def render_batch(self, key) -> tuple:
        """(key, FilmSums of the batch (its tile only), render seconds, pid, process CPU seconds, invalid samples
        dropped in the batch)."""
        b = Batch.from_key(key)
        self.session.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        self.session.render_pass(b.spp, sample_offset=b.offset, crop=b.crop)
        sums = self.session.film_sums()
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        if b.crop is not None:
            sums = sums.crop(*b.crop)
        return key, sums, dt, os.getpid(), cpu, int(self.session.stats["invalid_samples_pass"])


class FrameWorker:
    """One worker's Session over the shipped scene graph, posed per frame."""

    def __init__(self, scene, kwargs: dict):
        t0 = time.perf_counter()
        self.session = make_session(_resolve(scene), kwargs)
        self.setup_s = time.perf_counter() - t0

    def info(self) -> dict:
        return {"pid": os.getpid(), "node": _node(), "setup_s": self.setup_s,
                "primitives": self.session.stats.get("primitives"), "threads": self.session.threads}

    def render_frame(self, frame: int, t: float, spp: int) -> tuple:
        """(frame, image, FilmSums, render seconds, pid, invalid samples dropped): the frame's samples 0..spp at
        time t."""
        t0 = time.perf_counter()
        self.session.set_time(t)
        self.session.reset()
        self.session.render_pass(spp, sample_offset=0)
        dt = time.perf_counter() - t0
        return (frame, self.session.image(), self.session.film_sums(), dt, os.getpid(),
                int(self.session.stats["invalid_samples_pass"]))


def remote_class(cls, *, cpus: float, gpus: float, max_restarts: int, max_task_retries: int):
    """cls as a Ray actor class. A killed worker process is restarted (max_restarts) and its queued
    batches run again there (max_task_retries); the scheduler resubmits what still fails."""
    ray = import_ray()
    return ray.remote(cls).options(num_cpus=cpus, num_gpus=gpus, max_restarts=max_restarts,
                                   max_task_retries=max_task_retries, scheduling_strategy="SPREAD")


def worker_resources(resources: dict, workers: int | None, device: str,
                     worker_cpus: float | None) -> tuple[int, float, float, int]:
    """(workers, CPUs per worker, GPUs per worker, threads per Session) for the cluster's resources.
    Defaults: one worker per CPU (cpu) or per GPU (cuda). More workers than the cluster has CPUs share
    them (fractional CPUs, one thread each) rather than waiting for CPUs that never come."""
    total_cpu = float(resources.get("CPU", 0))
    total_gpu = float(resources.get("GPU", 0))
    if device == "cuda":
        if total_gpu < 1:
            raise HybridGIError("device 'cuda': the Ray cluster has no GPUs (ray start --num-gpus, or nodes with CUDA)")
        n = int(total_gpu) if workers is None else workers
        gpus = min(1.0, total_gpu / n)
    else:
        n = max(1, int(total_cpu // (worker_cpus or 1.0))) if workers is None else workers
        gpus = 0.0
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise HybridGIError(f"workers must be an integer >= 1, got {workers!r}")
    if worker_cpus is not None and not (worker_cpus > 0):
        raise HybridGIError(f"worker_cpus must be > 0, got {worker_cpus!r}")
    cpus = worker_cpus if worker_cpus is not None else 1.0
    if device == "cuda" and worker_cpus is None:
        cpus = min(1.0, total_cpu / n) if total_cpu > 0 else 0.0
    elif n * cpus > total_cpu + 1e-9:
        # 1/k of a CPU each, k = ceil(n / CPUs): whole-CPU nodes then hold k workers per CPU
        cpus = 1.0 / math.ceil(n / max(total_cpu, 1e-9)) if total_cpu >= 1 else total_cpu / n
    threads = max(1, math.floor(cpus + 1e-9))
    return int(n), cpus, gpus, threads
