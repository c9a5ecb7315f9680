"""docs/images/tonemaps.png: one Cornell box render (linear) shown through each tone curve of
hybridgi.codecs.display at +1.5 stops, side by side, labelled.

    PYTHONPATH=src python3 scripts/tonemap_figure.py [--out docs/images/tonemaps.png] [--spp 256]
"""
from __future__ import annotations

import argparse

import numpy as np
from PIL import Image, ImageDraw

import hybridgi as hg
from hybridgi.codecs.display import TONEMAPS, display8


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/images/tonemaps.png")
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--size", type=int, default=200)
    ap.add_argument("--exposure", type=float, default=1.5)
    a = ap.parse_args()
    scene = hg.cornell_box()
    scene.camera.width = scene.camera.height = a.size
    img = hg.render(scene, spp=a.spp, seed=0)
    pad = 22
    sheet = Image.new("RGB", (len(TONEMAPS) * a.size, a.size + pad), "white")
    draw = ImageDraw.Draw(sheet)
    for i, op in enumerate(TONEMAPS):
        sheet.paste(Image.fromarray(display8(img, op, a.exposure)), (i * a.size, pad))
        draw.text((i * a.size + 6, 5), f"{op}, exposure {a.exposure:+g}", fill="black")
    sheet.save(a.out, optimize=True)
    print(f"{a.out}: {sheet.size[0]}x{sheet.size[1]}, {a.spp} spp, mean linear {float(np.mean(img)):.4f}")


if __name__ == "__main__":
    main()
