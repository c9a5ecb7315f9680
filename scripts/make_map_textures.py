#!/usr/bin/env python3
"""Write the height and normal map test textures (tests/data/textures/, CC0, see its LICENSE.md):

  height.png  32x32 8-bit grey: 0.5 + 0.5 sin(6 pi u) sin(6 pi v), a smooth egg-crate height field
  normal.png  32x32 8-bit RGB: tangent-space normals (x, y, z) -> (n + 1) / 2 of a wavy surface,
              n = normalize(0.45 cos(4 pi u), 0.35 sin(6 pi v), 1)

Both are looked up with raw (no sRGB decoding) by Mitsuba's bumpmap/normalmap and by hybridgi.
"""
from pathlib import Path

import numpy as np
from PIL import Image

OUT = Path(__file__).resolve().parents[1] / "tests/data/textures"


def main():
    n = 32
    u = (np.arange(n) + 0.5) / n
    U, V = np.meshgrid(u, u)  # row = v (down), column = u
    h = 0.5 + 0.5 * np.sin(6 * np.pi * U) * np.sin(6 * np.pi * V)
    Image.fromarray(np.round(h * 255).astype(np.uint8), "L").save(OUT / "height.png")
    nrm = np.stack([0.45 * np.cos(4 * np.pi * U), 0.35 * np.sin(6 * np.pi * V), np.ones_like(U)], axis=-1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    Image.fromarray(np.round((nrm + 1) / 2 * 255).astype(np.uint8), "RGB").save(OUT / "normal.png")
    print(f"wrote {OUT / 'height.png'}, {OUT / 'normal.png'}")


if __name__ == "__main__":
    main()
