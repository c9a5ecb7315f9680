#!/usr/bin/env python3
"""Denoising benchmark (docs/denoise.md, docs/benchmarks.md): Intel Open Image Denoise through hybridgi.denoise.

1. Time per megapixel: the Cornell box rendered at 1 spp (raycast, so it has albedo and normal AOVs) at a
   few sizes, denoised colour only, with noisy aux buffers (cleanAux off) and with prefiltered aux buffers
   (hybridgi's default), OIDN quality high; the median of --repeats calls after one warm-up call (device and
   filter creation are not counted). On the CPU device, and on the CUDA device where OIDN finds one (host
   arrays: the copies to and from the GPU are included).
2. Error against spp: the Cornell box (path tracing, 128x128) at 1, 2, 4, ... spp, relative MSE against a
   --ref-spp render, raw and denoised (colour only; also guided by the AOVs where Session(aovs=True) exists),
   plotted to docs/images/denoise_convergence.png.

Usage: PYTHONPATH=src python3 bench/bench_denoise.py [--sizes 256,512,1024] [--repeats 5] [--ref-spp 4096]
       [--max-spp 256] [--plot docs/images/denoise_convergence.png]
"""
import argparse
import inspect
import os
import statistics
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

import hybridgi as hg
from hybridgi import denoising


def rel_mse(img, ref):
    """Relative MSE (Rousselle et al. 2011; epsilon 0.01), as tests/test_denoise.py measures it."""
    img, ref = np.asarray(img, np.float64), np.asarray(ref, np.float64)
    return float(((img - ref) ** 2 / (ref ** 2 + 1e-2)).mean())


def cbox(w, h, integrator="path"):
    sc = hg.cornell_box()
    sc.camera.width, sc.camera.height = w, h
    sc.integrator.type = integrator
    return sc


def timings(sizes, repeats, devices):
    print("\n## Denoise time (quality high; median of %d calls)\n" % repeats)
    print("| image | MP | device | colour only | + albedo, normal (noisy) | + albedo, normal (prefiltered) |")
    print("|---|---|---|---|---|---|")
    for n in sizes:
        s = hg.Session(cbox(n, n, "raycast"), seed=3)
        s.render_pass(1)
        img, a = s.image(), s.aovs()
        mp = n * n / 1e6
        for dev in devices:
            cells = []
            for kw in ({}, {"albedo": a["albedo"], "normal": a["normal"], "prefilter": False},
                       {"albedo": a["albedo"], "normal": a["normal"]}):
                denoising.denoise(img, device=dev, **kw)  # warm-up: device, filter and its buffers
                t = []
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    denoising.denoise(img, device=dev, **kw)
                    t.append(time.perf_counter() - t0)
                med = statistics.median(t)
                cells.append(f"{med * 1e3:.0f} ms ({med / mp:.2f} s/MP)")
            print(f"| {n}x{n} | {mp:.3f} | {dev} | " + " | ".join(cells) + " |", flush=True)


def convergence(ref_spp, max_spp, plot):
    w = h = 128
    aovs_any = "aovs" in inspect.signature(hg.Session.__init__).parameters
    t0 = time.perf_counter()
    ref_s = hg.Session(cbox(w, h), seed=1)
    left = ref_spp
    while left:  # in passes of 256 spp: the same film as one pass (exact sums)
        k = min(256, left)
        ref_s.render_pass(k)
        left -= k
    ref = ref_s.image()
    print(f"\n## Relative MSE against spp (Cornell box {w}x{h}, path tracing, reference {ref_spp} spp, "
          f"{time.perf_counter() - t0:.0f} s)\n")
    head = "| spp | raw | denoised (colour only) | gain |" + (" denoised (albedo + normal) | gain |" if aovs_any else "")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    rows = []
    spp = 1
    while spp <= max_spp:
        s = hg.Session(cbox(w, h), seed=7, **({"aovs": True} if aovs_any else {}))
        s.render_pass(spp)
        raw = rel_mse(s.image(), ref)
        col = rel_mse(s.denoised(aux=False), ref)
        aux = rel_mse(s.denoised(aux=True), ref) if aovs_any else None
        rows.append((spp, raw, col, aux))
        line = f"| {spp} | {raw:.3g} | {col:.3g} | {raw / col:.1f}x |"
        if aux is not None:
            line += f" {aux:.3g} | {raw / aux:.1f}x |"
        print(line, flush=True)
        spp *= 2
    if plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        x = [r[0] for r in rows]
        fig, ax = plt.subplots(figsize=(5.5, 3.8), dpi=120)
        ax.loglog(x, [r[1] for r in rows], "o-", label="raw")
        ax.loglog(x, [r[2] for r in rows], "s-", label="denoised, colour only")
        if aovs_any:
            ax.loglog(x, [r[3] for r in rows], "^-", label="denoised, albedo + normal")
        ax.loglog(x, [rows[0][1] / v for v in x], ":", color="gray", label="1 / spp")
        ax.set_xlabel("samples per pixel")
        ax.set_ylabel(f"relative MSE vs {ref_spp} spp")
        ax.set_title(f"Cornell box {w}x{h}, path tracing: Open Image Denoise", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(plot)
        print(f"\nplot: {plot}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="256,512,1024", help="square image sizes to time")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--max-spp", type=int, default=256)
    ap.add_argument("--plot", default="docs/images/denoise_convergence.png")
    ap.add_argument("--skip-timings", action="store_true")
    ap.add_argument("--skip-convergence", action="store_true")
    args = ap.parse_args()
    if not denoising.available():
        sys.exit("bench_denoise: pyoidn is not installed (pip install hybridgi[denoise])")
    devices = ["cpu"] + (["cuda"] if denoising.cuda_supported() else [])
    print(f"hybridgi denoise benchmark: {os.cpu_count()} CPU cores, OIDN devices {', '.join(devices)}"
          + ("" if "cuda" in devices else " (no CUDA device: the GPU column is empty)"))
    if not args.skip_timings:
        timings([int(v) for v in args.sizes.split(",")], args.repeats, devices)
    if not args.skip_convergence:
        convergence(args.ref_spp, args.max_spp, args.plot)


if __name__ == "__main__":
    main()
