#!/usr/bin/env python3
"""Cluster rendering (hybridgi.cluster, docs/cluster.md): 1 worker against 2 workers on this machine, the
scaling efficiency, and the per-batch costs (shipping the scene to the object store, the workers' start
with their BVH build, the reply's transfer and the exact merge), for the Cornell box and a 1M-triangle
scene (the Cornell box with its large box replaced by a tessellated sphere of --tris triangles).

Ray listens on every interface, so this script re-runs itself under `unshare -n` (a network namespace with
only loopback; issue #18's network rules) and starts one local Ray instance there with 2 CPUs, which every
render attaches to. Each configuration runs --repeats times, interleaved; medians are printed (the machine
is shared). The single-process Session with 1 thread is the baseline. Not a test.

    PYTHONPATH=src python3 bench/bench_cluster.py [--repeats 3] [--res 128] [--spp 32] [--tris 1000000] [--json out.json]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def _in_private_netns() -> bool:
    with open("/proc/net/dev") as f:
        return [ln.split(":", 1)[0].strip() for ln in f.read().splitlines()[2:]] == ["lo"]


if __name__ == "__main__" and not _in_private_netns():
    if os.environ.get("HYBRIDGI_BENCH_NETNS"):
        sys.exit("bench_cluster: still outside a loopback-only network namespace; not starting Ray")
    env = dict(os.environ, HYBRIDGI_BENCH_NETNS="1", PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    cmd = "ip link set lo up && exec " + " ".join([sys.executable, os.path.abspath(__file__)] + [
        "'" + a.replace("'", "'\\''") + "'" for a in sys.argv[1:]])
    sys.exit(subprocess.call(["unshare", "-n", "sh", "-c", cmd], env=env))

import numpy as np  # noqa: E402

import hybridgi as hg  # noqa: E402
from hybridgi.math.transform import scale, translate  # noqa: E402


def sphere_mesh(n_tris: int) -> hg.MeshKernel:
    """A UV sphere of about n_tris triangles (2 per grid cell), unit radius."""
    m = max(4, int(round((n_tris / 2) ** 0.5)))
    th = np.linspace(0, np.pi, m + 1)
    ph = np.linspace(0, 2 * np.pi, m + 1)
    t, p = np.meshgrid(th, ph, indexing="ij")
    pos = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    i = np.arange(m)[:, None] * (m + 1) + np.arange(m)[None, :]
    a, b, c, d = i, i + 1, i + m + 1, i + m + 2
    tri = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    return hg.MeshKernel(pos.astype(np.float32), tri.astype(np.uint32), normals=pos.astype(np.float32),
                         source="bench sphere")


def scene(name: str, res: int, tris: int) -> hg.Scene:
    sc = hg.cornell_box()
    sc.camera.width = sc.camera.height = res
    sc.integrator.max_depth = 5
    if name == "mesh1m":
        n = next(c for c in sc.root.children if c.name == "large-box")
        n.kernel = sphere_mesh(tris)
        n.transform = translate([-0.33, -0.68, -0.28]) @ scale(0.32)
    return sc


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--tris", type=int, default=1_000_000)
    ap.add_argument("--scenes", default="cbox,mesh1m")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    import ray
    from hybridgi.cluster import render_cluster
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(address="local", num_cpus=2, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    out = {"args": vars(args), "scenes": {}}
    for name in args.scenes.split(","):
        sc = scene(name, args.res, args.tris)
        runs = {"local": [], 1: [], 2: []}
        ref = None
        for _ in range(args.repeats):
            t = time.perf_counter()
            s = hg.Session(sc, seed=1, threads=1)
            build = time.perf_counter() - t
            t, c = time.perf_counter(), time.process_time()
            s.render_pass(args.spp)
            runs["local"].append({"render_s": time.perf_counter() - t, "cpu_s": time.process_time() - c,
                                  "build_s": build,
                                  "primitives": s.stats["primitives"]})
            ref = s.film_sums().digest()
            for w in (1, 2):
                r = render_cluster(sc, spp=args.spp, workers=w, seed=1)
                assert r.sums.digest() == ref, "cluster film differs from the single-process one"
                st = r.stats
                runs[w].append({k: st[k] for k in ("wall_s", "arrays_s", "ship_s", "scene_bytes", "start_s", "loop_s", "merge_s", "get_s",
                                                   "render_s", "cpu_s", "batches", "samples_per_s")})
        med = lambda rows, k: statistics.median(r[k] for r in rows)  # noqa: E731
        res = {"primitives": runs["local"][0]["primitives"], "local_render_s": med(runs["local"], "render_s"),
               "local_build_s": med(runs["local"], "build_s"), "local_cpu_s": med(runs["local"], "cpu_s")}
        for w in (1, 2):
            rows = runs[w]
            b = med(rows, "batches")
            res[f"w{w}"] = {k: med(rows, k) for k in rows[0]}
            # time the workers were not rendering, per batch: scheduling, transfer, merge, the idle tail
            res[f"w{w}"]["overhead_per_batch_s"] = statistics.median(
                (r["loop_s"] * w - r["render_s"]) / r["batches"] for r in rows)
            res[f"w{w}"]["merge_per_batch_ms"] = 1e3 * med(rows, "merge_s") / b
            res[f"w{w}"]["get_per_batch_ms"] = 1e3 * med(rows, "get_s") / b
        res["efficiency_loop"] = res["w1"]["loop_s"] / (2 * res["w2"]["loop_s"])
        res["efficiency_wall"] = res["w1"]["wall_s"] / (2 * res["w2"]["wall_s"])
        res["speedup_loop"] = res["w1"]["loop_s"] / res["w2"]["loop_s"]
        res["loadavg_1min"] = os.getloadavg()[0]  # other jobs on the machine: 2 workers need 2 free cores
        out["scenes"][name] = res
        print(f"{name}: {res['primitives']} primitives, {args.res}x{args.res}, {args.spp} spp, "
              f"{args.repeats} repeats (medians); load average {res['loadavg_1min']:.1f} on {os.cpu_count()} cores")
        print(f"  single process, 1 thread: render {res['local_render_s']:.3f} s ({res['local_cpu_s']:.3f} s CPU; "
              f"scene + BVH {res['local_build_s']:.3f} s)")
        for w in (1, 2):
            r = res[f"w{w}"]
            print(f"  {w} worker(s): wall {r['wall_s']:.3f} s = arrays {r['arrays_s']:.3f} + ship {r['ship_s']:.3f} "
                  f"({r['scene_bytes'] / 1e6:.1f} MB) + start/BVH {r['start_s']:.3f} "
                  f"+ render loop {r['loop_s']:.3f}; {r['batches']:.0f} batches, worker render {r['render_s']:.3f} s "
                  f"({r['cpu_s']:.3f} s CPU); "
                  f"per batch: overhead {1e3 * r['overhead_per_batch_s']:.1f} ms, get {r['get_per_batch_ms']:.2f} ms, "
                  f"merge {r['merge_per_batch_ms']:.2f} ms")
        print(f"  2 vs 1 worker: speedup {res['speedup_loop']:.2f} (render loop), efficiency "
              f"{100 * res['efficiency_loop']:.0f}% (loop), {100 * res['efficiency_wall']:.0f}% (wall)")
    ray.shutdown()
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
