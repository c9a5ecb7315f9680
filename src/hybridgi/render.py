"""Rendering API: progressive sessions over the C++ core.

Data flow: Scene (graph) -> SceneStorages (flat arrays) -> core.Renderer
(device data, BVH) -> render passes -> film -> image.
"""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from .errors import DeviceMemoryError, HybridGIError, MemoryLimitError, SceneError
from .film import FilmSums
from .scene.graph import BVH_BUILDERS, BVH_UPDATES, LIGHT_SELECTIONS, Camera, Integrator, Scene
from .scene.integrators import integrator_type
from .scene.registry import core_options
from .scene.values import choice, quoted
from .scene.storage import SceneStorages

_ARRAY_KEYS = ("positions", "normals", "uvs", "indices", "tri_material", "tri_light", "materials", "components",
               "textures", "texels", "lights", "light_tris", "shapes", "shape_data", "media", "media_data",
               "camera_medium")
_RECORDS = (("materials", "MaterialRecord"), ("components", "ComponentRecord"), ("textures", "TextureRecord"),
            ("lights", "LightRecord"), ("shapes", "ShapeRecord"), ("media", "MediumRecord"))
_OPTIONAL = ("shapes", "shape_data", "media")  # absent in files written before shapes (media) existed


def camera_tangents(cam: Camera) -> tuple[float, float]:
    """Half extents of the image plane at z = 1, with Mitsuba's fov_axis rules."""
    aspect = cam.width / cam.height
    t = math.tan(math.radians(cam.fov) / 2.0)
    axis = cam.fov_axis
    if axis == "smaller":
        axis = "x" if aspect < 1 else "y"
    elif axis == "larger":
        axis = "y" if aspect < 1 else "x"
    if axis == "x":
        return t, t / aspect
    if axis == "y":
        return t * aspect, t
    d = math.hypot(cam.width, cam.height)  # diagonal
    return t * cam.width / d, t * cam.height / d


class SerializedScene:
    """A scene as flat arrays only (no graph): what travels to another machine.
    Save with `save_scene_arrays`, load with `load_scene_arrays`; renders like a Scene."""

    def __init__(self, arrays: dict, camera: Camera, integrator: Integrator, name: str = "scene"):
        self._arrays, self.camera, self.integrator, self.name = arrays, camera, integrator, name

    def arrays(self) -> dict:
        return self._arrays


def save_scene_arrays(scene: Scene | SerializedScene, path: str | Path) -> None:
    """Write the serialized scene (all storages' arrays + camera + integrator) to one .npz file."""
    arrays = SceneStorages(scene).arrays() if isinstance(scene, Scene) else scene.arrays()
    meta = {
        "format": "hybridgi-arrays", "version": 1, "name": scene.name,
        "camera": {"to_world": scene.camera.to_world.tolist(), "fov": scene.camera.fov,
                   "fov_axis": scene.camera.fov_axis, "width": scene.camera.width, "height": scene.camera.height,
                   "filter": scene.camera.filter, "filter_radius": scene.camera.filter_radius,
                   "filter_stddev": scene.camera.filter_stddev},
        "integrator": scene.integrator.to_dict(),
    }
    payload = {k: v for k, v in arrays.items() if v is not None}
    for k, _ in _RECORDS:  # records travel as raw bytes; layouts come from the core
        if k in payload:
            payload[k] = np.ascontiguousarray(payload[k]).view(np.uint8)
    np.savez_compressed(path, __meta__=np.frombuffer(json.dumps(meta).encode(), np.uint8), **payload)


