"""Isosurface kernel: the level set f = iso of the trilinear interpolant of a
scalar grid (cpp/include/hybridgi/shapes/isosurface.h), from a NumPy array or
a raw / .npy volume file.

Conventions
- ``volume`` is a 3-D array in C order (z, y, x): x varies fastest, as in raw
  volume files. Sample (i, j, k) = volume[k, j, i] sits at
  ``origin + spacing * (i, j, k)``; the grid box is origin .. origin +
  spacing * (dims - 1).
- Values keep their original units and range (a uint8 volume stays 0..255,
  uint16 0..65535): they are converted to float32 without scaling, and ``iso``
  is in the same units (rounded to float32). ``dtype`` and ``value_range``
  record what the data was.
- Inside is f > iso; the normal points outward, towards values below iso
  (CT / density convention). For fields whose inside is *below* iso (signed
  distance fields), set ``flip_normals``.

Acceleration: min/max over bricks of ``brick``^3 cells; a brick whose cells
can hold the surface (some cell has min <= iso < max over its 8 samples)
becomes one BVH primitive, shrunk to the box of those cells. Cells whose 8
samples are all above iso, or all at or below it, cannot hold the surface
(trilinear interpolation stays within its corner values).
"""
from __future__ import annotations

import gzip
import hashlib
import os
from pathlib import Path

import numpy as np

from ...errors import SceneError
from .base import ShapeKernel, positive, register, vec3

DTYPES = {"uint8": np.uint8, "uint16": np.uint16, "float32": np.float32}
MAX_EXACT = 1 << 24  # counts travel as float32 holding exact integers
HEADER = 8  # floats per brick header (shapes/isosurface.h kBrickHeader)


def _volume_array(volume, what: str) -> np.ndarray:
    a = np.asarray(volume)
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise SceneError(f"{what}: expected a numeric 3-D array (z, y, x), got dtype {a.dtype}")
    if a.ndim != 3:
        raise SceneError(f"{what}: expected a 3-D array (z, y, x), got shape {a.shape}")
    if min(a.shape) < 2:
        raise SceneError(f"{what}: every dimension needs at least 2 samples, got shape (z, y, x) = {a.shape}")
    if max(a.shape) >= MAX_EXACT or a.size > (1 << 31):
        raise SceneError(f"{what}: volume of shape {a.shape} is too large (at most 2^24 samples per axis "
                         f"and 2^31 in total)")
    if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
        raise SceneError(f"{what}: volume contains NaN or infinite values")
    return a


