"""A render as a job of batches: sample ranges (and tiles) that any process may render, merged exactly,
with checkpoints and a time budget (issue #18; docs/cluster.md).

A batch is (sample offset, spp, crop). Since the film's sums are exact (hybridgi.film) and every RNG stream
is keyed by (seed, pixel, sample index), batches rendered anywhere, in any order, merge to the film of one
uninterrupted single-process render, bit for bit. `RenderJob` keeps the plan, what is done, the merged
sums and the checkpoint file; `render_local` runs a job in this process (a Session); hybridgi.cluster runs
one on Ray workers.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import HybridGIError
from .film import FilmSums, check_checkpoint_matches, read_checkpoint, write_checkpoint


@dataclass(frozen=True)
class Batch:
    """Samples [offset, offset + spp) of the pixels in crop = (x, y, w, h), or of the whole film."""
    offset: int
    spp: int
    crop: tuple[int, int, int, int] | None = None

    def key(self) -> tuple:
        return (self.offset, self.spp) + (tuple(self.crop) if self.crop else ())

    @staticmethod
    def from_key(k) -> "Batch":
        k = [int(v) for v in k]
        if len(k) not in (2, 6):
            raise ValueError(f"batch key {k!r}")
        return Batch(k[0], k[1], tuple(k[2:]) if len(k) == 6 else None)


def tiles(width: int, height: int, size: int) -> list[tuple[int, int, int, int]]:
    """The film cut into size x size tiles (smaller at the right and bottom edges), row by row."""
    return [(x, y, min(size, width - x), min(size, height - y))
            for y in range(0, height, size) for x in range(0, width, size)]


def plan_batches(spp: int, batch_spp: int, width: int, height: int, tile: int | None = None,
                 first: int = 0) -> list[Batch]:
    """Samples first..first+spp in batches of batch_spp (the last may be smaller), each over the whole film
    or over every tile; sample-major, so the first batches done cover the whole image."""
    windows = tiles(width, height, tile) if tile else [None]
    out = []
    for off in range(first, first + spp, batch_spp):
        n = min(batch_spp, first + spp - off)
        out.extend(Batch(off, n, w) for w in windows)
    return out


def default_batch_spp(spp: int | None, workers: int) -> int:
    """About four batches per worker (so a lost or slow one costs little), at most 64 samples each."""
    if spp is None:
        return 4
    return max(1, min(64, math.ceil(spp / (4 * max(1, workers)))))


class RenderJob:
    """The plan of a render and its progress. `spp` None with a `time_budget` renders open-ended: batches of
    `batch_spp` continue while the budget allows starting another (from the measured time per batch).
    `checkpoint`: the file written every `checkpoint_every` seconds (and at the end), atomically. `resume`:
    a checkpoint to continue from; it must have this render's `fingerprint` (Session.fingerprint() plus
    the job's spp, batch size and tiles)."""

    def __init__(self, fingerprint: dict, width: int, height: int, spp: int | None, batch_spp: int,
                 tile: int | None = None, time_budget: float | None = None, checkpoint: str | Path | None = None,
                 checkpoint_every: float = 60.0, resume: str | Path | None = None):
        if spp is None and time_budget is None:
            raise HybridGIError("a render job needs spp or a time budget")
        if batch_spp < 1:
            raise HybridGIError(f"batch spp must be >= 1, got {batch_spp}")
        if time_budget is not None and not (time_budget > 0 and math.isfinite(time_budget)):
            raise HybridGIError(f"time budget must be a positive number of seconds, got {time_budget!r}")
        if checkpoint_every is not None and not (checkpoint_every > 0):
            raise HybridGIError(f"checkpoint interval must be a positive number of seconds, got {checkpoint_every!r}")
        self.width, self.height, self.spp, self.batch_spp, self.tile = width, height, spp, batch_spp, tile
        self.fingerprint = dict(fingerprint, job={"spp": spp, "batch_spp": batch_spp, "tile": tile})
        self.time_budget = time_budget
        self.checkpoint = Path(checkpoint) if checkpoint else None
        self.checkpoint_every = checkpoint_every
        self.sums = FilmSums.zeros(width, height)
        self.done: set[tuple] = set()
        self._queue = plan_batches(spp, batch_spp, width, height, tile) if spp is not None else []
        self._next_open = 0  # open-ended: the next sample offset to plan
        self._in_flight: set[tuple] = set()
        self.worker_stats: dict[str, dict] = {}
        self._t0 = time.monotonic()
        self._last_ckpt = self._t0
        self._batch_times: list[float] = []
        self.resumed_spp = 0
        if resume is not None:
            self._resume(resume)

    # ------------------------------------------------------------------ plan
    def _resume(self, path) -> None:
        sums, meta = read_checkpoint(path)
        check_checkpoint_matches(path, meta, self.fingerprint)
        if (sums.width, sums.height) != (self.width, self.height):
            raise HybridGIError(f"{path}: checkpoint film is {sums.width}x{sums.height}, this render's {self.width}x{self.height}")
        try:
            done = {Batch.from_key(k).key() for k in meta.get("done", [])}
        except (TypeError, ValueError) as e:
            raise HybridGIError(f"{path}: checkpoint's list of done batches is damaged ({e})") from None
        self.sums, self.done = sums, done
        self._queue = [b for b in self._queue if b.key() not in done]
        if self.spp is None:  # open-ended: continue after the last sample done
            self._next_open = max((k[0] + k[1] for k in done), default=0)
        self.resumed_spp = sum(k[1] for k in done if len(k) == 2)

    def finished(self) -> bool:
        return not self._queue and not self._in_flight and (self.spp is not None or not self._may_start())

    def _may_start(self) -> bool:
        if self.time_budget is None:
            return True
        elapsed = time.monotonic() - self._t0
        est = sorted(self._batch_times)[len(self._batch_times) // 2] if self._batch_times else 0.0
        return elapsed + est <= self.time_budget

    def take(self) -> Batch | None:
        """The next batch to render, or None (all handed out, or the time budget would be exceeded)."""
        if not self._may_start():
            return None
        if not self._queue and self.spp is None:
            self._queue = plan_batches(self.batch_spp, self.batch_spp, self.width, self.height, self.tile, self._next_open)
            self._next_open += self.batch_spp
        if not self._queue:
            return None
        b = self._queue.pop(0)
        self._in_flight.add(b.key())
        return b

    def give_back(self, b: Batch) -> None:
        """A batch that was not rendered (its worker was lost for good): it goes to the front of the queue."""
        self._in_flight.discard(b.key())
        self._queue.insert(0, b)

    def complete(self, b: Batch, sums: FilmSums | None, seconds: float, worker: str = "local") -> None:
        """Batch b is done: `sums` are its samples (cropped to b.crop when it has one), merged exactly;
        None when the caller's film already holds them (render_local)."""
        key = b.key()
        self._in_flight.discard(key)
        if key in self.done:  # a retried batch that also finished the first time: merge it once
            return
        if sums is not None:
            x, y = (b.crop[0], b.crop[1]) if b.crop else (0, 0)
            self.sums.add(sums, x, y)
        self.done.add(key)
        self._batch_times.append(seconds)
        w = self.worker_stats.setdefault(worker, {"batches": 0, "samples": 0, "seconds": 0.0})
        px = (b.crop[2] * b.crop[3]) if b.crop else self.width * self.height
        w["batches"] += 1
        w["samples"] += px * b.spp
        w["seconds"] += seconds

    # ------------------------------------------------------------------ progress
    @property
    def samples_done(self) -> int:
        """Pixel samples done, over all batches."""
        n = 0
        for k in self.done:
            n += k[1] * (k[4] * k[5] if len(k) == 6 else self.width * self.height)
        return n

    @property
    def samples_total(self) -> int | None:
        return None if self.spp is None else self.spp * self.width * self.height

    def stats(self) -> dict:
        out = {}
        for name, w in sorted(self.worker_stats.items()):
            out[name] = dict(w, samples_per_s=w["samples"] / w["seconds"] if w["seconds"] > 0 else 0.0)
        return out

    # ------------------------------------------------------------------ checkpoints
    def maybe_checkpoint(self, force: bool = False, sums=None) -> bool:
        """Write the checkpoint if one is asked for and the interval has passed (or force). `sums`: a
        callable giving the merged sums when they live elsewhere (render_local: the session's film); they
        are fetched only when a checkpoint is written."""
        if self.checkpoint is None:
            return False
        now = time.monotonic()
        if not force and now - self._last_ckpt < self.checkpoint_every:
            return False
        if sums is not None:
            self.sums = sums()
        write_checkpoint(self.checkpoint, self.sums,
                         {"fingerprint": self.fingerprint, "done": sorted(list(k) for k in self.done)})
        self._last_ckpt = now
        return True


def render_local(session, job: RenderJob, progress=None, stop=None) -> FilmSums:
    """Run `job` in this process on `session` (a hybridgi.Session). The session's film holds the merged
    samples; after a resume it starts from the checkpoint's sums. `progress(done, total)` is called after
    each batch (total None when open-ended). `stop()` returning True (Ctrl-C) ends the job after the
    current batch, as the time budget does; the final checkpoint is written either way. Returns the final
    sums (the session's film)."""
    if job.tile is not None:
        raise HybridGIError("a local render job renders whole films (tiles are for cluster workers)")
    if job.done:
        session.set_film_sums(job.sums, spp=max(k[0] + k[1] for k in job.done))
    else:
        session.reset()
    while stop is None or not stop():
        b = job.take()
        if b is None:
            break
        t0 = time.monotonic()
        session.render_pass(b.spp, sample_offset=b.offset)
        job.complete(b, None, time.monotonic() - t0)
        job.maybe_checkpoint(sums=session.film_sums)
        if progress is not None:
            progress(job.samples_done, job.samples_total)
    job.sums = session.film_sums()
    job.maybe_checkpoint(force=True)
    return job.sums
