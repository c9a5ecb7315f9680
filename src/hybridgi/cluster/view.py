"""The viewer on a cluster (`hybridgi view --cluster`): progressive passes farmed out to Ray workers and
merged into the viewer's film (issue #18, item 8; docs/cluster.md).

The viewer's own Session keeps rendering; each idle worker gets the next range of sample indices, so the
viewer's passes and the workers' never overlap, and their exact sums (hybridgi.film) merge into one film
that equals a single-process render of the same samples. Every restart of the accumulation (a camera move,
a setting, an edit) starts a new epoch: passes still queued are cancelled (`ray.cancel`), one a worker is
already running finishes and is dropped, as is anything tagged with an older epoch. The scene travels
through the object store only when its arrays change (a material or volume edit); a camera move ships
only the camera.
"""
from __future__ import annotations

import os
import time

import numpy as np

from ..errors import HybridGIError, MemoryLimitError
from ..film import FilmSums
from ..render import SerializedScene, Session
from .connect import connect, import_ray
from .workers import remote_class, worker_resources


class ViewWorker:
    """One worker's Session for the viewer: rebuilt when the scene's arrays change, re-aimed per epoch."""

    def __init__(self, seed: int, device: str, threads: int, max_memory: int | None = None):
        self.seed, self.device, self.threads, self.max_memory = seed, device, threads, max_memory
        self.session = None
        self.key = None

    def info(self) -> dict:
        return {"pid": os.getpid()}

    def render(self, key, payload_box: list, camera, integrator, offset: int, spp: int, epoch: int) -> tuple:
        """(epoch, offset, spp, FilmSums, seconds, invalid samples dropped): samples offset.. offset + spp of the
        view."""
        t0 = time.perf_counter()
        if key != self.key:
            # the payload is boxed in a list so Ray does not fetch it for every pass, only here
            payload = import_ray().get(payload_box[0])
            self.session = Session(SerializedScene(payload["arrays"], camera, integrator, payload["name"]),
                                   seed=self.seed, device=self.device, threads=self.threads,
                                   max_memory=self.max_memory)
            self.key = key
        self.session.scene.camera, self.session.scene.integrator = camera, integrator
        self.session.reset()
        self.session.render_pass(spp, sample_offset=offset)
        return (epoch, offset, spp, self.session.film_sums(), time.perf_counter() - t0,
                int(self.session.stats["invalid_samples_pass"]))


class PassFarm:
    """The workers of `hybridgi view --cluster` and the passes they have in flight."""

    def __init__(self, address: str | None = None, workers: int | None = None, device: str = "cpu", seed: int = 0,
                 max_memory: int | None = None):
        self.conn = connect(address, cpus=workers)
        ray = self.ray = self.conn.ray
        n, cpus, gpus, threads = worker_resources(self.conn.resources, workers, device, None)
        cls = remote_class(ViewWorker, cpus=cpus, gpus=gpus, max_restarts=-1, max_task_retries=0)
        # max_memory (the CLI's --max-memory) is each worker's own Session limit, as for render --cluster
        self.workers = [cls.remote(seed, device, threads, max_memory) for _ in range(n)]
        ray.get([w.info.remote() for w in self.workers])  # started (or a clear error now, not mid-view)
        self._inflight: dict = {}  # ObjectRef -> (worker index, epoch, offset, spp)
        self._busy: set[int] = set()
        self._epoch = -1
        self._key = None
        self._box = None
        self._camera = self._integrator = None
        self.passes = 0           # merged worker passes (tests, stats)
        self.dropped = 0          # results of an older epoch, or of a lost worker
        self.invalid_samples = 0  # dropped NaN/Inf/negative samples of the merged passes of this accumulation

    @property
    def size(self) -> int:
        return len(self.workers)

    def restart(self, epoch: int, session: Session) -> None:
        """A new accumulation: cancel what is queued, ship the scene if its arrays changed."""
        for ref in list(self._inflight):
            self.ray.cancel(ref)  # queued passes never run; a running one finishes and is dropped
        self._epoch = epoch
        self.invalid_samples = 0
        version, arrays = session.scene_arrays()
        key = (id(session), version)
        if key != self._key:
            arrays = {k: (np.ascontiguousarray(v) if isinstance(v, np.ndarray) else v) for k, v in arrays.items()}
            self._box = [self.ray.put({"arrays": arrays, "name": session.scene.name})]
            self._key = key
        self._camera, self._integrator = session.scene.camera, session.scene.integrator

    def idle(self) -> list[int]:
        return [i for i in range(len(self.workers)) if i not in self._busy]

    def submit(self, worker: int, offset: int, spp: int) -> None:
        ref = self.workers[worker].render.remote(self._key, self._box, self._camera, self._integrator,
                                                 offset, spp, self._epoch)
        self._inflight[ref] = (worker, self._epoch, offset, spp)
        self._busy.add(worker)

    def in_flight(self) -> int:
        return len(self._inflight)

    def poll(self, epoch: int, timeout: float = 0.0) -> tuple[list[tuple[int, int, FilmSums]], list[tuple[int, int]]]:
        """(done, lost) of accumulation `epoch`: done passes as (offset, spp, sums); lost ones (their worker
        died: Ray restarts it) as (offset, spp), to be rendered again. Waits up to `timeout` for the first.
        Results of any other epoch are dropped."""
        current = epoch
        if not self._inflight:
            return [], []
        ready, _ = self.ray.wait(list(self._inflight), num_returns=len(self._inflight), timeout=timeout)
        done, lost = [], []
        for ref in ready:
            w, epoch, offset, spp = self._inflight.pop(ref)
            self._busy.discard(w)
            try:
                r_epoch, r_offset, r_spp, sums, _dt, bad = self.ray.get(ref)
            except Exception as e:  # cancelled (an older epoch), or the worker process died
                cause = getattr(e, "cause", None)  # a RayTaskError carries the worker's own exception
                if isinstance(cause, MemoryLimitError):  # not a lost worker: every retry would be refused
                    raise MemoryLimitError(f"a cluster worker: {cause}") from None
                if epoch == self._epoch == current:
                    lost.append((offset, spp))
                else:
                    self.dropped += 1
                continue
            if not (r_epoch == self._epoch == current):
                self.dropped += 1
                continue
            self.passes += 1
            self.invalid_samples += bad
            done.append((r_offset, r_spp, sums))
        return done, lost

    def close(self) -> None:
        for ref in list(self._inflight):
            self.ray.cancel(ref)
        self._inflight.clear()
        for w in self.workers:
            try:
                self.ray.kill(w)
            except Exception:
                pass
        self.workers = []
        self.conn.close()


def open_farm(address, workers, device, seed, max_memory=None) -> PassFarm:
    try:
        return PassFarm(address, workers, device, seed, max_memory)
    except HybridGIError:
        raise
    except Exception as e:
        raise HybridGIError(f"view --cluster: the workers did not start ({type(e).__name__}: {e})") from None
