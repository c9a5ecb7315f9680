"""glTF 2.0 importer (.gltf with external or data: URI buffers, and binary .glb).

    scene = hybridgi.load_file("model.glb", lenient=False, camera=None, width=None, height=None)

Library: none — the container (JSON, GLB chunks, buffers) is parsed here, the
accessors are decoded with NumPy. PyPI `pygltflib` (1.16.5, maintained) was
evaluated first and rejected for reading: it only decodes data: URIs whose
media type is exactly `application/octet-stream` (a valid
`data:application/gltf-buffer;base64,...` buffer raises IndexError), returns
None with a "please open an issue" warning for a missing buffer file, accepts
NaN and duplicate keys in the JSON, keeps a truncated GLB BIN chunk without a
word, raises struct.error/ValueError on a short header or a wrong field type,
and keeps no JSON paths, so every check below would have to be redone on its
output anyway. trimesh's glTF loader merges and re-processes primitives (and
brings its own material model). What a renderer needs from the container
(12-byte GLB header, two chunk kinds, base64, relative file URIs) is small
enough to parse strictly, with every error naming the file and the glTF JSON
path (`$.meshes[2].primitives[0].attributes.POSITION`) and what was expected.

Mapping (docs/scene-format.md, section "glTF 2.0", is the reference):

- Scene `scene` (default: scenes[0]; without scenes: every node that is no
  node's child) -> the root's children. Each glTF node -> a Node with its name
  (made unique), its local TRS (T @ R @ S) or column-major `matrix`. glTF is
  right-handed, +Y up, metres: hybridgi's (Mitsuba's) world conventions are the
  same, so no axis change is made.
- Each (mesh, primitive) -> one MeshKernel, shared by every node that uses the
  mesh. A node whose mesh has one primitive holds the kernel itself; with
  several primitives (or a light as well) each gets a child node
  "<node>/primitives[j]". A node whose world transform mirrors (det < 0) uses a
  second shared kernel with reversed winding, because glTF then counts
  clockwise triangles as front-facing.
- Modes TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN (converted to triangles);
  POINTS/LINES -> error, or warning + skip with lenient=True.
- Without NORMAL the spec asks for flat normals: the primitive is un-welded
  (3 vertices per triangle) and each corner gets its face normal.
- Materials (metallic-roughness) -> a weighted sum of components (eq. 11):
  Lambert (1 - m) 0.96 c, a white GGX rough_conductor (1 - m) 0.04 (the
  dielectric specular, F0 of IOR 1.5) and a white GGX rough_conductor m c (the
  metal), alpha = roughness^2 (>= 1e-3); c = baseColorFactor times the sRGB
  base-colour texture, which modulates the Lambert and metal weights per texel
  (with the sampler's wrap and magFilter). The metallicRoughness texture is
  averaged (a warning); normalTexture -> normal_map (frames agree, no channel
  flip); alphaMode MASK/BLEND -> an alpha texture (MASK thresholded at
  alphaCutoff; BLEND is stochastic cut-out opacity). doubleSided -> two_sided.
  emissiveFactor * emissiveStrength (times the emissive texture's mean, a
  warning) > 0 -> AreaEmitter (one-sided unless doubleSided).
- Cameras: the first perspective camera in the scene (depth-first), or the node
  named by `camera`; to_world = node_world @ diag(-1, 1, -1, 1) (glTF looks
  down -Z, x right; hybridgi looks down +z, x left), yfov -> fov along 'y'.
- KHR_lights_punctual: point -> PointLightKernel(intensity * color), spot ->
  SpotLightKernel(intensity * color, cutoff = outerConeAngle, beam = innerConeAngle;
  glTF's smooth falloff between the cones becomes Mitsuba's linear-in-angle one),
  directional -> DirectionalLightKernel(intensity * color); candela read as W/sr and
  lux as W/m^2 per RGB channel. glTF lights shine down their node's -Z, hybridgi's
  along local +z: spot and directional lights sit in a child node turned by 180
  degrees about x. `range` (a cut-off hint) is ignored: the falloff stays physical.
"""
from __future__ import annotations

import base64
import binascii
import io
import math
import re
import struct
import warnings
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..errors import SceneError, SceneWarning
from ..io.files import read_bytes
from ..math.transform import look_at, quat_to_matrix, transform_bounds
from ..scene.graph import (AreaEmitter, Camera, Component, DirectionalLightKernel, Material, MeshKernel, Node,
                           PointLightKernel, Scene, SpotLightKernel,
                           Texture)

# Extensions this importer understands. KHR_texture_transform is accepted but not applied yet (a warning
# where a textureInfo uses it): the textures are looked up with the untransformed TEXCOORD_0.
SUPPORTED_EXTENSIONS = ("KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_mesh_quantization",
                        "KHR_texture_transform")

DEFAULT_WIDTH = 512

# componentType -> (little-endian NumPy dtype, name, max for normalized integers)
_COMPONENTS = {
    5120: ("i1", "BYTE", 127.0),
    5121: ("u1", "UNSIGNED_BYTE", 255.0),
    5122: ("<i2", "SHORT", 32767.0),
    5123: ("<u2", "UNSIGNED_SHORT", 65535.0),
    5125: ("<u4", "UNSIGNED_INT", None),
    5126: ("<f4", "FLOAT", None),
}
_TYPES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP", 4: "TRIANGLES", 5: "TRIANGLE_STRIP",
          6: "TRIANGLE_FAN"}
_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
_REQUIRED = object()
_FLOAT = 5126
_INT_ATTR = (5120, 5121, 5122, 5123)


def _ct(c) -> str:
    return f"{c} ({_COMPONENTS[c][1]})" if c in _COMPONENTS else str(c)


# --------------------------------------------------------------------------- public API
def load_file(path, lenient: bool = False, camera=None, width=None, height=None) -> Scene:
    """Load a .gltf or .glb file as a Scene.

    lenient: unsupported primitive modes, lights, cameras and unreadable textures become
    SceneWarnings and are skipped instead of errors. camera: name (or index) of the glTF node
    whose camera to use (default: the first camera in the scene). width/height: image size
    (default width 512, height from the camera's aspectRatio)."""
    path = Path(path)
    data = read_bytes(path, "scene file")
    doc, bin_chunk = parse_container(data, str(path), path.suffix.lower())
    return _Importer(doc, bin_chunk, path, lenient, camera, width, height).build()


