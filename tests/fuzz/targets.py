"""The fuzz targets of issue #20: one function per FILE input path, taking the fuzzer's bytes.

Each target writes the bytes to a file of its format (in a per-process scratch folder, so relative
references stay inside it), calls the loader exactly as users reach it, and, where the input loads
as a scene, renders an 8x8 image at 1 spp and checks that it is finite. The contract checked
(docs/reliability.md, "Fuzzing"): bad input ends in a `hybridgi.errors.HybridGIError` (a one-line
message naming the file); anything else, a NaN/Inf image, a segfault, an abort or a hang past
10 s (libFuzzer's -timeout, scripts/fuzz.sh) is a finding.

Multi-file targets (OBJ + its MTL, Mitsuba XML + an included file) split the input at SPLIT.
`core_arrays` does not read a file: it mutates the arrays a Session hands to `_core.set_scene`
(the storages' output for a small scene with triangles, shapes, textures, lights and a medium),
steered by the fuzzer's bytes through atheris' FuzzedDataProvider.

Used by tests/fuzz/run.py (atheris, coverage-guided), tests/test_fuzz_smoke.py and
tests/test_fuzz_regressions.py.
"""
from __future__ import annotations

import io
import json
import os
import struct
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

SPLIT = b"\n%%--8<--%%\n"  # separates the files of a multi-file input (main file first)


class Finding(Exception):
    """A result that is neither a render nor a HybridGIError: a NaN image, a broken invariant."""


_SCRATCH: Path | None = None


def scratch() -> Path:
    """This process's scratch folder (created once; the fuzzers run one target per process)."""
    global _SCRATCH
    if _SCRATCH is None:
        _SCRATCH = Path(tempfile.mkdtemp(prefix="hybridgi-fuzz-"))
    return _SCRATCH


def _write(name: str, data: bytes) -> Path:
    p = scratch() / name
    p.write_bytes(data)
    return p


def _split(data: bytes, n: int) -> list[bytes]:
    parts = data.split(SPLIT, n - 1)
    return parts + [b""] * (n - len(parts))


# --------------------------------------------------------------------------- rendering a loaded input
def render_check(scene, what: str) -> None:
    """Render `scene` at 8x8, 1 spp, depth <= 4, and require a finite image (issue #20: 'a NaN image')."""
    import hybridgi
    cam = scene.camera
    cam.width, cam.height = 8, 8
    if getattr(cam, "filter", "box") == "gaussian":
        cam.filter_radius = min(float(cam.filter_radius), 4.0)
    img = hybridgi.render(scene, spp=1, seed=1, threads=1, max_depth=4)
    if img.shape != (8, 8, 3):
        raise Finding(f"{what}: image of shape {img.shape}, expected (8, 8, 3)")
    if not np.all(np.isfinite(img)):
        raise Finding(f"{what}: the rendered image has {int(np.sum(~np.isfinite(img)))} NaN/Inf values")


def kernel_scene(kernel, name="fuzz"):
    """A scene around one mesh or shape kernel: a point light and a camera looking at the origin."""
    from hybridgi.math.transform import translate
    from hybridgi.scene.graph import Camera, Node, PointLightKernel, Scene
    root = Node("root")
    root.add_child(Node("object", kernel=kernel))
    root.add_child(Node("lamp", kernel=PointLightKernel([5.0, 5.0, 5.0]), transform=translate([0.0, 0.0, 4.0])))
    return Scene(root, camera=Camera.look_at([0.0, 0.5, 4.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], width=8, height=8),
                 name=name)


CAMERA = {"width": 8, "height": 8, "to_world": [{"look_at": {"origin": [0, 0.5, 4], "target": [0, 0, 0], "up": [0, 1, 0]}}]}


# --------------------------------------------------------------------------- the targets
def t_json(data: bytes) -> None:
    import hybridgi
    s = hybridgi.load_file(_write("scene.json", data))
    render_check(s, "json")


def t_obj(data: bytes) -> None:
    from hybridgi.io.obj import load_obj
    obj, mtl = _split(data, 2)
    _write("m.mtl", mtl)
    k = load_obj(_write("mesh.obj", obj))
    render_check(kernel_scene(k), "obj")


def t_ply(data: bytes) -> None:
    from hybridgi.io.ply import load_ply
    k = load_ply(_write("mesh.ply", data))
    render_check(kernel_scene(k), "ply")