def load_scene_arrays(path: str | Path) -> SerializedScene:
    from .scene.storage import record_dtypes
    try:
        with np.load(path, allow_pickle=False) as z:  # never unpickle: an object array is an error here
            data = {k: z[k] for k in z.files}
        odd = [k for k, v in data.items() if not isinstance(v, np.ndarray)]  # NpzFile gives other members as bytes
        if odd:
            raise ValueError(f"member(s) {', '.join(map(repr, odd))} are not .npy arrays")
        meta = json.loads(bytes(data.pop("__meta__")).decode())
    except FileNotFoundError:
        raise SceneError(f"{path}: no such file") from None
    except Exception as e:  # zip/npz/JSON damage, or a pickled (object) array
        raise SceneError(f"{path}: not a hybridgi scene-array file ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != "hybridgi-arrays":
        raise SceneError(f"{path}: not a hybridgi scene-array file")
    lay = record_dtypes()
    arrays = {k: data.get(k) for k in _ARRAY_KEYS}
    for k, rec in _RECORDS:
        if arrays[k] is None and k in _OPTIONAL:
            continue
        if arrays[k] is None:
            raise SceneError(f"{path}: not a scene-array file of this hybridgi version (no '{k}')")
        if arrays[k].dtype != np.uint8 or arrays[k].ndim != 1 or arrays[k].size % lay[rec].itemsize:
            raise SceneError(f"{path}: array '{k}': expected the bytes of {rec}s (uint8, a multiple of "
                             f"{lay[rec].itemsize} bytes), got {arrays[k].dtype} of shape {arrays[k].shape}")
        arrays[k] = arrays[k].view(lay[rec])
    check_scene_arrays(arrays, str(path))
    try:  # the metadata's fields, each checked by Camera / Integrator; a missing or mistyped one names itself
        c, i = meta["camera"], meta["integrator"]
        if not isinstance(c, dict) or not isinstance(i, dict):
            raise TypeError("camera and integrator must be objects")
        cam = Camera(to_world=np.array(c["to_world"], dtype=np.float64), fov=c["fov"], fov_axis=c["fov_axis"],
                     width=c["width"], height=c["height"], filter=c.get("filter", "box"),
                     filter_radius=c.get("filter_radius"), filter_stddev=c.get("filter_stddev", 0.5))
        integ = Integrator(**i)
        name = meta.get("name", "scene")
        if not isinstance(name, str):
            raise TypeError(f"name must be a string, got {type(name).__name__}")
    except SceneError as e:
        raise SceneError(f"{path}: metadata: {e}") from None
    except KeyError as e:
        raise SceneError(f"{path}: metadata: missing field {e}") from None
    except (TypeError, ValueError, OverflowError) as e:
        raise SceneError(f"{path}: metadata: {e}") from None
    return SerializedScene(arrays, cam, integ, name)


# What each array of a serialized scene must be (render._set_scene hands them to _core.set_scene): its dtype
# (record arrays: the core's record dtype) and its number of axes (None: any); required unless optional.
_ARRAY_RULES = {"positions": ("float32", 2), "normals": ("float32", 2), "uvs": ("float32", 2),
                "indices": ("uint32", 2), "tri_material": ("uint32", 1), "tri_light": ("int32", 1),
                "texels": ("float32", 1), "light_tris": ("uint32", 1), "shape_data": ("float32", 1),
                "media_data": ("float32", 1)}
_ARRAY_OPTIONAL = ("normals", "uvs", "shapes", "shape_data", "media", "media_data", "camera_medium")


def check_scene_arrays(arrays: dict, where: str) -> None:
    """Check the types and axes of a serialized scene's arrays (a SerializedScene, a .npz file), naming the
    array: the core checks their sizes, indices and records (cpp/src/renderer/scene_upload.cpp), but it
    needs the right types to start with."""
    from .scene.storage import record_dtypes
    lay = record_dtypes()
    if not isinstance(arrays, dict):
        raise SceneError(f"{where}: scene arrays must be a dict of NumPy arrays, got {type(arrays).__name__}")
    unknown = sorted(set(arrays) - set(_ARRAY_KEYS), key=str)
    if unknown:
        raise SceneError(f"{where}: unknown scene array(s) {', '.join(map(repr, unknown))}")
    for k in _ARRAY_KEYS:
        v = arrays.get(k)
        if v is None:
            if k not in _ARRAY_OPTIONAL:
                raise SceneError(f"{where}: scene array '{k}' is missing")
            continue
        if k == "camera_medium" and isinstance(v, np.generic):
            v = np.asarray(v)  # SceneStorages.arrays() gives a NumPy scalar, a .npz file a 0-d array
        if not isinstance(v, np.ndarray):
            raise SceneError(f"{where}: scene array '{k}' must be a NumPy array, got {type(v).__name__}")
        if k == "camera_medium":
            if v.shape != () or v.dtype.kind not in "iu":
                raise SceneError(f"{where}: scene array 'camera_medium' must be an integer scalar (a medium "
                                 f"index, -1 for none), got {v.dtype} of shape {v.shape}")
            continue
        rec = dict(_RECORDS).get(k)
        dt, nd = (lay[rec], 1) if rec else _ARRAY_RULES[k]
        if v.dtype != np.dtype(dt) or v.ndim != nd:
            want = rec + " records" if rec else dt
            raise SceneError(f"{where}: scene array '{k}' must be {nd}-D {want}, got {v.dtype} of shape {v.shape}")


def _device_error(e: Exception) -> HybridGIError:
    """The core's failure as a user-facing error; running out of device memory is its own type."""
    msg = str(e)
    if "out of memory" in msg:
        return DeviceMemoryError(msg)
    return HybridGIError(msg)


_SIZE_UNITS = {"": 1, "B": 1, "K": 1 << 10, "KB": 1 << 10, "KIB": 1 << 10, "M": 1 << 20, "MB": 1 << 20,
               "MIB": 1 << 20, "G": 1 << 30, "GB": 1 << 30, "GIB": 1 << 30, "T": 1 << 40, "TB": 1 << 40, "TIB": 1 << 40}


def parse_memory_size(value, name: str = "max_memory") -> int | None:
    """Bytes from an int or a size such as '512M', '8G', '1.5GiB' (binary units: K = 1024); None = no limit."""
    if value is None:
        return None
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        n = int(value)
    elif isinstance(value, str):
        import re
        m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([A-Za-z]*)\s*", value)
        unit = m.group(2).upper() if m else None
        if m is None or unit not in _SIZE_UNITS:
            raise SceneError(f"{name} must be a size such as 512M, 8G or 1.5GiB (or bytes), got {value!r}")
        n = int(float(m.group(1)) * _SIZE_UNITS[unit])
    else:
        raise SceneError(f"{name} must be a size such as 512M, 8G or 1.5GiB (or bytes), got {value!r}")
    if n < 1 or n >= 1 << 62:
        raise SceneError(f"{name} must be at least 1 byte and below 4 EiB, got {value!r}")
    return n


def _memory_error(e: MemoryError) -> MemoryLimitError:
    return MemoryLimitError(f"memory: {e}")


def _check_int(name, v, lo, hi=None):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo or (hi is not None and v > hi):
        rng = f">= {lo}" if hi is None else f"in {lo}..{hi}"
        raise SceneError(f"{name} must be an integer {rng}, got {v!r}")
    return int(v)


def _bytes(a):
    return None if a is None or len(a) == 0 else a.view(np.uint8)


# The CUDA renderer's traversal when neither Session(bvh_traversal=) nor
# HYBRIDGI_GPU_TRAVERSAL says (docs/bvh.md: to be set from scripts/gpu_check.sh timings).
GPU_TRAVERSAL_DEFAULT = "wide"
TRAVERSALS = core_options()["bvh_traversal"]  # the core's table (cpp/src/bindings/options.h)


def _resolve_traversal(traversal, device):
    if traversal is None and device == "cuda":
        import os
        env = os.environ.get("HYBRIDGI_GPU_TRAVERSAL")
        if env is not None and env not in TRAVERSALS:
            raise SceneError(f"HYBRIDGI_GPU_TRAVERSAL must be {quoted(TRAVERSALS)}, got {env!r}")
        traversal = env or GPU_TRAVERSAL_DEFAULT
    if traversal is None:
        traversal = "wide"
    return choice(traversal, TRAVERSALS, "bvh_traversal")


class Session:
    """A progressive rendering session: call `render_pass` repeatedly; the film
    accumulates (box-filtered jittered samples, paper §3.1.2).

    Edits to the scene graph (`scene.set_transform`, `scene.set_material`,
    `scene.set_vertices`, `scene.update`, `set_time`, adding/removing nodes) are
    picked up by the next pass: only the changed nodes' storage ranges are
    rewritten, the BVH is refit or rebuilt (`bvh_update`, docs/bvh.md), the
    film restarts. `bvh_builder` ("binned", "sbvh" or "ploc") and `bvh_update` ("auto",
    "refit", "rebuild") override the scene's `bvh` settings. `bvh_traversal` picks
    the kernels' traversal: "wide" (the 8-wide BVH; the CPU's AVX traversal) or
    "cwbvh" (compressed wide nodes, Ylitie et al. 2017, made for GPUs; runs on the
    CPU too); None = "wide" on the CPU, on CUDA the environment variable
    HYBRIDGI_GPU_TRAVERSAL if set, else GPU_TRAVERSAL_DEFAULT (docs/bvh.md). `max_memory` (bytes, or a
    size such as "8G") caps what the renderer may hold on the host and on the GPU: a scene, film or pass
    that would need more, or more than is free, raises MemoryLimitError before allocating
    (docs/reliability.md, "Memory limits"). `aovs=True` (or setting `record_aovs` later) makes every pass
    also accumulate the auxiliary buffers of any integrator, read by `aovs()`: depth, and the normal and
    albedo of the first non-specular surface seen through mirrors and glass, as Open Image Denoise wants
    them (docs/integrators.md, "AOVs"); the raycast integrator always records them. The image is
    bit-identical with or without them.
    """

    def __init__(self, scene: Scene | SerializedScene, seed: int = 0, threads: int | None = None,
                 device: str = "cpu", max_depth: int | None = None, light_selection: str | None = None,
                 bvh_builder: str | None = None, bvh_update: str | None = None,
                 bvh_traversal: str | None = None, max_memory: int | str | None = None, aovs: bool = False):
        # Names from the extension module itself: import-linter cannot see _core (C++), and reads
        # `from . import _core` as an import of the hybridgi facade, which imports every layer.
        from ._core import Renderer, cuda_available, cuda_device_count, record_layouts
        if not isinstance(scene, (Scene, SerializedScene)):
            raise SceneError(f"expected a hybridgi Scene, got {type(scene).__name__}")
        if device == "auto":
            device = "cuda" if cuda_available() and cuda_device_count()[0] > 0 else "cpu"
        if device not in ("cpu", "cuda"):
            raise SceneError(f"device must be 'cpu', 'cuda' or 'auto', got {device!r}")
        if device == "cuda":
            n, err = cuda_device_count()
            if n == 0:
                raise HybridGIError(f"device 'cuda' is not usable: {err or 'no CUDA device found'}")
        # Every argument is checked here, naming it; the core only looks the names up (docs/contributing.md,
        # "Where input is checked").
        for name, value, names in (("light_selection", light_selection, LIGHT_SELECTIONS),
                                   ("bvh_builder", bvh_builder, BVH_BUILDERS), ("bvh_update", bvh_update, BVH_UPDATES)):
            if value is not None:
                choice(value, names, name)
        self.scene = scene
        self.seed = _check_int("seed", seed, 0, 2**63 - 1)
        self.threads = 0 if threads is None else _check_int("threads", threads, 1, 1024)
        self.device = device
        self.max_depth = max_depth
        if max_depth is not None and (isinstance(max_depth, bool) or not isinstance(max_depth, (int, np.integer))
                                      or (max_depth < 1 and max_depth != -1)):
            raise SceneError(f"max_depth must be -1 or an integer >= 1, got {max_depth!r}")
        self.light_selection = light_selection
        # BVH: arguments override the scene's settings (scene.bvh); docs/bvh.md has the policy.
        from .scene.graph import BvhSettings
        base = getattr(scene, "bvh", None) or BvhSettings()
        # a new BvhSettings checks the scene's fields again (they may have been set since it was made)
        bvh = BvhSettings(builder=bvh_builder if bvh_builder is not None else base.builder,
                          update=bvh_update if bvh_update is not None else base.update, refit_limit=base.refit_limit)
        self.bvh_builder = bvh.builder or ("ploc" if device == "cuda" else "binned")
        self.bvh_update = bvh.update
        self._strategy = None  # test hook: (s, t) renders that BDPT strategy alone, unweighted
        self.record_aovs = aovs
        self.bvh_traversal = _resolve_traversal(bvh_traversal, device)
        self.max_memory = parse_memory_size(max_memory)
        self._core = Renderer()
        self._core.set_memory_limit(self.max_memory or 0)
        # The GPU builds the BVH itself when the builder is PLOC (its kernels run there).
        self._core.set_bvh_options(self.bvh_builder, bvh.update, bvh.refit_limit,
                                   "cuda" if device == "cuda" and self.bvh_builder == "ploc" else "cpu")
        self._core.set_traversal(self.bvh_traversal, device)
        self._bvh_counts = {"build": 0, "refit": 0}
        self._consts = record_layouts()["constants"]
        self._storages = SceneStorages(scene) if isinstance(scene, Scene) else None
        self._scene_version = None
        self._cam_key = None
        self.stats: dict = {}
        self._time = 0.0
        self._rays = 0
        self._invalid = 0
        self._upload()

    # ------------------------------------------------------------------ sync
    def _upload(self) -> None:
        selection = self._selection()
        if self._storages is not None:
            self._storages.sync()
            version = (self._storages.version, selection)
            arrays = self._storages.arrays()
        else:
            version = ("static", selection)
            arrays = self.scene.arrays()
            if version != self._scene_version:
                check_scene_arrays(arrays, f"scene '{self.scene.name}'")
        if version != self._scene_version:
            a = arrays
            self._core.set_dirty(self._dirty_info(a))
            try:
                st = self._set_scene(a)
            except MemoryError as e:  # the core's memory budget (before the BVH build)
                raise _memory_error(e) from None
            except (ValueError, TypeError) as e:  # the core's validation of the arrays (TypeError: nanobind's)
                raise SceneError(f"scene '{self.scene.name}': {e}") from None
            except RuntimeError as e:  # a device failure while building the BVH on the GPU
                raise _device_error(e) from None
            self._scene_version = version
            self._bvh_counts[st["bvh_update"]] += 1
            mprims = st["primitives"] / 1e6
            self.stats.update({"primitives": st["primitives"], "bvh_references": st["bvh_references"],
                               "bvh_build_ms": st["bvh_build_ms"],
                               "bvh_total_ms": st["bvh_total_ms"], "sah_cost": st["sah_cost"],
                               "bvh_nodes": st["bvh_nodes"], "bvh_depth": st["bvh_depth"],
                               "light_power": list(st["light_power"]),
                               "bvh_builder": st["bvh_builder"], "bvh_update": st["bvh_update"],
                               "bvh_ms_per_mprim": st["bvh_build_ms"] / mprims if mprims > 0 else 0.0,
                               "bvh_device_ms": st["bvh_device_ms"], "bvh_note": st["bvh_note"],
                               "bvh_ploc_ms": st["bvh_ploc_ms"], "bvh_collapse_ms": st["bvh_collapse_ms"],
                               "bvh_traversal": st["bvh_traversal"] if self.device == "cpu" else self.bvh_traversal,
                               "bvh_builds": self._bvh_counts["build"], "bvh_refits": self._bvh_counts["refit"]})
            self._cam_key = None  # restart the film
        self._set_camera()

    def _selection(self) -> str:
        """p_L(k) for `one`: the Session's light_selection if given, else the scene integrator's."""
        return self.light_selection or getattr(self.scene.integrator, "light_selection", "uniform")

    def _dirty_info(self, a) -> dict:
        """What changed since the last set_scene, for the device copy (upload only that):
        row ranges of the storages' vertex/triangle arrays, and for the small record arrays
        (rebuilt whole on every sync) whether their content differs from last time."""
        info = {}
        if self._storages is not None:
            info.update(self._storages.take_dirty_rows())
        prev = getattr(self, "_prev_records", None) or {}
        rec = {}
        for k in ("materials", "components", "textures", "texels", "lights", "light_tris"):
            v = np.asarray(a[k])
            old = prev.get(k)
            info[k] = old is None or old.shape != v.shape or old.dtype != v.dtype or not np.array_equal(old, v)
            rec[k] = v.copy() if info[k] else old
        self._prev_records = rec
        return info

    def upload_plan(self) -> dict:
        """The copies the next CUDA upload would make, per array: ("full", bytes) or a list of
        (byte offset, bytes) ranges (also computed on builds without CUDA; for tests and tools)."""
        self._upload()
        return self._core.upload_plan()

    def _set_scene(self, a):
        """The storages' arrays by name, as the core's set_scene takes them (record arrays as bytes)."""
        named = {k: a.get(k) for k in ("positions", "normals", "uvs", "indices", "tri_material", "tri_light", "texels",
                                       "light_tris", "shape_data")}
        named.update({k: a[k].view(np.uint8) for k in ("materials", "components", "textures", "lights")})
        named["shapes"] = _bytes(a.get("shapes"))
        if a.get("media") is not None:  # participating media (docs/media.md)
            named["media"] = _bytes(a["media"])
            named["media_data"] = a.get("media_data")
            named["camera_medium"] = int(a.get("camera_medium", -1))
        return self._core.set_scene(named, self._selection(), self.threads)

    def _set_camera(self) -> None:
        cam = self.scene.camera
        cam.check()  # its fields may have been set since it was made
        filt = (cam.filter, cam.filter_radius, cam.filter_stddev)
        to_world = np.ascontiguousarray(cam.to_world, np.float64)
        key = (to_world.tobytes(), cam.fov, cam.fov_axis, cam.width, cam.height, filt)
        if key != self._cam_key:
            tx, ty = camera_tangents(cam)
            try:
                self._core.set_camera(to_world, tx, ty, cam.width, cam.height, *filt)
            except MemoryError as e:  # the film would pass the memory budget: refused before allocating
                raise _memory_error(e) from None
            self._cam_key = key
            self._time, self._rays, self._invalid = 0.0, 0, 0

    def set_time(self, t: float) -> None:
        """Advance an animated scene to time t (seconds): the next pass refits or rebuilds
        the BVH (bvh_update policy) and restarts the film."""
        if not isinstance(self.scene, Scene):
            raise SceneError("set_time: scene arrays (.npz) have no scene graph to animate")
        self.scene.set_time(t)

    def sync(self) -> None:
        """Apply the scene graph's pending edits now (every pass does it first): the changed storage ranges
        are rewritten, the BVH refit or rebuilt, and the film restarts (spp 0) if the scene or camera changed."""
        self._upload()

    def reset(self) -> None:
        """Restart accumulation (keeps the scene)."""
        self._core.reset()
        self._time, self._rays, self._invalid = 0.0, 0, 0

    # ------------------------------------------------------------------ render
    def render_pass(self, spp: int = 1, sample_offset: int | None = None, crop=None) -> dict:
        """Add `spp` samples per pixel to the film. Sample indices run from `sample_offset` (default: the
        samples rendered so far, self.spp), so passes of any size, in any order, on any machine, give the
        same film bit for bit (the sums are exact: hybridgi.film). `crop` = (x, y, width, height) renders
        only those pixels (a tile; not for bdpt, whose light paths reach every pixel)."""
        spp = _check_int("spp", spp, 1, 1 << 20)
        if sample_offset is not None:
            sample_offset = _check_int("sample_offset", sample_offset, 0, (1 << 32) - 1 - spp)
        cam = self.scene.camera
        if crop is not None:
            crop = _check_crop(crop, cam.width, cam.height)
            if self.scene.integrator.type == "bdpt":
                raise SceneError("crop: bdpt renders the whole film (its light paths reach any pixel); "
                                 "split a bdpt render by samples instead")
        self._upload()
        integ = self.scene.integrator
        integ.check()
        depth = integ.max_depth if self.max_depth is None else self.max_depth
        kind = integrator_type(integ.type)
        kind.check_depth(depth)  # a Session's max_depth overrides the scene's
        kind.check_camera(self.scene.camera)
        if self._strategy is not None and integ.type != "bdpt":
            raise SceneError(f"set_strategy: a single strategy (s, t) needs the bdpt integrator, "
                             f"the scene's is '{integ.type}'")
        try:
            flags = (0 if integ.absorbs else self._consts["PATH_NO_ABSORPTION"]) | \
                (self._consts["PATH_ALL_LIGHTS"] if integ.direct == "all" else 0) | \
                (self._consts["HIDE_EMITTERS"] if integ.hide_emitters else 0)
            st = self._core.render_pass(dict(
                spp=spp, seed=self.seed, max_depth=depth, rr_depth=integ.rr_depth, threads=self.threads,
                device=self.device, path_flags=flags, integrator=integ.type, light_length=integ.light_length,
                eye_length=integ.eye_length, mis=integ.mis, strategy=self._strategy,
                aovs=self._record_aovs or integ.type == "raycast",
                sampler=integ.sampler, step=integ.step, sample_offset=sample_offset,
                crop=None if crop is None else list(crop)))
        except MemoryError as e:  # the pass's buffers would pass the memory budget
            raise _memory_error(e) from None
        except (RuntimeError, ValueError) as e:
            raise _device_error(e) from None
        self._time += st["time_s"]
        self._rays += st["rays"]
        self._invalid += st["invalid_samples"]
        cam = self.scene.camera
        total = self._core.spp
        self.stats.update({
            "time_s": self._time, "spp": total,
            "samples_per_s": cam.width * cam.height * total / self._time if self._time > 0 else 0.0,
            "mrays_per_s": self._rays / self._time / 1e6 if self._time > 0 else 0.0,
            "rays": self._rays, "device": self.device,
            # samples dropped as NaN, infinite or negative (docs/integrators.md, "Invalid samples"): this pass's
            # and all since the film (re)started
            "invalid_samples_pass": st["invalid_samples"], "invalid_samples": self._invalid,
            "bvh_traversal": st["traversal"],  # what the pass used (a failed conversion falls back to "wide")
        })
        if st["traversal_note"]:
            self.stats["traversal_note"] = st["traversal_note"]
        return dict(self.stats)

    def memory(self) -> dict:
        """The renderer's memory estimate (docs/reliability.md, "Memory limits"): host and device parts
        (bytes by name), their totals, the limit (0 = none) and the host memory available now."""
        return self._core.memory()

    @property
    def spp(self) -> int:
        """Samples per pixel of the passes so far: the next pass's default sample offset."""
        return self._core.spp

    def film_sums(self) -> FilmSums:
        """The film's exact sums (hybridgi.film.FilmSums): what a cluster merges and a checkpoint keeps."""
        self._upload()
        return FilmSums.from_core(self._core.film_sums())

    def set_film_sums(self, sums: FilmSums, spp: int | None = None) -> None:
        """Continue from saved sums (a checkpoint): the film becomes `sums`, the next pass starts at
        sample `spp` (default: the sums' per-pixel count, which must then be the same everywhere)."""
        self._upload()
        cam = self.scene.camera
        sums.check()
        if (sums.width, sums.height) != (cam.width, cam.height):
            raise SceneError(f"film sums are {sums.width}x{sums.height}, the camera's film {cam.width}x{cam.height}")
        if spp is None:
            spp = sums.spp
            if spp is None:
                raise SceneError("film sums: pixels have different sample counts; give spp")
        self._core.set_film_sums(sums.sum_hi, sums.sum_lo, sums.sumsq, sums.count, _check_int("spp", spp, 0))

    def scene_arrays(self) -> tuple[object, dict]:
        """(version, arrays): the scene's flat arrays as the core has them, and a version that changes
        whenever they do (what a viewer farm ships to its workers again)."""
        self._upload()
        return self._scene_version, (self._storages.arrays() if self._storages is not None else self.scene.arrays())

    def fingerprint(self) -> dict:
        """What decides this render's samples: a hash of the scene's arrays and the settings (camera,
        integrator, seed, depth, light choice, device). A checkpoint is resumed only by a Session with the
        same fingerprint."""
        self._upload()
        a = self._storages.arrays() if self._storages is not None else self.scene.arrays()
        h = hashlib.sha256()
        for k in sorted(a):
            v = a[k]
            if v is None:
                continue
            v = np.ascontiguousarray(v)
            h.update(f"{k}:{v.dtype.str}:{v.shape}".encode())
            h.update(v.view(np.uint8).tobytes() if v.ndim else v.tobytes())
        cam = self.scene.camera
        integ = self.scene.integrator.to_dict()
        if self.max_depth is not None:
            integ["max_depth"] = self.max_depth
        return {"scene": h.hexdigest(),
                "camera": {"to_world": np.asarray(cam.to_world, np.float64).round(12).tolist(), "fov": cam.fov,
                           "fov_axis": cam.fov_axis, "width": cam.width, "height": cam.height, "filter": cam.filter,
                           "filter_radius": cam.filter_radius, "filter_stddev": cam.filter_stddev},
                "integrator": integ, "seed": self.seed, "light_selection": self._selection(), "device": self.device}

    # ------------------------------------------------------------------ ray queries
    def _ray_batch(self, o, d, tmax):
        o = np.ascontiguousarray(o, np.float32).reshape(-1, 3)
        d = np.ascontiguousarray(d, np.float32).reshape(-1, 3)
        if len(o) != len(d):
            raise SceneError(f"ray_intersect: {len(o)} origins for {len(d)} directions")
        t = np.full(len(o), np.inf, np.float32) if tmax is None else np.ascontiguousarray(
            np.broadcast_to(np.asarray(tmax, np.float32), (len(o),)))
        return o, d, t

    def ray_intersect(self, origins, directions, tmax=None, coherent: bool = False) -> dict:
        """Closest hits of a batch of rays (Mitsuba's Scene.ray_intersect): dict with
        t (inf on miss), prim (storage triangle index, -1 on miss), b1, b2 barycentrics.
        coherent=True (Mitsuba's `coherent` hint): each 8 consecutive rays are neighbours (camera
        rays of a 4x2 pixel tile, shadow rays from nearby points to one light) and are traced as a
        packet (docs/bvh.md, "Packet traversal"); the hits are the same, up to the order in which
        exactly equal distances are met."""
        self._upload()
        t, prim, b1, b2 = self._core.intersect(*self._ray_batch(origins, directions, tmax), coherent=bool(coherent))
        return {"t": t, "prim": prim, "b1": b1, "b2": b2}

    def ray_test(self, origins, directions, tmax=None, coherent: bool = False) -> np.ndarray:
        """Any-hit (shadow) query: True where something lies within (0, tmax). coherent: as ray_intersect."""
        self._upload()
        return self._core.occluded(*self._ray_batch(origins, directions, tmax), coherent=bool(coherent))

    def image(self) -> np.ndarray:
        """Current mean image, (H, W, 3) float32 linear RGB."""
        return self._core.image()

    def variance(self) -> np.ndarray:
        """Per-pixel variance of the current mean (sample variance / spp), the i.i.d. estimate. It is the
        error of the mean for the `independent` sampler; with `sobol` (the default) a pixel's samples are
        stratified, not independent, and it over-estimates that error (an upper bound in practice:
        docs/integrators.md, "Sample generators"). For a z-test either pin `independent` or measure the
        spread of the images of several seeds (independent randomisations of the Sobol points)."""
        return self._core.variance()

    def moments(self) -> dict:
        """The per-pixel moments of the samples (Mitsuba's `moment` integrator, in RGB where Mitsuba's
        are XYZ), each (H, W, 3) float32: m1 the mean (the image), m2 the mean of the squared samples,
        variance the variance of the mean (as variance())."""
        n = self._core.spp
        m1, var = self.image(), self.variance()
        # variance() = (sum x^2 - n m1^2) / (n (n - 1)), so sum x^2 / n = variance (n - 1) + m1^2
        m2 = var.astype(np.float64) * max(n - 1, 0) + m1.astype(np.float64) ** 2
        return {"m1": m1, "m2": m2.astype(np.float32), "variance": var}

    @property
    def record_aovs(self) -> bool:
        """Whether the next passes accumulate the AOVs (any integrator; raycast always does)."""
        return self._record_aovs

    @record_aovs.setter
    def record_aovs(self, on: bool) -> None:
        if not isinstance(on, (bool, np.bool_)):
            raise SceneError(f"aovs must be True or False, got {on!r}")
        self._record_aovs = bool(on)

    def aovs(self) -> dict:
        """The auxiliary buffers (AOVs) of the passes that recorded them since the film last restarted,
        averaged over each pixel's samples with the image's reconstruction filter, for any integrator
        (docs/integrators.md, "AOVs"): depth (H, W) the distance along the primary ray to its first
        surface (0 where it escapes); normal (H, W, 3) the world shading normal, facing the viewer, and
        albedo (H, W, 3) the reflectance, both of the first non-specular surface the camera ray reaches
        through mirrors and glass (0 where it escapes); and what the pixel-centre ray hits: prim_id
        (H, W) int32, the storage triangle index, and shape_id (H, W) int32, the shape storage row
        (analytic and implicit shapes); -1 where it hits none of that kind."""
        if self._core.aov_spp == 0:
            raise HybridGIError("no AOVs rendered yet: render a pass with Session(..., aovs=True) (or set "
                                "session.record_aovs = True; the raycast integrator always records them); "
                                "they restart with the film")
        return self._core.aovs()

    # ------------------------------------------------------------------ notebooks (docs/notebooks.md)
    tonemap = "srgb"   # the display transform of _repr_png_/_repr_html_ and hybridgi.notebook (codecs.display)
    exposure = 0.0     # stops

    def _repr_png_(self):
        """Jupyter: the current image through the session's tonemap/exposure; none before the first pass."""
        if self._core.spp == 0:
            return None
        from .codecs.display import png_bytes
        return png_bytes(self.image(), self.tonemap, self.exposure)

    def _repr_html_(self):
        """Jupyter: the current image and the render statistics as a table."""
        import base64
        import html
        cam = self.scene.camera
        st = self.stats
        rows = [("scene", self.scene.name), ("film", f"{cam.width} x {cam.height}"), ("spp", self._core.spp),
                ("integrator", self.scene.integrator.type), ("device", self.device),
                ("display", f"{self.tonemap}, exposure {self.exposure:+g}")]
        if self._core.spp:
            rows += [("time", f"{st.get('time_s', 0.0):.3f} s"),
                     ("samples/s", f"{st.get('samples_per_s', 0.0) / 1e6:.3f} M"),
                     ("MRays/s", f"{st.get('mrays_per_s', 0.0):.2f}")]
        rows += [("primitives", st.get("primitives", 0)),
                 ("BVH", f"{st.get('bvh_builder', '?')}, {st.get('bvh_build_ms', 0.0):.2f} ms")]
        table = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
                        f"<td style='text-align:left'>{html.escape(str(v))}</td></tr>" for k, v in rows)
        png = self._repr_png_()
        pic = (f"<img src='data:image/png;base64,{base64.b64encode(png).decode()}' "
               f"style='image-rendering:pixelated' alt='{html.escape(self.scene.name)}'/>" if png is not None
               else "<em>no samples yet: call render_pass()</em>")
        return (f"<div style='display:flex;gap:1em;align-items:flex-start'>{pic}"
                f"<table><caption>hybridgi.Session</caption>{table}</table></div>")

    # ------------------------------------------------------------------ denoising (docs/denoise.md)
    def denoised(self, *, aux: bool | None = None, device: str | None = None, quality: str = "high",
                 prefilter: bool = True) -> np.ndarray:
        """The current image denoised by Intel Open Image Denoise (hybridgi.denoising; pip install
        hybridgi[denoise]), guided by this session's albedo and normal AOVs when it has them (the raycast
        integrator, or a Session made with aovs=True), prefiltered first as OIDN advises for noisy aux buffers
        (`prefilter`). `aux`: None uses them where they exist, True requires them, False denoises the colour
        alone. `device`: None = OIDN's CUDA device when this session renders on CUDA (and OIDN supports it,
        else its CPU device), the CPU device otherwise; or "cpu", "cuda", "auto" as hybridgi.denoise takes
        them. Returns (H, W, 3) float32, linear."""
        from .denoising import denoise
        if self._core.spp == 0:
            raise HybridGIError("denoised: the film is empty; render a pass first")
        if aux is not None and not isinstance(aux, bool):
            raise SceneError(f"denoised: aux must be None, True or False, got {aux!r}")
        buffers = None
        if aux is not False:
            try:
                buffers = self.aovs()
            except HybridGIError as e:
                if aux:
                    raise HybridGIError(f"denoised: aux=True needs the session's AOVs: {e}") from None
        if device is None:
            device = "auto" if self.device == "cuda" else "cpu"
        img = self.image()
        if buffers is None:
            return denoise(img, device=device, quality=quality)
        return denoise(img, buffers["albedo"], buffers["normal"], device=device, quality=quality,
                       prefilter=prefilter)

    def set_strategy(self, s: int | None, t: int | None = None) -> None:
        """Test hook (BDPT): render only strategy (s, t) without MIS weights, so that its image is
        an unbiased estimate of all paths of s + t - 1 edges it can sample; None restores MIS."""
        self._strategy = None if s is None else (_check_int("s", s, 0), _check_int("t", t, 1))
        self.reset()


def _check_crop(crop, width: int, height: int) -> tuple[int, int, int, int]:
    try:
        x, y, w, h = (int(v) for v in crop)
        ok = all(float(v) == int(v) for v in crop)
    except (TypeError, ValueError):
        ok = False
    if not ok or w < 1 or h < 1 or x < 0 or y < 0 or x + w > width or y + h > height:
        raise SceneError(f"crop must be (x, y, width, height) integers inside the {width}x{height} film, got {crop!r}")
    return x, y, w, h


def render(scene: Scene | SerializedScene, spp: int = 16, seed: int = 0, max_depth: int | None = None,
           threads: int | None = None, device: str = "cpu", passes: int = 1) -> np.ndarray:
    """Render `spp` samples per pixel and return the (H, W, 3) float32 image."""
    spp = _check_int("spp", spp, 1)
    passes = _check_int("passes", passes, 1, spp)
    s = Session(scene, seed=seed, threads=threads, device=device, max_depth=max_depth)
    done = 0
    for p in range(passes):
        n = (spp - done) // (passes - p)
        s.render_pass(n)
        done += n
    return s.image()
