"""Grids of heterogeneous media: NumPy arrays or volume files (codecs/volume_files.py: Mitsuba .vol,
NRRD, NIfTI, NanoVDB, OpenVDB, .npy/.npz, raw) checked into (z, y, x, channels) float32 arrays with
the file's placement, and the coarse majorant grid (media/heterogeneous.h)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...codecs.volume_files import VolumeFile, read_volume
from ...errors import SceneError

# The majorant may fall short of a float32 trilinear lookup by a few ulps of rounding: it is raised
# by this factor so that it bounds sigma_t exactly (a looser majorant only costs null collisions).
MAJORANT_MARGIN = 1.0 + 2.0 ** -18

# the options a grid file may carry as {"file": path, ...} (read_volume's keywords)
FILE_OPTIONS = ("grid", "level_set", "shape", "dtype", "offset", "endian")


def is_grid(v) -> bool:
    """Whether a medium parameter is a grid (a file, a file with options, a read file, or a >= 3-D array)."""
    return isinstance(v, (str, Path, dict, VolumeFile)) or np.ndim(v) >= 3


def grid(v, what: str, channels=(1, 3), display: str | None = None):
    """(values (z, y, x, c) float32, source) of a grid given as an array ((z, y, x) or (z, y, x, c); source
    None: it fills the unit cube), a volume file path, {"file": path, option: value} with read_volume's
    options (FILE_OPTIONS), or a VolumeFile from read_volume (source: that VolumeFile, whose to_world
    places the unit cube). Values must be finite and >= 0; errors name `what` and the file."""
    src = None
    if isinstance(v, dict):
        extra = set(v) - {"file", *FILE_OPTIONS}
        if "file" not in v or extra:
            raise SceneError(f"{what}: a grid file is given as {{'file': path}} with optional "
                             f"{', '.join(FILE_OPTIONS)}; got keys {sorted(v)}")
        opts = {k: v[k] for k in FILE_OPTIONS if k in v}
        if isinstance(opts.get("shape"), list):
            opts["shape"] = tuple(opts["shape"])
        src = _read(v["file"], what, channels, display, opts)
    elif isinstance(v, (str, Path)):
        src = _read(v, what, channels, display, {})
    elif isinstance(v, VolumeFile):
        src = v
    if src is not None:
        a, shown = src.values, f"{what}: {src.path}"
        a = a[..., None] if a.ndim == 3 else a
    else:
        shown = what
        try:
            a = np.asarray(v)
        except Exception:  # ragged nested lists and the like
            raise SceneError(f"{what}: expected a (z, y, x) or (z, y, x, channels) array, got {type(v).__name__}") from None
        if a.dtype.kind not in "fiub" or a.dtype.kind == "b":
            raise SceneError(f"{what}: expected an array of numbers, got dtype {a.dtype}")
        if a.ndim == 3:
            a = a[..., None]
    if a.ndim != 4 or min(a.shape) < 1 or a.shape[3] not in channels:
        raise SceneError(f"{shown}: expected a (z, y, x) or (z, y, x, c) array with c in {list(channels)} and "
                         f"every size >= 1, got shape {tuple(np.shape(a))}")
    a = np.ascontiguousarray(a, np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        k = tuple(int(i) for i in np.argwhere(bad)[0])
        raise SceneError(f"{shown}: {int(bad.sum())} value(s) are NaN or infinite, the first at (z, y, x, c) = {k}")
    if (a < 0).any():
        k = tuple(int(i) for i in np.argwhere(a < 0)[0])
        raise SceneError(f"{shown}: values must be >= 0, got {a[k]:g} at (z, y, x, c) = {k} "
                         f"({int((a < 0).sum())} negative value(s))")
    return a.astype(np.float32), src


def _read(path, what, channels, display, opts) -> VolumeFile:
    if not isinstance(path, (str, Path)):
        raise SceneError(f"{what}: 'file' must be a path, got {type(path).__name__}")
    shown = display if display is not None else str(path)
    try:
        return read_volume(path, channels, display=shown, **opts)
    except TypeError as e:  # a mistyped option reaching read_volume
        raise SceneError(f"{what}: {shown}: {e}") from None
    except SceneError as e:
        raise SceneError(f"{what}: {e}") from None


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
