#!/usr/bin/env python3
"""Volumetric path tracing benchmark: hybridgi `volpath` vs. Mitsuba 3 (llvm_ad_rgb) `volpath`, same files.

Each scene is one Mitsuba 3 XML file in bench/scenes/media/ that both renderers load (Mitsuba's
mi.load_file, hybridgi.load_file), so geometry, media, max_depth and rr_depth (5, Russian roulette as
Mitsuba's) are the same by construction:
  smoke_room  the Cornell box with a heterogeneous smoke plume (40^3 .vol grid, HG g = 0.4) behind a
              null box; exported from the built-in `smoke-room` (scripts/export_mitsuba_xml.py)
  aquarium    a closed glass tank of blue scattering water (homogeneous, HG g = 0.6) with a sphere and
              a mesh in it, on a table; exported from the built-in `aquarium`; max_depth 16
  fog_room    the Cornell box and the camera inside thin homogeneous isotropic fog (hand-written)

Per scene, in one run (threads as --threads for both: dr.set_thread_count, Session(threads=)):
  1. reference: hybridgi (default) or Mitsuba at --ref-spp, in --ref-chunks seeded chunks (their spread
     gives the reference's standard error);
  2. agreement: the other renderer at --check-spp in chunks; 8x8-pixel blocks' means, a z per block
     against the two standard errors, and the channel means' ratio. Timings mean nothing if this fails.
  3. throughput: --repeats renders of --spp each, hybridgi and Mitsuba interleaved (a loaded machine
     slows both alike), after one warm-up each (Mitsuba JIT-compiles its kernels on the first render);
     scene loading and BVH builds are outside the clock; samples/s = pixels x spp / median time.
  hybridgi ends paths by Russian roulette only, as Mitsuba (its default; --eq16 adds rows with the
  paper's absorption event of eq. 16, which does less work per sample).
  4. equal time: hybridgi at the spp that takes Mitsuba's median time (spp x throughput ratio); RMSE of
     each render against the reference (median over the repeats), and the reference's own noise.
     efficiency ratio = (Mitsuba's MSE x time) / (hybridgi's MSE x time) from step 3's renders.

Usage: DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
       python3 bench/bench_volpath.py [--res 128] [--spp 16] [--repeats 5] [--threads 2]
                                      [--scenes smoke_room,aquarium,fog_room] [--ref hybridgi|mitsuba]
                                      [--ref-spp 4096] [--check-spp 512] [--out FILE]
"""
import argparse
import os
import platform
import statistics
import time
from pathlib import Path

# Before NumPy loads: OpenBLAS's worker threads otherwise spin after any large
# array operation and steal cores from both renderers' timed runs.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")

import numpy as np

HERE = Path(__file__).resolve().parent
MEDIA = HERE / "scenes" / "media"
SCENES = {n: MEDIA / f"{n}.xml" for n in ("smoke_room", "aquarium", "fog_room")}
BLOCK = 8


# ---------------------------------------------------------------- the two renderers
class Mitsuba:
    name = "mitsuba"

    def __init__(self, xml, res, threads):
        import drjit as dr
        import mitsuba as mi
        mi.set_variant("llvm_ad_rgb")
        dr.set_thread_count(threads)
        self.dr, self.mi = dr, mi
        self.scene = mi.load_file(str(xml), width=res, height=res)
        self.warm = set()

    def render(self, spp, seed):
        """(image float64 HxWx3, seconds). The first render at a sample count compiles its kernel: warm up."""
        if spp not in self.warm:
            np.array(self.mi.render(self.scene, spp=spp, seed=10 ** 6 + spp))
            self.warm.add(spp)
        t0 = time.perf_counter()
        img = self.mi.render(self.scene, spp=spp, seed=seed)
        self.dr.eval(img)
        img = np.array(img, dtype=np.float64)[..., :3]  # the clock stops once the image exists on the host
        return img, time.perf_counter() - t0


class Hybridgi:
    name = "hybridgi"

    def __init__(self, xml, res, threads, absorption=False):
        """absorption False: paths end by Russian roulette only, as Mitsuba's (the same work per sample);
        True: the paper's component choice with its absorption event (eq. 16)."""
        import hybridgi
        self.hg = hybridgi
        self.scene = hybridgi.load_file(str(xml))
        self.scene.camera.width = self.scene.camera.height = res
        self.scene.integrator.absorption = absorption
        self.name = "hybridgi" if not absorption else "hybridgi eq. 16"
        self.threads = threads
        hybridgi.Session(self.scene, seed=0, threads=threads).render_pass(spp=1)  # warm-up: page-in, thread pool

    def render(self, spp, seed):
        s = self.hg.Session(self.scene, seed=seed, threads=self.threads)  # set_scene + BVH outside the clock
        t0 = time.perf_counter()
        s.render_pass(spp=spp)
        img = s.image()[..., :3].astype(np.float64)
        return img, time.perf_counter() - t0


