"""Mitsuba's `.serialized` triangle-mesh format (read only).

Library: none. No well-kept PyPI package reads this format (it exists only in
Mitsuba 0.6/2/3 themselves), and it is small and documented in Mitsuba 3's
`serialized` shape plugin, so it is read here by hand with `struct`, `zlib`
and NumPy.

Layout (all little endian). A file is a sequence of mesh records followed by
an end-of-file dictionary:

    record  := uint16 0x041C (format id), uint16 version (3 or 4),
               then one zlib (DEFLATE) stream holding:
                 uint32 flags   0x0001 vertex normals, 0x0002 uvs, 0x0008 vertex colors,
                                0x0010 use face normals, 0x1000 float32, 0x2000 float64
                 [version 4: the mesh name, UTF-8, NUL-terminated]
                 uint64 vertex count V, uint64 triangle count T
                 positions V*3 floats, [normals V*3], [uvs V*2], [colors V*3],
                 indices T*3 uint32 (uint64 when V > 0xFFFFFFFF)
    trailer := one offset per record (uint64 in version 4, uint32 in version 3;
               the first is 0), then uint32 record count

`load_serialized(path, shape_index)` returns one record as a MeshKernel with
the file's normals and uvs (vertex colors are skipped, as Mitsuba does) and
`face_normals` set from flag 0x0010. `write_serialized` writes the same format
(used by the tests; version 4, float32, or float64 with `double=True`).
"""
from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..scene.graph import MeshKernel

MAGIC = 0x041C
HAS_NORMALS, HAS_UVS, HAS_COLORS, FACE_NORMALS = 0x0001, 0x0002, 0x0008, 0x0010
SINGLE, DOUBLE = 0x1000, 0x2000


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise SceneError(f"{path}: file not found") from None
    except OSError as e:
        raise SceneError(f"{path}: cannot read file ({e.strerror or e})") from None


def mesh_count(path) -> int:
    """Number of mesh records in the file (from its end-of-file dictionary)."""
    path = Path(path)
    return len(_offsets(path, _read_bytes(path)))


def _offsets(path: Path, data: bytes) -> list[int]:
    if len(data) < 4:
        raise SceneError(f"{path}: not a Mitsuba .serialized file (only {len(data)} bytes)")
    magic, version = struct.unpack_from("<HH", data, 0)
    if magic != MAGIC:
        raise SceneError(f"{path}: not a Mitsuba .serialized file (format id 0x{magic:04X}, expected 0x041C)")
    if version not in (3, 4):
        raise SceneError(f"{path}: unsupported .serialized version {version} (expected 3 or 4)")
    if len(data) < 8:
        raise SceneError(f"{path}: truncated .serialized file (no end-of-file dictionary)")
    (count,) = struct.unpack_from("<I", data, len(data) - 4)
    size = 8 if version == 4 else 4
    start = len(data) - 4 - size * count
    if count == 0 or start < 4:
        raise SceneError(f"{path}: corrupt end-of-file dictionary (it claims {count} meshes in "
                         f"{len(data)} bytes)")
    offs = list(struct.unpack_from(f"<{count}{'Q' if version == 4 else 'I'}", data, start))
    for i, o in enumerate(offs):
        if o + 4 > start or struct.unpack_from("<H", data, o)[0] != MAGIC:
            raise SceneError(f"{path}: corrupt end-of-file dictionary (mesh {i} offset {o} does not "
                             f"point at a mesh record)")
    return offs


