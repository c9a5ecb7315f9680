"""Scene -> hybridgi's JSON scene format (docs/scene-format.md), so that
`hybridgi convert IN OUT.json` writes the native format from any loader.

    d = scene_to_dict(scene, out_dir)    # a dict that validates against schema/scene.schema.json
    write_file(scene, "out/scene.json")   # the same, written atomically by the caller's choice

What is written, and how it loads back to the same scene (same nodes in the same
order, same kernels shared by the same nodes, same materials, emitters, transforms,
camera and integrator, so it renders identically):

- Mesh kernels read from an OBJ or PLY file are written as `{"type": "mesh", "file": ...}`
  with the path relative to the output file's folder, but only when loading that file
  the way the JSON loader does (smooth normals where the file has none, or
  `"face_normals": true` when the kernel has no normals) reproduces the kernel array for
  array. A kernel that differs from its file (flipped normals, Mitsuba's OBJ uv flip of
  files with uvs, edited data) and every generated or inline mesh is written inline:
  positions, indices, normals, uvs. Mitsuba's rectangle and cube become
  `{"type": "rectangle"}` / `{"type": "cube"}` when they are unchanged.
- Numbers: float32 arrays are written as the float64 numbers they equal, and every
  float is written with Python's shortest round-trip repr, so nothing is rounded.
- Transforms are written as 4x4 matrices (rows), the identity is left out.
- Names: kernels and materials are named by their own name or file stem, made unique
  with "-2", "-3", ...; node names are written as they are.
"""
from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np

from ..errors import SceneError, SceneWarning
from ..scene.analytic import ShapeKernel
from ..scene.lights import LightKernel
from ..scene.graph import AreaEmitter, MeshKernel, Node, Scene, TexturedParam
from ..codecs.image import write_image


def write_file(scene: Scene, path) -> None:
    """Write `scene` as a JSON scene file at `path` (validated against the schema first)."""
    path = Path(path)
    d = scene_to_dict(scene, path.resolve().parent)
    from .json_scene import validate
    validate(d, f"{path} (as written)")
    path.write_text(dumps(d) + "\n", encoding="utf-8")


def dumps(d, indent: str = "") -> str:
    """JSON text, indented, with number lists on one line (a vertex, a matrix row, a whole small matrix)."""
    def scalar(v):
        return not isinstance(v, (dict, list))

    inner = indent + "  "
    if isinstance(d, dict):
        if not d:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {dumps(v, inner)}" for k, v in d.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(d, list):
        if all(scalar(v) for v in d):
            return "[" + ", ".join(json.dumps(v, allow_nan=False) for v in d) + "]"
        if len(d) <= 4 and all(isinstance(v, list) and all(scalar(x) for x in v) for v in d):
            return "[" + ", ".join(dumps(v) for v in d) + "]"
        return "[\n" + ",\n".join(inner + dumps(v, inner) for v in d) + "\n" + indent + "]"
    return json.dumps(d, allow_nan=False)


def scene_to_dict(scene: Scene, out_dir=None) -> dict:
    """The JSON document for `scene`; file paths are made relative to `out_dir`
    (default: the working directory)."""
    return _Writer(Path(out_dir) if out_dir is not None else Path.cwd()).scene(scene)


def _f(x) -> float:
    return float(x)


def _list(a) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def _animation(a) -> dict:
    """Keys as loaded: matrices when they came as matrices, else translate / rotate
    (quaternions, exact) / scale, leaving out identity channels."""
    d = {"times": _list(a.times)}
    if a.from_matrices:
        d["matrix"] = [_list(a.at(t)) for t in a.times]
    else:
        if np.any(a.translate != 0):
            d["translate"] = _list(a.translate)
        if np.any(a.rotate != [0.0, 0.0, 0.0, 1.0]):
            d["rotate"] = _list(a.rotate)
        if np.any(a.stretch != np.eye(3)):
            d["scale"] = [_list(np.diag(s)) for s in a.stretch]
    if a.interpolation != "linear":
        d["interpolation"] = a.interpolation
    return d


