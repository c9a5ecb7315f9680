"""Mitsuba's binary grid volume files (`.vol`), as its `gridvolume` and `sdfgrid` plugins read them.

Library: none (the format exists only in Mitsuba); `struct` and NumPy. Layout, little endian:

    "VOL", uint8 version 3, int32 encoding (1 = float32, the one Mitsuba 3 reads),
    int32 xres, yres, zres, int32 channels, float32 bounding box (xmin, ymin, zmin, xmax, ymax, zmax),
    then xres * yres * zres * channels float32 values, channels fastest, then x, y, z.

`load_vol` returns the values as a (z, y, x, channels) float32 array and the box (2, 3);
`write_vol` writes the format (used by the tests; Mitsuba's `VolumeGrid.write` writes the same bytes).
"""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import SceneError
from .files import read_bytes

_HEADER = struct.Struct("<3sBiiiii6f")  # 48 bytes


def load_vol(path, display: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    shown = display if display is not None else str(path)
    data = read_bytes(Path(path), "volume file", shown)
    if len(data) < _HEADER.size:
        raise SceneError(f"{shown}: .vol header: the file has {len(data)} bytes; the header alone needs "
                         f"{_HEADER.size} (truncated?)")
    magic, version, enc, nx, ny, nz, ch, *box = _HEADER.unpack_from(data)
    if magic != b"VOL":
        raise SceneError(f"{shown}: .vol header: expected the magic bytes 'VOL' of a Mitsuba grid volume, "
                         f"got {bytes(data[:3])!r}")
    if version != 3:
        raise SceneError(f"{shown}: .vol header: version {version}; expected 3")
    if enc != 1:
        raise SceneError(f"{shown}: .vol header: encoding {enc}; expected 1 (float32, the one Mitsuba 3 reads)")
    if min(nx, ny, nz, ch) < 1:
        raise SceneError(f"{shown}: .vol header: resolution {nx} x {ny} x {nz} with {ch} channel(s); expected "
                         f"positive numbers")
    count = nx * ny * nz * ch
    have = (len(data) - _HEADER.size) // 4
    if have < count:
        raise SceneError(f"{shown}: .vol data: {nx} x {ny} x {nz} x {ch} channel(s) need {count} float32 values "
                         f"({4 * count} bytes after the header), the file has {len(data) - _HEADER.size} bytes "
                         f"(truncated?)")
    a = np.frombuffer(data, "<f4", count, _HEADER.size).reshape(nz, ny, nx, ch).astype(np.float32)
    return a, np.array(box, np.float64).reshape(2, 3)


def write_vol(path, values, bbox=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))) -> None:
    """values: (z, y, x) or (z, y, x, channels)."""
    a = np.asarray(values, np.float32)
    if a.ndim == 3:
        a = a[..., None]
    nz, ny, nx, ch = a.shape
    head = _HEADER.pack(b"VOL", 3, 1, nx, ny, nz, ch, *np.asarray(bbox, np.float64).reshape(6).tolist())
    Path(path).write_bytes(head + np.ascontiguousarray(a, "<f4").tobytes())
