"""Render the built-in Fig. 8 example (hybridgi.scenes.fig8, the paper's §4.3) in both variants
to docs/images/fig8_down.png and fig8_up.png (path tracing). The light-up image is shown with
the same exposure as the light-down one, and again brightened 4x (fig8_up_x4.png), since its
objects receive only indirect light.
Run: PYTHONPATH=src python3 scripts/render_fig8.py   (SPP, SIZE environment variables)"""
import os
import time
from pathlib import Path

import hybridgi as hg
from hybridgi.scenes import fig8

OUT = Path(__file__).resolve().parents[1] / "docs" / "images"

if __name__ == "__main__":
    spp, size = int(os.environ.get("SPP", "256")), int(os.environ.get("SIZE", "320"))
    OUT.mkdir(parents=True, exist_ok=True)
    for light in ("down", "up"):
        scene = fig8(light)
        scene.camera.width = scene.camera.height = size
        t0 = time.perf_counter()
        img = hg.render(scene, spp=spp, seed=1)
        dt = time.perf_counter() - t0
        hg.write_image(OUT / f"fig8_{light}.png", img)
        if light == "up":
            hg.write_image(OUT / "fig8_up_x4.png", 4 * img)
        print(f"fig8-{light}: {size}x{size}, {spp} spp, {dt:.1f} s, mean radiance {img.mean():.4f}")