def t_gltf(data: bytes) -> None:
    import hybridgi
    s = hybridgi.load_file(_write("scene.gltf", data))
    render_check(s, "gltf")


def t_glb(data: bytes) -> None:
    import hybridgi
    s = hybridgi.load_file(_write("scene.glb", data))
    render_check(s, "glb")


def t_mitsuba_xml(data: bytes) -> None:
    import hybridgi
    main, inc = _split(data, 2)
    _write("inc.xml", inc)
    s = hybridgi.load_file(_write("scene.xml", main))
    render_check(s, "mitsuba_xml")


def t_serialized(data: bytes) -> None:
    from hybridgi.io.serialized import load_serialized, mesh_count
    p = _write("mesh.serialized", data)
    n = mesh_count(p)
    k = load_serialized(p, n - 1)
    render_check(kernel_scene(k), "serialized")


def t_bezier(data: bytes) -> None:
    from hybridgi.scene.analytic.bezier import BezierKernel
    k = BezierKernel.from_file(_write("patches.txt", data))
    render_check(kernel_scene(k), "bezier")


def _image(ext):
    def t(data: bytes) -> None:
        from hybridgi.codecs.image import read_image
        from hybridgi.scene.graph import Material, Texture
        p = _write("image" + ext, data)
        a = read_image(p)
        if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.float32:
            raise Finding(f"image{ext}: read_image gave {a.dtype} {a.shape}, expected float32 (H, W, 3)")
        # the same file as a texture: a textured area light seen by the camera (HDR values allowed there)
        import hybridgi
        s = hybridgi.load_dict({
            "textures": {"t": {"file": p.name}},
            "kernels": {"r": {"type": "rectangle"}},
            "nodes": [{"kernel": "r", "emitter": {"type": "area", "radiance": 1, "radiance_texture": "t"}}],
            "camera": CAMERA}, base_dir=scratch())
        render_check(s, f"image{ext}")
    t.__name__ = f"t_image_{ext[1:]}"
    return t


def _volume(ext):
    def t(data: bytes) -> None:
        from hybridgi.codecs.volume_files import read_volume
        from hybridgi.scenes.volume import volume_scene
        p = _write("volume" + ext, data)
        vf = read_volume(p)
        if not np.all(np.isfinite(vf.values)) or not np.all(np.isfinite(vf.to_world)):
            raise Finding(f"volume{ext}: read_volume returned non-finite values or placement")
        render_check(volume_scene(p, width=8, height=8), f"volume{ext}")
    t.__name__ = f"t_volume_{ext.strip('.').replace('.', '_')}"
    return t


RAW_DTYPES = ("uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64")


def t_volume_raw(data: bytes) -> None:
    """Raw samples: the first 8 bytes give nx, ny, nz (uint16 each), the dtype index and the endianness."""
    from hybridgi.codecs.volume_files import read_volume
    from hybridgi.scenes.volume import volume_scene
    head, body = data[:8], data[8:]
    head = head + b"\0" * (8 - len(head))
    nx, ny, nz, code = struct.unpack("<HHHH", head)
    p = _write("volume.raw", body)
    vf = read_volume(p, shape=(nx, ny, nz), dtype=RAW_DTYPES[code % 8], endian="big" if code & 8 else "little")
    if not np.all(np.isfinite(vf.values)):
        raise Finding("volume.raw: read_volume returned non-finite values")
    render_check(volume_scene(vf.values, to_world=vf.to_world, width=8, height=8), "volume.raw")


_VDB = [None]  # this interpreter's OpenVDB reader module, once imported: hybridgi.codecs._openvdb_read, or False
_CRASH_SIGNALS = ("SIGABRT", "SIGSEGV", "SIGBUS", "SIGFPE", "SIGILL", "SIGXCPU")


def openvdb_reader():
    """hybridgi.codecs._openvdb_read where this interpreter imports OpenVDB's Python module (Debian's python3),
    else None."""
    if _VDB[0] is None:
        try:
            from hybridgi.codecs import _openvdb_read as mod
        except ImportError:
            mod = False
        _VDB[0] = mod
    return _VDB[0] or None


