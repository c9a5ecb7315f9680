"""Volume files -> one dense grid and its placement, for heterogeneous media and DVR.

    vf = read_volume(path)                  # dispatch by extension, see READERS
    vf.values     float32 (z, y, x) or (z, y, x, c), x fastest (as codecs/mitsuba_vol.py)
    vf.to_world   (4, 4) float64: the grid's unit cube [0, 1]^3 -> world; voxel (k, j, i) has its centre
                  at ((i + 0.5) / nx, (j + 0.5) / ny, (k + 0.5) / nz) (cell-centred, media/heterogeneous.h)
    vf.name, vf.format, vf.dtype (the file's value type), vf.value_range (min, max of values),
    vf.grid_class ("fog volume", "level set", or None), vf.path

Readers (docs/media.md, "Volume files"), each a maintained library except where none exists:

| extension | library | geometry |
|---|---|---|
| .vol | none (Mitsuba-only format): codecs/mitsuba_vol.py | the file's bounding box |
| .nrrd, .nhdr | pynrrd | space origin + space directions (else spacings) |
| .nii, .nii.gz | nibabel | the image affine (sform, else qform, nibabel's rule) |
| .nvdb | NVIDIA Warp (warp-lang, optional), CPU device | the grid's Map and its active index box |
| .vdb | OpenVDB's Python module (Debian python3-openvdb, optional; in a subprocess) | Transform + active voxel box |
| .npy, .npz | NumPy | identity (.npz: optional `to_world` array) |
| .raw[.gz] or `shape=` | NumPy | spacing 1 |

Options: `channels` (allowed channel counts; default (1, 3)), `grid` (name in a multi-grid VDB
file), `level_set` (None: a LevelSet grid is refused; "density": converted, see below), and for raw
samples `shape` (nx, ny, nz), `dtype`, `offset`, `endian`.
Values must be finite (NaN or infinity is an error naming the voxel); signs are kept (CT data are
negative; a density medium checks >= 0 itself). Every problem is a SceneError naming the file.
A level set (narrow-band SDF phi, negative inside, world units) becomes density
clip(0.5 - phi / h, 0, 1), h = the voxel size: 1 inside, 0 outside, a linear ramp one voxel wide
across the surface.
"""
from __future__ import annotations

import functools
import gzip
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..math.transform import scale as scale_matrix, translate
from .files import read_bytes, reason

READERS = (".vol", ".nrrd", ".nhdr", ".nii", ".nii.gz", ".nvdb", ".vdb", ".npy", ".npz", ".raw", ".raw.gz")
RAW_DTYPES = ("uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64")
LEVEL_SET = (None, "density")
# the interpreter with Debian's python3-openvdb (this one, with NumPy 2, cannot import it)
OPENVDB_PYTHON = os.environ.get("HYBRIDGI_OPENVDB_PYTHON", "/usr/bin/python3")
# the OpenVDB reader's CPU-time budget: this much, plus 1 s per 16 MiB of file (a good file reads at about
# 170 MB/s of CPU, dense copy included: 68 MB in 0.4 s, so this is 25x that and more)
OPENVDB_CPU_BASE_S = 5.0  # a damaged file fails within 5-6 s, short of the 10 s that counts as a hang (issue #20)


def openvdb_cpu_seconds(size: int) -> int:
    """Whole seconds (RLIMIT_CPU's unit) for a file of `size` bytes."""
    return int(OPENVDB_CPU_BASE_S) + size // (16 << 20)


@dataclass(frozen=True)
class VolumeFile:
    values: np.ndarray
    to_world: np.ndarray
    name: str
    format: str
    dtype: str
    value_range: tuple
    path: str
    grid_class: str | None = None
    extra: dict = field(default_factory=dict)  # per format: space, background, ...


def suffix(path) -> str:
    n = Path(path).name.lower()
    for s in (".nii.gz", ".raw.gz"):
        if n.endswith(s):
            return s
    return Path(n).suffix


def unit_cube_to_world(index_to_world, lo, n) -> np.ndarray:
    """The unit cube onto world space for a grid whose voxel centres sit at integer indices lo..lo+n-1
    (x, y, z) under index_to_world: index = lo + u n - 0.5."""
    return (np.asarray(index_to_world, np.float64) @ translate(np.asarray(lo, np.float64) - 0.5)
            @ scale_matrix(np.asarray(n, np.float64)))


