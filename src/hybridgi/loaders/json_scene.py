"""JSON scene loader (format version 1, docs/scene-format.md).

Two stages: the document is validated against schema/scene.schema.json first,
so the build stage below can trust shapes and types and only has to check
what a schema cannot (names that must resolve, files that must exist, meshes).
Every problem is a SceneError "<file>: <JSON path>: <what was expected>".

Materials of OBJ faces (the rule, also in the docs): a node's own `material`
overrides everything; otherwise a face whose slot has an MTL material uses it;
otherwise the material inherited from the nearest ancestor. MTL `Ke` > 0 makes
a face emissive only where its MTL material is used; a node's `emitter`
applies to all its faces. `face_material`/`face_emission` implement this.

Normals of mesh kernels (Mitsuba 3's defaults): a mesh from a file or inline
arrays without normals gets smooth vertex normals (MeshKernel.compute_vertex_normals,
Mitsuba's angle weighting); `"face_normals": true` discards any normals, the
file's or inline ones included, so the mesh renders faceted. Built-in
rectangle/cube keep their own flat normals.
"""
from __future__ import annotations

import json
import math
import re
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..math.transform import compose
from ..scene.animation import Animation
from ..scene.lights import LIGHT_TYPES
from ..scene.graph import AreaEmitter, BvhSettings, Camera, Integrator, Material, MeshKernel, Node, Scene, Texture, TexturedParam

_SCHEMA_PATH = Path(__file__).resolve().parent.parent / "schema" / "scene.schema.json"


# --------------------------------------------------------------------------- public API
def load_file(path) -> Scene:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{path}: scene file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"{path}: cannot read scene file ({e})") from None
    return load_dict(parse_json(text, str(path)), base_dir=path.resolve().parent, source=str(path))


def load_dict(d, base_dir=None, source: str = "<dict>") -> Scene:
    validate(d, source)
    return _Builder(d, Path(base_dir) if base_dir is not None else Path.cwd(), source).build()


def parse_json(text: str, source: str):
    """json.loads that also rejects NaN/Infinity and duplicate keys (both silently accepted by Python)."""
    def pairs(kv):
        seen = {}
        for k, v in kv:
            if k in seen:
                raise _DuplicateKey(k)
            seen[k] = v
        return seen

    def constant(c):
        raise _BadConstant(c)

    try:
        return json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
    except json.JSONDecodeError as e:
        raise SceneError(f"{source}: line {e.lineno}, column {e.colno}: invalid JSON: {e.msg}") from None
    except _BadConstant as e:
        where = _locate(text, r"(?<![A-Za-z_\"])" + re.escape(str(e)))
        raise SceneError(f"{source}: {where}: invalid JSON: {e} is not a number (JSON has no NaN or Infinity)") from None
    except _DuplicateKey as e:  # the hook gets no position; name the key instead
        raise SceneError(f"{source}: invalid JSON: duplicate key '{e}' in an object (each key may appear once)") from None


def validate(d, source: str = "<dict>") -> None:
    import jsonschema

    err = jsonschema.exceptions.best_match(_validator().iter_errors(d))
    if err is not None:
        raise SceneError(f"{source}: {json_path(err.absolute_path)}: {_human(err)}")


def face_material(node: Node, slot: int) -> Material | None:
    """The material of a face with face slot `slot` on `node`'s mesh (rule in the module docstring)."""
    if node.material is not None:
        return node.material
    k = node.kernel
    if isinstance(k, MeshKernel) and 0 <= slot < len(k.slot_names) and k.slot_names[slot] in k.slot_materials:
        return k.slot_materials[k.slot_names[slot]]
    return node.effective_material()


def face_emission(node: Node, slot: int) -> tuple | None:
    """Emitted radiance of such a face, or None."""
    if node.emitter is not None:
        return node.emitter.radiance
    k = node.kernel
    if node.material is None and isinstance(k, MeshKernel) and 0 <= slot < len(k.slot_names):
        return getattr(k, "slot_emission", {}).get(k.slot_names[slot])
    return None


# --------------------------------------------------------------------------- validation messages
class _BadConstant(ValueError):
    pass


class _DuplicateKey(ValueError):
    pass


