"""PLY loading (ascii and binary) with plyfile.

Library: plyfile — small, maintained, numpy-native, reads every PLY encoding
and reports parse errors with the header line or the element row.

Mapping: element `vertex` with x y z (required), nx ny nz (optional, all three),
uv from u v, s t or texture_u texture_v (first complete pair wins); element
`face` with a list property `vertex_indices` or `vertex_index`; polygons are
fan-triangulated (v0 v1 v2, v0 v2 v3, ...) in file order. Without nx ny nz the
kernel's normals stay None here (the scene loader then computes smooth ones,
see MeshKernel.compute_vertex_normals).
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..scene.graph import MeshKernel

_UV_NAMES = (("u", "v"), ("s", "t"), ("texture_u", "texture_v"))


def load_ply(path) -> MeshKernel:
    import plyfile

    path = Path(path)
    if not path.is_file():
        raise SceneError(f"{path}: file not found")
    _check_counts(path)
    try:
        with warnings.catch_warnings():  # plyfile/numpy warn on empty ascii elements
            warnings.simplefilter("ignore")
            ply = plyfile.PlyData.read(str(path))
    except Exception as e:  # noqa: BLE001 - plyfile messages carry the line/row; keep them, drop the traceback
        raise SceneError(f"{path}: not a valid PLY file: {e}") from None

    names = [el.name for el in ply.elements]
    if "vertex" not in names:
        raise SceneError(f"{path}: no 'vertex' element (expected 'element vertex N' with x y z)")
    v = ply["vertex"].data
    props = v.dtype.names or ()
    if not all(c in props for c in "xyz"):
        raise SceneError(f"{path}: vertex element lacks x, y or z (has {', '.join(props)})")
    pos = np.stack([v[c] for c in "xyz"], axis=1).astype(np.float64)
    normals = np.stack([v[c] for c in ("nx", "ny", "nz")], axis=1) if all(
        c in props for c in ("nx", "ny", "nz")) else None
    uvs = next((np.stack([v[a], v[b]], axis=1) for a, b in _UV_NAMES if a in props and b in props), None)

    if "face" not in names:
        raise SceneError(f"{path}: no 'face' element (expected 'element face N' with a vertex_indices list)")
    f = ply["face"].data
    key = next((k for k in ("vertex_indices", "vertex_index") if k in (f.dtype.names or ())), None)
    if key is None:
        raise SceneError(f"{path}: face element has no 'vertex_indices' or 'vertex_index' list "
                         f"(has {', '.join(f.dtype.names or ())})")
    tris = _triangulate(path, f[key])
    return MeshKernel(pos, tris, normals=normals, uvs=uvs, source=str(path))


# bytes of each PLY scalar type (binary); names and their aliases from the PLY spec (Turk 1994)
_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
          "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def _check_counts(path: Path) -> None:
    """Refuse a header whose element counts cannot fit in the file before plyfile allocates its arrays
    (a header may claim 10^12 vertices: issue #20). Each row needs at least its scalars' bytes in binary
    files, or two characters per property (a digit and a separator) in ascii ones; a list property needs at
    least its count. Malformed headers are left to plyfile, whose messages name the line."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
        size = f.seek(0, 2)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return
    body = size - (head.find(b"\n", end) + 1 if head.find(b"\n", end) >= 0 else size)
    ascii_, elements = False, []
    for line in head[:end].decode("ascii", errors="replace").splitlines():
        t = line.split()
        if len(t) >= 2 and t[0] == "format":
            ascii_ = t[1] == "ascii"
        elif len(t) >= 3 and t[0] == "element" and t[2].isdigit():
            elements.append([t[1], int(t[2]), 0])
        elif len(t) >= 3 and t[0] == "property" and elements:
            typ = t[2] if t[1] == "list" else t[1]
            elements[-1][2] += 2 if ascii_ else _SIZES.get(typ, 1)
    need = 0
    for name, count, row in elements:
        need += count * max(row, 1)
        if need > body:
            raise SceneError(f"{path}: header claims {count} '{name}' rows, which need at least {count * max(row, 1)} "
                             f"bytes, but the file has {body} bytes after its header (truncated or a bad count?)")


def _triangulate(path, faces) -> np.ndarray:
    if len(faces) == 0:
        raise SceneError(f"{path}: mesh has no faces")
    if faces.dtype != object:  # fixed-length lists come back as a 2-D array
        faces = list(faces)
    lens = np.fromiter((len(p) for p in faces), np.int64, len(faces))
    bad = np.flatnonzero(lens < 3)
    if len(bad):
        raise SceneError(f"{path}: face {bad[0]} has {lens[bad[0]]} vertices; expected at least 3")
    flat = np.concatenate([np.asarray(p, np.int64) for p in faces])
    if np.all(lens == 3):
        return flat.reshape(-1, 3)
    # fan: for a face starting at s with n vertices, triangles (s, s+k, s+k+1), k = 1..n-2
    t = lens - 2
    start = np.repeat(np.cumsum(lens) - lens, t)
    k = np.arange(t.sum()) - np.repeat(np.cumsum(t) - t, t) + 1
    return np.stack([flat[start], flat[start + k], flat[start + k + 1]], axis=1)