def read_volume(path, channels=(1, 3), *, grid: str | None = None, level_set: str | None = None,
                shape=None, dtype: str | None = None, offset: int = 0, endian: str = "little",
                display: str | None = None) -> VolumeFile:
    """Read a volume file (see the module docstring); `display` replaces the path in messages."""
    path = Path(path)
    shown = display if display is not None else str(path)
    ext = suffix(path)
    if level_set not in LEVEL_SET:
        raise SceneError(f"{shown}: level_set must be None (refuse level sets) or 'density', got {level_set!r}")
    if shape is not None or ext in (".raw", ".raw.gz"):
        return _finish(_raw(path, shown, shape, dtype, offset, endian), channels, shown)
    raw_opts = [k for k, v in (("dtype", dtype), ("offset", offset), ("endian", endian != "little")) if v]
    if raw_opts:
        raise SceneError(f"{shown}: {', '.join(raw_opts)} only apply to raw samples (give shape=(nx, ny, nz))")
    reader = _READERS.get(ext)
    if reader is None:
        raise SceneError(f"{shown}: unsupported volume file extension '{ext or path.name}' (expected one of "
                         f"{', '.join(READERS)}, or raw samples with shape=(nx, ny, nz) and dtype)")
    if not path.is_file():
        raise SceneError(f"{shown}: volume file not found")
    if grid is not None and ext not in (".vdb", ".nvdb"):
        raise SceneError(f"{shown}: grid={grid!r} names a grid of a multi-grid .vdb/.nvdb file; a {ext} file has one")
    kw = {"grid": grid, "level_set": level_set} if ext in (".vdb", ".nvdb") else {}
    return _finish(reader(path, shown, **kw), channels, shown)


def _finish(r: dict, channels, shown) -> VolumeFile:
    """Shape, channel and finiteness checks; float32 values (3-D for one channel)."""
    a = r.pop("values")
    if a.dtype.kind not in "fiu":
        raise SceneError(f"{shown}: expected numeric samples, got dtype {a.dtype}")
    if a.ndim not in (3, 4):
        raise SceneError(f"{shown}: expected a 3-D grid (z, y, x) or (z, y, x, channels), got {a.ndim}-D data of "
                         f"shape {a.shape}")
    c = 1 if a.ndim == 3 else a.shape[3]
    if c not in channels:
        raise SceneError(f"{shown}: {c} channel(s) per voxel (shape {a.shape}); expected {' or '.join(map(str, channels))}")
    if min(a.shape) < 1:
        raise SceneError(f"{shown}: empty grid of shape {a.shape}")
    if a.ndim == 4 and c == 1:
        a = a[..., 0]
    dtype = r.pop("dtype", str(a.dtype))
    v = np.ascontiguousarray(a, np.float32)
    if a.dtype.kind == "f" and a.dtype.itemsize > 4 and np.isfinite(a).all() and not np.isfinite(v).all():
        raise SceneError(f"{shown}: values beyond the float32 range (max |v| {np.abs(a).max():g})")
    bad = ~np.isfinite(v)
    if bad.any():
        k = tuple(int(i) for i in np.argwhere(bad)[0])
        raise SceneError(f"{shown}: {int(bad.sum())} value(s) are NaN or infinite, the first at "
                         f"({'z, y, x' if v.ndim == 3 else 'z, y, x, c'}) = {k}")
    m = np.asarray(r.pop("to_world"), np.float64)
    if m.shape != (4, 4) or not np.isfinite(m).all() or abs(np.linalg.det(m[:3, :3])) < 1e-300:
        raise SceneError(f"{shown}: the file's geometry gives a singular or non-finite placement {m.tolist()}")
    return VolumeFile(values=v, to_world=m, dtype=dtype, value_range=(float(v.min()), float(v.max())),
                      path=shown, extra=r.pop("extra", {}), **r)


# ---------------------------------------------------------------------------------------- readers
def _vol(path, shown):
    from .mitsuba_vol import load_vol
    a, box = load_vol(path, shown)
    lo, hi = box
    if not np.all(np.isfinite(box)) or np.any(hi <= lo):
        raise SceneError(f"{shown}: the bounding box {box.tolist()} is empty or not finite")
    return {"values": a, "to_world": translate(lo) @ scale_matrix(hi - lo), "name": path.stem, "format": "vol",
            "dtype": "float32"}