class _Writer:
    def __init__(self, out_dir: Path):
        self.out = out_dir.resolve()
        self.kernels: dict[int, str] = {}
        self.kernel_specs: dict[str, dict] = {}
        self.materials: dict[int, str] = {}
        self.material_specs: dict[str, dict] = {}
        self.textures: dict[int, str] = {}
        self.texture_specs: dict[str, dict] = {}
        self.media: dict[int, str] = {}
        self.media_specs: dict[str, dict] = {}

    def unique(self, base: str, taken) -> str:
        base = base or "unnamed"
        name, i = base, 1
        while name in taken:
            i += 1
            name = f"{base}-{i}"
        return name

    def scene(self, scene: Scene) -> dict:
        if not isinstance(scene, Scene):
            raise SceneError(f"cannot write a {type(scene).__name__} as a JSON scene (expected a Scene with a graph; "
                             f"scene arrays have no graph left)")
        cam = scene.camera
        d = {"version": 1,
             "camera": {"type": "perspective", "fov": _f(cam.fov), "fov_axis": cam.fov_axis,
                        "to_world": _list(cam.to_world), "width": int(cam.width), "height": int(cam.height),
                        "filter": cam.filter, "filter_radius": _f(cam.filter_radius),
                        "filter_stddev": _f(cam.filter_stddev)},
             "integrator": scene.integrator.to_dict()}
        if cam.medium is not None:
            d["camera"]["medium"] = self.medium(cam.medium)
        root = scene.root
        if root.kernel is None and root.material is None and root.emitter is None and \
                np.array_equal(root.transform, np.eye(4)):
            nodes = [self.node(c) for c in root.children]
        else:  # keep what the root carries on one top node
            nodes = [self.node(root)]
        b = scene.bvh
        if (b.builder, b.update, b.refit_limit) != (None, "auto", 1.3):
            d["bvh"] = {k: v for k, v in (("builder", b.builder), ("update", b.update),
                                          ("refit_limit", b.refit_limit)) if v is not None}
        d["materials"] = self.material_specs
        if self.texture_specs:
            d["textures"] = self.texture_specs
        if self.media_specs:
            d["media"] = self.media_specs
        d["kernels"] = self.kernel_specs
        d["nodes"] = nodes
        return d

    def node(self, n: Node) -> dict:
        d = {}
        if n.name:
            d["name"] = n.name
        if n.kernel is not None:
            d["kernel"] = self.kernel(n.kernel)
        if n.material is not None:
            d["material"] = self.material(n.material)
        static = n.animation_base if n.animation is not None else n.transform  # animated: the static part
        if not np.array_equal(static, np.eye(4)):
            d["transform"] = _list(static)
        if n.animation is not None:
            d["animation"] = _animation(n.animation)
        if n.emitter is not None:
            e: AreaEmitter = n.emitter
            d["emitter"] = {"type": "area", "radiance": [_f(x) for x in e.radiance], "two_sided": bool(e.two_sided)}
            if e.texture is not None:
                d["emitter"]["radiance_texture"] = self.texture(e.texture)
        for side in ("interior", "exterior"):
            if getattr(n, side) is not None:
                d[side] = self.medium(getattr(n, side))
        if n.children:
            d["children"] = [self.node(c) for c in n.children]
        return d

    def medium(self, m) -> str:
        """The name of a medium in $.media (homogeneous ones: grids are not written yet)."""
        if id(m) in self.media:
            return self.media[id(m)]
        if m.type != "homogeneous":
            raise SceneError(f"medium '{m.name}': writing a {m.type} medium to JSON is not supported yet "
                             f"(its grids have no file format here); only homogeneous media are written")
        name = self.unique(m.name or "medium", self.media_specs)
        p = m.params
        self.media_specs[name] = {"type": m.type, "phase": {"type": m.phase.type, **{k: _f(v) for k, v in m.phase.params.items()}},
                                  "sigma_t": [_f(x) for x in p["sigma_t"]], "albedo": [_f(x) for x in p["albedo"]],
                                  "scale": _f(p["scale"]), "emission": [_f(x) for x in p["emission"]]}
        self.media[id(m)] = name
        return name

    # ---- materials
    def material(self, m) -> str:
        if id(m) in self.materials:
            return self.materials[id(m)]
        name = self.unique(m.name, self.material_specs)
        if m.type == "diffuse":
            spec = {"type": "diffuse", "reflectance": [_f(x) for x in m.reflectance], "two_sided": bool(m.two_sided)}
        else:
            comps = []
            for c in m.components:
                if getattr(c, "weight_texture", None) is not None:
                    raise SceneError(f"material '{m.name}': a {c.type} component with a weight texture cannot be "
                                     f"written to JSON yet (textures keep no file name to refer to)")
                cd = {"type": c.type, "weight": [_f(x) for x in c.weight]}
                params = dict(c.params)
                if getattr(c, "weight_factor", None) is not None:
                    params["weight_factor"] = c.weight_factor
                for k, v in params.items():
                    if isinstance(v, TexturedParam):
                        cd[k] = {"texture": self.texture(v.texture), "channel": v.channel, "scale": _f(v.scale),
                                 "offset": _f(v.offset)}
                        if v.square:
                            cd[k]["square"] = True
                    elif isinstance(v, (str, bool)):  # distribution, nonlinear
                        cd[k] = v
                    else:
                        cd[k] = _f(v) if np.ndim(v) == 0 else _list(v)
                comps.append(cd)
            spec = {"type": m.type, "components": comps, "two_sided": bool(m.two_sided)}
            if getattr(m, "selection", "throughput") != "throughput":
                spec["selection"] = m.selection
        self.materials[id(m)] = name
        self.material_specs[name] = spec
        return name

    # ---- textures (of textured parameters): texels written as linear float EXR next to the file
    def texture(self, t) -> str:
        if id(t) in self.textures:
            return self.textures[id(t)]
        name = self.unique(t.name, self.texture_specs)
        if not np.all(t.texels[..., 3] == 1.0):
            raise SceneError(f"texture '{t.name}': an alpha channel other than 1 cannot be written to JSON yet "
                             f"(textures are written as RGB EXR files)")
        file = self.out / f"{name}.exr"
        write_image(file, t.texels[..., :3])
        spec = {"file": os.path.relpath(file, self.out), "filter": t.filter, "wrap": t.wrap, "srgb": False}
        if tuple(t.scale) != (1.0, 1.0, 1.0):
            spec["scale"] = [_f(x) for x in t.scale]
        m = getattr(t, "uv_transform", None)
        if m is not None and not np.array_equal(m, np.eye(3)[:2]):
            spec["uv_transform"] = _list(m)
        self.textures[id(t)] = name
        self.texture_specs[name] = spec
        return name

    # ---- kernels
    def kernel(self, k) -> str:
        if id(k) in self.kernels:
            return self.kernels[id(k)]
        if isinstance(k, LightKernel) and k.spec() is not None:  # scene/lights/: each type writes itself
            base, spec = k.type_name, _plain(k.spec())
        elif isinstance(k, MeshKernel):
            base, spec = self.mesh(k)
        elif isinstance(k, ShapeKernel):  # spec_in: kernels with data files refer to them from the output directory
            base, spec = k.type_name, _plain(k.spec_in(self.out) if hasattr(k, "spec_in") else k.spec())
        else:
            raise SceneError(f"cannot write a kernel of type {type(k).__name__} to JSON (the writer has mesh, "
                             f"rectangle, cube, point, spot, directional, constant and sunsky kernels)")
        name = self.unique(base, self.kernel_specs)
        self.kernels[id(k)] = name
        self.kernel_specs[name] = spec
        return name

    def mesh(self, k: MeshKernel) -> tuple[str, dict]:
        from ..scene import shapes
        for t in ("rectangle", "cube"):
            if k.source == f"<{t}>" and _same(k, getattr(shapes, t)()):
                return t, {"type": t}
        src = Path(k.source) if k.source and not k.source.startswith("<") else None
        if src is not None and src.suffix.lower() in (".obj", ".ply") and src.is_file():
            face_normals = k.normals is None
            if _same(k, _reload(src, face_normals)):
                rel = os.path.relpath(src.resolve(), self.out)
                spec = {"type": "mesh", "file": Path(rel).as_posix()}
                if face_normals:
                    spec["face_normals"] = True
                return src.stem, spec
        if k.face_slots is not None and k.slot_materials and np.any(k.face_slots >= 0):
            warnings.warn(f"{k.source}: written inline, the mesh loses its per-face (MTL) materials; "
                          f"nodes without their own material use their parent's", SceneWarning, stacklevel=4)
        spec = {"type": "mesh", "positions": _list(k.positions), "indices": k.indices.astype(np.int64).tolist()}
        if k.normals is not None:
            spec["normals"] = _list(k.normals)
        else:
            spec["face_normals"] = True
        if k.uvs is not None:
            spec["uvs"] = _list(k.uvs)
        base = Path(k.source.split("@")[0]).stem if src is not None else "mesh"
        return base or "mesh", spec


def _plain(d: dict) -> dict:
    return {k: (_f(v) if isinstance(v, float) else v) for k, v in d.items()}


def _reload(path: Path, face_normals: bool) -> MeshKernel:
    """The kernel the JSON loader makes of {"type": "mesh", "file": path, "face_normals": ...}."""
    from ..io.obj import load_obj
    from ..io.ply import load_ply
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        k = (load_obj if path.suffix.lower() == ".obj" else load_ply)(path)
    if face_normals:
        k.normals = None
    elif k.normals is None:
        k.compute_vertex_normals()
    return k


def _same(a: MeshKernel, b: MeshKernel) -> bool:
    def eq(x, y):
        return (x is None and y is None) or (x is not None and y is not None and x.shape == y.shape
                                              and np.array_equal(x, y))
    if not (eq(a.positions, b.positions) and eq(a.indices, b.indices) and eq(a.normals, b.normals)
            and eq(a.uvs, b.uvs)):
        return False
    sa = a.face_slots if a.face_slots is not None and a.slot_materials else None
    sb = b.face_slots if b.face_slots is not None and b.slot_materials else None
    return eq(sa, sb) and (sa is None or list(a.slot_names) == list(b.slot_names))
