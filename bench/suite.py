#!/usr/bin/env python3
"""The benchmark suite of issue #19: the paper's Table 1 scenes with our columns, in one command.

Per scene found under --shared (default ../shared/scenes next to the repository; the scenes themselves are
third-party data, never in the repo): triangles; BVH build ms (ours: the Session's binned SAH + collapse,
Embree 3 at RTC_BUILD_QUALITY_MEDIUM and HIGH); path tracing at 800x600, depth 10 (MRays/s, Msamples/s, and
the ratios to Mitsuba 3 llvm_ad_rgb that bench_render.py measures: samples/s like for like, termination by
Russian roulette only, and equal-quality efficiency 1 / (variance x time) with hybridgi's defaults: Sobol, roulette only);
the traversal ratio to Embree on the same rays (primary, diffuse second-bounce and shadow rays; ours
against rtcIntersect1/rtcOccluded1 and, for the coherent sets, against 8-ray packets); bytes per
triangle (geometry + BVH); a GPU column (--device cuda); and the paper's GTX 560 figures beside.
Medians of --repeats runs; both renderers and Embree on --threads threads (default 2), in the same run.

Dependencies (beyond hybridgi's): Mitsuba 3 (pip `mitsuba`, the llvm variant needs libLLVM:
DRJIT_LIBLLVM_PATH is set to Debian's libLLVM-19 if unset and present; --no-mitsuba skips it), and for the
Embree columns g++ with OpenMP and Embree 3 (Debian: `apt-get install -y libembree-dev`): the suite compiles
bench/embree/embree_rays.cpp on first use into --cache (default ~/.cache/hybridgi-bench); without them the
Embree columns are "-" and a line says why. Ray sets and their file format: bench/raysets.py.

Usage: python bench/suite.py [--scenes sibenik,cbox,...] [--spp 16] [--repeats 3] [--rays 480000]
                             [--no-mitsuba] [--no-embree] [--device cpu|cuda] [--out FILE.md] [--json FILE]
                             [--shared DIR] [--cache DIR] [--threads 2] [--min-time 0.25]
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
if any((HERE.parent / "src" / "hybridgi").glob("_core*")):  # a dev build linked into the source tree
    sys.path.insert(0, str(HERE.parent / "src"))  # (never otherwise: tests import this module, and a src/ without
    # its _core would shadow the installed package for every later import in their process)

from _common import HEIGHT, MAX_DEPTH, WIDTH, _cpu, bench_hybridgi, bench_mitsuba  # noqa: E402  (sets OPENBLAS)
from raysets import FLAG_COHERENT  # noqa: E402

import numpy as np  # noqa: E402

SHARED = HERE.parent.parent / "shared" / "scenes"
LLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"
EMBREE_SRC = HERE / "embree" / "embree_rays.cpp"
EMBREE_FLAGS = ["-O3", "-march=native", "-fopenmp", "-std=c++17"]

# The paper's Table 1 (GTX 560, 800x600, path tracing depth 10), MRays/s.
PAPER_GTX560 = {"sponza": "28–38", "sibenik": "40", "conference": "37", "fairy_forest": "112",
                "san_miguel": "20–23", "ruins": "41"}


@dataclass
class Spec:
    key: str
    label: str
    files: tuple = ()  # relative to --shared: any one of them (first found) makes the scene available
    note: str = ""


SPECS = [
    Spec("sponza", "Sponza (Crytek)", note="not in ../shared (SEED-BENCHMARK-SCENES.md)"),
    Spec("sibenik", "Sibenik", ("sibenik/sibenik.obj",)),
    Spec("conference", "Conference", ("conference/conference_331179_derived.obj", "conference/conference.zip")),
    Spec("fairy_forest", "Fairy Forest", note="not in ../shared (SEED-BENCHMARK-SCENES.md)"),
    Spec("san_miguel", "San Miguel", note="not in ../shared (SEED-BENCHMARK-SCENES.md)"),
    Spec("ruins", "Ruins", note="not in ../shared (SEED-BENCHMARK-SCENES.md)"),
    Spec("cbox", "Cornell box"),
    Spec("bunny_buddha", "bunny + buddha", ("mitsuba-data/common/meshes/bunny.ply",
                                            "stanford-happy-buddha-100k/stanford-buddha.obj")),
    Spec("hybrid", "hybrid (Fig. 8 room)"),
    Spec("torus1m", "torus 1M (procedural)"),
]
KEYS = [s.key for s in SPECS]


@dataclass
class Row:
    """One table row; None fields print as "-"."""
    key: str
    label: str
    found: bool = False
    note: str = ""
    triangles: int | None = None
    primitives: int | None = None
    build_ms: float | None = None
    embree_build_ms: tuple | None = None  # (medium, high)
    mrays: float | None = None
    msamples: float | None = None
    mitsuba_ratio: float | None = None
    efficiency_ratio: float | None = None
    traversal: dict = field(default_factory=dict)  # set -> {"ours", "query", "hits", "embree": {q: {...}}}
    bytes_per_tri: float | None = None
    gpu_mrays: float | None = None
    notes: list = field(default_factory=list)


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


# ------------------------------------------------------------------ scenes
def _scene_json(mesh_file, camera, light, face_normals=False, reflectance=0.6):
    """A one-mesh scene with one rectangular area light facing down (-y), two-sided grey diffuse walls."""
    return {
        "version": 1,
        "camera": {"type": "perspective", "fov": camera["fov"], "fov_axis": "x", "width": WIDTH, "height": HEIGHT,
                   "to_world": [{"look_at": {"origin": camera["origin"], "target": camera["target"], "up": [0, 1, 0]}}]},
        "integrator": {"type": "path", "max_depth": MAX_DEPTH},
        "materials": {"grey": {"type": "diffuse", "reflectance": [reflectance] * 3, "two_sided": True},
                      "lamp": {"type": "diffuse", "reflectance": [0.0] * 3}},
        "kernels": {"mesh": {"type": "mesh", "file": str(mesh_file), **({"face_normals": True} if face_normals else {})},
                    "rect": {"type": "rectangle"}},
        "nodes": [{"name": "mesh", "kernel": "mesh", "material": "grey"},
                  {"name": "light", "kernel": "rect", "material": "lamp",
                   "transform": [{"translate": light["center"]}, {"rotate": {"axis": [1, 0, 0], "angle": 90}},
                                 {"scale": [light["half"][0], light["half"][1], 1]}],
                   "emitter": {"type": "area", "radiance": [light["radiance"]] * 3}}],
    }


# Sibenik (y up, nave along +x, floor near y = -12): from the west end of the nave towards the altar;
# a 16 x 5 rectangle light hangs below the nave vault (docs/benchmarks.md, "Benchmark suite").
SIBENIK_VIEW = {"fov": 75, "origin": [-17, -10, 0], "target": [0, -8, 0]}
SIBENIK_LIGHT = {"center": [0, 2, 0], "half": [8, 2.5], "radiance": 8.0}
# Conference (y up, scene units ~ 3 mm, floor at y = 0, ceiling 650): from a corner over the table; an
# 800 x 500 rectangle light just below the ceiling. Flat shading: the derived OBJ has no normals.
CONFERENCE_VIEW = {"fov": 70, "origin": [1150, 350, 450], "target": [0, 100, -300]}
CONFERENCE_LIGHT = {"center": [150, 630, -200], "half": [400, 250], "radiance": 6.0}


def conference_from_zip(zpath: Path, out: Path) -> Path:
    """The derived OBJ's geometry from the original archive (conference/conference.bin: C arrays
    `float conference_vertices[]` and `unsigned int conference_indices[]`), written as binary PLY."""
    with zipfile.ZipFile(zpath) as z:
        name = next(n for n in z.namelist() if n.endswith("conference.bin"))
        text = z.read(name).decode("latin-1")
    def array(ident):
        m = re.search(ident + r"\s*\[\s*\]\s*=\s*\{(.*?)\}", text, re.S)
        if not m:
            raise ValueError(f"{zpath}: no array {ident} in {name}")
        return m.group(1)
    v = np.array(re.findall(r"[-+0-9.eE]+", array("conference_vertices")), np.float32).reshape(-1, 3)
    i = np.array(re.findall(r"\d+", array("conference_indices")), np.uint32).reshape(-1, 3)
    write_ply(out, v, i)
    return out


def write_ply(path: Path, positions, indices) -> None:
    """Binary little-endian PLY (vertex x y z float, face list uchar int), read by hybridgi and Mitsuba alike."""
    positions = np.ascontiguousarray(positions, "<f4")
    faces = np.zeros(len(indices), [("n", "u1"), ("v", "<i4", (3,))])
    faces["n"], faces["v"] = 3, indices
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(positions)}\nproperty float x\n"
            f"property float y\nproperty float z\nelement face {len(indices)}\n"
            "property list uchar int vertex_indices\nend_header\n")
    with open(path, "wb") as f:
        f.write(head.encode("ascii"))
        f.write(positions.tobytes())
        f.write(faces.tobytes())


def torus_mesh(nu=1000, nv=500, R=1.0, r=0.35):
    """tests/test_ploc.py's bumpy torus grid (2 nu nv triangles: 1M at the defaults; bench_bvh.py's torus1m)."""
    sys.path.insert(0, str(HERE.parent / "tests"))
    from test_ploc import torus
    return torus(nu, nv, R, r)


def scene_path(spec: Spec, shared: Path, cache: Path):
    """The scene file both renderers load (written into the cache where the suite makes it), None for the
    Cornell box (hybridgi.cornell_box() and mitsuba.cornell_box()); raises FileNotFoundError naming the file."""
    if spec.key == "cbox":
        return None
    if spec.key == "hybrid":  # the repo's own Fig. 8 room (src/hybridgi/scenes/fig8_room.json)
        return HERE.parent / "src" / "hybridgi" / "scenes" / "fig8_room.json"
    if spec.key == "torus1m":
        ply = cache / "torus1m.ply"
        if not ply.exists():
            write_ply(ply, *torus_mesh())
        d = _scene_json(ply, {"fov": 50, "origin": [0, -3.2, 2.4], "target": [0, 0, 0]},
                        {"center": [0, 0, 2.5], "half": [1.5, 1.5], "radiance": 6.0})
        d["camera"]["to_world"][0]["look_at"]["up"] = [0, 0, 1]
        # the light faces -z (down onto the torus lying in the xy plane) and a floor below it
        d["nodes"][1]["transform"] = [{"translate": [0, 0, 2.5]}, {"rotate": {"axis": [1, 0, 0], "angle": 180}},
                                      {"scale": [1.5, 1.5, 1]}]
        d["nodes"].append({"name": "floor", "kernel": "rect", "material": "grey",
                           "transform": [{"translate": [0, 0, -0.5]}, {"scale": [4, 4, 1]}]})
        out = cache / "torus1m.json"
        out.write_text(json.dumps(d, indent=1))
        return out
    found = [shared / f for f in spec.files if (shared / f).exists()]
    if spec.key == "bunny_buddha":
        missing = [shared / f for f in spec.files if not (shared / f).exists()]
        if missing:
            raise FileNotFoundError(f"{missing[0]} not found")
        d = json.loads((HERE / "scenes" / "bunny_buddha.json").read_text())
        for k in d["kernels"].values():  # its files name ../shared/scenes relative to bench/scenes: use --shared
            if "file" in k and "shared/scenes/" in k["file"]:
                k["file"] = str(shared / k["file"].split("shared/scenes/", 1)[1])
        out = cache / "bunny_buddha.json"
        out.write_text(json.dumps(d, indent=1))
        return out
    if not found:
        raise FileNotFoundError(f"{shared / spec.files[0]} not found")
    mesh = found[0]
    if spec.key == "sibenik":
        d = _scene_json(mesh, SIBENIK_VIEW, SIBENIK_LIGHT)
    elif spec.key == "conference":
        if mesh.suffix == ".zip":
            ply = cache / "conference_331179.ply"
            mesh = ply if ply.exists() else conference_from_zip(mesh, ply)
        d = _scene_json(mesh, CONFERENCE_VIEW, CONFERENCE_LIGHT, face_normals=True)
    else:
        raise ValueError(spec.key)
    out = cache / f"{spec.key}.json"
    out.write_text(json.dumps(d, indent=1))
    return out


def load_scene(path):
    import hybridgi as hg
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. Sibenik's OBJ names an MTL that was never shipped
        s = hg.cornell_box() if path is None else hg.load_file(path)
    s.camera.width, s.camera.height = WIDTH, HEIGHT
    s.integrator.max_depth = MAX_DEPTH
    return s


# ------------------------------------------------------------------ geometry for Embree
def triangle_soup(session, scene):
    """World-space triangles of the scene for Embree: the mesh storage, plus each rectangle shape as the
    two triangles it is exactly. Returns (positions, indices, None), or (None, None, reason) when the
    scene has analytic shapes Embree's triangles cannot represent."""
    a = session._storages.arrays()
    P = [np.asarray(a["positions"], np.float32).reshape(-1, 3)]
    I = [np.asarray(a["indices"], np.uint32).reshape(-1, 3)]
    base = len(P[0])
    other = []
    for node in scene.nodes():
        k = node.kernel
        if k is None or hasattr(k, "indices"):
            continue
        kind = getattr(k, "type_name", type(k).__name__)
        if kind != "rectangle":
            other.append(kind)
            continue
        M = node.world_transform() @ k.object_matrix()
        c = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1]], np.float64) @ M[:3, :].T
        P.append(c.astype(np.float32))
        I.append(np.array([[0, 1, 2], [0, 2, 3]], np.uint32) + base)
        base += 4
    if other:
        return None, None, f"analytic shapes ({', '.join(sorted(set(other)))}) have no Embree triangles"
    return np.concatenate(P), np.concatenate(I), None


