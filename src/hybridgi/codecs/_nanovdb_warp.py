"""NanoVDB (.nvdb) grids read through NVIDIA Warp on its CPU device (warp-lang, optional: imported
only when a .nvdb file is read; `volume_files.read_volume` turns a missing Warp into a clear error).

Warp decompresses the file, validates the tree and samples it (`wp.volume_lookup_f`, the NanoVDB
ReadAccessor); this module only launches one kernel that copies the active index box into a dense
array, and reads four GridData/TreeData fields Warp does not expose (grid class, value type, the
double-precision Map, the root's active index box) at their offsets in NanoVDB.h (GridData is 672
bytes: Map at 296 with mMatD at +88 and mVecD at +232, gridClass at 632, gridType at 636; TreeData
follows, mNodeOffset[3] at +24 is the root, whose first 24 bytes are its CoordBBox)."""
from __future__ import annotations

import numpy as np
import warp as wp
import warp.config

warp.config.log_level = wp.LOG_ERROR  # no banner on every process that reads a file

GRID_TYPES = {0: "Unknown", 1: "Float", 2: "Double", 3: "Int16", 4: "Int32", 5: "Int64", 6: "Vec3f",
              7: "Vec3d", 8: "Mask", 9: "Half", 10: "UInt32", 11: "Boolean", 12: "RGBA8", 13: "Fp4",
              14: "Fp8", 15: "Fp16", 16: "FpN", 17: "Vec4f", 18: "Vec4d", 19: "Index", 20: "OnIndex",
              21: "IndexMask", 22: "OnIndexMask", 23: "PointIndex", 24: "Vec3u8", 25: "Vec3u16", 26: "UInt8"}
GRID_CLASSES = {0: "Unknown", 1: "LevelSet", 2: "FogVolume", 3: "Staggered", 4: "PointIndex",
                5: "PointData", 6: "Topology", 7: "VoxelVolume", 8: "IndexGrid", 9: "TensorGrid"}
SUPPORTED = ("Float",)  # what wp.volume_lookup_f samples


@wp.kernel
def _dense_float(vol: wp.uint64, lo: wp.vec3i, out: wp.array3d(dtype=float)):
    k, j, i = wp.tid()
    out[k, j, i] = wp.volume_lookup_f(vol, i + lo[0], j + lo[1], k + lo[2])


def _info(v) -> dict:
    b = v.array().numpy()
    f8 = lambda o, n: np.frombuffer(b[o:o + 8 * n].tobytes(), "<f8")  # noqa: E731
    root = 672 + int(np.frombuffer(b[672 + 24:672 + 32].tobytes(), "<i8")[0])
    box = np.frombuffer(b[root:root + 24].tobytes(), "<i4").reshape(2, 3).astype(np.int64)
    m = np.eye(4)
    m[:3, :3] = f8(384, 9).reshape(3, 3)   # world = mMatD @ ijk + mVecD (Map::applyMap)
    m[:3, 3] = f8(528, 3)
    cls, typ = np.frombuffer(b[632:640].tobytes(), "<u4")
    return {"name": v.get_grid_info().name, "class": GRID_CLASSES.get(int(cls), f"class {int(cls)}"),
            "type": GRID_TYPES.get(int(typ), f"type {int(typ)}"), "index_to_world": m, "box": box}


def grids(data: bytes) -> list:
    """[(volume, info)] of every grid in the file's bytes (Warp's loader and validation)."""
    v = wp.Volume.load_from_nvdb(data, device="cpu")
    out = []
    while v is not None:
        out.append((v, _info(v)))
        v = v.load_next_grid()
    return out


def dense(v, box) -> np.ndarray:
    """(z, y, x) float32 values of a Float grid over the index box (inclusive)."""
    lo, hi = np.asarray(box[0]), np.asarray(box[1])
    out = wp.zeros(tuple(int(n) for n in (hi - lo + 1)[::-1]), dtype=float, device="cpu")
    wp.launch(_dense_float, dim=out.shape, inputs=[v.id, wp.vec3i(*(int(x) for x in lo)), out], device="cpu")
    return out.numpy()


@wp.kernel
def _store_float(vol: wp.uint64, lo: wp.vec3i, src: wp.array3d(dtype=float)):
    k, j, i = wp.tid()
    wp.volume_store_f(vol, i + lo[0], j + lo[1], k + lo[2], src[k, j, i])


def from_dense(values, lo=(0, 0, 0), index_to_world=None, bg_value=0.0):
    """A Float wp.Volume (CPU) holding (z, y, x) values at indices lo + (i, j, k), placed by a 4x4
    index_to_world (default identity); Warp activates every 8^3 leaf the box touches (the rest of
    those leaves reads bg_value). The inverse of `dense`, for writing .nvdb files (save_to_nvdb)."""
    a = np.ascontiguousarray(values, np.float32)
    m = np.eye(4) if index_to_world is None else np.asarray(index_to_world, np.float64)
    k, j, i = np.indices(a.shape).reshape(3, -1)
    pts = np.stack([i, j, k], axis=1).astype(np.int32) + np.asarray(lo, np.int32)
    v = wp.Volume.allocate_by_tiles(wp.array(pts, dtype=wp.vec3i, device="cpu"), bg_value=float(bg_value),
                                    transform=wp.mat33f(*m[:3, :3].reshape(9)), translation=wp.vec3f(*m[:3, 3]),
                                    device="cpu")
    wp.launch(_store_float, dim=a.shape, inputs=[v.id, wp.vec3i(*(int(x) for x in lo)),
                                                 wp.array(a, dtype=float, device="cpu")], device="cpu")
    return v