def _vdb_cpu_seconds(size: int) -> float:
    """The child's CPU-time budget: the reader's (volume_files.openvdb_cpu_seconds), or HG_FUZZ_VDB_CPU_S
    (scripts/fuzz.sh: 0.25 s, so that an input that spins fails long before libFuzzer's 10 s timeout, and costs
    little: about 1% of the inputs spin; a good fuzzer-sized file reads in a few ms)."""
    from hybridgi.codecs.volume_files import openvdb_cpu_seconds
    v = os.environ.get("HG_FUZZ_VDB_CPU_S")
    return float(v) if v else openvdb_cpu_seconds(size)


def _vdb_forked(mod, path: Path, out: Path) -> tuple[int, str]:
    """What `read_volume` runs in its subprocess (`_openvdb_read.main`: `read_reported`, `save`), in a fork of this
    process: an abort or segfault inside OpenVDB ends the child as it ends the reader's process, and the same
    kind of limits apply (`limit_memory`: 2 GiB + 64 x the file, here over what this process has mapped
    already; `limit_cpu`). A fork costs milliseconds, a new interpreter 0.5 s. Returns (returncode, stderr) as
    subprocess.run gives them; the Python code in the child is not in libFuzzer's counts, the checks of
    its output in the parent are."""
    import resource
    import signal
    import traceback
    err = scratch() / "reader.stderr"
    pid = os.fork()
    if pid == 0:  # the child: default signal actions (libFuzzer's handlers would report the child's crash)
        try:
            for name in _CRASH_SIGNALS:
                signal.signal(getattr(signal, name), signal.SIG_DFL)
            with open("/proc/self/status") as f:
                mapped = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
            lim = mapped + int(os.environ.get("HG_FUZZ_VDB_HEADROOM_MB", "2048")) * 2**20 + 64 * os.path.getsize(path)
            resource.setrlimit(resource.RLIMIT_AS, (lim, resource.getrlimit(resource.RLIMIT_AS)[1]))
            cpu = _vdb_cpu_seconds(os.path.getsize(path))
            if cpu >= 1:
                mod.limit_cpu(cpu)
            else:  # RLIMIT_CPU counts whole seconds; a profiling timer counts the same CPU time finer
                signal.signal(signal.SIGPROF, signal.SIG_DFL)
                signal.setitimer(signal.ITIMER_PROF, cpu)
            mod.save(mod.read_reported(str(path)), str(out))
            code = 0
        except BaseException:  # noqa: BLE001 - as the reader's process: a traceback on stderr, exit status 1
            err.write_text(traceback.format_exc())
            code = 1
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    rc = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
    if rc == -signal.SIGPROF:  # the budget's end, as the reader's RLIMIT_CPU ends it
        rc = -signal.SIGXCPU
    return rc, (err.read_text() if err.is_file() else "")


def t_volume_vdb(data: bytes) -> None:
    """OpenVDB, as hybridgi reads it: what `codecs/_openvdb_read.py` does in its process (OpenVDB's module reads
    the file), then what `read_volume` does with that output and exit status (`_vdb_output`, `_vdb_checked`,
    `_finish`), level sets converted (level_set="density": the deeper path). Fuzzed under the interpreter that
    imports OpenVDB (Debian's python3, OPENVDB_TARGETS), the reader in a fork (`_vdb_forked`); under any other,
    `read_volume` itself (the reader in its subprocess, 0.5 s a file: how the regression tests replay findings).
    The reader failing with a traceback (exit status 1) is a finding; killed by a signal inside OpenVDB is its
    one-line error (the library's, not hybridgi's, and contained). Not rendered: Debian's NumPy 1.x is not the
    renderer's environment, and the values a render gets are those `_finish` checks, as in the other volume
    targets, whose renders cover that part."""
    from hybridgi.codecs import volume_files as vfm
    p = _write("volume.vdb", data)
    mod = openvdb_reader()
    if mod is None:
        vf = vfm.read_volume(p, level_set="density")
    else:
        out = scratch() / "grid.npz"
        for f in (out, Path(str(out) + ".error"), scratch() / "reader.stderr"):
            f.unlink(missing_ok=True)
        rc, stderr = _vdb_forked(mod, p, out)
        if rc < 0 and os.environ.get("HG_FUZZ_VDB_SIGNALS"):  # scripts/fuzz.sh counts OpenVDB's crashes
            import signal
            with open(os.environ["HG_FUZZ_VDB_SIGNALS"], "a") as f:
                f.write(f"{signal.Signals(-rc).name} {len(data)}\n")
        if rc > 0:
            raise Finding(f"volume.vdb: the OpenVDB reader failed with exit status {rc}: {stderr[-2000:]}")
        r = vfm._vdb_output(out, rc, stderr, str(p), sys.executable, _vdb_cpu_seconds(len(data)))
        vf = vfm._finish(vfm._vdb_checked(r, str(p), "density"), (1, 3), str(p))
    if not np.all(np.isfinite(vf.values)) or not np.all(np.isfinite(vf.to_world)):
        raise Finding("volume.vdb: read_volume returned non-finite values or placement")
    if vf.values.dtype != np.float32 or vf.values.ndim != 3 or vf.format != "vdb":
        raise Finding(f"volume.vdb: read_volume gave {vf.format} {vf.values.dtype} {vf.values.shape}")