def load_volume(path, dims=None, dtype=None, offset: int = 0, endian: str = "little",
                display: str | None = None) -> np.ndarray:
    """A volume file as a (z, y, x) array: .npy (its own shape and dtype), or raw
    samples (``dims`` = [nx, ny, nz], ``dtype`` uint8/uint16/float32, x fastest)
    after ``offset`` header bytes; a name ending in .gz is gunzipped first."""
    from ...codecs.files import read_bytes
    path = Path(path)
    shown = display or str(path)
    name = path.name.lower()
    raw_args = {"dims": dims, "dtype": dtype}
    if name.endswith(".npy"):
        given = [k for k, v in raw_args.items() if v is not None] + (["offset"] if offset else []) + \
            (["endian"] if endian != "little" else [])
        if given:
            raise SceneError(f"{shown}: a .npy volume carries its own shape and dtype; remove {', '.join(given)}")
        if not path.is_file():
            raise SceneError(f"{shown}: volume file not found")
        try:
            a = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as e:
            raise SceneError(f"{shown}: not a readable .npy file ({e})") from None
        return _volume_array(a, shown)
    if dims is None or dtype is None:
        missing = [k for k, v in raw_args.items() if v is None]
        raise SceneError(f"{shown}: a raw volume needs {' and '.join(missing)} "
                         f"(dims [nx, ny, nz], dtype uint8, uint16 or float32)")
    d = np.asarray(dims).reshape(-1) if not isinstance(dims, str) else np.zeros(0)
    if d.size != 3 or not all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x >= 2 for x in dims):
        raise SceneError(f"{shown}: dims must be 3 integers [nx, ny, nz], each >= 2, got {dims!r}")
    if dtype not in DTYPES:
        raise SceneError(f"{shown}: dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
    if endian not in ("little", "big"):
        raise SceneError(f"{shown}: endian must be 'little' or 'big', got {endian!r}")
    if isinstance(offset, bool) or not isinstance(offset, (int, np.integer)) or offset < 0:
        raise SceneError(f"{shown}: offset must be a non-negative integer (header bytes to skip), got {offset!r}")
    data = read_bytes(path, "volume file", shown)
    if name.endswith(".gz"):
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError) as e:
            raise SceneError(f"{shown}: cannot gunzip the volume ({e})") from None
    nx, ny, nz = (int(x) for x in dims)
    dt = np.dtype(DTYPES[dtype]).newbyteorder("<" if endian == "little" else ">")
    need = nx * ny * nz * dt.itemsize
    have = len(data) - offset
    if have != need:
        raise SceneError(f"{shown}: size mismatch: dims {nx} x {ny} x {nz} of {dtype} need {need} bytes"
                         f"{f' after the {offset}-byte header' if offset else ''}, the file has "
                         f"{max(have, 0)}{' (after decompression)' if name.endswith('.gz') else ''}")
    a = np.frombuffer(data, dt, count=nx * ny * nz, offset=offset).reshape(nz, ny, nx)
    return _volume_array(a.astype(a.dtype.newbyteorder("=")), shown)


