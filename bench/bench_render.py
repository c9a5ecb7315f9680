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
import json
import os
import platform
import statistics
import time
from pathlib import Path

# Before NumPy loads: OpenBLAS's worker threads otherwise spin after any large
# array operation and steal cores from both renderers' timed runs.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

HERE = Path(__file__).resolve().parent
SCENES = {"cbox": None, "bunny_buddha": HERE / "scenes" / "bunny_buddha.json"}
WIDTH, HEIGHT, MAX_DEPTH = 800, 600, 10


# ---------------------------------------------------------------- Mitsuba side
def _mi_transform(mi, t):
    """hybridgi <transform> -> ScalarTransform4f; Mitsuba's chaining composes
    left to right exactly like the contract's op lists."""
    T = mi.ScalarTransform4f
    if t is None:
        return T()
    if len(t) == 4 and all(isinstance(r, (list, tuple)) for r in t):  # plain 4x4 matrix
        return T(np.array(t, dtype=float))
    m = T()
    for op in t:
        (k, v), = op.items()
        if k == "translate":
            m = m.translate(v)
        elif k == "rotate":
            m = m.rotate(v["axis"], v["angle"])
        elif k == "scale":
            m = m.scale(v if isinstance(v, (list, tuple)) else [v] * 3)
        elif k == "matrix":
            m = m @ T(np.array(v, dtype=float))
        elif k == "look_at":
            m = m @ T().look_at(**v)
        else:
            raise ValueError(f"unsupported transform op {k}")
    return m


def _rgb(v):
    return {"type": "rgb", "value": [float(v)] * 3 if np.isscalar(v) else [float(x) for x in v]}


def json_to_mitsuba(mi, path):
    """Convert the subset of hybridgi's JSON format the bench scenes use."""
    path = Path(path)
    j = json.loads(path.read_text())
    cam = j["camera"]
    d = {"type": "scene",
         "sensor": {"type": "perspective", "fov": cam["fov"], "fov_axis": cam.get("fov_axis", "smaller"),
                    "to_world": _mi_transform(mi, cam.get("to_world")),
                    "film": {"type": "hdrfilm", "width": cam["width"], "height": cam["height"]}}}
    for name, m in j.get("materials", {}).items():
        bsdf = {"type": "diffuse", "reflectance": _rgb(m.get("reflectance", 0.5))}
        d[name] = {"type": "twosided", "bsdf": bsdf} if m.get("two_sided") else bsdf
    kernels = j.get("kernels", {})

    def add(node, parent_m, parent_mat):
        m = parent_m @ _mi_transform(mi, node.get("transform"))
        mat = node.get("material", parent_mat)
        if "kernel" in node:  # point lights are not needed by the bench scenes
            k = kernels[node["kernel"]]
            if k["type"] in ("rectangle", "cube"):
                s = {"type": k["type"]}
            elif k["type"] == "mesh" and "file" in k:
                f = (path.parent / k["file"]).resolve()
                s = {"type": f.suffix[1:].lower(), "filename": str(f)}
            else:
                raise ValueError(f"unsupported kernel {k}")
            s["to_world"] = m
            if mat:
                s["bsdf"] = {"type": "ref", "id": mat}
            if "emitter" in node:
                s["emitter"] = {"type": "area", "radiance": _rgb(node["emitter"]["radiance"])}
            d[node["name"]] = s
        for c in node.get("children", []):
            add(c, m, mat)

    for n in j["nodes"]:
        add(n, mi.ScalarTransform4f(), None)
    return d


def bench_mitsuba(scene_path, spp, repeats, sampler="independent"):
    import drjit as dr
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    d = mi.cornell_box() if scene_path is None else json_to_mitsuba(mi, scene_path)
    d["sensor"]["film"].update(width=WIDTH, height=HEIGHT, rfilter={"type": "box"})
    d["integrator"] = {"type": "path", "max_depth": MAX_DEPTH}  # rr_depth defaults to 5, as in hybridgi
    d["sensor"]["sampler"] = {"type": sampler, "sample_count": spp}
    scene = mi.load_dict(d)
    np.array(mi.render(scene, spp=spp, seed=0))  # warm-up: JIT compile + kernel cache
    times, imgs = [], []
    for i in range(repeats):
        t0 = time.perf_counter()
        img = mi.render(scene, spp=spp, seed=i + 1)
        dr.eval(img)
        imgs.append(np.array(img))  # copy out: the clock stops only once the image really exists
        times.append(time.perf_counter() - t0)
    print(f"  mitsuba   {scene_path or 'cbox'} ({sampler}): times {[round(x, 3) for x in times]}", flush=True)
    t = statistics.median(times)
    return {"time_s": t, "samples_per_s": WIDTH * HEIGHT * spp / t, "var": _pixel_variance(imgs)}


def _pixel_variance(imgs):
    """Mean over pixels of the variance across the independent renders: the
    estimator's variance at this spp, for efficiency = 1 / (variance x time)."""
    return float(np.var(np.stack(imgs)[..., :3].astype(np.float64), axis=0, ddof=1).mean())


# ---------------------------------------------------------------- hybridgi side
def bench_hybridgi(scene_path, spp, repeats, absorption=True, **integrator):
    """absorption=True: the paper's component choice with absorption (eq. 16),
    hybridgi's default; False: termination by Russian roulette only, as
    Mitsuba's path tracer does (the same work per sample). integrator: other
    Integrator fields (e.g. type="bdpt", light_length=0: path tracing through
    the wavefront pipeline)."""
    import hybridgi
    scene = hybridgi.cornell_box() if scene_path is None else hybridgi.load_file(scene_path)
    scene.camera.width, scene.camera.height = WIDTH, HEIGHT
    scene.integrator.max_depth = MAX_DEPTH
    scene.integrator.absorption = absorption
    for k, v in integrator.items():
        setattr(scene.integrator, k, v)
    hybridgi.Session(scene, seed=0).render_pass(spp=1)  # warm-up (page-in, thread pool start)
    times, mrays, imgs = [], [], []
    for i in range(repeats):
        s = hybridgi.Session(scene, seed=i + 1)  # built outside the clock: loading/BVH excluded
        t0 = time.perf_counter()
        s.render_pass(spp=spp)
        imgs.append(s.image())
        times.append(time.perf_counter() - t0)
        mrays.append(s.stats["mrays_per_s"])
    print(f"  hybridgi  {scene_path or 'cbox'} (absorption {absorption}{', ' if integrator else ''}"
          f"{', '.join(f'{k} {v}' for k, v in integrator.items())}): times {[round(x, 3) for x in times]}", flush=True)
    t = statistics.median(times)
    return {"time_s": t, "samples_per_s": WIDTH * HEIGHT * spp / t, "mrays_per_s": statistics.median(mrays),
            "var": _pixel_variance(imgs)}


def _cpu():
    try:
        return next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        return platform.machine()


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
        m = bench_hybridgi(SCENES[name], a.spp, a.repeats)
        w = bench_hybridgi(SCENES[name], a.spp, a.repeats, type="bdpt", light_length=0)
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
