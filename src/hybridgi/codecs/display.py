"""Display transforms: linear scene radiance -> 8-bit sRGB for PNG/JPEG files, the viewer and notebooks.

    y = curve(2^exposure * x)      display-linear in [0, 1], per the tone curve below
    code = round(255 * srgb_oetf(y))

The float files (EXR, PFM) never go through here: they stay linear, as rendered.

Tone curves (`TONEMAPS`), on x >= 0 (negative and NaN values show black, +inf white):
  srgb      min(x, 1): a plain clip (Blender's "Standard" view); what an 8-bit file got before curves existed
  reinhard  x / (1 + x), per channel (Reinhard et al. 2002, "Photographic Tone Reproduction for Digital
            Images", eq. 3)
  aces      Narkowicz's fit of the ACES reference rendering + output transforms, per channel:
            x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14), clipped to [0, 1] (K. Narkowicz 2016, "ACES
            Filmic Tone Mapping Curve", knarkowicz.wordpress.com; applied to x as given, without the 0.6
            pre-scale the post suggests, so exposure 0 keeps the scene's brightness)
  agx       Troy Sobotka's AgX base transform (Blender 4.0's default view), as published in code by Filament
            (google/filament PR #7236) and three.js (AgXToneMapping in src/renderers/shaders/ShaderChunk/
            tonemapping_pars_fragment.glsl.js), with Benjamin Wrensch's 6th-order polynomial fit of the AgX
            base contrast sigmoid ("Minimal AgX Implementation", iolite-engine.com, 2023): linear sRGB ->
            linear Rec.2020 -> inset matrix -> log2 encoding over [-12.47393, 4.026069] EV (middle grey 0.18
            with 10 stops below and 6.5 above) -> sigmoid -> outset matrix -> power 2.2 -> linear sRGB ->
            clip. Bright saturated colours desaturate towards white instead of clipping per channel.
"""
from __future__ import annotations

import io
import math

import numpy as np

from ..errors import SceneError

TONEMAPS = ("srgb", "reinhard", "aces", "agx")
EXPOSURE_RANGE = (-20.0, 20.0)  # stops; 2^20 keeps float32 far from overflow

# GLSL's mat3(a, b, c) has columns a, b, c, so M * v = v0 a + v1 b + v2 c: as rows here, v @ M.
# The constants are three.js's (BT.2407 primaries conversions; Filament's inset and outset matrices).
_SRGB_TO_REC2020 = np.array([[0.6274, 0.0691, 0.0164],
                             [0.3293, 0.9195, 0.0880],
                             [0.0433, 0.0113, 0.8956]])
_REC2020_TO_SRGB = np.array([[1.6605, -0.1246, -0.0182],
                             [-0.5876, 1.1329, -0.1006],
                             [-0.0728, -0.0083, 1.1187]])
_AGX_INSET = np.array([[0.856627153315983, 0.137318972929847, 0.11189821299995],
                       [0.0951212405381588, 0.761241990602591, 0.0767994186031903],
                       [0.0482516061458583, 0.101439036467562, 0.811302368396859]])
_AGX_OUTSET = np.array([[1.1271005818144368, -0.1413297634984383, -0.14132976349843826],
                        [-0.11060664309660323, 1.157823702216272, -0.11060664309660294],
                        [-0.016493938717834573, -0.016493938717834257, 1.2519364065950405]])
_AGX_MIN_EV, _AGX_MAX_EV = -12.47393, 4.026069  # log2(0.18 * 2^-10), log2(0.18 * 2^6.5)
_AGX_IN = (_SRGB_TO_REC2020 @ _AGX_INSET).astype(np.float32)    # both matrices at once (row vectors)
_AGX_OUT = (_AGX_OUTSET).astype(np.float32)
_AGX_TO_SRGB = _REC2020_TO_SRGB.astype(np.float32)
_AGX_POLY = (15.5, -40.14, 31.96, -6.868, 0.4298, 0.1191, -0.00232)  # x^6 ... x^0 (Wrensch's fit)


def srgb_oetf(x: np.ndarray) -> np.ndarray:
    """The sRGB encoding (IEC 61966-2-1) of display-linear values, clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


_LUT_SIZE = 4096
_SRGB_LUT = np.round(srgb_oetf(np.linspace(0.0, 1.0, _LUT_SIZE)) * 255.0).astype(np.uint8)


def check_display(tonemap: str, exposure) -> tuple[str, float]:
    """The display settings as given by a user (Python API): a known curve and a finite exposure in stops."""
    if not isinstance(tonemap, str) or tonemap not in TONEMAPS:
        raise SceneError(f"tonemap must be one of {', '.join(TONEMAPS)}; got {tonemap!r}")
    lo, hi = EXPOSURE_RANGE
    if isinstance(exposure, bool) or not isinstance(exposure, (int, float, np.integer, np.floating)) \
            or not math.isfinite(exposure) or not lo <= exposure <= hi:
        raise SceneError(f"exposure must be a number of stops in [{lo:g}, {hi:g}], got {exposure!r}")
    return tonemap, float(exposure)


def _mix(x: np.ndarray, m: np.ndarray, out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """out = x @ m for (..., 3) float32 rows and a 3x3 m, as plane operations into given buffers (tmp: one
    (...) plane): BLAS's batched matmul of 3-vectors is slow, its threads compete with the renderer's, and
    every temporary of a frame's size costs fresh pages."""
    for j in range(3):
        o = out[..., j]
        np.multiply(x[..., 0], m[0, j], out=o)
        for i in (1, 2):
            np.multiply(x[..., i], m[i, j], out=tmp)
            o += tmp
    return out