def bricks(values: np.ndarray, iso: np.float32, brick: int) -> np.ndarray:
    """(count, 6) cell ranges lo.xyz, hi.xyz of the bricks that can hold the
    surface, each shrunk to the box of its active cells (C order over bricks)."""
    v = values
    mn = np.minimum(v[:-1], v[1:])
    mx = np.maximum(v[:-1], v[1:])
    mn = np.minimum(mn[:, :-1], mn[:, 1:])
    mx = np.maximum(mx[:, :-1], mx[:, 1:])
    mn = np.minimum(mn[:, :, :-1], mn[:, :, 1:])
    mx = np.maximum(mx[:, :, :-1], mx[:, :, 1:])
    active = (mn <= iso) & (mx > iso)  # per cell (z, y, x): the class f > iso can change inside
    del mn, mx
    B = brick
    cz, cy, cx = active.shape
    nb = [-(-c // B) for c in (cz, cy, cx)]
    pad = np.zeros((nb[0] * B, nb[1] * B, nb[2] * B), bool)
    pad[:cz, :cy, :cx] = active
    a6 = pad.reshape(nb[0], B, nb[1], B, nb[2], B)
    ax = a6.any(axis=(1, 3))                     # (bz, by, bx, ix)
    ay = a6.any(axis=(1, 5)).transpose(0, 1, 3, 2)  # (bz, by, bx, iy)
    az = a6.any(axis=(3, 5)).transpose(0, 2, 3, 1)  # (bz, by, bx, iz)
    on = ax.any(axis=-1)
    out = np.zeros((int(on.sum()), 6), np.int64)
    bz, by, bx = np.nonzero(on)
    for col, (m, base) in enumerate(((ax, bx), (ay, by), (az, bz))):
        sel = m[bz, by, bx]
        lo = np.argmax(sel, axis=1)
        hi = B - np.argmax(sel[:, ::-1], axis=1)
        out[:, col] = base * B + lo
        out[:, 3 + col] = base * B + hi
    return out


@register
class IsosurfaceKernel(ShapeKernel):
    type_name = "isosurface"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "file": {
            "type": "string",
            "minLength": 1,
            "x-expected": "a path to a volume: .npy, or raw samples (x fastest) with dims and dtype; a name ending in .gz is gunzipped"},
        "iso": {"type": "number", "x-expected": "a number (the level, in the volume's own units)"},
        "dims": {
            "type": "array",
            "minItems": 3,
            "maxItems": 3,
            "items": {"type": "integer", "minimum": 2, "x-expected": "an integer >= 2"},
            "x-expected": "[nx, ny, nz]: 3 integers >= 2 (samples per axis, x fastest in the file)"},
        "dtype": {"enum": ["uint8", "uint16", "float32"], "x-expected": "uint8, uint16 or float32"},
        "offset": {"type": "integer", "minimum": 0, "x-expected": "a non-negative integer (header bytes to skip)"},
        "endian": {"enum": ["little", "big"], "x-expected": "little or big"},
        "spacing": {
            "type": "array",
            "minItems": 3,
            "maxItems": 3,
            "items": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"},
            "x-expected": "3 positive numbers (distance between samples along x, y, z)"},
        "origin": {"$ref": "#/$defs/vec3"},
        "brick": {
            "type": "integer",
            "minimum": 2,
            "maximum": 64,
            "x-expected": "an integer in 2..64 (cells per brick side)"}}, "required": ["file", "iso"]}
    area_sampling = False  # no exact area sampling of a level set
    fields = {"file": None, "iso": None, "dims": None, "dtype": None, "offset": 0, "endian": "little",
              "spacing": [1.0, 1.0, 1.0], "origin": [0.0, 0.0, 0.0], "brick": 8}

    def __init__(self, volume, iso: float, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), brick: int = 8,
                 flip_normals: bool = False, source: str = "isosurface"):
        super().__init__(flip_normals)
        a = _volume_array(volume, f"{source} volume")
        try:
            iso_f = float(iso)
        except (TypeError, ValueError):
            iso_f = float("nan")
        if isinstance(iso, bool) or not np.isfinite(iso_f):
            raise SceneError(f"{source}: iso must be a finite number, got {iso!r}")
        sp = vec3(spacing, f"{source} spacing")
        for x in sp:
            positive(x, f"{source} spacing")
        if isinstance(brick, bool) or not isinstance(brick, (int, np.integer)) or not 2 <= brick <= 64:
            raise SceneError(f"{source}: brick must be an integer in 2..64 (cells per brick side), got {brick!r}")
        self.volume = a
        self.dtype = str(a.dtype)
        self.value_range = (float(a.min()), float(a.max()))
        self.iso = iso_f
        self.spacing = sp
        self.origin = vec3(origin, f"{source} origin")
        self.brick = int(brick)
        self.source = source
        self.file = None  # (path, dims, dtype, offset, endian) when loaded from a file
        self._data = None
        self._count = None

    @classmethod
    def from_file(cls, file, iso, dims=None, dtype=None, offset=0, endian="little", **kw) -> "IsosurfaceKernel":
        k = cls(load_volume(file, dims, dtype, offset, endian), iso, source=str(file), **kw)
        k.file = (Path(file).resolve(), dims, dtype, offset, endian)
        return k

    @classmethod
    def from_spec(cls, spec: dict, where: str) -> "IsosurfaceKernel":
        unknown = set(spec) - set(cls.fields) - {"type", "flip_normals"}
        if unknown:
            raise SceneError(f"{where}: unknown field(s) {', '.join(sorted(unknown))} for an 'isosurface' kernel "
                             f"(expected: {', '.join(list(cls.fields) + ['flip_normals'])})")
        for f in ("file", "iso"):
            if f not in spec:
                raise SceneError(f"{where}: an 'isosurface' kernel needs '{f}'")
        try:
            return cls.from_file(spec["file"], spec["iso"], spec.get("dims"), spec.get("dtype"), spec.get("offset", 0),
                                 spec.get("endian", "little"), spacing=spec.get("spacing", (1.0, 1.0, 1.0)),
                                 origin=spec.get("origin", (0.0, 0.0, 0.0)), brick=spec.get("brick", 8),
                                 flip_normals=spec.get("flip_normals", False))
        except SceneError as e:
            raise SceneError(f"{where}: {e}") from None

    # ---- what the core reads
    @property
    def dims(self) -> tuple[int, int, int]:
        nz, ny, nx = self.volume.shape
        return nx, ny, nz

    def _build(self):
        """Brick headers (lo.xyz, hi.xyz, offset as hi16, lo16) and the bricks'
        sample blocks (shapes/isosurface.h)."""
        if self._data is None:
            v = np.ascontiguousarray(self.volume, np.float32)
            b = bricks(v, np.float32(self.iso), self.brick)
            if len(b) >= MAX_EXACT:
                raise SceneError(f"{self.source}: {len(b)} bricks are too many (at most 2^24); use a larger brick")
            sizes = np.prod(b[:, 3:] - b[:, :3] + 1, axis=1)
            offsets = HEADER * len(b) + np.cumsum(sizes) - sizes
            total = HEADER * len(b) + int(sizes.sum())
            if total >= 1 << 32:
                raise SceneError(f"{self.source}: the bricks need {total} floats, more than 2^32")
            out = np.empty(total, np.float32)
            head = np.concatenate([b, (offsets >> 16)[:, None], (offsets & 0xFFFF)[:, None]], axis=1)
            out[:HEADER * len(b)] = head.astype(np.float32).reshape(-1)
            for (lx, ly, lz, hx, hy, hz), off, n in zip(b, offsets, sizes):
                out[off:off + n] = v[lz:hz + 1, ly:hy + 1, lx:hx + 1].reshape(-1)
            self._count = len(b)
            self._data = out
        return self._data

    def brick_ranges(self) -> np.ndarray:
        """(count, 6) int cell ranges of the BVH primitives (lo.xyz, hi.xyz)."""
        d = self._build()
        return d[:HEADER * self._count].reshape(-1, HEADER)[:, :6].astype(np.int64)

    def object_matrix(self) -> np.ndarray:
        m = np.diag([*self.spacing, 1.0])
        m[:3, 3] = self.origin
        return m

    def params(self) -> np.ndarray:
        self._build()
        nx, ny, nz = self.dims
        return np.array([nx, ny, nz, self.iso, self._count, 0, 0, 0], np.float32)

    def data(self) -> np.ndarray:
        return self._build()

    # ---- scene format
    def spec(self) -> dict:
        if self.file is None:
            raise SceneError(f"{self.source}: an isosurface from an in-memory array is written with its volume "
                             f"(use spec_in(directory))")
        return self._spec_for(str(self.file[0]))

    def spec_in(self, out_dir: Path) -> dict:
        """The scene-format description for a scene written to out_dir: the
        volume file relative to it, or, for an in-memory volume, a .npy written there."""
        out_dir = Path(out_dir)
        if self.file is not None:
            return self._spec_for(Path(os.path.relpath(self.file[0], out_dir.resolve())).as_posix())
        a = np.ascontiguousarray(self.volume)
        h = hashlib.sha1(a.tobytes() + str((a.dtype, a.shape)).encode()).hexdigest()[:12]
        name = f"isosurface-{h}.npy"
        out_dir.mkdir(parents=True, exist_ok=True)
        np.save(out_dir / name, a)
        return self._spec_for(name, raw=False)

    def _spec_for(self, file: str, raw: bool | None = None) -> dict:
        d = {"type": "isosurface", "file": file, "iso": self.iso}
        if raw is None:
            raw = not file.lower().endswith(".npy")
        if raw and self.file is not None:
            _, dims, dtype, offset, endian = self.file
            d.update({"dims": [int(x) for x in dims], "dtype": dtype})
            if offset:
                d["offset"] = int(offset)
            if endian != "little":
                d["endian"] = endian
        d.update({"spacing": self.spacing.tolist(), "origin": self.origin.tolist(), "brick": self.brick})
        if self.flip_normals:
            d["flip_normals"] = True
        return d
