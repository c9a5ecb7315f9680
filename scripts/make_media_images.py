#!/usr/bin/env python3
"""The pictures of docs/media.md: the built-in media examples (`smoke-room`, `aquarium`) and the scenes
compared with Mitsuba 3 in tests/test_volpath.py (tests/data/mitsuba/media/*.xml), rendered by hybridgi's
volpath to sRGB PNGs in docs/images/media/ (small: each well under 100 KB).

    /work/main/.venv/bin/python scripts/make_media_images.py [--spp 256] [--res 200] [--only NAME] [--threads 2]
"""
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs/images/media"
XML = ROOT / "tests/data/mitsuba/media"


def scenes():
    import hybridgi as hg
    from hybridgi.scenes import BUILTIN
    yield "smoke_room", lambda: BUILTIN["smoke-room"]()
    yield "aquarium", lambda: BUILTIN["aquarium"]()
    for f in sorted(XML.glob("*.xml")):
        yield f.stem, lambda f=f: hg.load_file(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--res", type=int, default=200, help="the examples' size; the test scenes keep 4x theirs")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--only", default=None)
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    import hybridgi as hg
    from hybridgi.codecs.image import write_image
    OUT.mkdir(parents=True, exist_ok=True)
    for name, make in scenes():
        if a.only and name != a.only:
            continue
        scene = make()
        cam = scene.camera
        if name in ("smoke_room", "aquarium"):
            cam.width = cam.height = a.res
        else:  # the test scenes are 48x48: 4x, still small
            cam.width, cam.height = 4 * cam.width, 4 * cam.height
        s = hg.Session(scene, seed=1, threads=a.threads)
        t0 = time.perf_counter()
        s.render_pass(spp=a.spp)
        out = OUT / f"{name}.png"
        write_image(out, s.image())
        print(f"{out.relative_to(ROOT)}: {cam.width}x{cam.height}, {a.spp} spp, {time.perf_counter() - t0:.0f} s, "
              f"{out.stat().st_size // 1024} KB", flush=True)


if __name__ == "__main__":
    main()