def _numpy(path, shown):
    try:
        f = np.load(path, allow_pickle=False)
    except Exception as e:  # noqa: BLE001 - NumPy's header parser also raises SyntaxError, TokenError, ...
        raise SceneError(f"{shown}: not a readable {path.suffix} file ({reason(e)})") from None
    m = np.eye(4)
    if isinstance(f, np.ndarray):
        a = f
    else:
        with f:
            keys = [k for k in f.files if k != "to_world"]
            key = "values" if "values" in keys else (keys[0] if len(keys) == 1 else None)
            if key is None:
                raise SceneError(f"{shown}: a .npz volume holds 'values' (or one array) and an optional 'to_world'; "
                                 f"found {f.files}")
            try:
                a = f[key]
                if not isinstance(a, np.ndarray):  # a zip member that is not a .npy file: NpzFile gives its bytes
                    raise SceneError(f"{shown}: member {key!r} is not a .npy array")
                if "to_world" in f.files:
                    m = np.asarray(f["to_world"], np.float64)
            except SceneError:
                raise
            except Exception as e:  # noqa: BLE001 - zip members cut short, bad headers (SyntaxError, ...)
                raise SceneError(f"{shown}: cannot read array {key!r} ({reason(e)})") from None
        if m.shape != (4, 4):
            raise SceneError(f"{shown}: 'to_world' must be a 4x4 matrix, got shape {m.shape}")
    return {"values": a, "to_world": m, "name": path.stem, "format": path.suffix[1:]}


def _raw(path, shown, shape, dtype, offset, endian):
    if shape is None or dtype is None:
        missing = [k for k, v in (("shape", shape), ("dtype", dtype)) if v is None]
        raise SceneError(f"{shown}: raw samples need {' and '.join(missing)} (shape (nx, ny, nz), dtype one of "
                         f"{', '.join(RAW_DTYPES)})")
    s = list(shape) if isinstance(shape, (list, tuple)) else []
    if len(s) != 3 or not all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x >= 1 for x in s):
        raise SceneError(f"{shown}: shape must be three positive integers (nx, ny, nz), got {shape!r}")
    if dtype not in RAW_DTYPES:
        raise SceneError(f"{shown}: dtype must be one of {', '.join(RAW_DTYPES)}, got {dtype!r}")
    if endian not in ("little", "big"):
        raise SceneError(f"{shown}: endian must be 'little' or 'big', got {endian!r}")
    if isinstance(offset, bool) or not isinstance(offset, (int, np.integer)) or offset < 0:
        raise SceneError(f"{shown}: offset must be a non-negative integer (header bytes to skip), got {offset!r}")
    data = read_bytes(path, "volume file", shown)
    if path.name.lower().endswith(".gz"):
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError) as e:
            raise SceneError(f"{shown}: cannot gunzip the samples ({e})") from None
    nx, ny, nz = (int(x) for x in s)
    dt = np.dtype(dtype).newbyteorder("<" if endian == "little" else ">")
    need = nx * ny * nz * dt.itemsize
    if len(data) - offset != need:
        raise SceneError(f"{shown}: size mismatch: {nx} x {ny} x {nz} {dtype} samples need {need} bytes"
                         f"{f' after {offset} header bytes' if offset else ''}, the file has {max(len(data) - offset, 0)}"
                         f"{' (truncated?)' if len(data) - offset < need else ''}")
    a = np.frombuffer(data, dt, nx * ny * nz, offset).reshape(nz, ny, nx)
    return {"values": a.astype(a.dtype.newbyteorder("=")), "to_world": unit_cube_to_world(np.eye(4), 0, (nx, ny, nz)),
            "name": path.name, "format": "raw", "dtype": dtype}


