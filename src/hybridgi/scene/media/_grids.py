"""Grids of heterogeneous media: NumPy arrays or Mitsuba `.vol` files checked into (z, y, x,
channels) float32 arrays, and the coarse majorant grid (media/heterogeneous.h)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...codecs.mitsuba_vol import load_vol
from ...errors import SceneError

# The majorant may fall short of a float32 trilinear lookup by a few ulps of rounding: it is raised
# by this factor so that it bounds sigma_t exactly (a looser majorant only costs null collisions).
MAJORANT_MARGIN = 1.0 + 2.0 ** -18


def grid(v, what: str, channels=(1, 3), display: str | None = None):
    """(values (z, y, x, c) float32, box (2, 3) or None) of a grid given as an array ((z, y, x) or
    (z, y, x, c)) or a `.vol` path (its box from the file); values must be finite and >= 0."""
    box = None
    if isinstance(v, (str, Path)):
        a, box = load_vol(v, display)
        lo, hi = box
        if not np.all(np.isfinite(box)) or np.any(hi <= lo):
            raise SceneError(f"{what}: {display or v}: the bounding box {box.tolist()} is empty or not finite")
    else:
        try:
            a = np.asarray(v)
        except Exception:  # ragged nested lists and the like
            raise SceneError(f"{what}: expected a (z, y, x) or (z, y, x, channels) array, got {type(v).__name__}") from None
        if a.dtype.kind not in "fiub" or a.dtype.kind == "b":
            raise SceneError(f"{what}: expected an array of numbers, got dtype {a.dtype}")
        if a.ndim == 3:
            a = a[..., None]
    if a.ndim != 4 or min(a.shape) < 1 or a.shape[3] not in channels:
        raise SceneError(f"{what}: expected a (z, y, x) or (z, y, x, c) array with c in {list(channels)} and "
                         f"every size >= 1, got shape {tuple(np.shape(a))}")
    a = np.ascontiguousarray(a, np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        k = tuple(int(i) for i in np.argwhere(bad)[0])
        raise SceneError(f"{what}: {int(bad.sum())} value(s) are NaN or infinite, the first at (z, y, x, c) = {k}")
    if (a < 0).any():
        k = tuple(int(i) for i in np.argwhere(a < 0)[0])
        raise SceneError(f"{what}: values must be >= 0, got {a[k]:g} at (z, y, x, c) = {k}")
    return a.astype(np.float32), box


def default_majorant_res(res_xyz) -> tuple:
    """Bricks of 8 voxels per axis (at least one brick)."""
    return tuple(max(1, -(-int(n) // 8)) for n in res_xyz)


def majorant_grid(values: np.ndarray, maj_res_xyz) -> np.ndarray:
    """(mz, my, mx, c) float32: per brick and channel, the max of every voxel whose value a
    trilinear lookup (cell-centred, clamped) at a point of the brick can read, widened by one voxel
    on each side against float rounding at brick faces, times MAJORANT_MARGIN. Separable: the max
    over a box is the max along z of the max along y of the max along x."""
    m = np.asarray(values, np.float32)
    for axis, nb in zip((2, 1, 0), maj_res_xyz):  # array axes x, y, z
        n = m.shape[axis]
        parts = []
        for b in range(int(nb)):
            lo = int(np.floor(b / nb * n - 0.5)) - 1
            hi = int(np.floor((b + 1) / nb * n - 0.5)) + 2
            lo, hi = max(lo, 0), min(max(hi, lo + 1), n - 1)
            parts.append(np.take(m, range(lo, hi + 1), axis=axis).max(axis=axis, keepdims=True))
        m = np.concatenate(parts, axis=axis)
    return (m.astype(np.float64) * MAJORANT_MARGIN).astype(np.float32)