def t_scene_npz(data: bytes) -> None:
    import hybridgi
    s = hybridgi.load_scene_arrays(_write("scene.npz", data))
    render_check(s, "scene_npz")


def _ckpt_fingerprint():
    return {"scene": "0" * 16, "integrator": {"type": "path"}, "camera": {"width": 4, "height": 3}}


def t_checkpoint(data: bytes) -> None:
    """A checkpoint read as `hybridgi render --resume` reads it: its sums, metadata and done batches."""
    from hybridgi.film import read_checkpoint
    from hybridgi.job import RenderJob
    p = _write("render.ckpt.npz", data)
    sums, meta = read_checkpoint(p)
    img = sums.image()
    if not np.all(np.isfinite(img)) or not np.all(np.isfinite(sums.variance())):
        raise Finding("checkpoint: a checkpoint that read without error gives a non-finite image or variance")
    job = RenderJob(_ckpt_fingerprint(), 4, 3, spp=8, batch_spp=2, resume=p)
    if not np.all(np.isfinite(job.sums.image())):
        raise Finding("checkpoint: the resumed job's image is not finite")


TARGETS = {
    "json": t_json,
    "obj": t_obj,
    "ply": t_ply,
    "gltf": t_gltf,
    "glb": t_glb,
    "mitsuba_xml": t_mitsuba_xml,
    "serialized": t_serialized,
    "bezier": t_bezier,
    "image_png": _image(".png"),
    "image_jpeg": _image(".jpg"),
    "image_exr": _image(".exr"),
    "image_hdr": _image(".hdr"),
    "image_pfm": _image(".pfm"),
    "volume_vol": _volume(".vol"),
    "volume_nrrd": _volume(".nrrd"),
    "volume_nifti": _volume(".nii"),
    "volume_npy": _volume(".npy"),
    "volume_npz": _volume(".npz"),
    "volume_nvdb": _volume(".nvdb"),
    "volume_raw": t_volume_raw,
    "scene_npz": t_scene_npz,
    "checkpoint": t_checkpoint,
}


# targets run by the interpreter that imports OpenVDB's Python module (Debian's /usr/bin/python3 with
# python3-openvdb; scripts/fuzz.sh's VDB_PYTHON): not in ALL, which the project's interpreter runs
OPENVDB_TARGETS = {"volume_vdb": t_volume_vdb}


# --------------------------------------------------------------------------- the core through set_scene
_BASE = None


