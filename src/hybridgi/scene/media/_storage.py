"""Packing media into the flat arrays the core reads (media/medium.h): one MediumRecord per medium,
addressed by its index, and one float32 pool with every grid. Not yet part of the scene storages
(scene/storage.py): media on nodes come with the volumetric integrators (docs/media.md)."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ..registry import core_tables
from .base import Medium, medium_record_dtype, medium_type, record_dtype


class FloatPool:
    """Grids appended one after another; `add` returns the offset (in floats) of its array."""

    def __init__(self):
        self.parts, self.size = [], 0

    def add(self, a) -> int:
        a = np.ascontiguousarray(a, np.float32).reshape(-1)
        off = self.size
        if off + a.size >= 2 ** 32:
            raise SceneError(f"media: the grids need {off + a.size} floats; offsets are 32-bit (at most 2^32 - 1)")
        self.parts.append(a)
        self.size += a.size
        return off

    def array(self) -> np.ndarray:
        return np.concatenate(self.parts) if self.parts else np.zeros(1, np.float32)


def pack_media(media) -> tuple[np.ndarray, np.ndarray]:
    """(records (n,) of the core's MediumRecord dtype, data float32): medium i is records[i]."""
    tables = core_tables()
    dt = record_dtype("MediumRecord")
    recs = np.zeros(len(media), dt)
    pool = FloatPool()
    consts = tables["constants"]
    for i, m in enumerate(media):
        if not isinstance(m, Medium):
            raise SceneError(f"media[{i}]: expected a Medium, got {m.__class__.__name__}")
        r = np.zeros((), medium_record_dtype(m.type))  # the header and this type's payload, by name
        r["type"] = tables["media"][m.type]
        ph = m.phase.record(record_dtype("PhaseRecord"))
        r["phase_type"], r["phase_p"] = ph["type"], ph["p"]
        spec = medium_type(m.type)
        spec.fill(r, m.params, pool)
        if spec.emissive(m.params):
            r["flags"] |= np.uint32(consts["MEDIUM_EMISSIVE"])  # explicit: NumPy 1.x refuses an int into a 0-d uint32 in place
        recs[i] = np.frombuffer(r.tobytes(), dt)[0]
    return recs, pool.array()
