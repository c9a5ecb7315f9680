"""Texture translators: `fn(b, obj, u) -> Texture` (Builder.texture caches one per object)."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ...scene.graph import Texture
from .registry import UnsupportedError, translator


def uv_matrix(m4):
    """Mitsuba's to_uv (a 4x4 applied to (u, v, 0, 1)) as a 2x3 uv transform; None for none."""
    return None if m4 is None else np.asarray(m4, np.float64)[:2][:, [0, 1, 3]]


def checked_uv(o, m):
    """A to_uv transform must map (u, v, 0, 1) affinely in the uv plane (Mitsuba uses its x, y rows and
    the x, y, translation columns)."""
    if m is not None and not (np.allclose(m[3], [0, 0, 0, 1]) and np.all(np.isfinite(m))):
        raise SceneError(f"{o.loc}: {o.what()}: to_uv must be affine")
    return m


def luminance_texture(t: Texture, what: str) -> Texture:
    """A one-channel copy of t holding its luminance (Mitsuba's eval_1 of an RGB texture: Rec. 709 weights).
    Mitsuba 3.9.1's checkerboard eval_1 (used for a mask's opacity and a bump map's height) returns
    color1 where its eval returns color0 and vice versa; the same swap here keeps renders of one file equal."""
    rgb = t.texels[..., :3] * np.asarray(t.scale, np.float32)
    if getattr(t, "checkerboard_colors", None) is not None:
        rgb = rgb[::-1]  # rows swapped: [[c1, c0], [c0, c1]]
    lum = rgb @ np.array([0.212671, 0.715160, 0.072169], np.float32)
    return Texture(lum[..., None], filter=t.filter, wrap=t.wrap, name=f"{t.name} {what}", uv_transform=t.uv_transform)


@translator("texture", "checkerboard")
def checkerboard(b, o, u):
    """Exactly Mitsuba's pattern as a 2x2 texel texture (nearest, repeat) with the uv transform."""
    for k in ("color0", "color1"):
        p = o.props.get(k)
        if p is not None and p.kind in ("object", "ref"):
            raise UnsupportedError(f"{p.x.loc}: {o.what()}: {k} from a texture is not supported "
                                   f"(give an <rgb> or <float>)")
    c0, c1 = u.color("color0", (0.4, 0.4, 0.4)), u.color("color1", (0.2, 0.2, 0.2))
    m = uv_matrix(checked_uv(o, u.transform("to_uv")))
    u.done()
    return b.guard(o, Texture.checkerboard, c0, c1, uv_transform=m, name=o.id or "checkerboard")


@translator("texture", "bitmap")
def bitmap(b, o, u):
    """An image file (8-bit files decoded from sRGB unless `raw`)."""
    fn = u.string("filename", None)
    if fn is None:
        raise SceneError(f"{o.loc}: {o.what()}: missing 'filename'")
    filt = u.string("filter_type", "bilinear")
    wrap = u.string("wrap_mode", "repeat")
    raw = u.bool("raw", False)
    m = u.transform("to_uv")
    u.done()
    if filt not in ("bilinear", "nearest"):
        raise SceneError(f"{o.loc}: {o.what()}: filter_type must be 'bilinear' or 'nearest', got '{filt}'")
    if wrap not in ("repeat", "clamp"):
        raise UnsupportedError(f"{o.loc}: {o.what()}: wrap_mode '{wrap}' is not supported "
                               f"(hybridgi has repeat and clamp)")
    path = b.find_file(fn, o.x)
    return b.guard(o, Texture, file=path, filter=filt, wrap=wrap, srgb=not raw, name=path.name,
                   uv_transform=uv_matrix(checked_uv(o, m)))
