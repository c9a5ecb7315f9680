"""A heterogeneous medium on a 3-D grid (media/heterogeneous.h): sigma_t(x) = scale * sigma_t *
density(x) (a one-channel grid) or per RGB channel (a three-channel grid), optional albedo and
emission grids (each at its own resolution, filling the density's box), placed by to_world (the grid
fills the unit cube; a volume file's own placement first: to_world @ the file's to_world), with a
majorant grid of bricks (majorant_res, x y z)."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ..values import rgb
from ._grids import default_majorant_res, grid, is_grid, majorant_grid
from .base import MediumType, albedo_rgb, optical, register


def _rgb_or_grid(v, what: str, check_rgb, dens_src=None):
    """(constant RGB, None) or ((1, 1, 1), grid (z, y, x, 3)) for a value that may be a grid. The grid
    keeps its own resolution and takes the density's placement; where both are files that place their
    grids (not .vol, whose box Mitsuba ignores here too), the placements must agree."""
    if is_grid(v):
        g, src = grid(v, what)
        if src is not None and dens_src is not None and "vol" not in (src.format, dens_src.format):
            ref = dens_src.to_world
            if not np.allclose(src.to_world, ref, rtol=1e-6, atol=1e-9 * max(1.0, np.abs(ref).max())):
                raise SceneError(f"{what}: {src.path}: the grid's placement (to_world {np.round(src.to_world, 6).tolist()}) "
                                 f"differs from the density's ({np.round(ref, 6).tolist()}); grids of one medium share "
                                 f"one placement")
        return (1.0, 1.0, 1.0), np.repeat(g, 3, axis=3) if g.shape[3] == 1 else g
    return check_rgb(v, what), None


@register
class Heterogeneous(MediumType):
    name = "heterogeneous"
    doc = "coefficients from 3-D grids (NumPy arrays or volume files: .vol, .nrrd, .nii, .nvdb, .vdb, .npy)"
    params = {"density": None, "sigma_t": 1.0, "albedo": None, "sigma_s": None, "scale": 1.0, "emission": 0.0,
              "to_world": None, "majorant_res": None}

    def check(self, what, p):
        if p["density"] is None:
            raise SceneError(f"{what}: density is required (a (z, y, x) or (z, y, x, 3) array or a volume file)")
        dens, dens_src = grid(p["density"], f"{what}: density")
        res_zyx = dens.shape[:3]
        albedo_grid = None
        if p.get("albedo") is not None and is_grid(p["albedo"]):
            albedo_c, albedo_grid = _rgb_or_grid(p["albedo"], f"{what}: albedo", albedo_rgb, dens_src)
            if albedo_grid.max() > 1.0:
                k = tuple(int(i) for i in np.argwhere(albedo_grid > 1.0)[0])
                raise SceneError(f"{what}: albedo grid values must be in [0, 1], got {albedo_grid[k]:g} at "
                                 f"(z, y, x, c) = {k}")
            p = dict(p, albedo=albedo_c)
        p = optical(p, what)
        p["emission"], emission_grid = _rgb_or_grid(p["emission"], f"{what}: emission", rgb, dens_src)
        m = np.eye(4) if p["to_world"] is None else np.asarray(p["to_world"], np.float64)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)) or np.any(m[3] != (0, 0, 0, 1)):
            raise SceneError(f"{what}: to_world must be a finite affine 4x4 matrix (last row 0 0 0 1)")
        if dens_src is not None:  # a file's grid: its own placement (a .vol file's box), then the user's
            m = m @ dens_src.to_world
        if abs(np.linalg.det(m[:3, :3])) < 1e-12 * max(1.0, np.abs(m[:3, :3]).max()) ** 3:
            raise SceneError(f"{what}: to_world must be invertible")
        res_xyz = res_zyx[::-1]
        mr = p["majorant_res"] if p["majorant_res"] is not None else default_majorant_res(res_xyz)
        mr = np.broadcast_to(np.asarray(mr), (3,)) if np.ndim(mr) <= 1 else np.asarray(mr)
        if mr.shape != (3,) or mr.dtype.kind not in "iu" or np.any(mr < 1):
            raise SceneError(f"{what}: majorant_res must be a positive integer or three (x, y, z), "
                             f"got {p['majorant_res']!r}")
        p.update(density=dens, albedo_grid=albedo_grid, emission_grid=emission_grid, to_world=m,
                 majorant_res=tuple(int(x) for x in mr))
        return p

    def fill(self, r, p, data):
        from ..registry import core_tables
        c = core_tables()["constants"]
        dens = p["density"]
        r["sigma_t"] = [p["scale"] * s for s in p["sigma_t"]]
        r["albedo"] = p["albedo"]
        r["emission"] = p["emission"]
        r["to_local"] = np.linalg.inv(p["to_world"])[:3].reshape(12)
        r["res"] = dens.shape[:3][::-1]
        r["channels"] = dens.shape[3]
        r["density_offset"] = data.add(dens)
        r["maj_res"] = p["majorant_res"]
        r["maj_offset"] = data.add(majorant_grid(dens, p["majorant_res"]))
        grids = 0
        if p["albedo_grid"] is not None:
            r["albedo_res"] = p["albedo_grid"].shape[:3][::-1]
            r["albedo_offset"] = data.add(p["albedo_grid"])
            grids |= c["MEDIUM_ALBEDO_GRID"]
        if p["emission_grid"] is not None:
            r["emission_res"] = p["emission_grid"].shape[:3][::-1]
            r["emission_offset"] = data.add(p["emission_grid"])
            grids |= c["MEDIUM_EMISSION_GRID"]
        r["grids"] = grids
