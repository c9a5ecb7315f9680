"""A direct-volume-rendering medium (media/dvr.h): a scalar grid (CT, MRI; an array (z, y, x) or a
volume file) classified by a transfer function (scene/transfer_functions.py): sigma_t = opacity,
albedo = colour, Le = colour * emission_scale. The grid is stored normalised to [0, 1] over the data's
range and the transfer function baked over that range into a table; majorant bricks hold the table's
max opacity over the scalar range each brick's voxels reach, so transparent space is skipped and a new
transfer function changes only the table and the majorants (`retabulate`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import SceneError
from ...math.transform import scale as scale_matrix, translate
from ..transfer_functions import TABLE_SIZE, TransferFunction, transfer_function
from ..values import rgb
from ._grids import MAJORANT_MARGIN, default_majorant_res, majorant_grid
from .base import MediumType, register


def read_scalar_volume(path, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(values (z, y, x) float32, to_world 4x4 of the grid's unit cube) of a one-channel volume file
    (codecs/volume_files.py: NRRD, NIfTI, NanoVDB, VDB, npy/npz, Mitsuba .vol)."""
    from ...codecs.volume_files import read_volume
    try:
        v = read_volume(path, channels=(1,))
    except SceneError as e:
        raise SceneError(f"{what}: {e}") from None
    return np.asarray(v.values, np.float32), np.asarray(v.to_world, np.float64)


def _range_max_table(op: np.ndarray) -> np.ndarray:
    """M[i, j] = max(op[i..j]) for i <= j (n x n; n = the table size)."""
    n = len(op)
    j = np.arange(n)
    a = np.where(j[None, :] >= j[:, None], op[None, :], -np.inf)
    return np.maximum.accumulate(a, axis=1)


@register
class Dvr(MediumType):
    name = "dvr"
    doc = "direct volume rendering: a scalar grid through a transfer function (colour, opacity)"
    params = {"scalars": None, "transfer_function": "grayscale", "emission_scale": 1.0, "range": None,
              "to_world": None, "majorant_res": None, "table_size": TABLE_SIZE}

    def check(self, what, p):
        v = p["scalars"]
        if v is None:
            raise SceneError(f"{what}: scalars is required (a (z, y, x) array or a volume file)")
        file_m = None
        if isinstance(v, (str, Path)):
            a, file_m = read_scalar_volume(v, f"{what}: scalars")
        else:
            try:
                a = np.asarray(v)
            except Exception:
                raise SceneError(f"{what}: scalars: expected a (z, y, x) array, got {type(v).__name__}") from None
            if a.dtype.kind not in "fiu":
                raise SceneError(f"{what}: scalars: expected an array of numbers, got dtype {a.dtype}")
        if a.ndim != 3 or min(a.shape) < 1:
            raise SceneError(f"{what}: scalars: expected a (z, y, x) array with every size >= 1, got shape {a.shape}")
        a = np.asarray(a, np.float64)
        bad = ~np.isfinite(a)
        if bad.any():
            k = tuple(int(i) for i in np.argwhere(bad)[0])
            raise SceneError(f"{what}: scalars: {int(bad.sum())} value(s) are NaN or infinite, the first at "
                             f"(z, y, x) = {k}")
        if p["range"] is None:
            lo, hi = float(a.min()), float(a.max())
        else:
            r = p["range"]
            if np.ndim(r) != 1 or len(r) != 2 or not all(np.isfinite(np.asarray(r, np.float64))):
                raise SceneError(f"{what}: range must be (min, max) data values, got {r!r}")
            lo, hi = float(r[0]), float(r[1])
        if not hi > lo:
            hi = lo + 1.0  # a constant grid: any range maps it to 0
        tf = transfer_function(p["transfer_function"], f"{what}: transfer_function")
        n = p["table_size"]
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= 4096:
            raise SceneError(f"{what}: table_size must be an integer in 2..4096, got {n!r}")
        es = rgb(p["emission_scale"], f"{what}: emission_scale")
        m = file_m if file_m is not None else np.eye(4)
        if p["to_world"] is not None:
            m = np.asarray(p["to_world"], np.float64)
            if m.shape != (4, 4) or not np.all(np.isfinite(m)) or np.any(m[3] != (0, 0, 0, 1)):
                raise SceneError(f"{what}: to_world must be a finite affine 4x4 matrix (last row 0 0 0 1)")
        if abs(np.linalg.det(m[:3, :3])) < 1e-12 * max(1.0, np.abs(m[:3, :3]).max()) ** 3:
            raise SceneError(f"{what}: to_world must be invertible")
        res_xyz = a.shape[::-1]
        mr = p["majorant_res"] if p["majorant_res"] is not None else default_majorant_res(res_xyz)
        mr = np.broadcast_to(np.asarray(mr), (3,)) if np.ndim(mr) <= 1 else np.asarray(mr)
        if mr.shape != (3,) or mr.dtype.kind not in "iu" or np.any(mr < 1):
            raise SceneError(f"{what}: majorant_res must be a positive integer or three (x, y, z), "
                             f"got {p['majorant_res']!r}")
        u = np.clip((a - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)
        mres = tuple(int(x) for x in mr)
        # per-brick scalar range (majorant_grid's neighbourhoods, widened outwards)
        umax = np.minimum(majorant_grid(u[..., None], mres)[..., 0], 1.0)
        umin = np.maximum(1.0 - majorant_grid(1.0 - u[..., None], mres)[..., 0], 0.0)
        return dict(scalars=u, lo=lo, hi=hi, transfer_function=tf, table_size=int(n), to_world=m,
                    majorant_res=mres, umin=umin, umax=umax, emission_scale=es, range=(lo, hi))

    @staticmethod
    def table_and_majorants(p: dict, tf: TransferFunction | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(table (n, 4) float32, majorants (mz, my, mx, 1) float32) for transfer function tf (default
        p's): the only arrays a transfer-function edit rewrites."""
        tf = p["transfer_function"] if tf is None else tf
        n = p["table_size"]
        table = tf.table(p["lo"], p["hi"], n)
        rmax = _range_max_table(table[:, 3].astype(np.float64))
        i0 = np.clip(np.floor(p["umin"].astype(np.float64) * (n - 1)).astype(np.int64) - 1, 0, n - 1)
        i1 = np.clip(np.ceil(p["umax"].astype(np.float64) * (n - 1)).astype(np.int64) + 1, 0, n - 1)
        maj = (rmax[i0, i1] * MAJORANT_MARGIN).astype(np.float32)[..., None]
        return table, maj

    def fill(self, r, p, data):
        table, maj = self.table_and_majorants(p)
        u = p["scalars"]
        r["to_local"] = np.linalg.inv(p["to_world"])[:3].reshape(12)
        r["emission_scale"] = p["emission_scale"]
        r["res"] = u.shape[::-1]
        r["scalar_offset"] = data.add(u)
        r["maj_res"] = p["majorant_res"]
        r["maj_offset"] = data.add(maj)
        r["table_size"] = p["table_size"]
        r["table_offset"] = data.add(table)

    def emissive(self, p):
        return any(x > 0 for x in p["emission_scale"]) and p["transfer_function"].points[:, 1:4].max() > 0


def unit_box_to_world(res_xyz, spacing=(1.0, 1.0, 1.0)) -> np.ndarray:
    """to_world of a grid of res_xyz voxels of the given spacing, centred at the origin, its longest
    side 1 (the box `hybridgi render volume.nrrd` frames)."""
    ext = np.asarray(res_xyz, np.float64) * np.asarray(spacing, np.float64)
    ext = ext / ext.max()
    return translate(-0.5 * ext) @ scale_matrix(ext)
