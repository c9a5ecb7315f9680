"""Sensor, film, reconstruction filter and sampler translators.

- sensor: `fn(b, obj, u) -> Camera`; its film and sampler are translated on the way and set
  `b.film_filter` and `b.sampler_type`.
- film: `fn(b, obj, u) -> (width, height)`.
- rfilter: `fn(b, obj, u) -> (filter, radius, stddev)` for the Camera.
- sampler: `fn(b, obj, u) -> Integrator.sampler`; the sample count comes from render(spp=...).

Mitsuba's rules: `fov_axis` defaults to "x"; without `fov`, the `focal_length` (default 50mm, 36x24
mm film) gives a diagonal field of view; the default film is 768x576 with a gaussian filter.
"""
from __future__ import annotations

import math

import numpy as np

from ...errors import SceneError
from ...scene.graph import Camera
from .builder import DEFAULT_FILM
from .registry import UnsupportedError, translator

_DEFAULT_FILTER = ("gaussian", None, 0.5)  # Mitsuba's default rfilter


@translator("sensor", "perspective")
def perspective(b, obj, u):
    """A pinhole camera; near_clip, far_clip, focus_distance and the shutter are read and ignored."""
    fov = u.float("fov", None)
    fl = obj.props.get("focal_length")
    u.asked.append("focal_length")
    axis = u.string("fov_axis", "x").strip().lower()
    if fl is not None:
        u.used.add("focal_length")
        if fov is not None:
            raise SceneError(f"{fl.x.loc}: {obj.what()}: give either 'fov' or 'focal_length', not both")
    if fov is None:
        s = "50mm" if fl is None else str(fl.value)
        try:
            f = float(s.strip().lower().removesuffix("mm"))
        except ValueError:
            raise SceneError(f"{fl.x.loc}: {obj.what()}: focal_length must be like \"50mm\", got {s!r}") from None
        if not f > 0:
            raise SceneError(f"{fl.x.loc}: {obj.what()}: focal_length must be positive, got {s!r}")
        fov, axis = math.degrees(2 * math.atan(math.hypot(36, 24) / (2 * f))), "diagonal"
    m = u.transform("to_world")
    m = np.eye(4) if m is None else m
    cols = np.linalg.norm(m[:3, :3], axis=0)
    if np.any(np.abs(cols - 1) > 1e-3) or abs(abs(np.linalg.det(m[:3, :3])) - 1) > 1e-3:
        raise SceneError(f"{obj.loc}: {obj.what()}: to_world must not scale (Mitsuba rejects scale factors "
                         f"in a camera transform)")
    u.ignore("near_clip", "far_clip", "focus_distance", "shutter_open", "shutter_close")
    for k in ("principal_point_offset_x", "principal_point_offset_y"):
        if u.float(k, 0.0) != 0.0:
            b.soft(UnsupportedError(f"{obj.props[k].x.loc}: {obj.what()}: {k} other than 0 is not "
                                    f"supported"), "ignored")
    width, height = DEFAULT_FILM
    b.film_filter = _DEFAULT_FILTER
    films = u.objects("film")
    if films:
        try:
            width, height = b.translate(films[0])
        except UnsupportedError as e:
            b.soft(e, f"using a {width}x{height} RGB film")
    else:
        b.warn(f"{obj.loc}: {obj.what()} has no film; using Mitsuba's default {width}x{height} "
               f"with its default gaussian filter")
    for s in u.objects("sampler")[:1]:
        b.sampler_type = b.translate(s)
    media = u.objects("medium")  # the medium the camera sits in
    medium = b.medium(media[0]) if media else None
    u.done()
    ft, fr, fs = b.film_filter
    return b.guard(obj, Camera, to_world=m, fov=fov, fov_axis=axis, width=width, height=height,
                   filter=ft, filter_radius=fr, filter_stddev=fs, medium=medium)


@translator("film", "hdrfilm")
def hdrfilm(b, obj, u):
    """The image size and the rfilter; pixel and file formats are ignored (hybridgi's film is RGB)."""
    w, h = u.int("width", DEFAULT_FILM[0]), u.int("height", DEFAULT_FILM[1])
    crop = (u.int("crop_offset_x", 0), u.int("crop_offset_y", 0), u.int("crop_width", w), u.int("crop_height", h))
    if crop != (0, 0, w, h):
        b.soft(UnsupportedError(f"{obj.loc}: {obj.what()}: a crop window is not supported"),
               "rendering the whole film")
    u.ignore("pixel_format", "component_format", "file_format", "banner", "compensate", "sample_border")
    filters = u.objects("rfilter")
    b.film_filter = _DEFAULT_FILTER
    for f in filters[:1]:
        b.film_filter = b.translate(f)
    return w, h


# ---- reconstruction filters (drawn by filter importance sampling, and splatted by it in bdpt)
@translator("rfilter", "box")
def box(b, f, u):
    radius = u.float("radius", 0.5)
    if radius != 0.5:
        b.warn(f"{f.loc}: {f.what()}: hybridgi's box filter has radius 0.5 (each pixel averages its "
               f"own samples), not {radius:g}")
    return ("box", None, 0.5)


@translator("rfilter", "tent")
def tent(b, f, u):
    return ("tent", u.float("radius", 1.0), 0.5)


@translator("rfilter", "gaussian")
def gaussian(b, f, u):
    sd = u.float("stddev", 0.5)
    return ("gaussian", 4.0 * sd, sd)


@translator("rfilter", "mitchell", "catmullrom", "lanczos")
def negative_lobes(b, f, u):
    u.ignore(*f.props)
    b.warn(f"{f.loc}: {f.what()}: hybridgi has box, tent and gaussian reconstruction filters "
           f"(filters with negative lobes cannot be importance sampled); using gaussian")
    return _DEFAULT_FILTER


# ---- samplers: Mitsuba's stratified / low-discrepancy samplers -> hybridgi's Owen-scrambled Sobol
# sampler (the same expected image; only the noise differs)
@translator("sampler", "independent")
def independent(b, s, u):
    u.int("sample_count", 4)  # checked, not used: the spp is render()'s
    u.ignore(*s.props)
    return "independent"


@translator("sampler", "stratified", "multijitter", "orthogonal", "ldsampler")
def stratified(b, s, u):
    u.int("sample_count", 4)  # checked, not used: the spp is render()'s; the rest changes only the noise
    u.ignore(*s.props)
    return "sobol"