def chunked(r, spp_total, chunks, seed0):
    """Mean of `chunks` independent renders and its per-pixel standard error."""
    per = max(1, spp_total // chunks)
    imgs = np.stack([r.render(per, seed0 + k)[0] for k in range(chunks)])
    return imgs.mean(0), imgs.std(0, ddof=1) / np.sqrt(chunks)


def block_z(a, se_a, b, se_b):
    """z of each BLOCK x BLOCK block mean (per channel): the difference over the combined standard error."""
    h, w, _ = a.shape
    hb, wb = h // BLOCK, w // BLOCK

    def blocks(x):
        return x[:hb * BLOCK, :wb * BLOCK].reshape(hb, BLOCK, wb, BLOCK, 3)

    d = blocks(a - b).mean((1, 3))
    var = (blocks(se_a ** 2) + blocks(se_b ** 2)).sum((1, 3)) / BLOCK ** 4
    return d / np.sqrt(np.maximum(var, 1e-30))


def rmse(img, ref):
    return float(np.sqrt(np.mean((img - ref) ** 2)))


def _cpu():
    try:
        return next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        return platform.machine()


def bench_scene(name, a):
    xml = SCENES[name]
    mit, hyb = Mitsuba(xml, a.res, a.threads), Hybridgi(xml, a.res, a.threads)
    ref_r, chk_r = (hyb, mit) if a.ref == "hybridgi" else (mit, hyb)
    out = []

    t0 = time.perf_counter()
    ref, ref_se = chunked(ref_r, a.ref_spp, a.ref_chunks, 5000)
    chk, chk_se = chunked(chk_r, a.check_spp, a.ref_chunks, 9000)
    z = block_z(chk, chk_se, ref, ref_se)
    ratio = chk.mean((0, 1)) / np.maximum(ref.mean((0, 1)), 1e-30)
    ref_noise = float(np.sqrt(np.mean(ref_se ** 2)))
    print(f"  {name}: reference {ref_r.name} {a.ref_spp} spp; check {chk_r.name} {a.check_spp} spp: "
          f"channel ratio {np.round(ratio, 4)}, block |z| max {np.abs(z).max():.2f}, mean z^2 {np.mean(z ** 2):.2f} "
          f"({z.size} blocks x channels) [{time.perf_counter() - t0:.0f} s]", flush=True)

    modes = [hyb] + ([Hybridgi(xml, a.res, a.threads, absorption=True)] if a.eq16 else [])
    for h in modes:
        times = {h.name: [], "mitsuba": []}
        errs = {h.name: [], "mitsuba": []}
        for i in range(a.repeats):  # interleaved: load on the shared machine hits both alike
            for r in (h, mit):
                img, dt = r.render(a.spp, 100 + i)
                times[r.name].append(dt)
                errs[r.name].append(rmse(img, ref))
        th, tm = statistics.median(times[h.name]), statistics.median(times["mitsuba"])
        print(f"  {name}: times {h.name} {[round(x, 3) for x in times[h.name]]}, "
              f"mitsuba {[round(x, 3) for x in times['mitsuba']]}", flush=True)
        px = a.res * a.res
        rate_h, rate_m = px * a.spp / th, px * a.spp / tm
        mse_h, mse_m = statistics.median(errs[h.name]) ** 2, statistics.median(errs["mitsuba"]) ** 2
        eff = (mse_m * tm) / (mse_h * th)

        spp_eq = max(1, round(a.spp * rate_h / rate_m))  # hybridgi's samples in Mitsuba's median time
        eq_err, eq_t = [], []
        for i in range(a.repeats):
            img, dt = h.render(spp_eq, 200 + i)
            eq_err.append(rmse(img, ref))
            eq_t.append(dt)
        out.append(dict(name=name, mode=h.name, ref=ref_r.name, ratio=ratio, zmax=float(np.abs(z).max()),
                        z2=float(np.mean(z ** 2)), rate_h=rate_h, rate_m=rate_m, eff=eff, spp_eq=spp_eq,
                        t_eq=statistics.median(eq_t), tm=tm, rmse_m=statistics.median(errs["mitsuba"]),
                        rmse_h_eq=statistics.median(eq_err), ref_noise=ref_noise))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--ref", choices=["hybridgi", "mitsuba"], default="hybridgi")
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--ref-chunks", type=int, default=8)
    ap.add_argument("--check-spp", type=int, default=512)
    ap.add_argument("--eq16", action="store_true",
                    help="also time the paper's termination (eq. 16's absorption event; not like for like)")
    ap.add_argument("--out")
    a = ap.parse_args()

    rows = [f"{a.res}x{a.res}, {a.spp} spp per timed render, median of {a.repeats} interleaved renders, "
            f"{a.threads} threads each ({_cpu()}, {os.cpu_count()} cores); volpath, the files' max_depth, "
            f"rr_depth 5; reference: {a.ref} at {a.ref_spp} spp. Agreement: the other renderer at {a.check_spp} spp, "
            f"{BLOCK}x{BLOCK} block z-test.", "",
            "| scene | hybridgi mode | channel means ratio (check / ref) | block max abs z / mean z^2 | hybridgi Msamples/s "
            "| Mitsuba 3 llvm Msamples/s | samples/s ratio | RMSE at Mitsuba's time: Mitsuba / hybridgi (spp) "
            "| reference noise | efficiency ratio |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    results = [r for name in a.scenes.split(",") for r in bench_scene(name, a)]
    for r in results:
        mode = "rr only" if r["mode"] == "hybridgi" else "eq. 16"
        rows.append(f"| {r['name']} | {mode} | {' '.join(f'{x:.3f}' for x in r['ratio'])} "
                    f"| {r['zmax']:.2f} / {r['z2']:.2f} | {r['rate_h'] / 1e6:.3f} | {r['rate_m'] / 1e6:.3f} "
                    f"| {r['rate_h'] / r['rate_m']:.2f} | {r['rmse_m']:.4f} / {r['rmse_h_eq']:.4f} ({r['spp_eq']} spp, "
                    f"{r['t_eq']:.2f} s vs {r['tm']:.2f} s) | {r['ref_noise']:.4f} | {r['eff']:.2f} |")
    table = "\n".join(rows)
    print("\n" + table)
    if a.out:
        Path(a.out).write_text(table + "\n")


if __name__ == "__main__":
    main()
