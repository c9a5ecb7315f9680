"""Soak test (issue #20, item 5): resident memory over a long progressive render and over a
long dynamic-scene editing session must stay flat.

  python scripts/soak.py progressive --duration 3600 --out docs/img/soak_progressive
  python scripts/soak.py edits --edits 1000 --out docs/img/soak_edits

progressive: the Cornell box at a small size (--size, default 32x32) rendered pass after pass
(1 spp each, so a pass is short and the per-pass allocations are exercised many times), the
image read back every --readback passes as a viewer would. edits: the Cornell box plus mesh
nodes, --edits random edits mixed from set_transform / set_material / add_node / remove_node /
set_vertices, one pass after each.

VmRSS (/proc/self/status) is sampled over the run and written as CSV (<out>.csv) and a plot
(<out>.png, matplotlib from the bench extra). The verdict "flat": the least-squares slope of RSS
over the second half of the samples (the first half holds warm-up: allocator pools, first
builds, lazily created tables) is below --max-slope (KiB per minute for progressive, KiB per
edit for edits), and the second half's peak is within --max-growth KiB of the first half's
peak. Exit status 1 when not flat."""
from __future__ import annotations

import argparse
import csv
import gc
import sys
import time
from pathlib import Path

import numpy as np


def vm_rss_kib() -> int:
    """Resident set size of this process in KiB (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def small_cornell_box(size: int):
    import hybridgi as hg
    scene = hg.cornell_box()
    scene.camera.width = scene.camera.height = size
    return scene


def slope(x, y) -> float:
    """Least-squares slope of y over x."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if len(x) < 2 or np.ptp(x) == 0:
        return 0.0
    return float(np.polyfit(x, y, 1)[0])


def verdict(xs, rss, max_slope, max_growth):
    """(flat, slope over the second half, growth of the second half's peak over the first's)."""
    h = len(xs) // 2
    s = slope(xs[h:], rss[h:])
    growth = max(rss[h:]) - max(rss[:h]) if h else 0
    return s < max_slope and growth <= max_growth, s, growth


def run_progressive(args, rows):
    import hybridgi as hg
    s = hg.Session(small_cornell_box(args.size), seed=args.seed, threads=args.threads)
    t0 = time.monotonic()
    next_sample = 0.0
    passes = 0
    while True:
        now = time.monotonic() - t0
        if now >= next_sample:
            rows.append({"t_s": round(now, 2), "step": passes, "spp": s.spp, "rss_kib": vm_rss_kib(),
                         "py_objects": len(gc.get_objects())})
            next_sample += args.interval
            if now >= args.duration:
                break
        s.render_pass(spp=1)
        passes += 1
        if passes % args.readback == 0:
            img = s.image()
            if not np.all(np.isfinite(img)):
                raise RuntimeError(f"non-finite pixels after {passes} passes")
    return "t_min", [r["t_s"] / 60 for r in rows]


def run_edits(args, rows):
    import hybridgi as hg
    from hybridgi.scene import shapes
    rng = np.random.default_rng(args.seed)
    scene = small_cornell_box(args.size)
    cube = shapes.cube()
    # a deformable mesh node: a subdivided-looking cube is enough, set_vertices keeps its topology
    blob = hg.MeshKernel(cube.positions * 0.2, cube.indices, normals=cube.normals)
    base_pos = blob.positions.copy()
    scene.add_node(hg.Node("blob", kernel=blob, material=hg.Material("blob", reflectance=0.5)))
    s = hg.Session(scene, seed=args.seed, threads=args.threads)
    s.render_pass(spp=1)
    walls = ["floor", "ceiling", "back", "green-wall", "red-wall", "small-box", "large-box", "blob"]
    extras: list[str] = []
    counts = dict.fromkeys(("set_transform", "set_material", "add_node", "remove_node", "set_vertices"), 0)
    t0 = time.monotonic()
    serial = 0

    def material(k):
        kind = rng.integers(3)
        rgb = tuple(rng.uniform(0.05, 0.9, 3))
        if kind == 0:
            return hg.Material(f"m{k}", reflectance=rgb)
        if kind == 1:
            return hg.Material(f"m{k}", type="bsdf", components=[
                {"type": "oren_nayar", "weight": rgb, "sigma": float(rng.uniform(0, 1))}])
        tex = hg.Texture(texels=rng.uniform(0, 1, (8, 8, 4)).astype(np.float32), name=f"t{k}")
        return hg.Material(f"m{k}", type="bsdf", components=[
            hg.Component("lambert", weight=rgb, weight_texture=tex),
            hg.Component("ward", weight=(0.05, 0.05, 0.05), params={"alpha_x": float(rng.uniform(0.05, 0.5))})])

    rows.append({"t_s": 0.0, "step": 0, "spp": s.spp, "rss_kib": vm_rss_kib(), "py_objects": len(gc.get_objects())})
    for i in range(1, args.edits + 1):
        op = rng.choice(list(counts))
        if op == "add_node" and len(extras) >= 8:
            op = "remove_node"
        if op == "remove_node" and not extras:
            op = "add_node"
        if op == "set_transform":
            name = rng.choice(["small-box", "large-box", "blob"] + extras)
            node = scene.find(str(name))
            m = node.transform.copy()
            m[:3, 3] += rng.normal(0, 0.02, 3)
            m[:3, 3] = np.clip(m[:3, 3], -0.8, 0.8)
            scene.set_transform(node, m)
        elif op == "set_material":
            scene.set_material(str(rng.choice(walls + extras)), material(i))
        elif op == "add_node":
            serial += 1
            name = f"extra{serial}"
            if rng.integers(2):
                k = hg.MeshKernel(cube.positions, cube.indices, normals=cube.normals)
            else:
                from hybridgi.scene.analytic.sphere import SphereKernel
                k = SphereKernel((0.0, 0.0, 0.0), 1.0)
            m = np.diag([0.1, 0.1, 0.1, 1.0])
            m[:3, 3] = rng.uniform(-0.7, 0.7, 3)
            scene.add_node(hg.Node(name, kernel=k, transform=m, material=material(i)))
            extras.append(name)
        elif op == "remove_node":
            scene.remove_node(extras.pop(int(rng.integers(len(extras)))))
        else:
            p = base_pos.copy()
            p[:, 1] += 0.03 * np.sin(7 * p[:, 0] + 0.1 * i)
            scene.set_vertices("blob", p.astype(np.float32))
        counts[op] += 1
        s.render_pass(spp=1)
        if not np.all(np.isfinite(s.image())):
            raise RuntimeError(f"non-finite pixels after edit {i} ({op})")
        if i % args.sample_every == 0 or i == args.edits:
            rows.append({"t_s": round(time.monotonic() - t0, 2), "step": i, "spp": s.spp, "rss_kib": vm_rss_kib(),
                         "py_objects": len(gc.get_objects())})
    print("edits:", counts, "bvh builds/refits:", s._bvh_counts)
    return "edit", [r["step"] for r in rows]