def base_arrays():
    """The storages' arrays of a small scene with every array kind in use: the Cornell box (triangles, an
    area light), a sphere and a textured rectangle (shapes, shape data, textures), a point light and a
    homogeneous medium in the sphere; built once per process."""
    global _BASE
    if _BASE is None:
        import hybridgi
        from hybridgi.codecs.image import write_image
        from hybridgi.scene.storage import SceneStorages
        write_image(scratch() / "base_tex.exr", np.linspace(0.1, 0.9, 4 * 4 * 3, dtype=np.float32).reshape(4, 4, 3))
        s = hybridgi.load_dict({
            "textures": {"t": {"file": "base_tex.exr"}},
            "materials": {"white": {"reflectance": 0.7},
                          "tex": {"type": "bsdf", "components": [{"type": "lambert", "weight": 0.9, "weight_texture": "t"}]},
                          "null": {"type": "bsdf", "components": [{"type": "null"}]}},
            "media": {"fog": {"type": "homogeneous", "sigma_t": 1.0, "albedo": 0.5}},
            "kernels": {"box": {"type": "cube"}, "rect": {"type": "rectangle"}, "ball": {"type": "sphere"},
                        "lamp": {"type": "point", "intensity": 3}},
            "nodes": [{"kernel": "box", "material": "white", "transform": [{"translate": [0, -1.5, 0]}]},
                      {"kernel": "rect", "material": "tex", "transform": [{"translate": [0, 0, -1]}]},
                      {"kernel": "ball", "material": "null", "interior": "fog", "transform": [{"scale": 0.5}]},
                      {"kernel": "rect", "emitter": {"type": "area", "radiance": 2},
                       "transform": [{"translate": [0, 2, 0]}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}]},
                      {"kernel": "lamp", "transform": [{"translate": [1, 1, 2]}]}],
            "integrator": {"type": "volpath"},
            "camera": CAMERA}, base_dir=scratch())
        arrays = {k: (None if v is None else np.array(v)) for k, v in SceneStorages(s).arrays().items()}
        _BASE = (arrays, s.camera, s.integrator)
    return _BASE


_SPECIAL_F = (np.nan, np.inf, -np.inf, 3.0e38, -3.0e38, 1e-40, 0.0, -0.0, 1e19, -1.0)
_SPECIAL_I = (-1, -2, 2**31 - 1, 2**31, 2**32 - 1, 0, 1, 7, 1 << 20, -(2**31))
_DTYPES = ("float32", "float64", "int32", "uint32", "int64", "uint8", "int16", "bool", "float16", "complex64")


def _mutate(fdp, arrays: dict) -> str:
    """One hostile change to one array, chosen by the fuzzer's bytes; returns what was done."""
    keys = sorted(arrays)
    k = keys[fdp.ConsumeIntInRange(0, len(keys) - 1)]
    a = arrays[k]
    op = fdp.ConsumeIntInRange(0, 12)
    if a is None or op == 0:
        arrays[k] = None if op == 0 else np.zeros(fdp.ConsumeIntInRange(0, 8), np.float32)
        return f"{k}: none/zeros"
    a = np.array(a)
    flat = a.reshape(-1).view(np.uint8) if a.dtype.names else a.reshape(-1)
    n = flat.size
    if op in (1, 2, 3) and n:  # special values at a few places
        for _ in range(fdp.ConsumeIntInRange(1, 4)):
            i = fdp.ConsumeIntInRange(0, n - 1)
            if a.dtype.names:
                off = i - i % 4
                vals = _SPECIAL_F if op == 1 else _SPECIAL_I
                v = vals[fdp.ConsumeIntInRange(0, len(vals) - 1)]
                b = struct.pack("<f", v) if op == 1 else struct.pack("<I", v & 0xFFFFFFFF)
                flat[off:off + 4] = np.frombuffer(b[:max(0, min(4, n - off))], np.uint8)
            elif flat.dtype.kind == "f":
                flat[i] = _SPECIAL_F[fdp.ConsumeIntInRange(0, len(_SPECIAL_F) - 1)]
            elif flat.dtype.kind in "iu":
                v = _SPECIAL_I[fdp.ConsumeIntInRange(0, len(_SPECIAL_I) - 1)]
                info = np.iinfo(flat.dtype)
                flat[i] = min(max(v, info.min), info.max)
        arrays[k] = a
        return f"{k}: special values"
    if op == 4:  # random bytes over a span
        b = flat.view(np.uint8) if flat.dtype != np.uint8 else flat
        if b.size:
            i = fdp.ConsumeIntInRange(0, b.size - 1)
            r = fdp.ConsumeBytes(fdp.ConsumeIntInRange(1, 64))
            b[i:i + len(r)] = np.frombuffer(r, np.uint8)[:b.size - i]
        arrays[k] = a
        return f"{k}: random bytes"
    if op == 5:  # other dtype
        dt = _DTYPES[fdp.ConsumeIntInRange(0, len(_DTYPES) - 1)]
        arrays[k] = a.view(np.uint8).astype(dt) if a.dtype.names else a.astype(dt)
        return f"{k}: as {dt}"
    if op == 6:  # truncated
        arrays[k] = a[:fdp.ConsumeIntInRange(0, max(len(a) - 1, 0))] if a.ndim else a
        return f"{k}: truncated"
    if op == 7:  # grown with copies of its rows (indices then point past the positions' end)
        if a.ndim and len(a):
            arrays[k] = np.concatenate([a, a[:fdp.ConsumeIntInRange(1, len(a))]])
        return f"{k}: grown"
    if op == 8:  # other shape: flattened, transposed, or an extra axis
        how = fdp.ConsumeIntInRange(0, 2)
        arrays[k] = a.reshape(-1) if how == 0 else (a.T if how == 1 else a[None])
        return f"{k}: reshaped"
    if op == 9:  # not contiguous
        arrays[k] = a[::2] if a.ndim else a
        return f"{k}: strided"
    if op == 10 and k == "indices" and a.ndim == 2 and a.shape[1] == 3 and len(a):  # degenerate and out-of-range triangles
        i = fdp.ConsumeIntInRange(0, len(a) - 1)
        v = fdp.ConsumeIntInRange(0, 3)
        a[i] = [a[i][0]] * 3 if v == 0 else [2**32 - 1, 0, 1] if v == 1 else [0 if arrays["positions"] is None else len(arrays["positions"])] * 3 if v == 2 else a[i][::-1]
        arrays[k] = a
        return "indices: degenerate/out-of-range triangle"
    if op == 11 and k == "positions" and a.ndim == 2 and len(a):  # collapse a triangle, or a vertex far away
        i = fdp.ConsumeIntInRange(0, len(a) - 1)
        a[i] = a[0] if fdp.ConsumeBool() else a[i] * fdp.ConsumeFloatInRange(-1e30, 1e30)
        arrays[k] = a
        return "positions: coincident/huge vertex"
    arrays[k] = np.asfortranarray(a) if a.ndim > 1 else a.astype(a.dtype.newbyteorder()) if not a.dtype.names else a
    return f"{k}: layout/byte order"


