"""Emitter translators: `fn(b, obj, u)` -> an AreaEmitter for `area` (attached to the shape that holds
or references it) or a light Node for the others."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ...scene.graph import (AreaEmitter, ConstantLightKernel, DirectionalLightKernel, EnvmapKernel, Node,
                            PointLightKernel, SpotLightKernel, SunskyKernel, Texture)
from ...math.transform import translate as _translate
from .reader import coordinate_system
from .registry import UnsupportedError, translator

# Mitsuba's sunsky parameters that place the sun by location and time (not supported).
_SUNSKY_TIME = ("latitude", "longitude", "timezone", "year", "month", "day", "hour", "minute", "second")


def _node(b, obj, kernel, m) -> Node:
    return b.guard(obj, Node, b.unique(obj.id or obj.type), kernel, m)


@translator("emitter", "area")
def area(b, o, u):
    """The shape's AreaEmitter (front side, as Mitsuba's); a radiance <texture> (e.g. a bitmap) is
    looked up at the emitting point's uv."""
    tex = u.texture_of("radiance")
    rad = (1.0, 1.0, 1.0) if tex is not None else u.color("radiance", (1.0, 1.0, 1.0))
    u.done()
    return b.guard(o, AreaEmitter, radiance=rad, texture=tex)


@translator("emitter", "sunsky")
def sunsky(b, obj, u):
    """The Hosek-Wilkie sky and sun; complex_sun true -> the limb-darkened sun model."""
    m = u.transform("to_world")
    when = [n for n in _SUNSKY_TIME if n in obj.props]
    if "sun_direction" not in obj.props:
        raise UnsupportedError(f"{obj.loc}: {obj.what()}: the sun position from a location and time "
                               f"({', '.join(when) or 'Mitsuba defaults to Tokyo, 2010-07-10 15:00'}) "
                               f"is not supported: give 'sun_direction'")
    if when:
        raise SceneError(f"{obj.loc}: {obj.what()}: give either 'sun_direction' or the location and "
                         f"time ({', '.join(when)}), not both")
    args = dict(sun_direction=u.point("sun_direction"), turbidity=u.float("turbidity", 3.0),
                albedo=u.color("albedo", (0.3, 0.3, 0.3)), sun_scale=u.float("sun_scale", 1.0),
                sky_scale=u.float("sky_scale", 1.0), sun_aperture=u.float("sun_aperture", 0.5358),
                sun_model="limb_darkened" if u.bool("complex_sun", False) else "uniform")
    u.done()
    return _node(b, obj, b.guard(obj, SunskyKernel, **args), m)


@translator("emitter", "envmap")
def envmap(b, obj, u):
    """An environment image (bilinear lookup, Mitsuba's texel placement)."""
    m = u.transform("to_world")
    fn = u.string("filename", None)
    scale = u.float("scale", 1.0)
    u.done()
    if fn is None:
        raise SceneError(f"{obj.loc}: {obj.what()}: missing 'filename'")
    path = b.find_file(fn, obj.x)
    tex = b.guard(obj, Texture, file=path, filter="bilinear", wrap="repeat", name=path.name)
    return _node(b, obj, b.guard(obj, EnvmapKernel, tex, scale), m)


@translator("emitter", "constant")
def constant(b, obj, u):
    m = u.transform("to_world")
    rad = u.color("radiance", (1.0, 1.0, 1.0))
    u.done()
    return _node(b, obj, b.guard(obj, ConstantLightKernel, rad), m)


@translator("emitter", "directional")
def directional(b, obj, u):
    """`direction` becomes a frame whose +z is the direction (Mitsuba's coordinate_system)."""
    m = u.transform("to_world")
    irr = u.color("irradiance", (1.0, 1.0, 1.0))
    d = u.point("direction") if "direction" in obj.props else None
    u.done()
    if d is not None:
        if m is not None:
            raise SceneError(f"{obj.loc}: {obj.what()}: give either 'direction' or 'to_world', not both")
        z = np.asarray(d, float)
        if not np.linalg.norm(z) > 0:
            raise SceneError(f"{obj.loc}: {obj.what()}: direction must be non-zero")
        z = z / np.linalg.norm(z)
        x = coordinate_system(z)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2] = x, np.cross(z, x), z
    return _node(b, obj, b.guard(obj, DirectionalLightKernel, irr), m)


def _placed(obj, m, pos):
    """The light's transform from `position` or `to_world` (not both)."""
    if pos is not None and m is not None:
        raise SceneError(f"{obj.loc}: {obj.what()}: give either 'position' or 'to_world', not both")
    return _translate(pos) if pos is not None else m


@translator("emitter", "point")
def point(b, obj, u):
    m = u.transform("to_world")
    intensity = u.color("intensity", (1.0, 1.0, 1.0))
    pos = u.point("position")
    u.done()
    m = _placed(obj, m, pos)
    return _node(b, obj, b.guard(obj, PointLightKernel, intensity), m)


@translator("emitter", "spot")
def spot(b, obj, u):
    """Local +z is the axis; Mitsuba's falloff between beam_width and cutoff_angle."""
    m = u.transform("to_world")
    intensity = u.color("intensity", (1.0, 1.0, 1.0))
    pos = u.point("position")
    cutoff = u.float("cutoff_angle", 20.0)
    beam = u.float("beam_width", cutoff * 0.75)
    u.done()
    m = _placed(obj, m, pos)
    return _node(b, obj, b.guard(obj, SpotLightKernel, intensity, cutoff, beam), m)
