"""Screenshot of the interactive viewer for docs/viewer.md: the Cornell box served by the viewer,
opened in headless Chromium (Debian's chromium through Playwright), orbited a little, refined to
SPP samples per pixel, saved as docs/images/viewer.png.

    PYTHONPATH=src python3 scripts/viewer_screenshot.py [--spp 256] [--out docs/images/viewer.png]
"""
import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from pathlib import Path

import hybridgi as hg
from hybridgi.viewer import RenderEngine, ViewerServer

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--height", type=int, default=384)
    ap.add_argument("--out", default=str(ROOT / "docs" / "images" / "viewer.png"))
    args = ap.parse_args()

    from playwright.sync_api import sync_playwright

    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = args.width, args.height
    server = ViewerServer(RenderEngine(scene))
    url = server.start_in_thread()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True)
            # bypass_csp: wait_for_function evaluates strings, which the page's policy forbids
            page = browser.new_page(viewport={"width": 1100, "height": 620}, bypass_csp=True)
            page.goto(url)
            page.wait_for_function("window.hgViewer && hgViewer.frames > 0", timeout=30000)
            page.select_option("#tonemap", "aces")
            page.locator("#exposure").fill("0.5")
            box = page.locator("#image").bounding_box()
            x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            page.mouse.move(x, y)
            page.mouse.down()
            page.mouse.move(x - 50, y - 18, steps=8)  # a small orbit: the camera leaves the box's axis
            page.mouse.up()
            page.wait_for_timeout(300)
            page.locator("#max_spp").fill(str(args.spp))
            page.locator("#max_spp").dispatch_event("change")
            page.wait_for_function(f"hgViewer.lastFrame && hgViewer.lastFrame.spp >= {args.spp}", timeout=600000)
            page.wait_for_timeout(200)
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=args.out)
            browser.close()
    finally:
        server.stop_thread()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