def _locate(text: str, pattern: str) -> str:
    """Line/column of the first match of `pattern` (json gives no position for this error);
    good enough for a message, it does not skip matches inside strings."""
    m = re.search(pattern, text)
    if m is None:
        return "unknown position"
    i = m.start()
    return f"line {text.count(chr(10), 0, i) + 1}, column {i - text.rfind(chr(10), 0, i)}"


@lru_cache(maxsize=1)
def _validator():
    import jsonschema
    return jsonschema.Draft202012Validator(json.loads(_SCHEMA_PATH.read_text(encoding="utf-8")))


def json_path(parts) -> str:
    s = "$"
    for p in parts:
        if isinstance(p, int):
            s += f"[{p}]"
        elif re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", p):
            s += f".{p}"
        else:
            s += f"[{json.dumps(p)}]"
    return s


def _short(v) -> str:
    s = json.dumps(v) if not isinstance(v, float) or math.isfinite(v) else repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _expected(err):
    """The x-expected wording of the outermost enclosing anyOf (it names every accepted form),
    else of the failing schema."""
    found, e = None, err
    while e is not None:
        if isinstance(e.schema, dict) and "x-expected" in e.schema:
            found = e.schema["x-expected"]
        e = e.parent
    return found


def _human(err) -> str:
    v, inst, schema = err.validator, err.instance, err.schema if isinstance(err.schema, dict) else {}
    x = _expected(err)
    if v == "additionalProperties" and isinstance(inst, dict):
        allowed = list(schema.get("properties", {}))
        extra = [k for k in inst if k not in allowed]
        return (f"unknown field '{extra[0]}'" if extra else "unexpected field") + (
            f" (allowed: {', '.join(allowed)})" if allowed else "")
    if v == "required":
        missing = [k for k in err.validator_value if k not in inst]
        return f"missing required field '{missing[0] if missing else '?'}'" + (f": expected {x}" if x else "")
    if v == "enum":
        return f"expected one of {', '.join(json.dumps(c) for c in err.validator_value)}, got {_short(inst)}"
    if x is not None:
        return f"expected {x}, got {_short(inst)}"
    if v == "type":
        t = err.validator_value
        nouns = {"number": "a number", "integer": "an integer", "string": "a string", "array": "a list",
                 "object": "an object", "boolean": "true or false"}
        return f"expected {nouns.get(t, t)}, got {_short(inst)}"
    if v in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        op = {"minimum": ">=", "maximum": "<=", "exclusiveMinimum": ">", "exclusiveMaximum": "<"}[v]
        return f"expected a number {op} {err.validator_value}, got {_short(inst)}"
    if v in ("minItems", "maxItems"):
        return f"expected {'at least' if v == 'minItems' else 'at most'} {err.validator_value} items, got {len(inst)}"
    return err.message