def core_arrays(data: bytes, fdp_class) -> None:
    """Hostile record arrays through Session -> _core.set_scene, then an 8x8 render that must be finite."""
    from hybridgi.render import SerializedScene, Session
    base, cam, integ = base_arrays()
    fdp = fdp_class(data)
    arrays = {k: (None if v is None else v.copy()) for k, v in base.items()}
    done = [_mutate(fdp, arrays) for _ in range(fdp.ConsumeIntInRange(1, 4))]
    import copy
    cam = copy.deepcopy(cam)
    cam.width, cam.height = 8, 8
    s = SerializedScene(arrays, cam, integ, name="fuzz")
    sess = Session(s, seed=1, threads=1, max_depth=4)
    sess.render_pass(1)
    img = sess.image()
    if not np.all(np.isfinite(img)):
        raise Finding(f"core_arrays: non-finite image after {done}")


class MiniFDP:
    """The part of atheris.FuzzedDataProvider that core_arrays uses, in Python, for replaying a
    regression input without atheris (same byte consumption is NOT promised: regressions of
    core_arrays are stored as the arrays themselves, see tests/test_fuzz_regressions.py)."""

    def __init__(self, data: bytes):
        self.d, self.i = data, 0

    def _take(self, n):
        b = self.d[self.i:self.i + n]
        self.i += len(b)
        return b + b"\0" * (n - len(b))

    def ConsumeIntInRange(self, lo, hi):
        return lo + int.from_bytes(self._take(4), "little") % (hi - lo + 1)

    def ConsumeBool(self):
        return bool(self._take(1)[0] & 1)

    def ConsumeFloatInRange(self, lo, hi):
        return lo + (hi - lo) * (int.from_bytes(self._take(4), "little") / 2**32)

    def ConsumeBytes(self, n):
        return self._take(n)


def run(name: str, data: bytes, fdp_class=None) -> str:
    """Run target `name` on `data`. Returns "ok" or "error" (a HybridGIError: the expected outcome for bad
    input); raises on a finding."""
    from hybridgi.errors import HybridGIError
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if name == "core_arrays":
                core_arrays(data, fdp_class or MiniFDP)
            else:
                (TARGETS.get(name) or OPENVDB_TARGETS[name])(data)
        except HybridGIError as e:
            msg = str(e)
            if "\n" in msg.strip() or not msg.strip():
                raise Finding(f"{name}: an error message that is empty or not one line: {msg!r}") from e
            return "error"
    return "ok"


ALL = list(TARGETS) + ["core_arrays"]