def wall_median(fn, repeats, min_s=0.25):
    """Median seconds per call over `repeats` samples after one warm-up call; a sample makes as many calls
    as the warm-up says fill min_s (a pass of a few ms on a busy machine is otherwise measured in
    scheduler time slices; embree_rays.cpp does the same)."""
    t0 = time.perf_counter()
    fn()
    k = max(1, int(np.ceil(min_s / max(time.perf_counter() - t0, 1e-6))))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(k):
            out = fn()
        ts.append((time.perf_counter() - t0) / k)
    return statistics.median(ts), out


def time_ours(session, sets, repeats, min_s=0.25):
    """Session.ray_intersect / ray_test on each set (the C++ loop runs with the GIL released): MRays/s,
    the median of `repeats` samples after one warm-up, and the hit fraction."""
    res = {}
    for s in sets:
        if s.query == "any":
            fn = lambda s=s: session.ray_test(s.origins, s.directions, s.tmax)  # noqa: E731
        else:
            fn = lambda s=s: session.ray_intersect(s.origins, s.directions, s.tmax)  # noqa: E731
        t, out = wall_median(fn, repeats, min_s)
        hits = out if s.query == "any" else np.isfinite(out["t"])
        res[s.name] = {"ours": len(s.origins) / t / 1e6, "query": s.query, "rays": len(s.origins),
                       "hits": float(np.mean(hits)) if len(s.origins) else 0.0, "embree": {}}
        if s.flags & FLAG_COHERENT:  # the packet query (coherent=True), against Embree's 8-ray packets
            if s.query == "any":
                fp = lambda s=s: session.ray_test(s.origins, s.directions, s.tmax, coherent=True)  # noqa: E731
            else:
                fp = lambda s=s: session.ray_intersect(s.origins, s.directions, s.tmax, coherent=True)  # noqa: E731
            tp, _ = wall_median(fp, repeats, min_s)
            res[s.name]["ours_packet"] = len(s.origins) / tp / 1e6
    return res


