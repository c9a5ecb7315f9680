#!/usr/bin/env python3
"""Throughput benchmark: hybridgi vs. Mitsuba 3 (llvm_ad_rgb) on the same scenes.

Both renderers get the same scene (Mitsuba's dict is converted from the very
JSON hybridgi loads, so transforms/materials cannot drift apart), the same
resolution, max_depth 10, box filter, and all CPU threads. Timings exclude
scene loading/BVH build and one warm-up render (Mitsuba JIT-compiles its
kernel on the first call); we report the median of --repeats renders.

Usage: DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \
       python3 bench/bench_render.py [--spp 32] [--repeats 3] [--scenes cbox,bunny_buddha]
                                     [--only-mitsuba] [--out FILE]
"""
import argparse
import os
from pathlib import Path

# the shared code sets OPENBLAS_NUM_THREADS before NumPy loads
from _common import HEIGHT, MAX_DEPTH, WIDTH, _cpu, bench_hybridgi, bench_mitsuba  # noqa: F401

HERE = Path(__file__).resolve().parent
SCENES = {"cbox": None, "bunny_buddha": HERE / "scenes" / "bunny_buddha.json"}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--only-mitsuba", action="store_true")
    ap.add_argument("--ld", action="store_true",
                    help="also: hybridgi's sobol sampler (rr only) against Mitsuba's ldsampler (both low-discrepancy), "
                         "at --ld-spp samples (Mitsuba rounds ldsampler counts up to a square power of two)")
    ap.add_argument("--ld-spp", type=int, default=64, choices=[4, 16, 64, 256])
    ap.add_argument("--only-ld", action="store_true", help="with --ld: skip the independent-sampler rows")
    ap.add_argument("--pipeline", action="store_true",
                    help="hybridgi only: path tracing as one kernel (the path integrator) against the same "
                         "estimator run as the wavefront stages of the pipeline (bdpt with light_length 0)")
    ap.add_argument("--out")
    a = ap.parse_args()
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")
    if a.pipeline:
        return bench_pipeline(a)

    rows = [f"{WIDTH}x{HEIGHT}, {a.spp} spp, path max_depth {MAX_DEPTH}, box filter, median of {a.repeats} "
            f"({_cpu()}, {os.cpu_count()} threads). Efficiency = 1 / (pixel variance x time), as a ratio to "
            f"Mitsuba's; 'rr only' terminates paths like Mitsuba, 'eq. 16' adds the paper's absorption event.", "",
            "| scene | hybridgi mode | hybridgi Msamples/s | hybridgi MRays/s | Mitsuba 3 llvm Msamples/s "
            "| samples/s ratio | efficiency ratio |",
            "|---|---|---|---|---|---|---|"]
    for name in a.scenes.split(","):
        m = bench_mitsuba(SCENES[name], a.ld_spp if a.only_ld else a.spp, a.repeats)
        modes = [] if a.only_mitsuba or a.only_ld else [("rr only", False), ("eq. 16", True)]
        if not modes:
            rows.append(f"| {name} | - | pending | pending | {m['samples_per_s'] / 1e6:.3f} | pending | pending |")
        for label, absorption in modes:
            # like for like: Mitsuba's independent sampler against hybridgi's (sobol, the default, is the --ld row)
            h = bench_hybridgi(SCENES[name], a.spp, a.repeats, absorption, sampler="independent")
            eff = (m["var"] * m["time_s"]) / (h["var"] * h["time_s"])
            rows.append(f"| {name} | {label} | {h['samples_per_s'] / 1e6:.3f} | {h['mrays_per_s']:.2f} | "
                        f"{m['samples_per_s'] / 1e6:.3f} | {h['samples_per_s'] / m['samples_per_s']:.2f} | {eff:.2f} |")
            print(rows[-1], flush=True)
        if a.ld and not a.only_mitsuba:
            ml = bench_mitsuba(SCENES[name], a.ld_spp, a.repeats, "ldsampler")
            h = bench_hybridgi(SCENES[name], a.ld_spp, a.repeats, False, sampler="sobol")
            eff = (ml["var"] * ml["time_s"]) / (h["var"] * h["time_s"])
            # against Mitsuba's independent sampler, when it ran at the same spp
            eff_i = f"{(m['var'] * m['time_s']) / (h['var'] * h['time_s']):.2f}" if (a.only_ld or a.spp == a.ld_spp) else "-"
            rows.append(f"| {name} | rr only, sobol vs Mitsuba ldsampler, {a.ld_spp} spp (vs Mitsuba independent: {eff_i}) | "
                        f"{h['samples_per_s'] / 1e6:.3f} | {h['mrays_per_s']:.2f} | {ml['samples_per_s'] / 1e6:.3f} | "
                        f"{h['samples_per_s'] / ml['samples_per_s']:.2f} | {eff:.2f} |")
            print(rows[-1], flush=True)
    table = "\n".join(rows)
    print("\n" + table)
    if a.out:
        Path(a.out).write_text(table + "\n")


def bench_pipeline(a):
    """Megakernel vs wavefront path tracing on the CPU (docs/integrators.md): the same light
    paths are not traced (the pipeline picks BSDF components by weight and MIS-weights its two
    strategies from vertex densities), so efficiency = 1 / (variance x time) is reported too."""
    rows = [f"{WIDTH}x{HEIGHT}, {a.spp} spp, max_depth {MAX_DEPTH}, median of {a.repeats} ({_cpu()}, "
            f"{os.cpu_count()} threads). Efficiency ratio = (var x time) of the megakernel / that of the wavefront.", "",
            "| scene | megakernel Msamples/s | megakernel MRays/s | wavefront Msamples/s | wavefront MRays/s "
            "| samples/s ratio | efficiency ratio |", "|---|---|---|---|---|---|---|"]
    for name in a.scenes.split(","):
        # the same termination on both sides (eq. 16; bdpt's default, the path tracer's is roulette alone)
        m = bench_hybridgi(SCENES[name], a.spp, a.repeats, True)
        w = bench_hybridgi(SCENES[name], a.spp, a.repeats, True, type="bdpt", light_length=0)
        eff = (m["var"] * m["time_s"]) / (w["var"] * w["time_s"])
        rows.append(f"| {name} | {m['samples_per_s'] / 1e6:.3f} | {m['mrays_per_s']:.2f} | {w['samples_per_s'] / 1e6:.3f} "
                    f"| {w['mrays_per_s']:.2f} | {w['samples_per_s'] / m['samples_per_s']:.2f} | {eff:.2f} |")
        print(rows[-1], flush=True)
    table = "\n".join(rows)
    print("\n" + table)
    if a.out:
        Path(a.out).write_text(table + "\n")


if __name__ == "__main__":
    main()
