#!/usr/bin/env python3
"""Viewer update rate: the render thread of `hybridgi view` (hybridgi.viewer.RenderEngine) on the Cornell
box, one simulated client, no browser. For each resolution: frames per second while refining and after
camera moves (one orbit message every 50 ms, as a drag sends them), the median pass time and spp, and
the median tone-map + JPEG encode time. The goal (docs/viewer.md) is >= 10 updates/s wherever one
sample per pixel fits the 50 ms pass budget. --denoise also runs each case with the page's Denoise on
(Open Image Denoise per frame, docs/denoise.md): the median denoise time per frame, and the spp reached
in the same time (how much rendering the denoising costs).

Usage: PYTHONPATH=src python3 bench/viewer_fps.py [--device cpu|cuda] [--seconds 3] [--sizes 64x48,320x240,640x480]
       [--denoise]
"""
import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import hybridgi as hg
from hybridgi.viewer import RenderEngine


def run(size, device, seconds, threads, moving, denoise=False):
    w, h = size
    sc = hg.cornell_box()
    sc.camera.width, sc.camera.height = w, h
    frames = []
    eng = RenderEngine(sc, device=device, threads=threads, denoise=denoise,
                       on_frame=lambda hdr, data: frames.append((time.perf_counter(), hdr)))
    eng.start()
    eng.attach()
    time.sleep(0.3)  # warm-up (first passes, thread pools)
    frames.clear()
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        if moving:
            eng.submit({"type": "orbit", "dx": 0.01, "dy": 0.0})
        time.sleep(0.05)
    t1 = time.perf_counter()
    eng.stop()
    got = [f for f in frames if f[0] <= t1]
    st = [f[1]["stats"] for f in got]
    med = lambda k: statistics.median(s[k] for s in st if s.get(k) is not None) if st else float("nan")  # noqa: E731
    return {"size": f"{w}x{h}", "moving": moving, "fps": len(got) / (t1 - t0), "pass_ms": med("pass_ms"),
            "pass_spp": med("pass_spp"), "encode_ms": med("encode_ms"), "final_spp": got[-1][1]["spp"] if got else 0,
            "denoise_ms": med("denoise_ms") if denoise else None}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--sizes", default="64x48,320x240,640x480")
    ap.add_argument("--denoise", action="store_true", help="also each case with denoising on")
    args = ap.parse_args()
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    print(f"device {args.device}, threads {args.threads or 'all'}, {os.cpu_count()} cores")
    print(f"{'size':>10} {'camera':>8} {'updates/s':>10} {'pass ms':>8} {'pass spp':>9} {'encode ms':>10} {'spp':>7}"
          + (f" {'denoise ms':>10}" if args.denoise else ""))
    for size in sizes:
        for moving in (False, True):
            for dn in ((False, True) if args.denoise else (False,)):
                r = run(size, args.device, args.seconds, args.threads, moving, dn)
                print(f"{r['size']:>10} {'moving' if moving else 'still':>8} {r['fps']:>10.1f} {r['pass_ms']:>8.1f} "
                      f"{r['pass_spp']:>9.0f} {r['encode_ms']:>10.2f} {r['final_spp']:>7}"
                      + ((f" {r['denoise_ms']:>10.1f}" if dn else f" {'off':>10}") if args.denoise else ""))


if __name__ == "__main__":
    main()
