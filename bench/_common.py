"""Code shared by the benchmarks that compare hybridgi with Mitsuba 3 (bench_render.py, suite.py):
the JSON-to-Mitsuba scene converter and the timed renders of both sides (moved here from bench_render.py)."""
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
                if k.get("face_normals"):  # flat shading on both sides (Mitsuba's obj/ply option of that name)
                    s["face_normals"] = True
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


def bench_mitsuba(scene_path, spp, repeats, sampler="independent", threads=None):
    """threads: Dr.Jit's thread pool size (None: all cores)."""
    import drjit as dr
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    if threads:
        dr.set_thread_count(threads)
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
def bench_hybridgi(scene_path, spp, repeats, absorption=None, threads=None, device="cpu", bvh_builder=None, **integrator):
    """absorption=True: the paper's component choice with absorption (eq. 16);
    False: termination by Russian roulette only, as Mitsuba's path tracer does
    (the same work per sample); None: the integrator's default (False for the
    path tracers, True for bdpt). integrator: other
    Integrator fields (e.g. type="bdpt", light_length=0: path tracing through
    the wavefront pipeline). threads: the Session's (None: all cores); device: its backend; bvh_builder:
    its BVH builder (None: the default)."""
    import hybridgi
    scene = hybridgi.cornell_box() if scene_path is None else hybridgi.load_file(scene_path)
    scene.camera.width, scene.camera.height = WIDTH, HEIGHT
    scene.integrator.max_depth = MAX_DEPTH
    scene.integrator.absorption = absorption
    for k, v in integrator.items():
        setattr(scene.integrator, k, v)
    hybridgi.Session(scene, seed=0, threads=threads, device=device, bvh_builder=bvh_builder).render_pass(spp=1)  # warm-up (page-in, thread pool start)
    times, mrays, imgs = [], [], []
    for i in range(repeats):
        s = hybridgi.Session(scene, seed=i + 1, threads=threads, device=device, bvh_builder=bvh_builder)  # built outside the clock: loading/BVH excluded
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


