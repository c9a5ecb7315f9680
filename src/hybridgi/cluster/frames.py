"""Animation frames on Ray workers: one frame per task, handed to idle workers (issue #18, item 7).

Each worker holds the scene graph (shipped once, pickled, through the object store: `set_time` needs the
nodes' animations, and rewrites only the storage ranges of the nodes that move) and a Session that it
poses per frame. A frame is samples 0..spp at time frame / fps with the render's seed, so each image is
what `hybridgi render --frames` renders for it in one process, bit for bit.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import HybridGIError, SceneError
from ..scene.graph import Scene
from .connect import CONNECT_TIMEOUT, connect
from .run import MAX_RESTARTS, WorkerPool, worker_error
from .workers import FrameWorker, session_kwargs, worker_resources


@dataclass
class FramesResult:
    """images: frame -> (H, W, 3) float32; sums: frame -> FilmSums; stats as ClusterResult's (invalid_samples:
    over all frames)."""
    images: dict = field(default_factory=dict)
    sums: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)


def render_frames_cluster(scene, frames, *, fps, spp, address=None, workers=None, device="cpu", seed=0,
                          max_depth=None, session_options=None, on_frame=None, stop=None, worker_cpus=None,
                          connect_timeout=CONNECT_TIMEOUT, keep_images=True) -> FramesResult:
    """Render `frames` (frame numbers; time = frame / fps) with `spp` samples each, one frame per task over
    the workers; `on_frame(frame, image)` runs on the client as each frame arrives (in completion order),
    `stop()` True stops handing out frames. keep_images=False keeps only the stats (on_frame writes)."""
    if not isinstance(scene, Scene):
        raise SceneError("render_frames_cluster: frames need a scene graph to animate (a hybridgi Scene; "
                         "scene arrays (.npz) have none)")
    frames = list(frames)
    for f in frames:
        if isinstance(f, bool) or not isinstance(f, (int, np.integer)):
            raise SceneError(f"frames must be integers, got {f!r}")
    if len(set(frames)) != len(frames):
        raise SceneError("frames: a frame number appears twice")
    if not (isinstance(fps, (int, float)) and fps > 0):
        raise SceneError(f"fps must be a positive number, got {fps!r}")
    if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or spp < 1:
        raise SceneError(f"spp must be an integer >= 1, got {spp!r}")
    t_start = time.perf_counter()
    cpus_hint = None if workers is None or address is not None else workers * (worker_cpus or 1.0)
    conn = connect(address, cpus=cpus_hint, timeout=connect_timeout)
    ray = conn.ray
    pool = None
    out = FramesResult()
    per: dict = {}
    try:
        n, cpus, gpus, threads = worker_resources(conn.resources, workers, device, worker_cpus)
        n = min(n, len(frames)) or 1
        kwargs = session_kwargs(None, seed, device, max_depth, threads, session_options)
        t = time.perf_counter()
        ref = ray.put(scene)  # the graph, once: the workers pose it per frame
        ship_s = time.perf_counter() - t
        pool = WorkerPool(FrameWorker, n, ([ref], kwargs), cpus=cpus, gpus=gpus)
        infos = pool.infos()
        todo = list(frames)
        pending: dict = {}
        idle = list(range(n))
        failures = {i: 0 for i in idle}
        alive = set(idle)
        resubmitted = invalid = 0
        stopping = False
        t_loop = time.perf_counter()
        while True:
            stopping = stopping or (stop is not None and bool(stop()))
            while idle and todo and not stopping:
                i, f = idle.pop(0), todo.pop(0)
                pending[pool.handles[i].render_frame.remote(int(f), float(f) / fps, int(spp))] = (f, i)
            if not pending:
                break
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
            for r in ready:
                f, i = pending.pop(r)
                try:
                    frame, img, sums, seconds, pid, bad = ray.get(r)
                except (ray.exceptions.RayActorError, ray.exceptions.ObjectLostError):
                    todo.insert(0, f)  # retries used up on that worker: the frame runs elsewhere
                    resubmitted += 1
                    failures[i] += 1
                    if failures[i] <= MAX_RESTARTS:
                        idle.append(i)
                    else:
                        alive.discard(i)
                        if not alive:
                            raise HybridGIError(f"all {n} workers were lost") from None
                    continue
                except ray.exceptions.RayError as e:
                    raise worker_error(e, pool.names[i]) from None
                failures[i] = 0
                idle.append(i)
                invalid += bad
                w = per.setdefault(pool.names[i], {"frames": 0, "samples": 0, "seconds": 0.0, "pids": set()})
                w["frames"] += 1
                w["samples"] += img.shape[0] * img.shape[1] * spp
                w["seconds"] += seconds
                w["pids"].add(pid)
                if keep_images:
                    out.images[frame] = img
                    out.sums[frame] = sums
                if on_frame is not None:
                    on_frame(frame, img)
        loop_s = time.perf_counter() - t_loop
    finally:
        if pool is not None:
            pool.close()
        conn.close()
    for name, w in per.items():
        w["pids"] = sorted(w["pids"])
        w["samples_per_s"] = w["samples"] / w["seconds"] if w["seconds"] > 0 else 0.0
    samples = sum(w["samples"] for w in per.values())
    out.stats = {"workers": n, "per_worker": per, "ship_s": ship_s, "frames": sum(w["frames"] for w in per.values()),
                 "wall_s": time.perf_counter() - t_start, "loop_s": loop_s, "resubmitted": resubmitted,
                 "samples_per_s": samples / loop_s if loop_s > 0 else 0.0,
                 "setup_s": [i["setup_s"] for i in infos], "device": device, "address": address or "embedded",
                 "invalid_samples": invalid}
    return out