def _agx(x: np.ndarray) -> np.ndarray:
    """x: (..., 3) float32 >= 0, linear sRGB, overwritten; returns display-linear sRGB in [0, 1] in x
    (three.js's AgX, above)."""
    a, p, tmp = np.empty_like(x), np.empty_like(x), np.empty(x.shape[:-1], np.float32)
    _mix(x, _AGX_IN, a, tmp)
    np.maximum(a, np.float32(1e-10), out=a)  # log2 of zero or of a negative (out of the Rec.2020 gamut)
    np.log2(a, out=a)
    a -= np.float32(_AGX_MIN_EV)
    a *= np.float32(1.0 / (_AGX_MAX_EV - _AGX_MIN_EV))
    np.clip(a, np.float32(0.0), np.float32(1.0), out=a)
    p.fill(np.float32(_AGX_POLY[0]))  # Horner
    for k in _AGX_POLY[1:]:
        p *= a
        p += np.float32(k)
    _mix(p, _AGX_OUT, a, tmp)
    np.maximum(a, np.float32(0.0), out=a)
    np.power(a, np.float32(2.2), out=a)
    _mix(a, _AGX_TO_SRGB, x, tmp)
    return np.clip(x, np.float32(0.0), np.float32(1.0), out=x)


def tone_curve(rgb, tonemap: str = "srgb", exposure: float = 0.0) -> np.ndarray:
    """Linear (..., 3) float -> display-linear (..., 3) float32 in [0, 1]: exposure (stops), then the curve.
    The sRGB encoding is not applied (`to_srgb8` does that). Runs on one float32 copy, in place after that."""
    if tonemap not in TONEMAPS:
        raise SceneError(f"tonemap must be one of {', '.join(TONEMAPS)}; got {tonemap!r}")
    x = np.fmax(np.asarray(rgb, dtype=np.float32), np.float32(0.0))  # fmax: NaN -> 0 (and a copy)
    np.fmin(x, np.float32(1e6), out=x)  # +inf -> white under every curve, no inf/inf
    if exposure:
        x *= np.float32(2.0 ** exposure)
    if tonemap == "reinhard":
        np.divide(x, x + np.float32(1.0), out=x)
    elif tonemap == "aces":
        den = x * np.float32(2.43)
        den += np.float32(0.59)
        den *= x
        den += np.float32(0.14)
        num = x * np.float32(2.51)
        num += np.float32(0.03)
        num *= x
        np.divide(num, den, out=x)
    elif tonemap == "agx":
        if x.shape[-1] != 3:
            raise SceneError(f"tonemap 'agx' mixes the colour channels: expected (..., 3) RGB, got shape {x.shape}")
        x = _agx(x)
    return np.minimum(x, np.float32(1.0), out=x)


def to_srgb8(y: np.ndarray, exact: bool = True) -> np.ndarray:
    """Display-linear [0, 1] -> 8-bit sRGB codes. exact: the sRGB OETF itself (files); else a 4096-entry
    table of it (the viewer's frames: within one code of exact, several times faster)."""
    if exact:
        return np.round(srgb_oetf(y) * 255.0).astype(np.uint8)
    x = y * np.float32(_LUT_SIZE - 1)
    x += np.float32(0.5)
    return _SRGB_LUT[x.astype(np.uint16)]


def display8(rgb, tonemap: str = "srgb", exposure: float = 0.0, exact: bool = True) -> np.ndarray:
    """Linear (H, W, 3) float -> (H, W, 3) uint8 sRGB through the tone curve: what a PNG shows."""
    return to_srgb8(tone_curve(rgb, tonemap, exposure), exact)


def png_bytes(rgb, tonemap: str = "srgb", exposure: float = 0.0) -> bytes:
    """Linear (H, W, 3) or (H, W) float -> PNG file bytes through the display transform (Pillow)."""
    from PIL import Image
    tonemap, exposure = check_display(tonemap, exposure)
    a = np.asarray(rgb, dtype=np.float32)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise SceneError(f"png: expected an (H, W, 3) or (H, W) image, got shape {a.shape}")
    buf = io.BytesIO()
    Image.fromarray(display8(a[..., :3], tonemap, exposure), "RGB").save(buf, "PNG")
    return buf.getvalue()


class Image(np.ndarray):
    """A linear image that shows itself in Jupyter (`_repr_png_`) through a display transform: `tonemap`
    and `exposure` (stops) as above. Image(a) is a view of the array a (no copy), and an ndarray in every
    other way: NumPy functions, `__array__`, the buffer protocol and `__dlpack__` (np.from_dlpack,
    torch.from_dlpack) all see the same memory."""

    def __new__(cls, a, tonemap: str = "srgb", exposure: float = 0.0):
        obj = np.asarray(a).view(cls)
        obj.tonemap, obj.exposure = check_display(tonemap, exposure)
        return obj

    def __array_finalize__(self, obj):
        self.tonemap = getattr(obj, "tonemap", "srgb")
        self.exposure = getattr(obj, "exposure", 0.0)

    def __array_wrap__(self, arr, context=None, return_scalar=False):
        if arr.ndim == 0:  # a reduction (mean, max, ...): a plain NumPy scalar, not a 0-d Image
            return arr[()]
        return super().__array_wrap__(arr, context, return_scalar)

    def png(self) -> bytes:
        """The image as a PNG file's bytes through its display transform."""
        return png_bytes(self.view(np.ndarray), self.tonemap, self.exposure)

    def _repr_png_(self):
        # only what reads as a picture: (H, W) or (H, W, 3|4) numbers; anything else shows as an array
        shape_ok = self.ndim == 2 or (self.ndim == 3 and self.shape[2] in (3, 4))
        if not shape_ok or self.size == 0 or self.dtype.kind not in "fiu":
            return None
        return self.png()
