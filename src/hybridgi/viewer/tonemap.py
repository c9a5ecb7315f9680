"""Display transform for the viewer: exposure, tone mapping, sRGB, 8-bit encoding (server side).

Operators on linear radiance x (after the exposure 2^stops):
  linear    clamp(x, 0, 1)
  reinhard  x / (1 + x)                    (Reinhard et al. 2002, "Photographic tone reproduction", eq. 3, per channel)
  aces      Narkowicz's fit of the ACES filmic curve, (x (2.51 x + 0.03)) / (x (2.43 x + 0.59) + 0.14)
            (K. Narkowicz 2016, "ACES Filmic Tone Mapping Curve")
then the sRGB OETF through a 4096-entry table (the exact curve of codecs.image.srgb_oetf, much cheaper).
"""
from __future__ import annotations

import io

import numpy as np

from ..codecs.image import srgb_oetf

_LUT_SIZE = 4096
_SRGB_LUT = np.round(srgb_oetf(np.linspace(0.0, 1.0, _LUT_SIZE)) * 255.0).astype(np.uint8)


def tonemap(rgb: np.ndarray, exposure: float = 0.0, op: str = "linear") -> np.ndarray:
    """Linear (H, W, 3) float -> display-referred (H, W, 3) uint8 sRGB. NaN and negative values show
    black, +inf white. In place on one float32 copy: this runs for every streamed frame."""
    if op not in ("linear", "reinhard", "aces"):
        raise ValueError(f"unknown tone mapping {op!r}")
    x = np.fmax(np.asarray(rgb, dtype=np.float32), np.float32(0.0))  # fmax: NaN -> 0
    np.fmin(x, np.float32(1e6), out=x)
    if exposure:
        x *= np.float32(2.0 ** exposure)
    if op == "reinhard":
        np.divide(x, x + np.float32(1.0), out=x)
    elif op == "aces":
        den = x * np.float32(2.43)
        den += np.float32(0.59)
        den *= x
        den += np.float32(0.14)
        num = x * np.float32(2.51)
        num += np.float32(0.03)
        num *= x
        np.divide(num, den, out=x)
    np.minimum(x, np.float32(1.0), out=x)
    x *= np.float32(_LUT_SIZE - 1)
    x += np.float32(0.5)
    return _SRGB_LUT[x.astype(np.uint16)]


def encode(rgb8: np.ndarray, fmt: str = "jpeg", quality: int = 90) -> bytes:
    """uint8 RGB -> JPEG or PNG bytes (Pillow)."""
    from PIL import Image
    buf = io.BytesIO()
    img = Image.fromarray(np.ascontiguousarray(rgb8), "RGB")
    if fmt == "jpeg":
        img.save(buf, "JPEG", quality=quality)
    elif fmt == "png":
        img.save(buf, "PNG", compress_level=1)  # speed over size: frames are short-lived
    else:
        raise ValueError(f"unknown frame format {fmt!r}")
    return buf.getvalue()


MIME = {"jpeg": "image/jpeg", "png": "image/png"}
