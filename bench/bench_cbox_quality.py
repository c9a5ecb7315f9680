#!/usr/bin/env python3
"""Equal-quality efficiency on the default Cornell box (issue #19's second goal): hybridgi against
Mitsuba 3 (llvm_ad_rgb), 256x256, path tracing max_depth 8, 64 spp, the error measured against a
high-spp reference.

The scene is `hybridgi.cornell_box()` and `mitsuba.cornell_box()` (the same box; Mitsuba's film filter
set to hybridgi's box filter so the two converge to one image), each renderer with its defaults
otherwise: hybridgi's Sobol sampler and Russian roulette from depth 5, Mitsuba's independent sampler and
the same roulette. Two more rows: hybridgi with Sobol and the paper's eq. 16 termination (the absorption
event; the default until session 17), and hybridgi like for like (independent sampler), whose samples/s
ratio is at the same work per sample.

Reference: Mitsuba at --ref-spp, in --ref-chunks independent chunks, so its own noise (the per-pixel
variance of the chunk mean) is known; hybridgi's reference at --ref-spp / 4 checks that the two converge
to the same image (their difference against the noise of both). Each timed render (--repeats of them,
new seeds, after one warm-up: Mitsuba compiles its kernel on the first call) gives its MSE against the
reference; the reference's own noise is subtracted (an unbiased estimate of the render's error against
the true image). Efficiency = 1 / (MSE x seconds); the ratio hybridgi / Mitsuba is the goal (>= 1.5).
relMSE (per pixel (x - r)^2 / (r^2 + 1e-2), averaged) is reported beside it. Not a test; needs Mitsuba
and `DRJIT_LIBLLVM_PATH` (docs/benchmarks.md).

    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so python bench/bench_cbox_quality.py
"""
import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no BLAS threads spinning beside the renderers
import numpy as np  # noqa: E402


def hybridgi_renders(spp, seeds, threads, like_for_like=False, eq16=False):
    import hybridgi as hg
    scene = hg.cornell_box()
    if like_for_like:
        scene.integrator.sampler = "independent"
        scene.integrator.absorption = False
    if eq16:
        scene.integrator.absorption = True
    hg.Session(scene, seed=0, threads=threads).render_pass(spp=1)  # warm-up (thread pool, pages)
    out = []
    for seed in seeds:
        s = hg.Session(scene, seed=seed, threads=threads)  # BVH built outside the clock
        t0 = time.perf_counter()
        s.render_pass(spp=spp)
        img = np.asarray(s.image(), np.float64)[..., :3]
        out.append((time.perf_counter() - t0, img))
    return out


def mitsuba_renders(spp, seeds, threads):
    import drjit as dr
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    dr.set_thread_count(threads)
    d = mi.cornell_box()
    d["sensor"]["film"]["rfilter"] = {"type": "box"}
    d["sensor"]["sampler"] = {"type": "independent", "sample_count": spp}
    d["integrator"] = {"type": "path", "max_depth": 8}
    scene = mi.load_dict(d)
    np.array(mi.render(scene, spp=spp, seed=0))  # warm-up: the JIT compile
    out = []
    for seed in seeds:
        t0 = time.perf_counter()
        img = mi.render(scene, spp=spp, seed=seed)
        dr.eval(img)
        img = np.array(img, np.float64)[..., :3]  # the clock stops once the image is on the host
        out.append((time.perf_counter() - t0, img))
    return out


def errors(img, ref, ref_noise):
    mse = float(np.mean((img - ref) ** 2)) - ref_noise
    rel = float(np.mean((img - ref) ** 2 / (ref ** 2 + 1e-2)))
    return mse, rel


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--ref-chunks", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", help="also write the table as markdown")
    a = ap.parse_args()
    if a.ref_spp % a.ref_chunks or a.ref_spp < 4 * a.ref_chunks:
        ap.error("--ref-spp must be a multiple of --ref-chunks and at least 4 x it")

    chunk = a.ref_spp // a.ref_chunks
    print(f"reference: Mitsuba, {a.ref_chunks} x {chunk} spp", flush=True)
    ref_imgs = np.stack([img for _, img in mitsuba_renders(chunk, range(1000, 1000 + a.ref_chunks), a.threads)])
    ref = ref_imgs.mean(0)
    ref_noise = float(np.mean(ref_imgs.var(0, ddof=1) / a.ref_chunks))  # variance of the reference's mean
    print(f"  reference noise (mean per-pixel variance of its mean): {ref_noise:.3e}", flush=True)
    hq = a.ref_spp // 4
    print(f"check: hybridgi, 4 x {hq // 4} spp", flush=True)
    h_imgs = np.stack([img for _, img in hybridgi_renders(hq // 4, range(2000, 2004), a.threads)])
    h_ref, h_noise = h_imgs.mean(0), float(np.mean(h_imgs.var(0, ddof=1) / 4))
    diff = float(np.mean((h_ref - ref) ** 2))
    means = h_ref.reshape(-1, 3).mean(0) / ref.reshape(-1, 3).mean(0)
    print(f"  hybridgi / Mitsuba channel means {np.round(means, 4).tolist()}; mean squared difference "
          f"{diff:.3e} against the two references' noise {h_noise + ref_noise:.3e}", flush=True)

    rows = {}
    seeds = range(1, a.repeats + 1)
    for name, fn in (("hybridgi (defaults: sobol, rr only)", lambda: hybridgi_renders(a.spp, seeds, a.threads)),
                     ("hybridgi sobol, eq. 16", lambda: hybridgi_renders(a.spp, seeds, a.threads, eq16=True)),
                     ("hybridgi like for like (independent, rr only)",
                      lambda: hybridgi_renders(a.spp, seeds, a.threads, like_for_like=True)),
                     ("Mitsuba 3 llvm_ad_rgb (independent)", lambda: mitsuba_renders(a.spp, seeds, a.threads))):
        print(name, flush=True)
        runs = fn()
        t = statistics.median(x for x, _ in runs)
        e = [errors(img, ref, ref_noise) for _, img in runs]
        mse, rel = statistics.median(x for x, _ in e), statistics.median(x for _, x in e)
        rows[name] = (t, mse, rel)
        print(f"  times {[round(x, 3) for x, _ in runs]}, MSE {[f'{x:.3e}' for x, _ in e]}", flush=True)

    mt, mm, mr = rows["Mitsuba 3 llvm_ad_rgb (independent)"]
    lines = [f"Cornell box {256}x{256}, max_depth 8, {a.spp} spp, {a.threads} threads, medians of {a.repeats}; "
             f"reference Mitsuba {a.ref_spp} spp (noise {ref_noise:.2e} subtracted)", "",
             "| renderer | s | Msamples/s | MSE | relMSE | efficiency 1/(MSE s) | x Mitsuba efficiency (MSE) | "
             "x Mitsuba efficiency (relMSE) | x Mitsuba samples/s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, (t, mse, rel) in rows.items():
        eff = 1.0 / (mse * t) if mse > 0 else float("inf")
        lines.append(f"| {name} | {t:.3f} | {256 * 256 * a.spp / t / 1e6:.2f} | {mse:.3e} | {rel:.3e} | {eff:.3g} | "
                     f"{(mm * mt) / (mse * t):.2f} | {(mr * mt) / (rel * t):.2f} | {mt / t:.2f} |")
    table = "\n".join(lines)
    print("\n" + table)
    if a.out:
        with open(a.out, "w") as f:
            f.write(table + "\n")


if __name__ == "__main__":
    main()
