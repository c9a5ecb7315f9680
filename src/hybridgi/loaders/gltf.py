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

Modules: this one (the document, nodes, meshes, cameras), gltf_container.py (GLB chunks, buffers,
accessors), gltf_materials.py (materials, textures, images) and gltf_extensions.py (one handler per
extension, registered by name and place; the supported list and its errors come from it).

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
  per texel: roughness as a textured alpha, metallic as weight factors
  (1 - m(x), m(x)) next to the base-colour weight texture. KHR_materials_ior
  and _specular set F0, KHR_materials_clearcoat adds a coat lobe (gltf_materials.py
  has the table); occlusionTexture is ignored (a path tracer computes occlusion);
  KHR_texture_transform -> Texture.uv_transform. normalTexture -> normal_map (frames agree, no channel
  flip); alphaMode MASK/BLEND -> an alpha texture (MASK thresholded at
  alphaCutoff; BLEND is stochastic cut-out opacity). doubleSided -> two_sided.
  emissiveFactor * emissiveStrength > 0 -> AreaEmitter (one-sided unless
  doubleSided), textured by the sRGB emissiveTexture (looked up at TEXCOORD_0).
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

import math
import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import SceneError, SceneWarning
from ..codecs.files import read_bytes
from ..math.transform import look_at, quat_to_matrix, transform_bounds
from ..scene.graph import AreaEmitter, Camera, MeshKernel, Node, PointLightKernel, Scene
from .gltf_container import _FLOAT, _INT_ATTR, Buffers, _short, parse_container
from .gltf_extensions import hooks
from .gltf_extensions import supported as supported_extensions
from .gltf_materials import Materials

DEFAULT_WIDTH = 512

_MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP", 4: "TRIANGLES", 5: "TRIANGLE_STRIP",
          6: "TRIANGLE_FAN"}
_REQUIRED = object()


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

def _warn(msg: str) -> None:
    """Warn, attributed to the first caller outside the hybridgi package (the user's load_file call)."""
    import sys
    pkg, f, level = str(Path(__file__).resolve().parents[1]), sys._getframe(1), 2
    while f is not None and f.f_code.co_filename.startswith(pkg):
        f, level = f.f_back, level + 1
    warnings.warn(SceneWarning(msg), stacklevel=level)


# --------------------------------------------------------------------------- import
class _Importer(Buffers, Materials):
    def __init__(self, doc, bin_chunk, path: Path, lenient, camera, width, height):
        self.d, self.bin, self.path, self.src = doc, bin_chunk, path, str(path)
        self.base = path.resolve().parent
        self.lenient = bool(lenient)
        self.camera_opt, self.width, self.height = camera, self._size("width", width), self._size("height", height)
        self._top, self.buffers, self.views, self.accessors = {}, {}, {}, {}
        self.kernels, self.mirrored, self.materials, self.images, self.light_kernels = {}, {}, {}, {}, {}
        self.decoded, self.texture_objects = {}, {}
        self.material_ext, self.media_of = {}, {}  # gltf_materials.py: one material's extension values; media
        self.material_name, self.texture_ext = "", {}  # the material being read; one textureInfo's extension values
        self.quantized = False  # KHR_mesh_quantization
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

    def extensions_at(self, place, o, path):
        """(handler, extension object, its path) of each registered extension at `place` (gltf_extensions.py)
        that the object o carries."""
        for name, fn in hooks(place):
            ext = self.extension(o, path, name)
            if ext is not None:
                yield fn, ext, f"{path}.extensions.{name}"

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
        supported = supported_extensions()  # the registry of gltf_extensions.py
        for k, e in enumerate(req):
            if e not in supported:
                self.fail(f"$.extensionsRequired[{k}]", f"required extension {e!r} is not supported "
                          f"(supported: {', '.join(supported)})")
        used = self.field(self.d, "extensionsUsed", "$", "list", [])
        for name, fn in hooks("document"):
            if name in used or name in req:
                fn(self)
        ignored = [e for e in used if e not in supported and e not in req]
        if ignored:
            self.warn("$.extensionsUsed", f"extension(s) {', '.join(map(str, ignored))} ignored "
                      f"(supported: {', '.join(supported)})")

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
                mat, emission, two_sided, etex = self.material(prims[j].get("material"), f"{mp}.primitives[{j}]")
                if emission is not None and _area(k) == 0:
                    self.warn(f"{mp}.primitives[{j}]", "the primitive is emissive but has zero area: no emission")
                    emission = None
                em = None if emission is None else AreaEmitter(radiance=emission, two_sided=two_sided, texture=etex)
                parts.append((f"primitives[{j}]", k, mat, em))
                lo, hi = transform_bounds(k.positions, world)
                self.bounds = [np.minimum(self.bounds[0], lo), np.maximum(self.bounds[1], hi)]
        light = None
        for fn, ext, ep in self.extensions_at("node", n, p):
            light = fn(self, ext, ep)
        if light is not None and not isinstance(light, PointLightKernel):
            # glTF lights shine along the node's -Z, hybridgi's along local +z: turn by 180 degrees about x.
            node.add_child(Node(self.unique_name(f"{name}/light", i), kernel=light,
                                transform=np.diag([1.0, -1.0, -1.0, 1.0])))
        elif light is not None:
            parts.append(("light", light, None, None))
        if len(parts) == 1:
            _, node.kernel, node.material, node.emitter = parts[0]
            node.interior = self.interior_of(node.material)  # KHR_materials_volume
        else:
            for suffix, k, mat, em in parts:
                node.add_child(Node(self.unique_name(f"{name}/{suffix}", i), kernel=k, material=mat, emitter=em,
                                    interior=self.interior_of(mat)))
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