# ------------------------------------------------------------------ Embree
def embree_binary(cache: Path):
    """Compile embree_rays.cpp once per source and flags into the cache; (path, None) or (None, reason)."""
    gxx = shutil.which(os.environ.get("CXX", "g++"))
    if not gxx:
        return None, "g++ not found (install g++ for the Embree columns)"
    if not Path("/usr/include/embree3/rtcore.h").exists() and not os.environ.get("EMBREE_INCLUDE"):
        return None, "Embree 3 headers not found (apt-get install -y libembree-dev)"
    key = hashlib.sha256(EMBREE_SRC.read_bytes() + (EMBREE_SRC.parent / "embree_scene.h").read_bytes()  # its helpers
                         + " ".join(EMBREE_FLAGS).encode()).hexdigest()[:12]
    exe = cache / f"embree_rays-{key}"
    if exe.exists():
        return exe, None
    cmd = [gxx, *EMBREE_FLAGS, str(EMBREE_SRC), "-o", str(exe), "-lembree3"]
    if os.environ.get("EMBREE_INCLUDE"):
        cmd[1:1] = ["-I" + os.environ["EMBREE_INCLUDE"]]
    log(f"compiling {EMBREE_SRC.name}: {' '.join(cmd)}")
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode:
        return None, f"compiling {EMBREE_SRC.name} failed (is libembree-dev installed?): {r.stderr.strip()[-300:]}"
    return exe, None