def _nrrd(path, shown):
    try:
        import nrrd
    except ImportError:
        raise SceneError(f"{shown}: reading NRRD needs pynrrd (pip install pynrrd)") from None
    try:
        a, h = nrrd.read(str(path), index_order="C")  # C order: the file's fastest axis last
    except Exception as e:  # pynrrd raises NRRDError, ValueError, OSError, zlib errors on bad files
        raise SceneError(f"{shown}: cannot read NRRD ({reason(e)})") from None
    dims = int(h.get("dimension", a.ndim))
    dirs = h.get("space directions")
    kinds = [str(k).lower() for k in h.get("kinds", [])]
    # the header's per-axis fields must have one entry per axis (pynrrd parses them but does not check that)
    if dims != a.ndim:
        raise SceneError(f"{shown}: dimension {dims} does not match the data's {a.ndim} axes")
    try:
        dirs = None if dirs is None else np.asarray(dirs, np.float64)
        origin = np.asarray(h.get("space origin", np.zeros(3)), np.float64)
        spacings = np.asarray(h.get("spacings", [1.0] * dims), np.float64)
    except (TypeError, ValueError) as e:
        raise SceneError(f"{shown}: bad NRRD header field ({reason(e)})") from None
    for name, v, shape in (("space directions", dirs, (dims, None)), ("space origin", origin, (3,)),
                           ("spacings", spacings, (dims,)), ("kinds", np.array(kinds) if kinds else None, (dims,))):
        if v is not None and (v.ndim != len(shape) or any(w is not None and v.shape[i] != w for i, w in enumerate(shape))):
            raise SceneError(f"{shown}: NRRD field '{name}' has shape {v.shape}; expected "
                             f"{' x '.join(str(w if w is not None else 'n') for w in shape)} (dimension {dims})")
    if not np.all(np.isfinite(origin)):
        raise SceneError(f"{shown}: NRRD field 'space origin' is not finite: {origin.tolist()}")
    # spatial axes, in file order (x fastest): those with a space direction, else by kind, else all
    if dirs is not None:
        spatial = [i for i in range(dims) if np.all(np.isfinite(dirs[i]))]
    elif kinds:
        spatial = [i for i, k in enumerate(kinds) if k in ("domain", "space")]
    else:
        spatial = list(range(dims))
    if len(spatial) != 3 or dims - len(spatial) > 1:
        raise SceneError(f"{shown}: expected 3 spatial axes (and at most one channel axis), got {dims}-D data with "
                         f"sizes {list(h.get('sizes', a.shape[::-1]))} and {len(spatial)} spatial ax(es)")
    file_axes = [dims - 1 - i for i in range(dims)]  # C-order axis of each file axis
    other = [i for i in range(dims) if i not in spatial]
    a = np.moveaxis(a, [file_axes[i] for i in spatial[::-1]] + [file_axes[i] for i in other],
                    list(range(dims)))  # (z, y, x[, c])
    m = np.eye(4)
    if dirs is not None:
        d = dirs[spatial]
        if d.shape[1] != 3:
            raise SceneError(f"{shown}: space directions have {d.shape[1]} components; expected 3 (a 3-D space)")
        m[:3, :3] = d.T  # column a: the world step of file axis a
        m[:3, 3] = origin
    else:
        sp = spacings[spatial]
        m[:3, :3] = np.diag(np.where(np.isfinite(sp), sp, 1.0))
    n = a.shape[:3][::-1]
    return {"values": a, "to_world": unit_cube_to_world(m, 0, n), "name": path.name, "format": "nrrd",
            "dtype": str(h.get("type", a.dtype)), "extra": {"space": h.get("space")}}


def _nifti(path, shown):
    try:
        import nibabel
    except ImportError:
        raise SceneError(f"{shown}: reading NIfTI needs nibabel (pip install nibabel)") from None
    try:
        img = nibabel.load(str(path))
        a = np.asanyarray(img.dataobj)  # scl_slope/scl_inter applied by nibabel
        dtype = str(img.get_data_dtype())
        aff = np.asarray(img.affine, np.float64)
    except Exception as e:  # ImageFileError, EOFError ("expected N bytes"), OSError, gzip errors
        raise SceneError(f"{shown}: cannot read NIfTI ({reason(e)})") from None
    if a.ndim == 5 and a.shape[3] == 1:  # (i, j, k, 1, c): NIfTI's vector-valued voxels
        a = a[:, :, :, 0]
    if a.ndim not in (3, 4):
        raise SceneError(f"{shown}: expected a 3-D NIfTI image (or 4-D with the 4th axis as channels), got shape "
                         f"{a.shape}")
    a = np.moveaxis(a, (0, 1, 2), (2, 1, 0))  # (i, j, k[, c]) -> (k, j, i[, c])
    return {"values": a, "to_world": unit_cube_to_world(aff, 0, a.shape[:3][::-1]), "name": path.name,
            "format": "nifti", "dtype": dtype,
            "extra": {"qform_code": int(img.header["qform_code"]), "sform_code": int(img.header["sform_code"])}}