def parse_container(data: bytes, src: str, ext: str = ".gltf"):
    """(JSON document, BIN chunk or None) of a .gltf text or a .glb file (detected by its magic)."""
    from .json_scene import parse_json  # rejects NaN/Infinity and duplicate keys, reports line/column

    if data[:4] == _GLB_MAGIC:
        (text, bin_chunk), where = _glb_chunks(data, src), f"{src}: GLB JSON chunk"
    elif ext == ".glb":
        raise SceneError(f"{src}: GLB header: expected the magic bytes 'glTF' of a binary glTF file, "
                         f"got {bytes(data[:4])!r}")
    else:
        text, bin_chunk, where = data, None, src
    try:
        s = bytes(text).decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise SceneError(f"{where}: not UTF-8 text at byte {e.start}; expected glTF JSON") from None
    doc = parse_json(s, where)
    if not isinstance(doc, dict):
        raise SceneError(f"{where}: $: expected a JSON object (a glTF document), got {type(doc).__name__}")
    return doc, bin_chunk


def _glb_chunks(data: bytes, src: str):
    if len(data) < 12:
        raise SceneError(f"{src}: GLB header: the file has {len(data)} bytes; the header alone needs 12")
    _, version, length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise SceneError(f"{src}: GLB header: container version {version}; expected 2 (glTF 2.0)")
    if length > len(data):
        raise SceneError(f"{src}: GLB header: declares {length} bytes but the file has {len(data)} (truncated?)")
    if length < 12:
        raise SceneError(f"{src}: GLB header: declares a length of {length} bytes; expected at least 12")
    view = memoryview(data)[:length]
    chunks, pos = [], 12
    while pos < length:
        k = len(chunks)
        if pos + 8 > length:
            raise SceneError(f"{src}: GLB chunk {k} at byte {pos}: truncated chunk header "
                             f"({length - pos} of 8 bytes)")
        clen, ctype = struct.unpack_from("<II", view, pos)
        if pos + 8 + clen > length:
            raise SceneError(f"{src}: GLB chunk {k} at byte {pos}: chunk length {clen} runs past the end of "
                             f"the file ({length} bytes; truncated?)")
        chunks.append((ctype, view[pos + 8:pos + 8 + clen]))
        pos += 8 + clen
    if not chunks or chunks[0][0] != _CHUNK_JSON:
        raise SceneError(f"{src}: GLB chunk 0: expected the JSON chunk (type 0x4E4F534A) first")
    text = bytes(chunks[0][1]).rstrip(b" \x00")  # padding: spaces (some writers use zeros)
    bin_chunk = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _CHUNK_BIN else None
    return text, bin_chunk


def _warn(msg: str) -> None:
    """Warn, attributed to the first caller outside the hybridgi package (the user's load_file call)."""
    import sys
    pkg, f, level = str(Path(__file__).resolve().parents[1]), sys._getframe(1), 2
    while f is not None and f.f_code.co_filename.startswith(pkg):
        f, level = f.f_back, level + 1
    warnings.warn(SceneWarning(msg), stacklevel=level)