# --------------------------------------------------------------------------- build
class _Builder:
    def __init__(self, d, base_dir: Path, source: str):
        self.d, self.base, self.src = d, base_dir, source
        self.textures = {n: self._guard(f"$.textures{_key(n)}", Texture, file=self.base / t["file"], name=n,
                                        **{k: v for k, v in t.items() if k != "file"})
                         for n, t in d.get("textures", {}).items()}
        self.materials = {n: self._guard(f"$.materials{_key(n)}", Material, n, **self._with_textures(n, m))
                          for n, m in d.get("materials", {}).items()}
        self.media = {n: self._guard(f"$.media{_key(n)}", self._medium, n, m) for n, m in d.get("media", {}).items()}
        self.kernel_specs = d.get("kernels", {})
        self.kernels = {}  # name -> Kernel, loaded on first reference so shared kernels are one object

    def _with_textures(self, name, m):
        """Material arguments with texture names resolved to Texture objects."""
        m = dict(m)
        for key, arg in (("alpha_texture", "alpha"), ("normal_texture", "normal_map"), ("bump_texture", "bump_map")):
            if key in m:
                t = self.textures.get(m[key])
                if t is None:
                    self.fail(f"$.materials{_key(name)}.{key}",
                              f"unknown texture '{m[key]}' (defined: {', '.join(self.textures) or 'none'})")
                m[arg] = t
                del m[key]
        if "components" not in m:
            return m
        comps = []
        for i, c in enumerate(m["components"]):
            c = dict(c)
            if "weight_texture" in c:
                t = self.textures.get(c["weight_texture"])
                if t is None:
                    self.fail(f"$.materials{_key(name)}.components[{i}].weight_texture",
                              f"unknown texture '{c['weight_texture']}' (defined: {', '.join(self.textures) or 'none'})")
                c["weight_texture"] = t
            for k, v in list(c.items()):  # textured parameters: {"texture": name, "channel", "scale", "offset"}
                if isinstance(v, dict) and "texture" in v:
                    t = self.textures.get(v["texture"])
                    if t is None:
                        self.fail(f"$.materials{_key(name)}.components[{i}].{k}.texture",
                                  f"unknown texture '{v['texture']}' (defined: {', '.join(self.textures) or 'none'})")
                    c[k] = TexturedParam(t, v.get("channel"), v.get("scale", 1.0), v.get("offset", 0.0),
                                         v.get("square", False))
            comps.append(c)
        return {**m, "components": comps}

    def _medium(self, name, m):
        """A Medium from its $.media entry: `type`, an optional `phase` {"type", params}, the type's
        parameters (grid files relative to the scene file)."""
        from ..scene.media import Medium
        from ..scene.phases import Phase
        m = dict(m)
        t = m.pop("type")
        ph = dict(m.pop("phase", {}))
        phase = Phase(ph.pop("type", "isotropic"), **ph)
        for k in ("density", "albedo", "emission", "scalars"):
            if isinstance(m.get(k), str):
                m[k] = self.base / m[k]
            elif isinstance(m.get(k), dict) and isinstance(m[k].get("file"), str):  # {"file", read options}
                m[k] = {**m[k], "file": self.base / m[k]["file"]}
        tf = m.get("transfer_function")
        if isinstance(tf, dict) and isinstance(tf.get("image"), str):  # dvr: a 1-D image beside the scene
            m["transfer_function"] = {**tf, "image": self.base / tf["image"]}
        return Medium(t, phase=phase, name=name, **m)

    def medium_ref(self, path, name):
        m = self.media.get(name)
        if m is None:
            self.fail(path, f"unknown medium '{name}' (defined: {', '.join(self.media) or 'none'})")
        return m

    def fail(self, path, msg):
        raise SceneError(f"{self.src}: {path}: {msg}")

    def _guard(self, path, fn, *a, **kw):
        """Run a graph constructor; its SceneError gets this file and JSON path in front."""
        try:
            return fn(*a, **kw)
        except (SceneError, ValueError, np.linalg.LinAlgError) as e:
            msg = str(e)
        self.fail(path, msg)  # outside `except`: no chained library traceback

    def transform(self, path, t):
        m = self._guard(path, compose, t)
        if not np.all(np.isfinite(m)):
            self.fail(path, "transform is not finite")
        if np.linalg.det(m[:3, :3]) == 0:
            self.fail(path, "transform is singular (a zero scale?); expected an invertible transform")
        return m

    def build(self) -> Scene:
        d = self.d
        cam = dict(d.get("camera", {}))
        cam.pop("type", None)
        if "to_world" in cam:
            cam["to_world"] = self.transform("$.camera.to_world", cam["to_world"])
        if "medium" in cam:
            cam["medium"] = self.medium_ref("$.camera.medium", cam["medium"])
        camera = self._guard("$.camera", Camera, **cam)
        integrator = self._guard("$.integrator", Integrator, **d.get("integrator", {}))
        nodes = [self.node(f"$.nodes[{i}]", n) for i, n in enumerate(d.get("nodes", []))]
        name = Path(self.src).stem if not self.src.startswith("<") else "scene"
        bvh = self._guard("$.bvh", BvhSettings, **d.get("bvh", {}))
        return self._guard("$", Scene, Node("root", children=nodes), camera, integrator, name=name, bvh=bvh)

    def node(self, path, n) -> Node:
        kernel = self.kernel(f"{path}.kernel", n["kernel"]) if "kernel" in n else None
        material = None
        if "material" in n:
            material = self.materials.get(n["material"])
            if material is None:
                self.fail(f"{path}.material", f"unknown material '{n['material']}' "
                          f"(defined: {', '.join(self.materials) or 'none'})")
        emitter = None
        if "emitter" in n:
            from ..scene.analytic import ShapeKernel
            if not isinstance(kernel, (MeshKernel, ShapeKernel)):
                self.fail(f"{path}.emitter", "an area emitter needs a node with a mesh or shape kernel")
            e = {k: v for k, v in n["emitter"].items() if k != "type"}
            if "radiance_texture" in e:
                tn = e.pop("radiance_texture")
                if tn not in self.textures:
                    self.fail(f"{path}.emitter.radiance_texture", f"unknown texture '{tn}' "
                              f"(defined: {', '.join(self.textures) or 'none'})")
                e["texture"] = self.textures[tn]
            emitter = self._guard(f"{path}.emitter", AreaEmitter, **e)
        transform = self.transform(f"{path}.transform", n["transform"]) if "transform" in n else None
        children = [self.node(f"{path}.children[{i}]", c) for i, c in enumerate(n.get("children", []))]
        name = n.get("name", path[2:])  # default: the JSON path, unique by construction
        animation = None
        if "animation" in n:  # Animation's messages name the channel and key under this path
            try:
                animation = Animation(where=f"{path}.animation", **n["animation"])
            except SceneError as e:
                msg = str(e)
                raise SceneError(f"{self.src}: {msg}") from None
        media = {side: self.medium_ref(f"{path}.{side}", n[side]) for side in ("interior", "exterior") if side in n}
        return self._guard(path, Node, name, kernel, transform, material, emitter, children, animation, **media)

    def kernel(self, path, name):
        if name in self.kernels:
            return self.kernels[name]
        spec = self.kernel_specs.get(name)
        if spec is None:
            self.fail(path, f"unknown kernel '{name}' (defined: {', '.join(self.kernel_specs) or 'none'})")
        kpath = f"$.kernels{_key(name)}"
        t = spec["type"]
        from ..scene.analytic import SHAPE_TYPES
        if t in SHAPE_TYPES:  # non-triangle kernels (scene/analytic/)
            cls = SHAPE_TYPES[t]
            # file fields are relative to the scene file's folder
            paths = set(getattr(cls, "path_fields", ())) | {"file"}
            spec = {**spec, **{f: str(self.base / spec[f]) for f in paths if isinstance(spec.get(f), str)}}
            k = cls.from_spec(spec, f"{self.src}: {kpath}")
        elif t == "cube":
            from ..scene import shapes
            k = shapes.cube()
        elif t in LIGHT_TYPES:  # scene/lights/: each type reads its own kernel object
            k = LIGHT_TYPES[t].from_spec(spec, _KernelContext(self, kpath))
        else:
            if "file" in spec:
                k = self.mesh_file(kpath, spec["file"])
            else:
                # MeshKernel's messages already start with its source (this file and path)
                k = MeshKernel(spec["positions"], spec["indices"], spec.get("normals"), spec.get("uvs"),
                               source=f"{self.src}: {kpath}")
            if spec.get("face_normals", False):
                k.normals = None  # Mitsuba: existing or computed vertex normals are discarded
            elif k.normals is None:
                k.compute_vertex_normals()
        self.kernels[name] = k
        return k

    def mesh_file(self, kpath, file):
        p = Path(file)
        p = p if p.is_absolute() else self.base / p
        ext = p.suffix.lower()
        if ext not in (".obj", ".ply"):
            self.fail(f"{kpath}.file", f"unsupported mesh file '{file}' (expected a .obj or .ply file)")
        if not p.is_file():
            self.fail(f"{kpath}.file", f"mesh file not found: {p}")
        from ..io.obj import load_obj
        from ..io.ply import load_ply
        try:
            return (load_obj if ext == ".obj" else load_ply)(p)
        except SceneError as e:
            msg = str(e)
        self.fail(kpath, msg)


def _key(name: str) -> str:
    return json_path([name])[1:]


class _KernelContext:
    """What a light type's from_spec needs of the loader: error context and the scene's folder."""

    def __init__(self, loader, path):
        self.path, self.base = path, loader.base
        self.guard = loader._guard
