"""A film's raw state, merged exactly: what cluster workers send back and what checkpoints keep.

The core sums each pixel's samples in 128-bit fixed point (cpp/include/hybridgi/film/exact_sum.h:
64 integer bits, 64 fraction bits), because double sums round differently when the samples are
grouped differently. Integer adds are associative, so passes, tiles and cluster batches merge to the
bits of a single-process render. `FilmSums.add` is that add (with the core's saturation), and
`image()` repeats the core's readout operation for operation, so a merged film gives the image the
core would give, bit for bit (tests/test_film_sums.py checks both against the core).

The squared sums (for the variance) stay float64: merging them rounds like any double sum.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import HybridGIError

_TWO_M64 = 2.0 ** -64
_I64_MIN = np.int64(-2**63)
_I64_MAX = np.int64(2**63 - 1)


@dataclass
class FilmSums:
    """Exact per-pixel sums of a film (or of a tile of one): sum_hi (H, W, 3) int64 and sum_lo
    (H, W, 3) uint64 (the value is sum_hi + sum_lo * 2^-64), sumsq (H, W, 3) float64, count (H, W)
    uint32 samples per pixel."""
    sum_hi: np.ndarray
    sum_lo: np.ndarray
    sumsq: np.ndarray
    count: np.ndarray

    @classmethod
    def zeros(cls, width: int, height: int) -> "FilmSums":
        return cls(np.zeros((height, width, 3), np.int64), np.zeros((height, width, 3), np.uint64),
                   np.zeros((height, width, 3), np.float64), np.zeros((height, width), np.uint32))

    @classmethod
    def from_core(cls, d: dict) -> "FilmSums":
        return cls(d["sum_hi"], d["sum_lo"], d["sumsq"], d["count"])

    @property
    def width(self) -> int:
        return self.count.shape[1]

    @property
    def height(self) -> int:
        return self.count.shape[0]

    @property
    def spp(self) -> int | None:
        """Samples per pixel when every pixel has the same count, else None."""
        c = self.count
        return int(c.flat[0]) if c.size and np.all(c == c.flat[0]) else None

    def copy(self) -> "FilmSums":
        return FilmSums(self.sum_hi.copy(), self.sum_lo.copy(), self.sumsq.copy(), self.count.copy())

    def check(self, what: str = "film sums") -> None:
        """The arrays' dtypes and shapes agree (a checkpoint or a worker's reply is read through this)."""
        h, w = self.count.shape if self.count.ndim == 2 else (-1, -1)
        for name, a, dt, shape in (("sum_hi", self.sum_hi, np.int64, (h, w, 3)), ("sum_lo", self.sum_lo, np.uint64, (h, w, 3)),
                                   ("sumsq", self.sumsq, np.float64, (h, w, 3)), ("count", self.count, np.uint32, (h, w))):
            if not isinstance(a, np.ndarray) or a.dtype != dt or a.shape != shape or h < 0:
                got = f"{a.dtype} {a.shape}" if isinstance(a, np.ndarray) else type(a).__name__
                raise HybridGIError(f"{what}: '{name}' must be {np.dtype(dt).name} of shape (H, W{', 3' if name != 'count' else ''}), "
                                    f"got {got}")

    def crop(self, x: int, y: int, w: int, h: int) -> "FilmSums":
        s = (slice(y, y + h), slice(x, x + w))
        return FilmSums(self.sum_hi[s].copy(), self.sum_lo[s].copy(), self.sumsq[s].copy(), self.count[s].copy())

    def add(self, other: "FilmSums", x: int = 0, y: int = 0) -> None:
        """self += other, exactly; other may be a tile placed with its corner at pixel (x, y)."""
        h, w = other.count.shape
        if x < 0 or y < 0 or x + w > self.width or y + h > self.height:
            raise HybridGIError(f"film sums: a {w}x{h} tile at ({x}, {y}) does not fit a {self.width}x{self.height} film")
        s = (slice(y, y + h), slice(x, x + w))
        a_hi, a_lo = self.sum_hi[s], self.sum_lo[s]
        lo = a_lo + other.sum_lo  # uint64 wraps: the carry is lo < a_lo
        carry = (lo < a_lo).astype(np.uint64)
        hi = (a_hi.view(np.uint64) + other.sum_hi.view(np.uint64) + carry).view(np.int64)
        # saturate where both operands have one sign and the result the other (exact_add in exact_sum.h)
        sa, sb, sr = a_hi < 0, other.sum_hi < 0, hi < 0
        over = (sa == sb) & (sr != sa)
        if over.any():
            hi = np.where(over, np.where(sa, _I64_MIN, _I64_MAX), hi)
            lo = np.where(over, np.where(sa, np.uint64(0), np.uint64(2**64 - 1)), lo)
        self.sum_hi[s], self.sum_lo[s] = hi, lo
        self.sumsq[s] += other.sumsq
        self.count[s] += other.count

    def mean(self) -> np.ndarray:
        """The sums as float64, rounded as the core rounds them (exact_to_double)."""
        return self.sum_hi.astype(np.float64) + self.sum_lo.astype(np.float64) * _TWO_M64

    def image(self) -> np.ndarray:
        """(H, W, 3) float32: the core's Renderer.image() of these sums, bit for bit."""
        n = self.count[..., None].astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            img = (self.mean() / n).astype(np.float32)
        return np.where(n > 0, img, np.float32(0))

    def variance(self) -> np.ndarray:
        """(H, W, 3) float32: the variance of the mean, as the core's Renderer.variance() (the i.i.d.
        estimate: with the sobol sampler an over-estimate of the error, see Session.variance())."""
        n = self.count[..., None].astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            m = self.mean() / n
            var = (self.sumsq - n * m * m) / (n - 1.0)
            v = (np.maximum(var, 0.0) / n).astype(np.float32)
        return np.where(n >= 2, v, np.float32(0))

    def digest(self) -> str:
        """SHA-256 of the exact sums and counts (what 'bit for bit' compares)."""
        h = hashlib.sha256()
        for a in (self.sum_hi, self.sum_lo, self.count):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()