# --------------------------------------------------------------------------- import
class _Importer:
    def __init__(self, doc, bin_chunk, path: Path, lenient, camera, width, height):
        self.d, self.bin, self.path, self.src = doc, bin_chunk, path, str(path)
        self.base = path.resolve().parent
        self.lenient = bool(lenient)
        self.camera_opt, self.width, self.height = camera, self._size("width", width), self._size("height", height)
        self._top, self.buffers, self.views, self.accessors = {}, {}, {}, {}
        self.kernels, self.mirrored, self.materials, self.images, self.light_kernels = {}, {}, {}, {}, {}
        self.decoded, self.texture_objects = {}, {}
        self.names: set[str] = {"root"}
        self.camera_nodes: list = []  # (glTF node index, unique name, world matrix), depth-first
        self.bounds = [np.full(3, np.inf), np.full(3, -np.inf)]

    # ---------------------------------------------------------------- messages
    def fail(self, path, msg):
        raise SceneError(f"{self.src}: {path}: {msg}")

    def warn(self, path, msg):
        _warn(f"{self.src}: {path}: {msg}")

    def unsupported(self, path, msg):
        """An element hybridgi cannot represent yet: an error, or a warning and a skip when lenient."""
        if self.lenient:
            self.warn(path, f"{msg}; skipped (lenient)")
        else:
            self.fail(path, f"{msg} (load with lenient=True to skip it)")

    def _size(self, name, v):
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= 16384:
            raise SceneError(f"{self.src}: {name} option: expected an integer in 1..16384, got {v!r}")
        return int(v)

    # ---------------------------------------------------------------- typed JSON access
    def field(self, o, key, path, kind, default=_REQUIRED, lo=None, hi=None, n=None):
        """o[key] checked to be of `kind` (int, number, str, bool, object, list, numbers), or default."""
        p = f"{path}.{key}"
        if key not in o:
            if default is _REQUIRED:
                self.fail(path, f"missing required field '{key}'")
            return default
        v = o[key]
        if kind in ("int", "number"):
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and (kind == "number" or float(v).is_integer())
            if not ok:
                self.fail(p, f"expected {'an integer' if kind == 'int' else 'a number'}, got {_short(v)}")
            v = int(v) if kind == "int" else float(v)
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                rng = f">= {lo}" if hi is None else (f"<= {hi}" if lo is None else f"in [{lo}, {hi}]")
                self.fail(p, f"expected a number {rng}, got {_short(o[key])}")
            return v
        if kind == "numbers":
            if (not isinstance(v, list) or len(v) != n
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
                self.fail(p, f"expected a list of {n} numbers, got {_short(v)}")
            a = np.asarray(v, np.float64)
            if (lo is not None and np.any(a < lo)) or (hi is not None and np.any(a > hi)):
                self.fail(p, f"expected {n} numbers in [{lo}, {hi}], got {_short(v)}")
            return a
        types = {"str": (str, "a string"), "bool": (bool, "true or false"), "object": (dict, "an object"),
                 "list": (list, "a list")}[kind]
        if not isinstance(v, types[0]):
            self.fail(p, f"expected {types[1]}, got {_short(v)}")
        return v

    def top(self, name) -> list:
        """A top-level array (`$.meshes`, ...), each entry checked to be an object (once)."""
        if name not in self._top:
            a = self.field(self.d, name, "$", "list", [])
            for i, x in enumerate(a):
                if not isinstance(x, dict):
                    self.fail(f"$.{name}[{i}]", f"expected an object, got {_short(x)}")
            self._top[name] = a
        return self._top[name]

    def index(self, o, key, path, array, default=_REQUIRED):
        """o[key] as an index into the top-level array `array`."""
        i = self.field(o, key, path, "int", default)
        if i is None or i is default:
            return i
        n = len(self.top(array))
        if not 0 <= i < n:
            self.fail(f"{path}.{key}", f"index {i} is out of range: $.{array} has {n} entries"
                      + (f" (expected 0..{n - 1})" if n else ""))
        return i

    def extension(self, o, path, name):
        exts = self.field(o, "extensions", path, "object", {})
        return self.field(exts, name, f"{path}.extensions", "object", None)

    # ---------------------------------------------------------------- build
    def build(self) -> Scene:
        self.check_asset()
        roots = self.scene_roots()
        root = Node("root")
        for r in roots:
            n = self.node(r, np.eye(4))
            if n is not None:
                root.add_child(n)
        cam = self.pick_camera()
        return Scene(root, camera=cam, name=self.path.stem)

    def check_asset(self):
        asset = self.field(self.d, "asset", "$", "object")
        v = self.field(asset, "version", "$.asset", "str")
        m = re.fullmatch(r"(\d+)\.(\d+)", v)
        if m is None or m.group(1) != "2":
            self.fail("$.asset.version", f"glTF version {v!r} is not supported; expected \"2.0\" (glTF 2.x)")
        mv = self.field(asset, "minVersion", "$.asset", "str", None)
        if mv is not None and mv != "2.0":
            self.fail("$.asset.minVersion", f"the file needs glTF {mv}; this importer reads glTF 2.0")
        req = self.field(self.d, "extensionsRequired", "$", "list", [])
        for k, e in enumerate(req):
            if e not in SUPPORTED_EXTENSIONS:
                self.fail(f"$.extensionsRequired[{k}]", f"required extension {e!r} is not supported "
                          f"(supported: {', '.join(SUPPORTED_EXTENSIONS)})")
        used = self.field(self.d, "extensionsUsed", "$", "list", [])
        self.quantized = "KHR_mesh_quantization" in used or "KHR_mesh_quantization" in req
        ignored = [e for e in used if e not in SUPPORTED_EXTENSIONS and e not in req]
        if ignored:
            self.warn("$.extensionsUsed", f"extension(s) {', '.join(map(str, ignored))} ignored "
                      f"(supported: {', '.join(SUPPORTED_EXTENSIONS)})")

    def scene_roots(self):
        nodes = self.top("nodes")
        parent = {}
        for i, n in enumerate(nodes):
            for k, _ in enumerate(self.field(n, "children", f"$.nodes[{i}]", "list", [])):
                cp = f"$.nodes[{i}].children"
                c = self._list_index(n["children"], k, cp, "nodes")
                if c == i:
                    self.fail(f"{cp}[{k}]", "a node cannot be its own child")
                if c in parent:
                    self.fail(f"{cp}[{k}]", f"node {c} is already a child of node {parent[c]} "
                              "(glTF nodes form disjoint trees)")
                parent[c] = i
        self.parent = parent
        scenes = self.top("scenes")
        if "scene" in self.d or scenes:
            si = self.index(self.d, "scene", "$", "scenes", 0 if scenes else _REQUIRED)
            sp = f"$.scenes[{si}]"
            lst = self.field(scenes[si], "nodes", sp, "list", [])
            roots = []
            for k in range(len(lst)):
                r = self._list_index(lst, k, f"{sp}.nodes", "nodes")
                if r in parent:
                    self.fail(f"{sp}.nodes[{k}]", f"node {r} is a child of node {parent[r]}; "
                              "a scene lists root nodes only")
                if r in roots:
                    self.fail(f"{sp}.nodes[{k}]", f"node {r} is listed twice")
                roots.append(r)
            return roots
        return [i for i in range(len(nodes)) if i not in parent]

    def _list_index(self, lst, k, path, array):
        v = lst[k]
        n = len(self.top(array))
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f"{path}[{k}]", f"expected an index into $.{array}, got {_short(v)}")
        if not 0 <= v < n:
            self.fail(f"{path}[{k}]", f"index {v} is out of range: $.{array} has {n} entries")
        return v

    def unique_name(self, name, i):
        name = name or f"nodes[{i}]"
        if name in self.names:
            name = f"{name} (nodes[{i}])"
        self.names.add(name)
        return name

    def node(self, i, parent_world) -> Node | None:
        n = self.top("nodes")[i]
        p = f"$.nodes[{i}]"
        local = self.node_matrix(n, p)
        world = parent_world @ local
        det = float(np.linalg.det(world[:3, :3]))
        name = self.unique_name(self.field(n, "name", p, "str", None), i)
        if det == 0.0 or not math.isfinite(det):
            self.warn(p, "the node's world transform is singular (a zero scale) or not finite: the node and "
                      "its children are invisible and are skipped")
            return None
        node = Node(name, transform=local)
        if "camera" in n:
            self.index(n, "camera", p, "cameras")
            self.camera_nodes.append((i, name, world))
        if "skin" in n:
            self.warn(f"{p}.skin", "skins are not supported: the mesh is rendered unskinned (bind pose)")
        parts = []  # (suffix, kernel, material, emitter)
        if "mesh" in n:
            m = self.index(n, "mesh", p, "meshes")
            mp = f"$.meshes[{m}]"
            prims = self.field(self.top("meshes")[m], "primitives", mp, "list")
            for j in range(len(prims)):
                k = self.primitive(m, j, det < 0)
                if k is None:
                    continue
                mat, emission, two_sided = self.material(prims[j].get("material"), f"{mp}.primitives[{j}]")
                if emission is not None and _area(k) == 0:
                    self.warn(f"{mp}.primitives[{j}]", "the primitive is emissive but has zero area: no emission")
                    emission = None
                em = AreaEmitter(radiance=emission, two_sided=two_sided) if emission is not None else None
                parts.append((f"primitives[{j}]", k, mat, em))
                lo, hi = transform_bounds(k.positions, world)
                self.bounds = [np.minimum(self.bounds[0], lo), np.maximum(self.bounds[1], hi)]
        light = self.light(n, p)
        if light is not None and not isinstance(light, PointLightKernel):
            # glTF lights shine along the node's -Z, hybridgi's along local +z: turn by 180 degrees about x.
            node.add_child(Node(self.unique_name(f"{name}/light", i), kernel=light,
                                transform=np.diag([1.0, -1.0, -1.0, 1.0])))
        elif light is not None:
            parts.append(("light", light, None, None))
        if len(parts) == 1:
            _, node.kernel, node.material, node.emitter = parts[0]
        else:
            for suffix, k, mat, em in parts:
                node.add_child(Node(self.unique_name(f"{name}/{suffix}", i), kernel=k, material=mat, emitter=em))
        for k in range(len(self.field(n, "children", p, "list", []))):
            c = self.node(n["children"][k], world)
            if c is not None:
                node.add_child(c)
        return node

    def node_matrix(self, n, p) -> np.ndarray:
        trs = [k for k in ("translation", "rotation", "scale") if k in n]
        if "matrix" in n:
            if trs:
                self.fail(p, f"has both 'matrix' and '{trs[0]}'; expected one of them (glTF 2.0 forbids both)")
            m = self.field(n, "matrix", p, "numbers", n=16).reshape(4, 4).T  # column-major
            if not np.allclose(m[3], (0, 0, 0, 1), atol=1e-6):
                self.fail(f"{p}.matrix", f"the last row is {m[3].tolist()}; expected [0, 0, 0, 1] "
                          "(an affine transform)")
            m[3] = (0, 0, 0, 1)
            return m
        t = self.field(n, "translation", p, "numbers", np.zeros(3), n=3)
        q = self.field(n, "rotation", p, "numbers", np.array([0.0, 0, 0, 1]), n=4)
        s = self.field(n, "scale", p, "numbers", np.ones(3), n=3)
        ql = np.linalg.norm(q)
        if ql == 0:
            self.fail(f"{p}.rotation", "the quaternion is zero; expected a unit quaternion [x, y, z, w]")
        m = np.eye(4)
        m[:3, :3] = quat_to_matrix(q / ql) * s  # R @ diag(s)
        m[:3, 3] = t
        return m

    # ---------------------------------------------------------------- meshes
    def primitive(self, m, j, mirrored: bool) -> MeshKernel | None:
        key = (m, j)
        if key not in self.kernels:
            self.kernels[key] = self.decode_primitive(m, j)
        k = self.kernels[key]
        if k is None or not mirrored:
            return k
        if key not in self.mirrored:  # glTF: a mirroring transform makes clockwise triangles the front
            self.mirrored[key] = MeshKernel(k.positions, k.indices[:, [0, 2, 1]], k.normals, k.uvs,
                                            source=f"{k.source} (mirrored)")
        return self.mirrored[key]

    def decode_primitive(self, m, j) -> MeshKernel | None:
        mp = f"$.meshes[{m}]"
        prims = self.field(self.top("meshes")[m], "primitives", mp, "list")
        pp = f"{mp}.primitives[{j}]"
        prim = prims[j]
        if not isinstance(prim, dict):
            self.fail(pp, f"expected an object, got {_short(prim)}")
        mode = self.field(prim, "mode", pp, "int", 4)
        if mode not in _MODES:
            self.fail(f"{pp}.mode", f"expected a primitive mode 0..6, got {mode}")
        if mode < 4:
            self.unsupported(f"{pp}.mode", f"mode {mode} ({_MODES[mode]}) is not supported: hybridgi renders "
                             "triangles (modes 4 TRIANGLES, 5 TRIANGLE_STRIP, 6 TRIANGLE_FAN)")
            return None
        if "targets" in prim:
            self.warn(f"{pp}.targets", "morph targets are not supported: the base mesh is rendered")
        attrs = self.field(prim, "attributes", pp, "object")
        ap = f"{pp}.attributes"
        if "POSITION" not in attrs:
            self.warn(ap, "no POSITION attribute: the primitive is skipped (as the glTF spec asks)")
            return None
        q = self.quantized
        pos = self.attribute(attrs, "POSITION", ap, ("VEC3",), (_FLOAT, *_INT_ATTR) if q else (_FLOAT,),
                             "integer positions need KHR_mesh_quantization")
        nv = len(pos)
        normals = uvs = None
        if "NORMAL" in attrs:
            normals = self.attribute(attrs, "NORMAL", ap, ("VEC3",), (_FLOAT, 5120, 5122) if q else (_FLOAT,),
                                     "integer normals need KHR_mesh_quantization", count=nv, normalized=True)
        if "TEXCOORD_0" in attrs:
            uv_comps = (_FLOAT, *_INT_ATTR) if q else (_FLOAT, 5121, 5123)
            uvs = self.attribute(attrs, "TEXCOORD_0", ap, ("VEC2",), uv_comps,
                                 "signed or unnormalized texture coordinates need KHR_mesh_quantization",
                                 count=nv, normalized=None if q else True)
        if "indices" in prim:
            ip = f"{pp}.indices"
            idx = self.accessor_of(prim, "indices", pp, ("SCALAR",), (5121, 5123, 5125), None, normalized=False)
            idx = idx.reshape(-1).astype(np.int64)
            bad = np.nonzero(idx >= nv)[0]
            if len(bad):
                self.fail(ip, f"index {idx[bad[0]]} (element {bad[0]}) is out of range: POSITION has {nv} vertices")
        else:
            ip, idx = f"{ap}.POSITION", np.arange(nv, dtype=np.int64)
        if mode == 4:
            if len(idx) % 3:
                self.fail(ip, f"{len(idx)} vertices do not make whole triangles (TRIANGLES needs a multiple of 3)")
            tris = idx.reshape(-1, 3)
        elif mode == 5:  # strip: triangle i = (i, i+1, i+2), odd ones flipped to keep the winding
            t = np.arange(max(len(idx) - 2, 0))
            odd = t % 2
            tris = np.stack([idx[t], idx[t + 1 + odd], idx[t + 2 - odd]], axis=1)
        else:  # fan: triangle i = (i+1, i+2, 0)
            t = np.arange(max(len(idx) - 2, 0))
            tris = np.stack([idx[t + 1], idx[t + 2], np.full(len(t), idx[0] if len(idx) else 0)], axis=1)
        if len(tris) == 0:
            self.warn(pp, "the primitive has no triangles; skipped")
            return None
        if normals is None:  # the spec asks for flat normals: one vertex per triangle corner
            p3 = pos[tris]
            fn = np.cross(p3[:, 1] - p3[:, 0], p3[:, 2] - p3[:, 0])
            ln = np.linalg.norm(fn, axis=1, keepdims=True)
            fn = np.where(ln > 0, fn / np.where(ln > 0, ln, 1.0), 0.0)  # zero-area: no normal (geometric)
            pos, normals = p3.reshape(-1, 3), np.repeat(fn, 3, axis=0)
            uvs = None if uvs is None else uvs[tris].reshape(-1, 2)
            tris = np.arange(3 * len(tris)).reshape(-1, 3)
        return MeshKernel(pos, tris, normals, uvs, source=f"{self.src}: {pp}")

    def attribute(self, attrs, sem, ap, types, comps, why, count=None, normalized=None):
        a = self.accessor_of(attrs, sem, ap, types, comps, why, normalized=normalized)
        p = f"{ap}.{sem}"
        if count is not None and len(a) != count:
            self.fail(p, f"accessor {attrs[sem]} has {len(a)} elements; expected {count}, one per POSITION vertex")
        bad = ~np.isfinite(a)
        if bad.any():
            self.fail(p, f"accessor {attrs[sem]} contains NaN or infinity (first at element "
                      f"{np.nonzero(bad.any(axis=1))[0][0]}); expected finite numbers")
        return a

    def accessor_of(self, o, key, path, types, comps, why, normalized=None) -> np.ndarray:
        """Decode the accessor o[key], after checking its type and componentType for this use."""
        i = self.index(o, key, path, "accessors")
        p, acc, ap = f"{path}.{key}", self.top("accessors")[i], f"$.accessors[{i}]"
        t = self.field(acc, "type", ap, "str")
        c = self.field(acc, "componentType", ap, "int")
        if c not in _COMPONENTS:
            self.fail(f"{ap}.componentType", f"expected one of {', '.join(_ct(x) for x in _COMPONENTS)}, got {c}")
        if t not in types:
            self.fail(p, f"accessor {i} has type {t!r}; expected {' or '.join(map(repr, types))}")
        if c not in comps:
            self.fail(p, f"accessor {i} has componentType {_ct(c)}; expected {' or '.join(_ct(x) for x in comps)}"
                      + (f" ({why})" if why and c in _COMPONENTS and c != 5125 else ""))
        norm = self.field(acc, "normalized", ap, "bool", False)
        if normalized is not None and c != _FLOAT and norm != normalized:
            self.fail(p, f"accessor {i} has normalized={str(norm).lower()}; expected "
                      f"{str(normalized).lower()} for componentType {_ct(c)} here")
        raw = self.accessor(i)
        if c == _FLOAT:
            return raw.astype(np.float64)
        if key == "indices":
            return raw
        if not norm:
            return raw.astype(np.float64)
        r = raw.astype(np.float64) / _COMPONENTS[c][2]
        return np.maximum(r, -1.0) if c in (5120, 5122) else r

    def accessor(self, i) -> np.ndarray:
        """The raw (count, components) array of accessor i (sparse substitution applied), cached."""
        if i in self.accessors:
            return self.accessors[i]
        acc, ap = self.top("accessors")[i], f"$.accessors[{i}]"
        c = self.field(acc, "componentType", ap, "int")
        t = self.field(acc, "type", ap, "str")
        if t not in _TYPES:
            self.fail(f"{ap}.type", f"expected one of {', '.join(_TYPES)}, got {t!r}")
        if t.startswith("MAT"):
            self.fail(f"{ap}.type", f"matrix accessors ({t}) are not used by this importer")
        count = self.field(acc, "count", ap, "int", lo=1)
        norm = self.field(acc, "normalized", ap, "bool", False)
        if norm and c in (5125, _FLOAT):
            self.fail(f"{ap}.normalized", f"true is not allowed with componentType {_ct(c)}")
        n, dt = _TYPES[t], np.dtype(_COMPONENTS[c][0])
        if "bufferView" in acc:
            bv = self.index(acc, "bufferView", ap, "bufferViews")
            view, stride = self.buffer_view(bv)
            off = self.field(acc, "byteOffset", ap, "int", 0, lo=0)
            elem = n * dt.itemsize
            if stride is not None and stride < elem:
                self.fail(f"$.bufferViews[{bv}].byteStride", f"byteStride {stride} is smaller than one element "
                          f"of accessor {i} ({t} of {_COMPONENTS[c][1]}: {elem} bytes)")
            start = off + self.field(self.top("bufferViews")[bv], "byteOffset", f"$.bufferViews[{bv}]", "int", 0)
            if start % dt.itemsize:
                self.fail(f"{ap}.byteOffset", f"the accessor starts at byte {start} of its buffer (bufferView "
                          f"{bv} byteOffset + accessor byteOffset); expected a multiple of {dt.itemsize}, the "
                          f"size of {_COMPONENTS[c][1]}")
            a = self._read(view, off, count, n, dt, stride or elem, ap, f"bufferView {bv}")
        else:
            a = np.zeros((count, n), dt)  # all zeros (sparse values may follow)
        if "sparse" in acc:
            self._sparse(acc["sparse"], a, count, n, dt, f"{ap}.sparse")
        self.accessors[i] = a
        return a

    def _read(self, view, off, count, n, dt, stride, ap, what) -> np.ndarray:
        need = off + stride * (count - 1) + n * dt.itemsize
        if need > len(view):
            self.fail(ap, f"reads bytes {off}..{need} of {what}, which has {len(view)} bytes; expected count, "
                      f"byteOffset and byteStride to stay inside it")
        return np.ndarray((count, n), dt, buffer=view, offset=off, strides=(stride, dt.itemsize)).copy()

    def _sparse(self, sp, a, count, n, dt, spp):
        if not isinstance(sp, dict):
            self.fail(spp, f"expected an object, got {_short(sp)}")
        sc = self.field(sp, "count", spp, "int", lo=1, hi=count)
        ind = self.field(sp, "indices", spp, "object")
        ip = f"{spp}.indices"
        ic = self.field(ind, "componentType", ip, "int")
        if ic not in (5121, 5123, 5125):
            self.fail(f"{ip}.componentType", f"expected 5121 (UNSIGNED_BYTE), 5123 (UNSIGNED_SHORT) or "
                      f"5125 (UNSIGNED_INT), got {_ct(ic)}")
        bv = self.index(ind, "bufferView", ip, "bufferViews")
        idt = np.dtype(_COMPONENTS[ic][0])
        idx = self._read(self.buffer_view(bv)[0], self.field(ind, "byteOffset", ip, "int", 0, lo=0), sc, 1, idt,
                         idt.itemsize, ip, f"bufferView {bv}").reshape(-1).astype(np.int64)
        if np.any(np.diff(idx) <= 0):
            self.fail(ip, "sparse indices are not strictly increasing")
        if idx[-1] >= count:
            self.fail(ip, f"sparse index {idx[-1]} is out of range: the accessor has {count} elements")
        val = self.field(sp, "values", spp, "object")
        vp = f"{spp}.values"
        bv = self.index(val, "bufferView", vp, "bufferViews")
        a[idx] = self._read(self.buffer_view(bv)[0], self.field(val, "byteOffset", vp, "int", 0, lo=0), sc, n, dt,
                            n * dt.itemsize, vp, f"bufferView {bv}")

    def buffer_view(self, j):
        if j in self.views:
            return self.views[j]
        bv, p = self.top("bufferViews")[j], f"$.bufferViews[{j}]"
        b = self.index(bv, "buffer", p, "buffers")
        data = self.buffer(b)
        off = self.field(bv, "byteOffset", p, "int", 0, lo=0)
        length = self.field(bv, "byteLength", p, "int", lo=1)
        stride = self.field(bv, "byteStride", p, "int", None, lo=4, hi=252)
        if stride is not None and stride % 4:
            self.fail(f"{p}.byteStride", f"expected a multiple of 4 in 4..252, got {stride}")
        if off + length > len(data):
            self.fail(p, f"byteOffset + byteLength = {off + length} is past the end of buffer {b} "
                      f"({len(data)} bytes)")
        self.views[j] = (data[off:off + length], stride)
        return self.views[j]

    def buffer(self, b) -> memoryview:
        if b in self.buffers:
            return self.buffers[b]
        buf, p = self.top("buffers")[b], f"$.buffers[{b}]"
        length = self.field(buf, "byteLength", p, "int", lo=1)
        uri = self.field(buf, "uri", p, "str", None)
        if uri is None:
            if self.bin is None or b != 0:
                self.fail(p, "has no uri; expected one (only buffer 0 of a .glb file may omit it, "
                          "to use the GLB BIN chunk)" + ("" if self.bin is not None or b != 0 else
                                                         ", but this file has no BIN chunk"))
            data, what = self.bin, "the GLB BIN chunk"
        elif uri.startswith("data:"):
            data, what = self.data_uri(uri, f"{p}.uri")[0], "the data: URI"
        else:
            f = self.resolve(uri, f"{p}.uri")
            data, err = _read_bytes(f)
            if err is not None:
                self.fail(f"{p}.uri", f"buffer file not found: {f}" if err == "missing"
                          else f"cannot read buffer file {f} ({err})")
            what = f"buffer file {f.name}"
        if len(data) < length:
            self.fail(f"{p}.byteLength", f"is {length} but {what} has only {len(data)} bytes")
        self.buffers[b] = memoryview(data)[:length]
        return self.buffers[b]

    def data_uri(self, uri, p):
        """(bytes, media type) of a base64 data: URI."""
        head, sep, payload = uri.partition(",")
        if not sep or not head.endswith(";base64"):
            self.fail(p, f"expected a base64 data: URI ('data:<type>;base64,...'), got {_short(uri)}")
        try:
            return base64.b64decode(payload, validate=True), head[5:-7]
        except (binascii.Error, ValueError) as e:
            err = str(e)
        self.fail(p, f"invalid base64 data in the data: URI ({err})")

    def resolve(self, uri, p) -> Path:
        if re.match(r"[A-Za-z][A-Za-z0-9+.-]*:", uri) and not re.match(r"[A-Za-z]:[\\/]", uri):
            self.fail(p, f"unsupported URI {_short(uri)}: expected a relative file path or a data: URI")
        return self.base / unquote(uri)

    # ---------------------------------------------------------------- materials
    # glTF's metallic-roughness model as a weighted sum of components (paper eq. 11; the table in
    # docs/scene-format.md, "glTF 2.0", is the reference). With base colour c(x) = factor * texture,
    # metallic m and roughness r (alpha = r^2, glTF's own definition):
    #   lambert          weight (1 - m) * 0.96 * c(x)
    #   rough_conductor  weight (1 - m) * 0.04         eta 1e-4, k 1e4 (F ~ 1): the dielectric specular, F0 of IOR 1.5
    #   rough_conductor  weight m * c(x)               eta 1e-4, k 1e4 (F ~ 1): the metal, reflectance c(x)
    # The weights sum to (1 - m) + m c <= 1 per channel, so eq. 12 holds without normalize. A component
    # whose scalar factor (1 - m or m) is 0 is left out.
    F0_DIELECTRIC = 0.04  # ((1.5 - 1) / (1.5 + 1))^2
    WHITE_CONDUCTOR = {"eta": 1e-4, "k": 1e4}  # Fresnel ~ 1 at every angle: the weight is the reflectance

    def material(self, mi, pp):
        """(Material, emitted radiance or None, two_sided) of a primitive's `material`."""
        if mi is None:
            if None not in self.materials:  # the glTF default material: white, metallic 1, roughness 1
                self.materials[None] = (self.metal_rough("gltf-default", np.ones(3), None, 1.0, 1.0), None, False)
            return self.materials[None]
        mi = self.index({"material": mi}, "material", pp, "materials")
        if mi in self.materials:
            return self.materials[mi]
        m, p = self.top("materials")[mi], f"$.materials[{mi}]"
        name = self.field(m, "name", p, "str", None) or f"materials[{mi}]"
        pbr = self.field(m, "pbrMetallicRoughness", p, "object", {})
        bp = f"{p}.pbrMetallicRoughness"
        base = self.field(pbr, "baseColorFactor", bp, "numbers", np.ones(4), n=4, lo=0, hi=1)
        metal = self.field(pbr, "metallicFactor", bp, "number", 1.0, lo=0, hi=1)
        rough = self.field(pbr, "roughnessFactor", bp, "number", 1.0, lo=0, hi=1)
        tex = None  # (linear RGBA texels, filter, wrap) of the base-colour texture
        if "baseColorTexture" in pbr:
            tex = self.texture(pbr, "baseColorTexture", bp)
        if "metallicRoughnessTexture" in pbr:
            mr = self.texture(pbr, "metallicRoughnessTexture", bp)
            if mr is not None:  # linear data (not sRGB): G = roughness, B = metallic
                g, b = (float(mr[0][..., c].mean(dtype=np.float64)) for c in (1, 2))
                metal, rough = metal * b, rough * g
                self.warn(f"{bp}.metallicRoughnessTexture", "per-texel metallic/roughness is not supported yet: "
                          f"the texture is averaged into metallic {metal:.4g}, roughness {rough:.4g}")
        two_sided = self.field(m, "doubleSided", p, "bool", False)
        btex = None if tex is None else self.texture_object(tex, f"{name}/baseColor")
        alpha = self.alpha_texture(m, p, name, base[3], tex)
        nmap = self.normal_map(m, p, name) if "normalTexture" in m else None
        mat = self.metal_rough(name, base[:3], btex, metal, rough, two_sided=two_sided, alpha=alpha, normal_map=nmap)
        if "occlusionTexture" in m:
            self.field(m, "occlusionTexture", p, "object")  # ignored: a path tracer computes occlusion
        emission = self.field(m, "emissiveFactor", p, "numbers", np.zeros(3), n=3, lo=0, hi=1)
        es = self.extension(m, p, "KHR_materials_emissive_strength")
        if es is not None:
            emission = emission * self.field(es, "emissiveStrength", f"{p}.extensions.KHR_materials_emissive_strength",
                                             "number", 1.0, lo=0)
        if "emissiveTexture" in m and emission.max() > 0:
            et = self.texture(m, "emissiveTexture", p)
            if et is not None:
                emission = emission * et[0][..., :3].reshape(-1, 3).mean(axis=0, dtype=np.float64)
                self.warn(f"{p}.emissiveTexture", "textured emission is not supported: the emissive "
                          f"texture is averaged into the radiance {_rgb_str(emission)}")
        self.materials[mi] = (mat, tuple(emission) if emission.max() > 0 else None, two_sided)
        return self.materials[mi]

    def metal_rough(self, name, c, texture, metal, rough, **kw) -> Material:
        c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
        alpha = max(rough * rough, 1e-3)
        ggx = dict(self.WHITE_CONDUCTOR, alpha_x=alpha)
        comps = []
        if metal < 1:
            comps.append(Component("lambert", tuple((1 - metal) * (1 - self.F0_DIELECTRIC) * c),
                                   weight_texture=texture))
            comps.append(Component("rough_conductor", (1 - metal) * self.F0_DIELECTRIC, dict(ggx)))
        if metal > 0:
            comps.append(Component("rough_conductor", tuple(metal * c), dict(ggx), weight_texture=texture))
        return Material(name, type="bsdf", components=comps, **kw)

    def alpha_texture(self, m, p, name, factor, tex):
        """Material.alpha for alphaMode MASK (alpha thresholded at alphaCutoff into 0/1) or BLEND (alpha kept:
        hybridgi's stochastic cut-out opacity, not ordered blending), or None when opaque."""
        mode = self.field(m, "alphaMode", p, "str", "OPAQUE")
        if mode not in ("OPAQUE", "MASK", "BLEND"):
            self.fail(f"{p}.alphaMode", f"expected \"OPAQUE\", \"MASK\" or \"BLEND\", got {_short(mode)}")
        cutoff = self.field(m, "alphaCutoff", p, "number", 0.5, lo=0)
        if mode == "OPAQUE":
            return None
        if tex is None:
            a = np.full((1, 1), factor, np.float32)
            filt, wrap = "nearest", "clamp"
        else:
            a, filt, wrap = tex[0][..., 3] * np.float32(factor), tex[1], tex[2]
        if mode == "MASK":
            a = (a >= cutoff).astype(np.float32)
        if np.all(a >= 1):
            return None  # opaque everywhere: no traversal filter needed
        t = np.ones(a.shape + (4,), np.float32)
        t[..., 3] = a
        return Texture(t, filter=filt, wrap=wrap, name=f"{name}/alpha")

    def normal_map(self, m, p, name):
        nt = self.texture(m, "normalTexture", p, srgb=False)
        if nt is None:
            return None
        scale = self.field(m["normalTexture"], "scale", f"{p}.normalTexture", "number", 1.0)
        if scale != 1:
            self.warn(f"{p}.normalTexture.scale", f"a normal scale of {scale:.4g} is not supported yet: scale 1 is used")
        # No channel flip: glTF's tangent space is (T along +u, B = N x T, N) with +Y up in the image, and
        # hybridgi's normal-map frame is (dp/du, n x dp/du, n) with v down the image, so n x dp/du points up
        # the image too (for a mapping that is not mirrored, glTF's tangent.w = +1): the two frames are the
        # same and the texels are used as stored (2 rgb - 1). Flipping G would tilt every normal the wrong
        # way (tests/test_gltf.py::test_normal_texture_frame renders the difference).
        return self.texture_object(nt, f"{name}/normal")

    def texture_object(self, tex, name):
        """One Texture per (decoded image, filter, wrap), shared by the materials that use it."""
        key = (id(tex[0]), tex[1], tex[2])
        if key not in self.texture_objects:
            self.texture_objects[key] = Texture(tex[0], filter=tex[1], wrap=tex[2], name=name)
        return self.texture_objects[key]

    def texture(self, o, key, path, srgb=True):
        """(linear RGBA texels (H, W, 4), filter, wrap) of the textureInfo o[key], or None (warned).
        RGB is decoded from sRGB when srgb; alpha is always linear."""
        info = self.field(o, key, path, "object")
        tp = f"{path}.{key}"
        ti = self.index(info, "index", tp, "textures")
        if self.field(info, "texCoord", tp, "int", 0, lo=0) != 0:
            self.warn(f"{tp}.texCoord", "only TEXCOORD_0 is loaded: the texture is looked up with TEXCOORD_0")
        if self.extension(info, tp, "KHR_texture_transform") is not None:
            self.warn(f"{tp}.extensions.KHR_texture_transform", "texture transforms are not applied yet")
        tex, xp = self.top("textures")[ti], f"$.textures[{ti}]"
        si = self.index(tex, "source", xp, "images", None)
        if si is None:
            self.warn(xp, "the texture has no PNG/JPEG `source` (only an extension's image, e.g. KTX2 or WebP?); "
                      "ignored")
            return None
        filt, wrap = self.sampler(tex, xp)
        if si not in self.images:
            self.images[si] = self.image(si)
        raw = self.images[si]
        if raw is None:
            return None
        k = (si, bool(srgb))
        if k not in self.decoded:
            from ..io.image import srgb_to_linear
            t = raw.copy()
            if srgb:
                t[..., :3] = srgb_to_linear(t[..., :3])
            self.decoded[k] = t
        return self.decoded[k], filt, wrap

    def sampler(self, tex, xp):
        """(filter, wrap) of a texture's glTF sampler (default: bilinear, repeat)."""
        si = self.index(tex, "sampler", xp, "samplers", None)
        if si is None:
            return "bilinear", "repeat"
        s, sp = self.top("samplers")[si], f"$.samplers[{si}]"
        mag = self.field(s, "magFilter", sp, "int", None)
        if mag not in (None, 9728, 9729):
            self.fail(f"{sp}.magFilter", f"expected 9728 (NEAREST) or 9729 (LINEAR), got {mag}")
        self.field(s, "minFilter", sp, "int", None)  # no mipmaps: the magnification filter is used throughout
        wraps = {33071: "clamp", 10497: "repeat", 33648: "repeat"}
        ws = []
        for key in ("wrapS", "wrapT"):
            w = self.field(s, key, sp, "int", 10497)
            if w not in wraps:
                self.fail(f"{sp}.{key}", f"expected 33071 (CLAMP_TO_EDGE), 33648 (MIRRORED_REPEAT) or "
                                         f"10497 (REPEAT), got {w}")
            if w == 33648 and 33648 not in ws:
                self.warn(f"{sp}.{key}", "MIRRORED_REPEAT is not supported yet: REPEAT is used")
            ws.append(w)
        ws = [wraps[w] for w in ws]
        if ws[0] != ws[1]:
            self.warn(sp, f"different wrapS and wrapT are not supported: '{ws[0]}' (wrapS) is used for both")
        return ("nearest" if mag == 9728 else "bilinear"), ws[0]

    def image(self, si):
        """The image's texels as stored: float32 RGBA (H, W, 4) in [0, 1] (8-bit / 255, no sRGB decoding),
        or None (warned, lenient)."""
        im, ip = self.top("images")[si], f"$.images[{si}]"
        uri = self.field(im, "uri", ip, "str", None)
        mime = self.field(im, "mimeType", ip, "str", None)
        where = f"{ip}.uri"
        if uri is not None and not uri.startswith("data:"):
            f = self.resolve(uri, where)
            data, err = _read_bytes(f)
            if err is not None:
                self.unsupported(where, f"image file not found: {f}" if err == "missing"
                                 else f"cannot read image file {f} ({err})")
                return None
        elif uri is not None:
            data, mime = self.data_uri(uri, where)
        elif "bufferView" in im:
            where = f"{ip}.bufferView"
            data = bytes(self.buffer_view(self.index(im, "bufferView", ip, "bufferViews"))[0])
        else:
            self.fail(ip, "expected a 'uri' or a 'bufferView'")
        from PIL import Image, UnidentifiedImageError
        fmt, a, err = None, None, None
        try:
            with Image.open(io.BytesIO(data)) as img:
                fmt = img.format
                if fmt in ("PNG", "JPEG"):
                    wide = img.mode.startswith("I;16") or img.mode == "I"
                    if wide:  # 16-bit grey
                        g = np.asarray(img, dtype=np.float32) / 65535.0
                        a = np.stack([g, g, g, np.ones_like(g)], axis=2)
                    else:
                        a = np.asarray(img.convert("RGBA"), dtype=np.float32) / 255.0
        except (OSError, UnidentifiedImageError) as e:
            err = str(e)
        if err is not None:
            self.unsupported(where, f"not a readable PNG or JPEG image ({err})")
            return None
        if a is None:
            self.unsupported(where, f"image format {fmt} ({mime or 'no mimeType'}) is not supported; "
                             "expected PNG or JPEG")
            return None
        return np.ascontiguousarray(a, dtype=np.float32)

    # ---------------------------------------------------------------- lights
    def light(self, n, p):
        ext = self.extension(n, p, "KHR_lights_punctual")
        if ext is None:
            return None
        ep = f"{p}.extensions.KHR_lights_punctual"
        li = self.field(ext, "light", ep, "int", lo=0)
        top = self.extension(self.d, "$", "KHR_lights_punctual") or {}
        lights = self.field(top, "lights", "$.extensions.KHR_lights_punctual", "list", [])
        if li >= len(lights):
            self.fail(f"{ep}.light", f"index {li} is out of range: $.extensions.KHR_lights_punctual.lights has "
                      f"{len(lights)} entries")
        if li in self.light_kernels:
            return self.light_kernels[li]
        lp = f"$.extensions.KHR_lights_punctual.lights[{li}]"
        L = lights[li]
        if not isinstance(L, dict):
            self.fail(lp, f"expected an object, got {_short(L)}")
        t = self.field(L, "type", lp, "str")
        if t not in ("point", "spot", "directional"):
            self.fail(f"{lp}.type", f"expected \"point\", \"spot\" or \"directional\", got {_short(t)}")
        color = self.field(L, "color", lp, "numbers", np.ones(3), n=3, lo=0, hi=1)
        intensity = self.field(L, "intensity", lp, "number", 1.0, lo=0)
        if t == "point":
            k = PointLightKernel(color * intensity)  # candela read as W/sr per RGB channel
        elif t == "spot":
            sp = self.field(L, "spot", lp, "object", {})
            inner = self.field(sp, "innerConeAngle", f"{lp}.spot", "number", 0.0, lo=0)
            outer = self.field(sp, "outerConeAngle", f"{lp}.spot", "number", math.pi / 4, lo=0)
            if not (0 <= inner < outer <= math.pi / 2):
                self.fail(f"{lp}.spot", f"expected 0 <= innerConeAngle < outerConeAngle <= pi/2, got {inner}, {outer}")
            k = SpotLightKernel(color * intensity, math.degrees(outer), math.degrees(inner))
        else:
            k = DirectionalLightKernel(color * intensity)  # lux read as W/m^2
        self.light_kernels[li] = k
        return k

    # ---------------------------------------------------------------- camera
    def pick_camera(self) -> Camera:
        cams = self.camera_nodes
        if self.camera_opt is not None:
            want = self.camera_opt
            match = [c for c in cams if want == c[0] or want == c[1]
                     or want == self.top("nodes")[c[0]].get("name")]
            if not match:
                have = ", ".join(repr(c[1]) for c in cams) or "none"
                raise SceneError(f"{self.src}: camera option: no node {want!r} with a camera in the scene "
                                 f"(nodes with cameras: {have})")
            cams = match[:1]
        for i, name, world in cams:
            cam = self.camera(i, world)
            if cam is not None:
                return cam
        return self.default_camera()

    def camera(self, i, world) -> Camera | None:
        ci = self.top("nodes")[i]["camera"]
        c, cp = self.top("cameras")[ci], f"$.cameras[{ci}]"
        t = self.field(c, "type", cp, "str")
        if t == "orthographic":
            self.unsupported(f"{cp}.type", "orthographic cameras are not supported yet")
            return None
        if t != "perspective":
            self.fail(f"{cp}.type", f"expected \"perspective\" or \"orthographic\", got {_short(t)}")
        pp = f"{cp}.perspective"
        persp = self.field(c, "perspective", cp, "object")
        yfov = self.field(persp, "yfov", pp, "number", lo=0)
        if not 0 < yfov < math.pi:
            self.fail(f"{pp}.yfov", f"expected a vertical field of view in (0, pi) radians, got {yfov}")
        aspect = self.field(persp, "aspectRatio", pp, "number", None, lo=0)
        if aspect == 0:
            self.fail(f"{pp}.aspectRatio", "expected a number > 0, got 0")
        w, h = self.image_size(aspect)
        # glTF camera: looks down -Z, +Y up, +X right. hybridgi: +z forward, +y up, +x left. The frame is
        # orthonormalized (a node scale must not distort the image): equal to world @ diag(-1, 1, -1, 1)
        # for a rigid world transform.
        try:
            to_world = look_at(world[:3, 3], world[:3, 3] - world[:3, 2], world[:3, 1])
        except SceneError as e:
            to_world, err = None, str(e)
        if to_world is None:
            self.fail(f"$.nodes[{i}]", f"the camera node's transform is degenerate ({err})")
        return Camera(to_world=to_world, fov=math.degrees(yfov), fov_axis="y", width=w, height=h)

    def image_size(self, aspect):
        w, h = self.width, self.height
        if w is not None and h is not None:
            return w, h
        if aspect is None:
            return (w or h or DEFAULT_WIDTH,) * 2
        if w is None and h is not None:
            return min(max(round(h * aspect), 1), 16384), h
        w = w or DEFAULT_WIDTH
        return w, min(max(round(w / aspect), 1), 16384)

    def default_camera(self) -> Camera:
        """No camera: look down -Z (glTF's view direction) at the centre of the meshes' world bounds, from
        far enough that their bounding sphere fits the smaller image extent."""
        lo, hi = self.bounds
        if not np.all(np.isfinite(lo)):
            lo, hi = -np.ones(3), np.ones(3)
        centre, r = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
        fov = 39.3077
        dist = r / math.sin(math.radians(fov) / 2)
        w, h = self.image_size(None)
        return Camera(to_world=look_at(centre + (0, 0, dist), centre, (0, 1, 0)), fov=fov, fov_axis="smaller",
                      width=w, height=h)


# --------------------------------------------------------------------------- helpers
def _area(k: MeshKernel) -> float:
    v = k.positions[k.indices]  # float32, like the core's own check
    return float(np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1).sum()) / 2


def _read_bytes(f: Path):
    """(bytes, None) or (None, "missing" | reason), so that errors are raised outside `except`
    (no chained library traceback)."""
    try:
        return f.read_bytes(), None
    except FileNotFoundError:
        return None, "missing"
    except OSError as e:
        return None, e.strerror or str(e)


def _rgb_str(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _short(v) -> str:
    import json
    try:
        s = json.dumps(v)
    except (TypeError, ValueError):
        s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."
