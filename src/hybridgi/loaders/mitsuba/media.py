"""Participating-media translators (docs/media.md): `<medium type="homogeneous">` (sigma_t, albedo,
scale; Mitsuba's defaults 1, 0.75, 1) with its nested `<phase type="isotropic|hg">` (hg: g, default
0.8 as Mitsuba's), each `fn(b, obj, u) -> Medium` / `-> Phase`. A shape's `interior` / `exterior`
and a sensor's nested medium are read by shapes.py and sensors.py through `Builder.medium`."""
from __future__ import annotations

import numpy as np

from ...codecs.mitsuba_vol import load_vol
from ...errors import SceneError
from ...math.transform import scale as scale_matrix, translate
from ...scene.media import Medium
from ...scene.phases import Phase
from .registry import UnsupportedError, translator


@translator("phase", "isotropic")
def isotropic(b, obj, u):
    return b.guard(obj, Phase, "isotropic")


@translator("phase", "hg")
def hg(b, obj, u):
    return b.guard(obj, Phase, "henyey_greenstein", g=u.float("g", 0.8))


@translator("medium", "homogeneous")
def homogeneous(b, obj, u):
    phases = u.objects("phase")
    if len(phases) > 1:
        raise SceneError(f"{phases[1].loc}: {obj.what()}: a medium takes one phase function")
    phase = b.cached(phases[0], b.translate) if phases else Phase("isotropic")  # Mitsuba's default
    sigma_t = u.color("sigma_t", (1.0, 1.0, 1.0))
    albedo = u.color("albedo", (0.75, 0.75, 0.75))
    scale = u.float("scale", 1.0)
    u.ignore("sample_emitters", "has_spectral_extinction")  # hybridgi always samples emitters
    return b.guard(obj, Medium, "homogeneous", phase=phase, name=obj.id or "", sigma_t=sigma_t, albedo=albedo,
                   scale=scale)


class _Volume:
    """A translated Mitsuba volume: a constant RGB, or a `.vol` grid (z, y, x, c) filling the unit cube
    under `to_world` (Mitsuba's gridvolume; with use_grid_bbox the file's box comes first)."""

    def __init__(self, value=None, grid=None, to_world=None, loc=""):
        self.value, self.grid, self.loc = value, grid, loc
        self.to_world = np.eye(4) if to_world is None else np.asarray(to_world, np.float64)


@translator("volume", "constvolume")
def constvolume(b, obj, u):
    return _Volume(value=u.color("value", (1.0, 1.0, 1.0)), loc=obj.x.loc)


@translator("volume", "gridvolume")
def gridvolume(b, obj, u):
    fn = u.string("filename", None)
    if fn is None:
        raise SceneError(f"{obj.x.loc}: {obj.what()}: 'filename' (a Mitsuba .vol file) is required "
                         f"(grids given as tensors exist only in Mitsuba's Python API)")
    if u.string("filter_type", "trilinear") != "trilinear":
        raise UnsupportedError(f"{obj.x.loc}: {obj.what()}: only filter_type 'trilinear' is supported")
    if u.string("wrap_mode", "clamp") != "clamp":
        raise UnsupportedError(f"{obj.x.loc}: {obj.what()}: only wrap_mode 'clamp' is supported")
    path = b.find_file(fn, obj.x)
    grid, box = load_vol(path, f"{obj.x.loc}: {obj.what()}: {fn}")
    m = u.transform("to_world")
    m = np.eye(4) if m is None else np.asarray(m, np.float64)
    if u.bool("use_grid_bbox", False):  # Mitsuba's default ignores the file's box: the unit cube
        m = m @ translate(box[0]) @ scale_matrix(box[1] - box[0])
    u.ignore("raw", "accel")  # raw: linear values (hybridgi never converts grids)
    return _Volume(grid=grid, to_world=m, loc=obj.x.loc)


def _volume(b, obj, u, name, default):
    """A heterogeneous medium's parameter: a nested/referenced <volume>, or a plain colour."""
    p = obj.props.get(name)
    if p is not None and p.kind in ("object", "ref"):
        t = b.resolve(p)
        if t.tag != "volume":
            raise SceneError(f"{p.x.loc}: {obj.what()}: '{name}' must be a <volume>, got {t.what()}")
        u.used.add(name)
        u.asked.append(name)
        return b.cached(t, b.translate)
    return _Volume(value=u.color(name, default), loc=obj.x.loc)


@translator("medium", "heterogeneous")
def heterogeneous(b, obj, u):
    """sigma_t and albedo as volumes (Mitsuba's defaults 1 and 0.75) times scale. A grid sigma_t is
    the density grid (sigma_t 1); a grid albedo must share its placement and resolution."""
    phases = u.objects("phase")
    if len(phases) > 1:
        raise SceneError(f"{phases[1].loc}: {obj.what()}: a medium takes one phase function")
    phase = b.cached(phases[0], b.translate) if phases else Phase("isotropic")
    sigma_t = _volume(b, obj, u, "sigma_t", (1.0, 1.0, 1.0))
    albedo = _volume(b, obj, u, "albedo", (0.75, 0.75, 0.75))
    scale = u.float("scale", 1.0)
    u.ignore("sample_emitters", "has_spectral_extinction")
    grids = [v for v in (sigma_t, albedo) if v.grid is not None]
    if not grids:  # constant coefficients: Mitsuba's heterogeneous medium is then a homogeneous one
        return b.guard(obj, Medium, "homogeneous", phase=phase, name=obj.id or "", sigma_t=sigma_t.value,
                       albedo=albedo.value, scale=scale)
    for v in grids[1:]:
        if not np.array_equal(v.to_world, grids[0].to_world):
            raise UnsupportedError(f"{v.loc}: {obj.what()}: the sigma_t and albedo grids must have the same "
                                   f"placement (hybridgi keeps one to_world per medium)")
    kw = dict(phase=phase, name=obj.id or "", scale=scale, to_world=grids[0].to_world)
    if sigma_t.grid is not None:  # the sigma_t grid is the density (sigma_t 1)
        kw.update(density=sigma_t.grid, sigma_t=(1.0, 1.0, 1.0))
    else:  # a constant sigma_t over the albedo grid: a density of ones there
        kw.update(density=np.ones(albedo.grid.shape[:3] + (1,), np.float32), sigma_t=sigma_t.value)
    kw["albedo"] = albedo.grid if albedo.grid is not None else albedo.value
    return b.guard(obj, Medium, "heterogeneous", **kw)