def _pick(shown, listed, grid, what):
    names = [g["name"] for g in listed]
    desc = ", ".join(f"'{g['name']}' ({g['type']}, {g['class']})" for g in listed)
    if grid is None:
        if len(listed) == 1:
            return 0
        if "density" in names:
            return names.index("density")
        raise SceneError(f"{shown}: the {what} file holds {len(listed)} grids ({desc}); choose one with grid=NAME")
    if grid not in names:
        raise SceneError(f"{shown}: no grid named '{grid}' in the {what} file (it holds {desc})")
    return names.index(grid)


def _level_set(shown, name, cls, values, index_to_world, level_set):
    """Fog volumes as they are; a level set refused or converted (module docstring)."""
    if cls.replace(" ", "").lower() != "levelset":
        return values
    if level_set is None:
        raise SceneError(f"{shown}: grid '{name}' is a level set (narrow-band SDF), not a density; pass "
                         f"level_set='density' to convert it (1 inside, 0 outside, a one-voxel ramp)")
    h = float(np.mean(np.linalg.norm(np.asarray(index_to_world)[:3, :3], axis=0)))
    return np.clip(0.5 - values.astype(np.float64) / h, 0.0, 1.0).astype(np.float32)


def _nvdb(path, shown, grid, level_set):
    try:
        from . import _nanovdb_warp as nw
    except ImportError as e:
        raise SceneError(f"{shown}: reading NanoVDB .nvdb files needs NVIDIA Warp (pip install warp-lang, or "
                         f"pip install 'hybridgi[nanovdb]'; {e})") from None
    data = read_bytes(path, "volume file", shown)
    try:
        found = nw.grids(data)
    except Exception as e:  # Warp raises RuntimeError, struct.error, zlib.error on bad or cut files
        raise SceneError(f"{shown}: not a readable NanoVDB file ({type(e).__name__}: {e}; truncated?)") from None
    listed = [{"name": i["name"], "type": i["type"], "class": i["class"]} for _, i in found]
    v, info = found[_pick(shown, listed, grid, "NanoVDB")]
    if info["type"] not in nw.SUPPORTED or info["class"] in ("PointIndex", "PointData", "Topology", "IndexGrid"):
        raise SceneError(f"{shown}: grid '{info['name']}' has type {info['type']} (class {info['class']}); supported: "
                         f"{', '.join(nw.SUPPORTED)} grids of class FogVolume or LevelSet")
    box = info["box"]
    if np.any(box[1] < box[0]):
        raise SceneError(f"{shown}: grid '{info['name']}' has no active voxels")
    values = _level_set(shown, info["name"], info["class"], nw.dense(v, box), info["index_to_world"], level_set)
    return {"values": values, "to_world": unit_cube_to_world(info["index_to_world"], box[0], box[1] - box[0] + 1),
            "name": info["name"], "format": "nvdb", "dtype": info["type"].lower(), "grid_class": info["class"],
            "extra": {"index_box": box.tolist()}}


def _vdb(path, shown, grid, level_set):
    return _vdb_checked(_vdb_subprocess(path, shown, grid), shown, level_set)


def _vdb_checked(r: dict, shown, level_set) -> dict:
    """What the reader (`_openvdb_read.read`) returned -> the fields of a VolumeFile, or a SceneError."""
    err = r.get("error")
    listed = r.get("grids", [])
    if err == "read":
        raise SceneError(f"{shown}: not a readable OpenVDB file ({r['message']}; truncated?)")
    if err in ("choose", "missing"):
        _pick(shown, listed, r.get("wanted"), "OpenVDB")
    c = r.get("chosen", {})
    if err == "type" or c.get("class") in ("point index", "point data"):
        raise SceneError(f"{shown}: grid '{c['name']}' has value type {c['type']} (class {c['class']}); supported: "
                         f"float or double grids of class fog volume or level set")
    if err == "transform":
        raise SceneError(f"{shown}: grid '{c['name']}' has a {r['transform']} transform; only linear (affine) "
                         f"transforms place a grid")
    if err == "empty":
        raise SceneError(f"{shown}: grid '{c['name']}' has no active voxels")
    box, m = np.asarray(r["box"]), np.asarray(r["index_to_world"])
    values = np.ascontiguousarray(np.transpose(r["values"], (2, 1, 0)))  # (x, y, z) -> (z, y, x)
    values = _level_set(shown, c["name"], r["vclass"], values, m, level_set)
    return {"values": values, "to_world": unit_cube_to_world(m, box[0], box[1] - box[0] + 1), "name": c["name"],
            "format": "vdb", "dtype": c["type"], "grid_class": r["vclass"],
            "extra": {"index_box": box.tolist(), "background": r["background"]}}