def plot(path, xs, xlabel, rss, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 2.6), dpi=90)
    ax.plot(xs, np.asarray(rss) / 1024, lw=1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("VmRSS (MiB)")
    ax.set_title(title, fontsize=9)
    lo, hi = min(rss) / 1024, max(rss) / 1024
    ax.set_ylim(lo - max(1.0, 0.1 * lo), hi + max(1.0, 0.1 * lo))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["progressive", "edits"])
    ap.add_argument("--duration", type=float, default=3600, help="progressive: seconds (default 3600)")
    ap.add_argument("--interval", type=float, default=10, help="progressive: seconds between RSS samples")
    ap.add_argument("--readback", type=int, default=100, help="progressive: read the image every N passes")
    ap.add_argument("--edits", type=int, default=1000, help="edits: how many (default 1000)")
    ap.add_argument("--sample-every", type=int, default=5, help="edits: sample RSS every N edits")
    ap.add_argument("--size", type=int, default=32, help="image width = height (default 32)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-slope", type=float, default=None,
                    help="flat if the second half's RSS slope is below this (KiB/min progressive, default 32; "
                         "KiB/edit edits, default 1)")
    ap.add_argument("--max-growth", type=float, default=2048, help="KiB (default 2048)")
    ap.add_argument("--out", type=Path, required=True, help="output prefix: writes <out>.csv and <out>.png")
    args = ap.parse_args(argv)
    max_slope = args.max_slope if args.max_slope is not None else (32.0 if args.mode == "progressive" else 1.0)
    rows: list[dict] = []
    t0 = time.monotonic()
    xlabel, xs = (run_progressive if args.mode == "progressive" else run_edits)(args, rows)
    rss = [r["rss_kib"] for r in rows]
    flat, s, growth = verdict(xs, rss, max_slope, args.max_growth)
    unit = "KiB/min" if args.mode == "progressive" else "KiB/edit"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out.with_suffix(".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    summary = (f"{args.mode}: {rows[-1]['step']} {'passes' if args.mode == 'progressive' else 'edits'} in "
               f"{time.monotonic() - t0:.0f} s, {len(rows)} samples; RSS start {rss[0] / 1024:.1f} MiB, "
               f"peak {max(rss) / 1024:.1f} MiB, end {rss[-1] / 1024:.1f} MiB; second-half slope {s:.2f} {unit} "
               f"(limit {max_slope}), second-half peak - first-half peak {growth} KiB (limit {args.max_growth:.0f}); "
               f"Python objects {rows[0]['py_objects']} -> {rows[-1]['py_objects']}: {'FLAT' if flat else 'NOT FLAT'}")
    plot(args.out.with_suffix(".png"), xs, "minutes" if args.mode == "progressive" else "edits", rss,
         f"{args.mode}: {'flat' if flat else 'NOT flat'}, slope {s:.2f} {unit}")
    print(summary)
    return 0 if flat else 1


if __name__ == "__main__":
    sys.exit(main())