# ---------------------------------------------------------------------------- checkpoints
CHECKPOINT_FORMAT = "hybridgi-checkpoint"
CHECKPOINT_VERSION = 1


def write_checkpoint(path: str | Path, sums: FilmSums, meta: dict) -> None:
    """Write the sums and `meta` (JSON: the render's fingerprint, the sample ranges done) to `path`
    atomically: a temporary file in the same folder, flushed to disk, then renamed over `path`, so a
    kill at any moment leaves either the old checkpoint or the new one."""
    path = Path(path)
    meta = dict(meta, format=CHECKPOINT_FORMAT, version=CHECKPOINT_VERSION)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, sum_hi=sums.sum_hi, sum_lo=sums.sum_lo, sumsq=sums.sumsq, count=sums.count,
                     meta=np.frombuffer(json.dumps(meta, sort_keys=True).encode(), np.uint8))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    try:  # the rename itself survives a power loss once the folder is synced
        dfd = os.open(path.parent or ".", os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def read_checkpoint(path: str | Path) -> tuple[FilmSums, dict]:
    """The sums and the metadata of a checkpoint; a file that is not one, or is damaged, gets an
    error naming it and what is wrong."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            missing = {"sum_hi", "sum_lo", "sumsq", "count", "meta"} - names
            if missing:
                raise HybridGIError(f"{path}: not a hybridgi checkpoint (missing {', '.join(sorted(missing))})")
            sums = FilmSums(z["sum_hi"], z["sum_lo"], z["sumsq"], z["count"])
            meta = json.loads(z["meta"].tobytes().decode())
    except HybridGIError:
        raise
    except FileNotFoundError:
        raise HybridGIError(f"{path}: checkpoint file not found") from None
    except Exception as e:  # zip, npy and JSON errors of a truncated or foreign file
        raise HybridGIError(f"{path}: not a readable hybridgi checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        raise HybridGIError(f"{path}: not a hybridgi checkpoint (format field missing)")
    if meta.get("version") != CHECKPOINT_VERSION:
        raise HybridGIError(f"{path}: checkpoint version {meta.get('version')!r}, this hybridgi reads {CHECKPOINT_VERSION}")
    sums.check(f"{path}")
    return sums, meta


def check_checkpoint_matches(path: str | Path, meta: dict, fingerprint: dict) -> None:
    """Refuse a checkpoint made for another scene or other settings, naming what differs."""
    old = meta.get("fingerprint")
    if not isinstance(old, dict):
        raise HybridGIError(f"{path}: checkpoint has no fingerprint of its render")
    diffs = [k for k in sorted(set(old) | set(fingerprint)) if old.get(k) != fingerprint.get(k)]
    if diffs:
        parts = []
        for k in diffs:
            a, b = old.get(k), fingerprint.get(k)
            if k == "scene":
                parts.append("the scene differs (its arrays hash to another value)")
            elif isinstance(a, dict) and isinstance(b, dict):  # name the fields (integrator.type, camera.width)
                parts += [f"{k}.{f}: checkpoint {a.get(f)!r}, this render {b.get(f)!r}"
                          for f in sorted(set(a) | set(b)) if a.get(f) != b.get(f)]
            else:
                parts.append(f"{k}: checkpoint {a!r}, this render {b!r}")
        raise HybridGIError(f"{path}: checkpoint is from a different render: " + "; ".join(parts))