def openvdb_available() -> bool:
    """Whether .vdb files can be read here (through OPENVDB_PYTHON)."""
    return _openvdb_interpreter() is not None


@functools.lru_cache(maxsize=None)
def _openvdb_interpreter():
    exe = shutil.which(OPENVDB_PYTHON) or (OPENVDB_PYTHON if os.path.isfile(OPENVDB_PYTHON) else None)
    if exe is None:
        return None
    ok = subprocess.run([exe, "-c", "import numpy\ntry:\n import pyopenvdb\nexcept ImportError:\n import openvdb"],
                        capture_output=True)
    return exe if ok.returncode == 0 else None


def _vdb_subprocess(path, shown, grid):
    """The reader in a process of its own, always (also where this interpreter could import OpenVDB): under its
    address-space cap a damaged file that makes OpenVDB 10 allocate what its garbage sizes say is a quick
    MemoryError instead of gigabytes for minutes (fuzzing found a 5.5 KB file that grew an in-process reader past
    8 GB in 10 minutes; docs/reliability.md), and a crash of the C++ library ends only that process."""
    exe = _openvdb_interpreter()
    if exe is None:
        raise SceneError(f"{shown}: reading OpenVDB .vdb files needs OpenVDB's Python module: on Debian 12 "
                         f"'apt install python3-openvdb' (used through {OPENVDB_PYTHON}, or set "
                         f"HYBRIDGI_OPENVDB_PYTHON to an interpreter that imports pyopenvdb)")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "grid.npz"
        cpu = openvdb_cpu_seconds(path.stat().st_size)
        p = subprocess.run([exe, str(Path(__file__).with_name("_openvdb_read.py")), str(path), str(out)]
                           + ([grid] if grid is not None else []), capture_output=True, text=True,
                           env=dict(os.environ, HYBRIDGI_OPENVDB_CPU_S=str(cpu)))
        return _vdb_output(out, p.returncode, p.stderr, shown, exe, cpu)


def _tail(text: str, n: int) -> str:
    """The end of the reader's stderr on one line, without the colour codes of OpenVDB's log lines."""
    return " ".join(re.sub(r"\x1b\[[0-9;]*m", "", text).split())[-n:]


def _vdb_output(out: Path, returncode: int, stderr: str, shown, exe, cpu) -> dict:
    """The reader's dict, from what `_openvdb_read.save` wrote to `out` and how its process ended (`cpu`: its
    CPU-time budget). OpenVDB 10 as Debian builds it keeps its assertions: some damaged files abort it
    (SIGABRT) inside the library."""
    if returncode in (-signal.SIGXCPU, -signal.SIGKILL):
        raise SceneError(f"{shown}: not a readable OpenVDB file (OpenVDB's reader, {exe}, used up its {cpu:g} s "
                         f"of CPU time for a file of this size; a damaged file can keep OpenVDB busy for minutes)")
    if returncode < 0:
        try:
            sig = signal.Signals(-returncode).name
        except ValueError:
            sig = str(-returncode)
        said = f": {_tail(stderr, 300)}" if stderr.strip() else ""
        raise SceneError(f"{shown}: not a readable OpenVDB file (OpenVDB's reader, {exe}, was killed by signal "
                         f"{sig}{said})")
    err = Path(str(out) + ".error")
    if returncode != 0 or not (out.is_file() or err.is_file()):
        raise SceneError(f"{shown}: the OpenVDB reader ({exe}) failed: {_tail(stderr, 400)}")
    if err.is_file():
        return {"error": "read", "message": err.read_text(errors="replace")[:400]}
    with np.load(out, allow_pickle=False) as f:
        r = json.loads(str(f["meta"]))
        r.update({k: f[k] for k in f.files if k != "meta"})
    return r


_READERS = {".vol": _vol, ".nrrd": _nrrd, ".nhdr": _nrrd, ".nii": _nifti, ".nii.gz": _nifti, ".nvdb": _nvdb,
            ".vdb": _vdb, ".npy": _numpy, ".npz": _numpy}