def run_embree(exe, ray_file, repeats, threads, min_s=0.25):
    r = subprocess.run([str(exe), str(ray_file), str(repeats), str(threads), str(min_s)], capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"embree_rays failed: {r.stderr.strip()[-300:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------ one scene
def bytes_per_triangle(session):
    """(nodes + triangle/shape blocks that the wide traversal reads + positions + indices) / primitives,
    from the testing hook's arrays (their nbytes, so a change of layout is followed)."""
    from hybridgi._core import testing
    wa = testing.wide_arrays(session._core)
    nodes, blocks = wa[0], wa[1]  # the third, src, maps wide slots to BVH2 nodes for refit: not traversed
    a = session._storages.arrays()
    geo = np.asarray(a["positions"]).nbytes + np.asarray(a["indices"]).nbytes
    prims = max(int(session.stats.get("primitives", 0)), 1)
    return (nodes.nbytes + blocks.nbytes + geo) / prims, nodes.nbytes / prims, blocks.nbytes / prims


def bench_scene(spec: Spec, a, exe, embree_reason) -> Row:
    import hybridgi as hg
    from raysets import make_ray_sets, write_rays
    row = Row(spec.key, spec.label)
    try:
        path = scene_path(spec, Path(a.shared), Path(a.cache))
    except FileNotFoundError as e:
        row.note = f"not found: {e}"
        log(f"{spec.label}: {row.note}")
        return row
    row.found = True
    log(f"{spec.label}: loading {path or 'hybridgi.cornell_box()'}")
    scene = load_scene(path)
    builds, s = [], None
    for _ in range(a.repeats):
        s = hg.Session(scene, threads=a.threads, bvh_builder=a.bvh_builder)
        builds.append(s.stats["bvh_build_ms"])
    row.build_ms = statistics.median(builds)
    row.primitives = int(s.stats["primitives"])
    row.triangles = int(np.asarray(s._storages.arrays()["indices"]).reshape(-1, 3).shape[0])
    row.bytes_per_tri, nb, bb = bytes_per_triangle(s)
    log(f"  {row.triangles} triangles, {row.primitives} primitives, build {row.build_ms:.1f} ms (median of "
        f"{builds}), {row.bytes_per_tri:.1f} B/primitive (nodes {nb:.1f}, blocks {bb:.1f})")

    # traversal: the same rays on both sides
    log(f"  ray sets ({a.rays} primary rays wanted)")
    sets, info = make_ray_sets(s, scene, a.rays)
    pos, idx, why = triangle_soup(s, scene)
    if why:
        row.notes.append(f"Embree: {why}; our traversal timed on the scene itself")
        trav_session = s
    else:
        root = hg.Node("root")  # one mesh node of exactly Embree's triangles
        root.add_child(hg.Node("soup", kernel=hg.MeshKernel(pos, idx)))
        trav_session = hg.Session(hg.Scene(root, camera=hg.Camera(width=8, height=8)), threads=a.threads,
                                  bvh_builder=a.bvh_builder)
    log("  timing Session.ray_intersect/ray_test: " + ", ".join(f"{x.name} {len(x.origins)}" for x in sets))
    row.traversal = time_ours(trav_session, sets, a.repeats, a.min_time)
    if not a.no_embree and exe and not why:
        rf = Path(a.cache) / f"rays-{spec.key}.bin"
        write_rays(rf, pos, idx, sets)
        log(f"  Embree on the same {len(idx)} triangles and rays")
        try:
            e = run_embree(exe, rf, a.repeats, a.threads, a.min_time)
            row.embree_build_ms = (e["build_ms_medium"], e["build_ms_high"])
            for q in ("medium", "high"):
                for name, v in e[f"sets_{q}"].items():
                    row.traversal[name]["embree"][q] = v
            row.embree_version = e["embree"]
        except (RuntimeError, ValueError, KeyError) as err:
            row.notes.append(f"Embree: {err}")
        finally:
            if not a.keep_rays:
                rf.unlink(missing_ok=True)
        for name, t in row.traversal.items():
            eh = t["embree"].get("high")
            if eh and abs(eh["hit_fraction"] - t["hits"]) > 0.005:
                row.notes.append(f"{name}: hit fractions differ (ours {t['hits']:.4f}, Embree {eh['hit_fraction']:.4f})")
    elif not why:
        row.notes.append(f"Embree: {'--no-embree' if a.no_embree else embree_reason}")
    for name, t in row.traversal.items():
        eh = t["embree"].get("high", {})
        log(f"  {name:9s} ours {t['ours']:.2f} MRays/s (8-packets {_f(t.get('ours_packet'))}), Embree high 1-ray {_f(eh.get('single_mrays'))}"
            f", 8-packets {_f(eh.get('packet8_mrays'))}; hits {t['hits']:.3f}")

    # path tracing: like for like (rr only, independent) and hybridgi's defaults (sobol, rr only)
    log(f"  path tracing {WIDTH}x{HEIGHT}, {a.spp} spp, depth {MAX_DEPTH}, rr only, independent sampler")
    # like for like: Mitsuba's independent sampler against ours (sobol, our default, only in the efficiency row)
    h = bench_hybridgi(path, a.spp, a.repeats, absorption=False, threads=a.threads, sampler="independent",
                       bvh_builder=a.bvh_builder)
    row.mrays, row.msamples = h["mrays_per_s"], h["samples_per_s"] / 1e6
    if not a.no_mitsuba:
        try:
            log("  Mitsuba 3 llvm_ad_rgb")
            m = bench_mitsuba(path, a.spp, a.repeats, threads=a.threads)
        except (ValueError, KeyError) as err:  # the converter's subset (e.g. no Julia sets in Mitsuba)
            row.notes.append(f"Mitsuba: scene not convertible ({err})")
            m = None
        except (ImportError, RuntimeError, AttributeError) as err:  # no mitsuba, or no libLLVM for its llvm variant
            row.notes.append(f"Mitsuba 3 not usable, its columns skipped from here on (pip install mitsuba; "
                             f"DRJIT_LIBLLVM_PATH): {err}")
            log(f"  {row.notes[-1]}")
            a.no_mitsuba, m = True, None
        if m:
            row.mitsuba_ratio = h["samples_per_s"] / m["samples_per_s"]
        if m and a.repeats < 2:
            row.notes.append("Mitsuba: the efficiency ratio needs --repeats >= 2 (variance across renders)")
        elif m:
            log("  hybridgi defaults (sobol, rr only) for equal-quality efficiency")
            hd = bench_hybridgi(path, a.spp, a.repeats, threads=a.threads, bvh_builder=a.bvh_builder)
            row.efficiency_ratio = (m["var"] * m["time_s"]) / (hd["var"] * hd["time_s"])
    if a.device == "cuda":
        log("  GPU path tracing")
        g = bench_hybridgi(path, a.spp, a.repeats, absorption=False, device="cuda", sampler="independent")
        row.gpu_mrays = g["mrays_per_s"]
    return row


# ------------------------------------------------------------------ table
def _f(v, fmt="{:.2f}"):
    return "-" if v is None else fmt.format(v)


def _ms(v):
    """Milliseconds: three significant digits below 100, whole ms with thousands separators above."""
    return "-" if v is None else f"{v:.3g}" if v < 100 else f"{v:,.0f}"


def _ratio(t, what, quality="high"):
    """Ours against Embree like for like: our one-ray query against rtcIntersect1/rtcOccluded1, our
    packets (coherent=True) against its 8-ray packets."""
    e = t["embree"].get(quality, {}).get(what) if t else None
    ours = t.get("ours_packet") if t and what == "packet8_mrays" else t["ours"] if t else None
    return None if not e or not ours else ours / e


def format_table(rows) -> str:
    """The markdown table (scenes in SPECS order; rows not run or not found print "-")."""
    head = ("| scene | triangles | build ms ours | build ms Embree medium / high | MRays/s | Msamples/s "
            "| × Mitsuba samples/s | × Mitsuba efficiency | × Embree primary (1-ray / 8-packet) "
            "| × Embree secondary | × Embree shadow (1-ray / 8-packet) | bytes/tri | GPU MRays/s | paper GTX 560 MRays/s |")
    out = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for r in rows:
        paper = PAPER_GTX560.get(r.key, "-")
        if not r.found:
            out.append(f"| {r.label} ({r.note or 'not run'}) | - | - | - | - | - | - | - | - | - | - | - | - | {paper} |")
            continue
        tv = r.traversal
        prim, sec, sh = tv.get("primary"), tv.get("secondary"), tv.get("shadow")
        tri = f"{r.triangles:,}" + (f" + {r.primitives - r.triangles} analytic" if r.primitives and r.primitives > r.triangles else "")
        eb = "-" if not r.embree_build_ms else f"{_ms(r.embree_build_ms[0])} / {_ms(r.embree_build_ms[1])}"
        out.append(f"| {r.label} | {tri} | {_ms(r.build_ms)} | {eb} | {_f(r.mrays)} | {_f(r.msamples, '{:.3f}')} "
                   f"| {_f(r.mitsuba_ratio)} | {_f(r.efficiency_ratio)} "
                   f"| {_f(_ratio(prim, 'single_mrays'))} / {_f(_ratio(prim, 'packet8_mrays'))} "
                   f"| {_f(_ratio(sec, 'single_mrays'))} "
                   f"| {_f(_ratio(sh, 'single_mrays'))} / {_f(_ratio(sh, 'packet8_mrays'))} "
                   f"| {_f(r.bytes_per_tri, '{:.1f}')} | {_f(r.gpu_mrays)} | {paper} |")
    return "\n".join(out)


def format_traversal(rows) -> str:
    """The absolute traversal figures behind the ratios: MRays/s per ray set, Embree at both build qualities."""
    out = ["| scene | rays | query | count | ours MRays/s 1-ray / 8-packet | Embree medium 1-ray / 8-packet | Embree high 1-ray / 8-packet "
           "| hit fraction ours / Embree |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for name, t in (r.traversal or {}).items():
            em, eh = t["embree"].get("medium", {}), t["embree"].get("high", {})
            out.append(f"| {r.label} | {name} | {t['query']} | {t['rays']:,} | {t['ours']:.2f} / {_f(t.get('ours_packet'))} "
                       f"| {_f(em.get('single_mrays'))} / {_f(em.get('packet8_mrays'))} "
                       f"| {_f(eh.get('single_mrays'))} / {_f(eh.get('packet8_mrays'))} "
                       f"| {t['hits']:.4f} / {_f(eh.get('hit_fraction'), '{:.4f}')} |")
    return "\n".join(out)


def machine(a) -> str:
    def version(mod):
        try:
            return __import__(mod).__version__
        except Exception:  # noqa: BLE001 -- an optional dependency: its absence is the answer
            return "not installed"
    import hybridgi
    try:
        commit = subprocess.run(["git", "-C", str(HERE), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True).stdout.strip() or "?"
    except OSError:
        commit = "?"
    gxx = shutil.which("g++")
    gv = subprocess.run([gxx, "--version"], capture_output=True, text=True).stdout.splitlines()[0] if gxx else "no g++"
    flags = "?"
    cache = HERE.parent / "build" / "dev" / "CMakeCache.txt"
    if cache.exists():
        m = re.search(r"^CMAKE_CXX_FLAGS_RELEASE:STRING=(.*)$", cache.read_text(), re.M)
        flags = m.group(1) if m else "?"
    return "\n".join([
        f"- machine: {_cpu()}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}; "
        f"{a.threads} threads on every side; our BVH builder {a.bvh_builder or 'binned (default)'}",
        f"- hybridgi {getattr(hybridgi, '__version__', '?')} (git {commit}), CPU module release flags `{flags}` "
        "(plus the project's own, CMakeLists.txt)",
        f"- Mitsuba {version('mitsuba') if not a.no_mitsuba else 'skipped'} (llvm_ad_rgb), NumPy {np.__version__}, "
        f"Python {platform.python_version()}",
        f"- Embree: {getattr(a, 'embree_version', 'not run')}, bench/embree/embree_rays.cpp by {gv}, `{' '.join(EMBREE_FLAGS)}`",
        f"- {WIDTH}x{HEIGHT}, path tracing max_depth {MAX_DEPTH}, {a.spp} spp, box filter; medians of {a.repeats}; "
        f"{a.rays} primary rays wanted per scene; traversal samples of >= {a.min_time} s",
    ])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", default=",".join(KEYS), help=f"comma-separated, from {','.join(KEYS)}")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rays", type=int, default=WIDTH * HEIGHT, help="primary rays per scene (800x600 at most)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--min-time", type=float, default=0.25,
                    help="seconds of passes per timed traversal sample, both sides (short passes are repeated)")
    ap.add_argument("--no-mitsuba", action="store_true")
    ap.add_argument("--no-embree", action="store_true")
    ap.add_argument("--keep-rays", action="store_true",
                    help="keep each scene's ray file (CACHE/rays-SCENE.bin) for bench/bvh_harness.cpp")
    ap.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="cuda: also fill the GPU column")
    ap.add_argument("--bvh-builder", default=None, choices=["binned", "sbvh", "ploc"],
                    help="our BVH builder on the CPU (default: the renderer's, binned; sbvh: spatial splits, Embree HIGH's like)")
    ap.add_argument("--shared", default=str(SHARED), help="folder of the shared scenes")
    ap.add_argument("--cache", default=str(Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hybridgi-bench"))
    ap.add_argument("--out", help="also write the tables and the machine as markdown")
    ap.add_argument("--json", help="also write every row's figures (traversal and Embree's output included) as JSON")
    a = ap.parse_args(argv)
    keys = [k.strip() for k in a.scenes.split(",") if k.strip()]
    bad = [k for k in keys if k not in KEYS]
    if bad:
        ap.error(f"unknown scene(s) {', '.join(bad)}; choose from {', '.join(KEYS)}")
    if a.repeats < 1 or a.spp < 1 or a.rays < 8 or a.threads < 1:
        ap.error("--repeats, --spp, --threads must be >= 1 and --rays >= 8")
    if a.device == "cuda":  # fail before the CPU work, not after the first scene
        from hybridgi._core import cuda_available, cuda_device_count
        n, err = cuda_device_count() if cuda_available() else (0, "this hybridgi module was built without CUDA")
        if n == 0:
            ap.error(f"--device cuda: no usable GPU ({err or 'no CUDA device found'})")
    if a.repeats < 2:  # one render: no variance across renders (the efficiency column says "-")
        warnings.filterwarnings("ignore", category=RuntimeWarning, module="numpy")
    if not a.no_mitsuba and "DRJIT_LIBLLVM_PATH" not in os.environ and Path(LLVM).exists():
        os.environ["DRJIT_LIBLLVM_PATH"] = LLVM
    Path(a.cache).mkdir(parents=True, exist_ok=True)
    exe, reason = (None, "--no-embree") if a.no_embree else embree_binary(Path(a.cache))
    if reason and not a.no_embree:
        log(f"Embree columns will be '-': {reason}")
    shared = Path(a.shared)
    log(f"shared scenes: {shared} ({'found' if shared.is_dir() else 'MISSING'})")
    rows = []
    for spec in SPECS:
        if spec.key not in keys:
            continue
        if not spec.files and spec.note:  # a Table 1 scene that ../shared does not have
            rows.append(Row(spec.key, spec.label, note="not found"))
            log(f"{spec.label}: not found ({spec.note})")
            continue
        rows.append(bench_scene(spec, a, exe, reason))
        if hasattr(rows[-1], "embree_version"):
            a.embree_version = rows[-1].embree_version
    table = format_table(rows)
    detail = format_traversal(rows)
    notes = [f"- {r.label}: {n}" for r in rows for n in r.notes]
    text = "\n\n".join(x for x in [table, "Traversal, absolute (same rays on both sides):", detail,
                                   "\n".join(notes) if notes else "", machine(a)] if x)
    print("\n" + text)
    if a.out:
        Path(a.out).write_text(text + "\n")
        log(f"wrote {a.out}")
    if a.json:
        Path(a.json).write_text(json.dumps({"machine": machine(a), "rows": [dataclasses.asdict(r) for r in rows]},
                                           indent=1) + "\n")
        log(f"wrote {a.json}")
    return rows


if __name__ == "__main__":
    main()