def load_serialized(path, shape_index: int = 0) -> MeshKernel:
    """Mesh number `shape_index` (0-based) of a .serialized file. The kernel gets the
    attribute `face_normals` (bool, from the record's flag 0x0010) and `name` (version 4)."""
    path = Path(path)
    data = _read_bytes(path)
    offs = _offsets(path, data)
    if not 0 <= shape_index < len(offs):
        raise SceneError(f"{path}: shape_index {shape_index} is out of range (the file has "
                         f"{len(offs)} mesh{'es' if len(offs) != 1 else ''}: 0..{len(offs) - 1})")
    where = f"{path}: mesh {shape_index}"
    off = offs[shape_index]
    _, version = struct.unpack_from("<HH", data, off)
    if version not in (3, 4):
        raise SceneError(f"{where}: unsupported record version {version} (expected 3 or 4)")
    # Decompress the record's head first, and the rest only up to the size its counts give: a record whose
    # counts (or whose zlib stream, a "zip bomb") claim more than DEFLATE's 1032:1 ratio allows for the
    # compressed bytes in the file is refused before anything that size is allocated.
    comp = data[off + 4:]
    try:
        d = zlib.decompressobj()
        raw, end = d.decompress(comp, 4096), -1
        while True:  # the head: flags, the NUL-terminated name (version 4), the two counts
            end = raw.find(b"\0", 4) if version == 4 else 3
            if (end >= 0 and len(raw) >= end + 17) or d.eof or not d.unconsumed_tail or len(raw) > 1 << 20:
                break
            raw += d.decompress(d.unconsumed_tail, 4096)
        if len(raw) >= 4 and end >= 0 and len(raw) >= end + 17:
            flags0 = struct.unpack_from("<I", raw, 0)[0]
            nv0, nt0 = struct.unpack_from("<QQ", raw, end + 1)
            fs = 8 if flags0 & DOUBLE else 4
            per_v = 3 + 3 * bool(flags0 & HAS_NORMALS) + 2 * bool(flags0 & HAS_UVS) + 3 * bool(flags0 & HAS_COLORS)
            total = end + 17 + nv0 * per_v * fs + nt0 * 3 * (8 if nv0 > 0xFFFFFFFF else 4)
            if total > 1032 * len(comp) + 64:
                raise SceneError(f"{where}: truncated record: {nv0} vertices and {nt0} triangles need {total} bytes, "
                                 f"more than {len(comp)} compressed bytes can hold")
            if total + 1 > len(raw) and d.unconsumed_tail:  # (max_length 0 would mean no limit)
                raw += d.decompress(d.unconsumed_tail, total + 1 - len(raw))
    except zlib.error as e:
        raise SceneError(f"{where}: corrupt compressed data ({e})") from None
    if not d.eof:
        raise SceneError(f"{where}: truncated compressed data" + (" (or more data than its counts say)"
                                                                    if d.unconsumed_tail else ""))

    pos = 0

    def take(n, what):
        nonlocal pos
        if pos + n > len(raw):
            raise SceneError(f"{where}: truncated record: {what} needs {n} bytes, "
                             f"{len(raw) - pos} are left")
        b = raw[pos:pos + n]
        pos += n
        return b

    (flags,) = struct.unpack("<I", take(4, "flags"))
    name = ""
    if version == 4:
        end = raw.find(b"\0", pos)
        if end < 0:
            raise SceneError(f"{where}: truncated record: the mesh name has no terminating NUL")
        name = raw[pos:end].decode("utf-8", errors="replace")
        pos = end + 1
    nv, nt = struct.unpack("<QQ", take(16, "vertex and triangle counts"))
    if flags & DOUBLE and flags & SINGLE:
        raise SceneError(f"{where}: flags 0x{flags:04X} ask for both single and double precision")
    ft = np.dtype("<f8") if flags & DOUBLE else np.dtype("<f4")
    limit = len(raw)  # sanity bound before allocating: every vertex needs at least 12 bytes
    if nv * 3 * ft.itemsize > limit or nt * 12 > limit:
        raise SceneError(f"{where}: truncated record: {nv} vertices and {nt} triangles do not fit "
                         f"in {limit} bytes")

    def arr(n, dt, what):
        return np.frombuffer(take(n * dt.itemsize, what), dt).astype(np.float64 if dt.kind == "f" else np.int64)

    p = arr(nv * 3, ft, "positions").reshape(-1, 3)
    n = arr(nv * 3, ft, "normals").reshape(-1, 3) if flags & HAS_NORMALS else None
    uv = arr(nv * 2, ft, "uvs").reshape(-1, 2) if flags & HAS_UVS else None
    if flags & HAS_COLORS:
        take(nv * 3 * ft.itemsize, "vertex colors")  # skipped, like Mitsuba
    it = np.dtype("<u8") if nv > 0xFFFFFFFF else np.dtype("<u4")
    idx = arr(nt * 3, it, "triangle indices").reshape(-1, 3)
    if pos != len(raw):
        raise SceneError(f"{where}: {len(raw) - pos} unexpected bytes after the triangle indices "
                         f"(flags 0x{flags:04X})")
    if n is not None and not np.all(np.isfinite(n)):
        raise SceneError(f"{where}: vertex normals contain NaN or infinity")
    k = MeshKernel(p, idx, normals=n, uvs=uv, source=f"{path}@{shape_index}")
    k.face_normals = bool(flags & FACE_NORMALS)
    k.name = name
    return k


def write_serialized(path, meshes, double: bool = False) -> None:
    """Write meshes (each a dict with positions, indices and optional normals, uvs, name,
    face_normals) as a version-4 .serialized file."""
    ft = "<f8" if double else "<f4"
    out, offs = bytearray(), []
    for m in meshes:
        p = np.asarray(m["positions"], ft).reshape(-1, 3)
        i = np.asarray(m["indices"], "<u4").reshape(-1, 3)
        flags = DOUBLE if double else SINGLE
        body = bytearray()
        parts = [p]
        if m.get("normals") is not None:
            flags |= HAS_NORMALS
            parts.append(np.asarray(m["normals"], ft).reshape(-1, 3))
        if m.get("uvs") is not None:
            flags |= HAS_UVS
            parts.append(np.asarray(m["uvs"], ft).reshape(-1, 2))
        if m.get("face_normals"):
            flags |= FACE_NORMALS
        body += struct.pack("<I", flags) + m.get("name", "").encode("utf-8") + b"\0"
        body += struct.pack("<QQ", len(p), len(i))
        for a in parts:
            body += a.tobytes()
        body += i.tobytes()
        offs.append(len(out))
        out += struct.pack("<HH", MAGIC, 4) + zlib.compress(bytes(body))
    out += struct.pack(f"<{len(offs)}Q", *offs) + struct.pack("<I", len(offs))
    Path(path).write_bytes(bytes(out))
