"""Display transform for the viewer's frames (server side): exposure, a tone curve and sRGB to 8 bits, the
curves of hybridgi.codecs.display (srgb, reinhard, aces, agx: the same as 8-bit files get), with the sRGB
OETF through a 4096-entry table (within one code of the exact curve, much cheaper); JPEG/PNG encoding."""
from __future__ import annotations

import io

import numpy as np

from ..codecs.display import TONEMAPS, display8

__all__ = ["MIME", "TONEMAPS", "encode", "tonemap"]


def tonemap(rgb: np.ndarray, exposure: float = 0.0, op: str = "srgb") -> np.ndarray:
    """Linear (H, W, 3) float -> display-referred (H, W, 3) uint8 sRGB. NaN and negative values show
    black, +inf white. This runs for every streamed frame."""
    if op not in TONEMAPS:
        raise ValueError(f"unknown tone mapping {op!r}")
    return display8(rgb, op, exposure, exact=False)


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
