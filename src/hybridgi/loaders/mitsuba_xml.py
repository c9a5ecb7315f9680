"""Mitsuba 3 XML scene importer (docs/scene-format.md, section "Mitsuba 3 XML").

    scene = hybridgi.load_file("cbox.xml", params={"spp": 64}, lenient=False)

Two stages, like the JSON loader:

1. `_Reader` turns the XML files into a tree of objects (`_Obj`: tag, type, id and
   named properties), the way Mitsuba's parser does: `<include>` (relative to the
   including file's folder, then the folders its includer searches), `<default>`
   and `$param` substitution in every attribute (longest name first, `\\$` escapes a
   dollar sign; `params=` overrides defaults; an undefined `$name` is an error that
   names it), `<alias>`, `<path>`, ids (duplicates are errors), forward references.
2. `_Builder` maps the objects onto hybridgi's scene graph: shapes become nodes
   (a shapegroup becomes one set of kernels shared by the nodes of every instance),
   bsdfs become Materials, emitters AreaEmitters or point-light nodes, the sensor
   the Camera, the integrator the Integrator.

Parsing uses the standard library's expat (`xml.parsers.expat`, what
`xml.etree` runs on) directly, so every element keeps its file, line and column
for the error messages. defusedxml is not needed: the parser refuses entity
declarations (the only way to build entity-expansion bombs), expat fetches no
external entities without a handler, and scene files have no DTD.

Errors are SceneError "<file>:<line>: <element>: <what was expected>"; malformed
XML gives "<file>:<line>:<column>: malformed XML: ...". Elements that Mitsuba has
but hybridgi cannot render yet raise `UnsupportedError` (a SceneError)
"<file>:<line>: <element> type '<x>' is not supported (hybridgi supports: ...)"; with
`lenient=True` each of those becomes a SceneWarning and the element is skipped
(a shape whose bsdf is unsupported gets the default material; an unsupported
shape or emitter is dropped; an unsupported parameter is ignored).

Mitsuba's rules that the mapping follows (each checked against Mitsuba 3.9.1):
transform ops compose in document order, each applied after the previous ones
(M = op_n ... op_2 op_1), and `<rotate>` does not normalize its axis; `fov_axis` defaults to "x"; without `fov`, the
`focal_length` (default 50mm, 36x24 mm film) gives a diagonal field of view; the
default film is 768x576; mesh files are found relative to the main scene file's
folder (so `fragments/shapes.xml` in the Cornell box names `meshes/...` relative
to `cbox/`), then `<path>` folders, then the naming file's own folder; uvs get
v -> 1 - v when `flip_tex_coords` (default true for OBJ, false for PLY); OBJ
materials (mtllib/usemtl) are ignored: every shape node gets its bsdf, or
Mitsuba's default (diffuse, reflectance 0.5); `flip_normals` reverses the winding
and the normals; meshes without normals get smooth ones unless `face_normals`.
"""
from __future__ import annotations

import math
import re
import warnings
from pathlib import Path
from xml.parsers import expat

import numpy as np

from ..errors import SceneError, SceneWarning
from ..io.files import read_bytes
from ..scene.graph import (AreaEmitter, Camera, Component, ConstantLightKernel, DirectionalLightKernel, EnvmapKernel, Integrator, Material, MeshKernel,
                           Node, PointLightKernel, Scene, SpotLightKernel, SunskyKernel, Texture)
from ..scene.graph import look_at as _look_at
from .json_scene import rodrigues as _rodrigues
from .json_scene import scale as _scale
from .json_scene import translate as _translate

# Issues that will add the missing types.

# Mitsuba 3.9.1's plugins per element (the PyPI wheel's plugins/ folder, plus its
# Python integrators), so that a Mitsuba type hybridgi lacks says "not supported yet"
# while a misspelt one says "unknown".
PLUGINS = {
    "bsdf": {"blendbsdf", "bumpmap", "circular", "conductor", "dielectric", "diffuse", "hair", "mask", "measured",
             "measured_polarized", "normalmap", "null", "plastic", "polarizer", "pplastic", "principled",
             "principledthin", "retarder", "roughconductor", "roughdielectric", "roughplastic", "thindielectric",
             "twosided"},
    "emitter": {"area", "constant", "directional", "directionalarea", "envmap", "point", "projector", "spot",
                "sunsky", "timed_sunsky"},
    "shape": {"bsplinecurve", "cube", "cylinder", "disk", "ellipsoids", "ellipsoidsmesh", "instance", "linearcurve",
              "merge", "obj", "ply", "rectangle", "sdfgrid", "serialized", "shapegroup", "sphere"},
    "sensor": {"batch", "distant", "irradiancemeter", "orthographic", "perspective", "radiancemeter", "thinlens"},
    "integrator": {"aov", "depth", "direct", "moment", "path", "ptracer", "stokes", "volpath", "volpathmis", "prb",
                   "prb_basic", "prb_projective", "prbvolpath", "direct_projective",
                   "bdpt"},  # bdpt: Mitsuba 0.6's, accepted for its scenes
    "texture": {"bitmap", "checkerboard", "mesh_attribute", "volume", "blackbody", "d65", "irregular", "regular",
                "srgb", "uniform", "rawconstant"},
    "film": {"hdrfilm", "specfilm"},
    "rfilter": {"box", "catmullrom", "gaussian", "lanczos", "mitchell", "tent"},
    "sampler": {"independent", "ldsampler", "multijitter", "orthogonal", "stratified"},
    "medium": {"homogeneous", "heterogeneous"},
    "phase": {"blendphase", "hg", "isotropic", "rayleigh", "sggx", "tabphase"},
    "volume": {"constvolume", "gridvolume"},
}
SUPPORTED = {"bsdf": {"diffuse", "twosided", "dielectric", "roughdielectric", "conductor", "roughconductor",
                      "blendbsdf", "plastic", "roughplastic", "thindielectric", "bumpmap", "normalmap", "mask"},
             "texture": {"bitmap", "checkerboard"},
             "emitter": {"area", "point", "spot", "directional", "constant", "envmap", "sunsky"},
             "shape": {"obj", "ply", "serialized", "rectangle", "cube", "sphere", "disk", "cylinder", "shapegroup",
                       "instance"},
             "sensor": {"perspective"}, "integrator": {"path", "direct", "bdpt"}, "film": {"hdrfilm"},
             "rfilter": PLUGINS["rfilter"], "sampler": PLUGINS["sampler"]}
_NO_ISSUE = {"sensor": "hybridgi has only the 'perspective' sensor",
             "film": "hybridgi's film is RGB: use 'hdrfilm'",
             "medium": "participating media are not planned", "phase": "participating media are not planned",
             "volume": "participating media are not planned"}
_OBJECT_TAGS = set(PLUGINS) | {"scene"}
_PROPERTY_TAGS = {"float", "integer", "boolean", "string", "rgb", "spectrum", "point", "vector", "transform"}
_TRANSFORM_OPS = {"translate", "rotate", "scale", "matrix", "lookat"}
_DEFAULT_FILM = (768, 576)  # Mitsuba's hdrfilm default size
_MAX_INCLUDE_DEPTH = 32


# Mitsuba 3's named indices of refraction (its ior.h table), for int_ior / ext_ior strings.
NAMED_IOR = {"vacuum": 1.0, "helium": 1.000036, "hydrogen": 1.000132, "air": 1.000277, "carbon dioxide": 1.00045,
             "water": 1.3330, "acetone": 1.36, "ethanol": 1.361, "carbon tetrachloride": 1.461, "glycerol": 1.4729,
             "benzene": 1.501, "silicone oil": 1.52045, "bromine": 1.661, "water ice": 1.31, "fused quartz": 1.458,
             "pyrex": 1.470, "acrylic glass": 1.49, "polypropylene": 1.49, "bk7": 1.5046, "sodium chloride": 1.544,
             "amber": 1.55, "pet": 1.5750, "diamond": 2.419}


class UnsupportedError(SceneError):
    """An element or parameter Mitsuba has and hybridgi cannot render (yet). `lenient=True` turns these
    into SceneWarnings."""


# --------------------------------------------------------------------------- public API
def load_file(path, params: dict | None = None, lenient: bool = False) -> Scene:
    """Load a Mitsuba 3 XML scene. `params` override the file's `<default>`s ($name substitution);
    `lenient` turns 'not supported yet' errors into warnings and skips those elements."""
    path = Path(path)
    reader = _Reader(path, params or {})
    root = reader.read()
    return _Builder(reader, root, lenient).build()


# --------------------------------------------------------------------------- XML elements with locations
class _X:
    """One XML element: tag, attributes (dict, in document order), children, and where it is."""

    __slots__ = ("tag", "attrs", "children", "file", "line", "col", "path")

    def __init__(self, tag, attrs, file, line, col, path):
        self.tag, self.attrs, self.children = tag, dict(attrs), []
        self.file, self.line, self.col, self.path = file, line, col, path

    @property
    def loc(self) -> str:
        return f"{self.file}:{self.line}"

    def desc(self) -> str:
        a = self.attrs
        if self.tag in _OBJECT_TAGS or (self.tag == "spectrum" and "type" in a):
            return f"{self.tag} type '{a.get('type', '?')}'" if "type" in a else f"<{self.tag}>"
        if "name" in a:
            return f'<{self.tag} name="{a["name"]}">'
        return f"<{self.tag}>"


class _NoEntities(Exception):
    pass


def parse_xml(path: Path, display: str) -> _X:
    """Parse one XML file into _X elements (line and column per element)."""
    data = read_bytes(path, "scene file", display)
    p = expat.ParserCreate()
    stack: list[_X] = []
    root: list[_X] = []

    def start(tag, attrs):
        x = _X(tag, attrs, display, p.CurrentLineNumber, p.CurrentColumnNumber + 1, path)
        (stack[-1].children if stack else root).append(x)
        stack.append(x)

    def end(tag):
        stack.pop()

    def entity(name, *args):
        raise _NoEntities(name)

    p.StartElementHandler, p.EndElementHandler, p.EntityDeclHandler = start, end, entity
    try:
        p.Parse(data, True)
    except expat.ExpatError as e:
        raise SceneError(f"{display}:{e.lineno}:{e.offset + 1}: malformed XML: {expat.ErrorString(e.code)}") from None
    except _NoEntities as e:
        raise SceneError(f"{display}:{p.CurrentLineNumber}:{p.CurrentColumnNumber + 1}: XML entity declarations "
                         f"are not allowed (entity '{e}')") from None
    return root[0]


# --------------------------------------------------------------------------- objects
class _Prop:
    """A named property: kind is a property tag (float, rgb, transform, ...), 'spectrum_list' /
    'spectrum_file' for spectra hybridgi cannot use, 'object' (value: _Obj) or 'ref' (value: id)."""

    __slots__ = ("kind", "value", "x")

    def __init__(self, kind, value, x):
        self.kind, self.value, self.x = kind, value, x


class _Obj:
    __slots__ = ("tag", "type", "id", "x", "props")

    def __init__(self, tag, type_, id_, x):
        self.tag, self.type, self.id, self.x = tag, type_, id_, x
        self.props: dict[str, _Prop] = {}

    @property
    def loc(self) -> str:
        return self.x.loc

    def what(self) -> str:
        return f"{self.tag} type '{self.type}'" + (f" (id '{self.id}')" if self.id else "")

    def add(self, name: str, prop: _Prop) -> None:
        old = self.props.get(name)
        if old is not None:
            raise SceneError(f"{prop.x.loc}: {prop.x.desc()}: {self.what()} already has a parameter '{name}' "
                             f"(at {old.x.loc}); expected each name once")
        self.props[name] = prop


def _tokens(s: str) -> list[str]:
    return [t for t in re.split(r"[\s,;]+", s.strip()) if t]


def _num(s: str, x: _X, what: str) -> float:
    try:
        return float(s)
    except ValueError:
        raise SceneError(f"{x.loc}: {x.desc()}: {what}: expected a number, got {s!r}") from None


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple, np.ndarray)):
        return ", ".join(_param_text(a) for a in np.asarray(v).reshape(-1).tolist())
    if isinstance(v, float):
        return repr(v)
    return str(v)


class _Reader:
    """XML files -> _Obj tree (Mitsuba's parser semantics, see the module docstring)."""

    def __init__(self, path: Path, params: dict):
        self.path, self.display = path, str(path)
        # [key "$name", value, used, given by the caller]; longest key first (Mitsuba's order)
        self.params = [["$" + str(k), _param_text(v), False, True] for k, v in params.items()]
        self._sort_params()
        self.ids: dict[str, _Obj] = {}
        self.path_dirs: list[Path] = []
        self.main_dir = path.resolve().parent if path.exists() else path.parent
        self._files: list[Path] = []  # include stack (resolved), for cycle detection
        self._counter = 0

    def _sort_params(self):
        self.params.sort(key=lambda p: -len(p[0]))

    def read(self) -> _Obj:
        x = parse_xml(self.path, self.display)
        if x.tag != "scene":
            raise SceneError(f"{x.loc}: root element is <{x.tag}>; expected <scene version=\"3.0.0\">")
        self._files.append(self.path.resolve())
        self._subst(x)
        self._version(x)
        self._attrs(x, {"version"}, set())
        root = _Obj("scene", "scene", None, x)
        self._children(x, root, [self.main_dir], is_root=True)
        for k, v, used, given in self.params:
            if given and not used:
                warnings.warn(f"{self.display}: parameter '{k[1:]}' is not used by the scene", SceneWarning,
                              stacklevel=3)
        return root

    # ---- helpers
    def _version(self, x: _X) -> None:
        v = x.attrs.get("version")
        if v is None:
            raise SceneError(f"{x.loc}: <scene> has no version attribute; expected version=\"3.0.0\"")
        parts = v.strip().split(".")
        if len(parts) != 3 or not all(p.isdigit() for p in parts):
            raise SceneError(f"{x.loc}: <scene>: invalid version {v!r}; expected three numbers like \"3.0.0\"")
        if int(parts[0]) not in (2, 3):
            raise SceneError(f"{x.loc}: <scene>: version {v} is not supported; expected a Mitsuba 2 or 3 scene "
                             f"(version 2.x or 3.x; Mitsuba 0.6 files need Mitsuba's in-memory upgrade)")

    def _attrs(self, x: _X, required: set, optional: set) -> None:
        for a in x.attrs:
            if a not in required and a not in optional:
                allowed = ", ".join(sorted(required | optional)) or "none"
                raise SceneError(f"{x.loc}: {x.desc()}: unexpected attribute '{a}' (allowed: {allowed})")
        for a in sorted(required):
            if a not in x.attrs:
                raise SceneError(f"{x.loc}: {x.desc()}: missing attribute '{a}'")

    def _subst(self, x: _X) -> None:
        for k, v in x.attrs.items():
            if "$" not in v:
                continue
            orig = v
            for p in self.params:
                key, val = p[0], p[1]
                pos = 0
                while (pos := v.find(key, pos)) >= 0:
                    if pos > 0 and v[pos - 1] == "\\":
                        pos += len(key)
                    else:
                        v = v[:pos] + val + v[pos + len(key):]
                        p[2] = True
                        pos += len(val)
            m = re.search(r"(?<!\\)\$(\w*)", v)
            if m:
                name = m.group(1)
                raise SceneError(f"{x.loc}: <{x.tag}> attribute {k}=\"{orig}\": undefined parameter ${name} "
                                 f"(expected <default name=\"{name}\" value=\"...\"/> or "
                                 f"load_file(..., params={{'{name}': ...}}))")
            x.attrs[k] = v.replace("\\$", "$")

    def _name(self, x: _X, counter: list) -> str:
        n = x.attrs.get("name")
        if n:
            return n
        counter[0] += 1
        return f"_arg_{counter[0] - 1}"

    # ---- elements
    def _children(self, x: _X, obj: _Obj, dirs: list[Path], is_root=False, counter=None):
        counter = counter if counter is not None else [0]
        for c in x.children:
            self._element(c, obj, dirs, counter, is_root)

    def _element(self, c: _X, parent: _Obj, dirs, counter, is_root):
        self._subst(c)
        tag = c.tag
        if tag == "default":
            self._attrs(c, {"name", "value"}, set())
            name = c.attrs["name"]
            if not name:
                raise SceneError(f"{c.loc}: <default>: the name must not be empty")
            if not any(p[0] == "$" + name for p in self.params):
                self.params.append(["$" + name, c.attrs["value"], False, False])
                self._sort_params()
        elif tag == "include":
            self._include(c, parent, dirs, counter, is_root)
        elif tag == "alias":
            self._attrs(c, {"id", "as"}, set())
            src, dst = c.attrs["id"], c.attrs["as"]
            if dst in self.ids:
                raise SceneError(f"{c.loc}: <alias>: id '{dst}' is already defined (at {self.ids[dst].loc})")
            if src not in self.ids:
                raise SceneError(f"{c.loc}: <alias>: no object with id '{src}' defined before this alias")
            self.ids[dst] = self.ids[src]
        elif tag == "path":
            self._attrs(c, {"value"}, set())
            if not is_root:
                raise SceneError(f"{c.loc}: <path> may only appear directly inside <scene>")
            p = Path(c.attrs["value"])
            cands = [p] if p.is_absolute() else [d / p for d in dirs]
            found = next((q for q in cands if q.is_dir()), None)
            if found is None:
                raise SceneError(f"{c.loc}: <path>: folder '{c.attrs['value']}' not found")
            dirs.insert(0, found)
            self.path_dirs.insert(0, found)
        elif tag == "ref":
            self._attrs(c, {"id"}, {"name"})
            parent.add(self._name(c, counter), _Prop("ref", c.attrs["id"], c))
        elif tag in _TRANSFORM_OPS:
            raise SceneError(f"{c.loc}: <{tag}> may only appear inside a <transform>")
        elif tag == "spectrum" and "type" in c.attrs:
            self._object(c, parent, dirs, counter)
        elif tag in _PROPERTY_TAGS:
            for g in c.children:
                if tag != "transform":
                    raise SceneError(f"{g.loc}: <{g.tag}> cannot appear inside the property {c.desc()}")
            parent.add(c.attrs.get("name", ""), self._property(c))
        elif tag == "scene":
            raise SceneError(f"{c.loc}: <scene> may only be the root element")
        elif tag in _OBJECT_TAGS:
            self._object(c, parent, dirs, counter)
        else:
            raise SceneError(f"{c.loc}: unknown element <{tag}> (expected an object such as <shape>, <bsdf>, "
                             f"<emitter>, <sensor>, <integrator>, a property such as <float>, <rgb>, "
                             f"<transform>, or <include>, <default>, <ref>)")

    def _object(self, c: _X, parent: _Obj, dirs, counter):
        self._attrs(c, {"type"}, {"id", "name"})
        oid = c.attrs.get("id")
        obj = _Obj(c.tag if c.tag != "spectrum" else "texture", c.attrs["type"], oid, c)
        if oid is not None:
            if oid in self.ids:
                raise SceneError(f"{c.loc}: {obj.what()}: duplicate id '{oid}' (first defined at {self.ids[oid].loc})")
            self.ids[oid] = obj
        parent.add(self._name(c, counter), _Prop("object", obj, c))
        self._children(c, obj, list(dirs))

    def _include(self, c: _X, parent: _Obj, dirs, counter, is_root):
        self._attrs(c, {"filename"}, {"name"})
        fn = c.attrs["filename"]
        p = Path(fn)
        cands = [p] if p.is_absolute() else [d / p for d in dirs]
        found = next((q for q in cands if q.is_file()), None)
        if found is None:
            tried = ", ".join(str(q) for q in cands)
            raise SceneError(f"{c.loc}: <include filename=\"{fn}\">: file not found (looked for {tried})")
        real = found.resolve()
        if real in self._files:
            chain = " -> ".join(str(f.name) for f in self._files[self._files.index(real):] + [real])
            raise SceneError(f"{c.loc}: <include filename=\"{fn}\">: include cycle ({chain})")
        if len(self._files) >= _MAX_INCLUDE_DEPTH:
            raise SceneError(f"{c.loc}: <include>: more than {_MAX_INCLUDE_DEPTH} nested includes")
        display = str(Path(c.file).parent / fn) if found == cands[0] and not p.is_absolute() else str(found)
        x = parse_xml(found, display)
        self._files.append(real)
        try:
            self._subst(x)
            inc_dirs = [found.parent] + [d for d in dirs]
            if x.tag == "scene":
                self._version(x)
                self._attrs(x, {"version"}, set())
                self._children(x, parent, inc_dirs, is_root=is_root, counter=counter)
            elif x.tag in _OBJECT_TAGS or x.tag == "spectrum":
                x.attrs.pop("version", None)
                if "name" in c.attrs and "name" not in x.attrs:
                    x.attrs["name"] = c.attrs["name"]
                self._object(x, parent, inc_dirs, counter)
            else:
                raise SceneError(f"{x.loc}: root element <{x.tag}> of an included file must be <scene> or an object")
        finally:
            self._files.pop()

    # ---- properties
    def _property(self, c: _X) -> _Prop:
        tag, a = c.tag, c.attrs
        if tag in ("float", "integer", "boolean", "string"):
            self._attrs(c, {"name", "value"}, set())
            v = a["value"]
            if tag == "float":
                return _Prop("float", _num(v, c, "value"), c)
            if tag == "integer":
                try:
                    return _Prop("integer", int(v.strip()), c)
                except ValueError:
                    raise SceneError(f"{c.loc}: {c.desc()}: expected an integer, got {v!r}") from None
            if tag == "boolean":
                if v.strip().lower() not in ("true", "false"):
                    raise SceneError(f"{c.loc}: {c.desc()}: expected true or false, got {v!r}")
                return _Prop("boolean", v.strip().lower() == "true", c)
            return _Prop("string", v, c)
        if tag == "rgb":
            self._attrs(c, {"name", "value"}, set())
            t = _tokens(a["value"])
            if len(t) not in (1, 3):
                raise SceneError(f"{c.loc}: {c.desc()}: expected 1 or 3 numbers, got {a['value']!r}")
            v = [_num(s, c, "value") for s in t]
            return _Prop("rgb", tuple(v * 3 if len(v) == 1 else v), c)
        if tag == "spectrum":
            self._attrs(c, {"name"}, {"value", "filename"})
            if ("value" in a) == ("filename" in a):
                raise SceneError(f"{c.loc}: {c.desc()}: expected exactly one of the attributes 'value' or 'filename'")
            if "filename" in a:
                return _Prop("spectrum_file", a["filename"], c)
            t = _tokens(a["value"])
            if len(t) == 1 and ":" not in t[0]:
                return _Prop("spectrum", _num(t[0], c, "value"), c)
            pairs = []
            for s in t:
                w = s.split(":")
                if len(w) != 2:
                    raise SceneError(f"{c.loc}: {c.desc()}: expected wavelength:value pairs, got {s!r}")
                pairs.append((_num(w[0], c, "wavelength"), _num(w[1], c, "value")))
            return _Prop("spectrum_list", pairs, c)
        if tag in ("point", "vector"):
            return _Prop(tag, self._xyz(c, 0.0, required=True), c)
        # transform
        self._attrs(c, {"name"}, set())
        m = np.eye(4)
        for op in c.children:
            self._subst(op)
            m = self._op(op) @ m
        if not np.all(np.isfinite(m)):
            raise SceneError(f"{c.loc}: {c.desc()}: the transform is not finite")
        return _Prop("transform", m, c)

    def _xyz(self, c: _X, default: float, required=False, extra=()) -> np.ndarray:
        a = c.attrs
        if "value" in a:
            if any(k in a for k in "xyz"):
                raise SceneError(f"{c.loc}: {c.desc()}: give either 'value' or 'x'/'y'/'z', not both")
            t = _tokens(a["value"])
            if len(t) not in (1, 3):
                raise SceneError(f"{c.loc}: {c.desc()}: 'value' must have 1 or 3 numbers, got {a['value']!r}")
            v = [_num(s, c, "value") for s in t]
            self._attrs(c, {"value"} | ({"name"} if c.tag in ("point", "vector") else set()), set(extra))
            return np.array(v * 3 if len(v) == 1 else v, float)
        names = {"name"} if c.tag in ("point", "vector") else set()
        self._attrs(c, names | (set("xyz") if required else set()), set("xyz") | set(extra))
        return np.array([_num(a[k], c, k) if k in a else default for k in "xyz"], float)

    def _op(self, op: _X) -> np.ndarray:
        t = op.tag
        if op.children:
            raise SceneError(f"{op.children[0].loc}: <{op.children[0].tag}> cannot appear inside <{t}>")
        if t == "translate":
            return _translate(self._xyz(op, 0.0))
        if t == "scale":
            return _scale(self._xyz(op, 1.0))
        if t == "rotate":
            axis = self._xyz(op, 0.0, extra=("angle",))
            if "angle" not in op.attrs:
                raise SceneError(f"{op.loc}: <rotate>: missing attribute 'angle' (degrees)")
            if not np.any(axis):
                raise SceneError(f"{op.loc}: <rotate>: the rotation axis is zero; expected x, y, z or "
                                 f"value=\"x, y, z\" with a non-zero axis")
            if abs(np.linalg.norm(axis) - 1) > 1e-6:
                warnings.warn(f"{op.loc}: <rotate>: the axis {tuple(axis.tolist())} is not of unit length; Mitsuba "
                              f"does not normalize it (the matrix then also scales and shears), and neither does "
                              f"hybridgi", SceneWarning, stacklevel=2)
            return _mitsuba_rotate(axis, _num(op.attrs["angle"], op, "angle"))
        if t == "matrix":
            self._attrs(op, {"value"}, set())
            v = [_num(s, op, "value") for s in _tokens(op.attrs["value"])]
            if len(v) == 16:
                return np.array(v, float).reshape(4, 4)
            if len(v) == 9:
                m = np.eye(4)
                m[:3, :3] = np.array(v, float).reshape(3, 3)
                return m
            raise SceneError(f"{op.loc}: <matrix>: expected 16 (or 9) numbers, got {len(v)}")
        if t == "lookat":
            self._attrs(op, {"origin", "target"}, {"up"})
            vec = {}
            for k in ("origin", "target", "up"):
                if k in op.attrs:
                    s = _tokens(op.attrs[k])
                    if len(s) != 3:
                        raise SceneError(f"{op.loc}: <lookat>: '{k}' must have 3 numbers, got {op.attrs[k]!r}")
                    vec[k] = np.array([_num(q, op, k) for q in s], float)
            o, tg = vec["origin"], vec["target"]
            up = vec.get("up", np.zeros(3))
            if np.linalg.norm(tg - o) == 0:
                raise SceneError(f"{op.loc}: <lookat>: origin and target coincide")
            if not np.any(up):
                up = _coordinate_system((tg - o) / np.linalg.norm(tg - o))
            if np.linalg.norm(np.cross(up, tg - o)) == 0:
                raise SceneError(f"{op.loc}: <lookat>: 'up' is parallel to the viewing direction")
            return _look_at(o, tg, up)
        raise SceneError(f"{op.loc}: <{t}> cannot appear inside <transform> (expected translate, rotate, "
                         f"scale, matrix or lookat)")


def _uv_matrix(m4):
    """Mitsuba's to_uv (a 4x4 applied to (u, v, 0, 1)) as a 2x3 uv transform; None for none."""
    return None if m4 is None else np.asarray(m4, np.float64)[:2][:, [0, 1, 3]]


def _luminance_texture(t: Texture, what: str) -> Texture:
    """A one-channel copy of t holding its luminance (Mitsuba's eval_1 of an RGB texture: Rec. 709 weights).
    Mitsuba 3.9.1's checkerboard eval_1 (used for a mask's opacity and a bump map's height) returns
    color1 where its eval returns color0 and vice versa; the same swap here keeps renders of one file equal."""
    rgb = t.texels[..., :3] * np.asarray(t.scale, np.float32)
    if getattr(t, "checkerboard_colors", None) is not None:
        rgb = rgb[::-1]  # rows swapped: [[c1, c0], [c0, c1]]
    lum = rgb @ np.array([0.212671, 0.715160, 0.072169], np.float32)
    return Texture(lum[..., None], filter=t.filter, wrap=t.wrap, name=f"{t.name} {what}", uv_transform=t.uv_transform)


def _copy_component(c):
    return Component(c.type, c.weight, dict(c.params), c.weight_texture)


def _mitsuba_rotate(axis, angle_deg) -> np.ndarray:
    """Mitsuba's Transform4f.rotate(axis, angle): the Rodrigues matrix of `axis` as given, *not*
    normalized (checked against Mitsuba 3.9.1); for a unit axis it equals json_scene.rotate."""
    return _rodrigues(axis, angle_deg)


def _coordinate_system(n) -> np.ndarray:
    """The first tangent of Mitsuba's coordinate_system(n) (Duff et al. 2017): the `up` Mitsuba's
    <lookat> uses when none is given."""
    x, y, z = n
    sign = 1.0 if z >= 0 else -1.0
    a = -1.0 / (sign + z)
    b = x * y * a
    return np.array([x * x * a * sign + 1.0, b * sign, -x * sign])


# --------------------------------------------------------------------------- building the scene graph
class _Use:
    """Reads an object's parameters; what is left unread at `done()` is an unsupported parameter."""

    def __init__(self, b: "_Builder", obj: _Obj):
        self.b, self.obj, self.used, self.asked = b, obj, set(), []

    def _get(self, name, kinds, expected):
        self.asked.append(name)
        p = self.obj.props.get(name)
        if p is None:
            return None
        self.used.add(name)
        if p.kind not in kinds:
            raise SceneError(f"{p.x.loc}: {self.obj.what()}: parameter '{name}' must be {expected}, "
                             f"got {p.x.desc() if p.kind != 'ref' else '<ref>'}")
        return p

    def float(self, name, default):
        p = self._get(name, ("float", "integer"), "a <float>")
        return default if p is None else float(p.value)

    def int(self, name, default):
        p = self._get(name, ("integer",), "an <integer>")
        return default if p is None else int(p.value)

    def bool(self, name, default):
        p = self._get(name, ("boolean",), "a <boolean>")
        return default if p is None else bool(p.value)

    def string(self, name, default):
        p = self._get(name, ("string",), "a <string>")
        return default if p is None else p.value

    def point(self, name):
        p = self._get(name, ("point", "vector"), "a <point>")
        return None if p is None else p.value

    def transform(self, name):
        p = self._get(name, ("transform",), "a <transform>")
        return None if p is None else p.value

    def texture_of(self, name):
        """The Texture a parameter refers to (a nested or referenced <texture>), else None."""
        p = self.obj.props.get(name)
        if p is None or p.kind not in ("object", "ref"):
            return None
        t = self.b.resolve(p)
        if t.tag != "texture":
            return None
        self.asked.append(name)
        self.used.add(name)
        return self.b.texture(t)

    def color(self, name, default):
        """An RGB triple from <rgb>, <float> (grey) or a constant <spectrum>."""
        self.asked.append(name)
        p = self.obj.props.get(name)
        if p is None:
            return default
        self.used.add(name)
        if p.kind == "rgb":
            return p.value
        if p.kind in ("float", "integer", "spectrum"):
            return (float(p.value),) * 3
        if p.kind in ("spectrum_list", "spectrum_file"):
            raise UnsupportedError(f"{p.x.loc}: {self.obj.what()}: {name}: spectral values (wavelength:value "
                                   f"pairs or a spectrum file) are not supported: hybridgi renders in RGB "
                                   f"(expected an <rgb> value or a single-number <spectrum>)")
        if p.kind in ("object", "ref"):
            t = self.b.resolve(p)
            if t.tag == "texture":
                raise UnsupportedError(f"{p.x.loc}: {self.obj.what()}: {name} from a texture ({t.what()}) "
                                       f"is not supported")
        raise SceneError(f"{p.x.loc}: {self.obj.what()}: parameter '{name}' must be an <rgb>, <float> or "
                         f"<spectrum>, got {p.x.desc() if p.kind != 'ref' else '<ref>'}")

    def objects(self, tag) -> list[_Obj]:
        out = []
        for name, p in self.obj.props.items():
            if p.kind in ("object", "ref"):
                t = self.b.resolve(p)
                if t.tag == tag:
                    self.used.add(name)
                    out.append(t)
        return out

    def ignore(self, *names):
        self.used.update(n for n in names if n in self.obj.props)

    def done(self):
        for name, p in self.obj.props.items():
            if name in self.used:
                continue
            if p.kind in ("object", "ref"):
                t = self.b.resolve(p)
                msg = f"{self.obj.what()} cannot take a nested {t.what()}"
            else:
                known = ", ".join(dict.fromkeys(self.asked)) or "none"
                msg = f"{self.obj.what()}: parameter '{name}' is not supported (known: {known})"
            self.b.soft(UnsupportedError(f"{p.x.loc}: {msg}"), "ignored")


# Mitsuba's sunsky parameters that place the sun by location and time (not supported).
_SUNSKY_TIME = ("latitude", "longitude", "timezone", "year", "month", "day", "hour", "minute", "second")


class _Builder:
    def __init__(self, reader: _Reader, root: _Obj, lenient: bool):
        self.r, self.root, self.lenient = reader, root, lenient
        self.default_material = Material("default", reflectance=(0.5, 0.5, 0.5))  # Mitsuba's default BSDF
        self.sampler_type = "independent"  # from the first sensor's <sampler>
        self._cache: dict[int, object] = {}      # id(_Obj) -> built value or the UnsupportedError it raised
        self._building: list[_Obj] = []
        self._attached: set[int] = set()         # area emitters used by a shape
        self._kernels: dict[tuple, MeshKernel] = {}
        self._names: dict[str, int] = {}
        self._warned: set[str] = set()

    # ---- plumbing
    def soft(self, e: UnsupportedError, consequence: str) -> None:
        """Strict: raise `e`. Lenient: warn once per message and carry on."""
        if not self.lenient:
            raise e
        msg = str(e)
        if msg not in self._warned:
            self._warned.add(msg)
            warnings.warn(f"{msg}; {consequence}", SceneWarning, stacklevel=4)

    def warn(self, msg: str) -> None:
        if msg not in self._warned:
            self._warned.add(msg)
            warnings.warn(msg, SceneWarning, stacklevel=4)

    def resolve(self, p: _Prop) -> _Obj:
        if p.kind == "object":
            return p.value
        t = self.r.ids.get(p.value)
        if t is None:
            known = ", ".join(sorted(self.r.ids)) or "none"
            raise SceneError(f"{p.x.loc}: <ref id=\"{p.value}\">: no object with id '{p.value}' (defined: {known})")
        return t

    def cached(self, obj: _Obj, fn):
        """fn(obj) once per object; an UnsupportedError is remembered and raised again."""
        k = id(obj)
        if k in self._cache:
            v = self._cache[k]
            if isinstance(v, UnsupportedError):
                raise v
            return v
        if any(o is obj for o in self._building):
            chain = " -> ".join(o.id or o.what() for o in self._building[self._building.index(obj):] + [obj])
            raise SceneError(f"{obj.loc}: {obj.what()}: circular reference ({chain})")
        self._building.append(obj)
        try:
            v = fn(obj)
        except UnsupportedError as e:
            self._cache[k] = e
            raise
        finally:
            self._building.pop()
        self._cache[k] = v
        return v

    def guard(self, obj_or_x, fn, *a, **kw):
        """Run a graph constructor; its SceneError/ValueError gets the element's location in front."""
        where = obj_or_x.loc + ": " + (obj_or_x.what() if isinstance(obj_or_x, _Obj) else obj_or_x.desc())
        try:
            return fn(*a, **kw)
        except (SceneError, ValueError) as e:
            msg = str(e)
        raise SceneError(f"{where}: {msg}")

    def unsupported_type(self, obj: _Obj) -> UnsupportedError:
        if obj.type not in PLUGINS.get(obj.tag, ()):
            return UnsupportedError(f"{obj.loc}: unknown {obj.tag} type '{obj.type}' (not a Mitsuba 3 plugin; "
                                    f"hybridgi supports: {', '.join(sorted(SUPPORTED.get(obj.tag, ()))) or 'none'})")
        if obj.tag in SUPPORTED and obj.tag not in _NO_ISSUE:
            return UnsupportedError(f"{obj.loc}: {obj.tag} type '{obj.type}' is not supported "
                                    f"(hybridgi supports: {', '.join(sorted(SUPPORTED[obj.tag]))})")
        return UnsupportedError(f"{obj.loc}: {obj.tag} type '{obj.type}' is not supported "
                                f"({_NO_ISSUE.get(obj.tag, 'no issue plans it')})")

    def unique(self, base: str) -> str:
        n = self._names.get(base, 0) + 1
        self._names[base] = n
        return base if n == 1 else f"{base}-{n}"

    # ---- the scene
    def build(self) -> Scene:
        nodes: list[Node] = []
        camera, integrator, sensors, integrators = None, None, [], []
        deferred: list[_Obj] = []
        u = _Use(self, self.root)
        for name, p in self.root.props.items():
            if p.kind not in ("object", "ref"):
                raise SceneError(f"{p.x.loc}: {p.x.desc()} cannot appear directly inside <scene> "
                                 f"(expected objects: shape, bsdf, emitter, sensor, integrator, ...)")
            u.used.add(name)
            obj = self.resolve(p)
            if obj.tag == "shape":
                if obj.type == "shapegroup":
                    deferred.append(obj)
                else:
                    n = self.shape_node(obj)
                    if n is not None:
                        nodes.append(n)
            elif obj.tag == "emitter":
                if obj.type == "area":
                    deferred.append(obj)
                else:
                    n = self.top_emitter(obj)
                    if n is not None:
                        nodes.append(n)
            elif obj.tag == "sensor":
                sensors.append(obj)
                if len(sensors) == 1:
                    try:
                        camera = self.camera(obj)
                    except UnsupportedError as e:
                        self.soft(e, "the sensor is skipped")
                        sensors.pop()
            elif obj.tag == "integrator":
                integrators.append(obj)
                if len(integrators) > 1:
                    raise SceneError(f"{obj.loc}: {obj.what()}: a scene has one integrator (the first is at "
                                     f"{integrators[0].loc})")
                try:
                    integrator = self.integrator(obj)
                except UnsupportedError as e:
                    self.soft(e, "using a path tracer with the defaults of Mitsuba's 'path' (max_depth -1, "
                                 "rr_depth 5)")
            elif obj.tag in ("bsdf", "texture"):
                deferred.append(obj)
            elif obj.tag in ("film", "rfilter", "sampler"):
                raise SceneError(f"{obj.loc}: {obj.what()} cannot appear directly inside <scene> "
                                 f"(expected it inside a <sensor>)")
            else:  # media, phase functions, volumes
                self.soft(self.unsupported_type(obj), "skipped")
        # definitions no shape used are still checked (Mitsuba instantiates them too)
        for obj in deferred:
            if obj.tag == "emitter":
                if id(obj) not in self._attached:
                    raise SceneError(f"{obj.loc}: {obj.what()}: an area emitter must be inside a <shape> or "
                                     f"referenced by one (<ref id=\"...\"/>)")
                continue
            if id(obj) in self._cache:
                continue
            try:
                {"bsdf": self.material, "texture": self.texture, "shape": self.shapegroup}[obj.tag](obj)
            except UnsupportedError as e:
                self.soft(e, "skipped")
        if len(sensors) > 1:
            self.warn(f"{sensors[1].loc}: the scene has {len(sensors)} sensors; hybridgi renders the first "
                      f"(at {sensors[0].loc})")
        if integrator is None:  # Mitsuba 3.9 refuses to render without one; hybridgi uses `path`'s defaults
            if not integrators:
                self.warn(f"{self.r.display}: the scene has no integrator; using a path tracer with the defaults "
                          f"of Mitsuba's 'path' (max_depth -1, rr_depth 5)")
            integrator = Integrator(type="path", max_depth=-1, rr_depth=5)
        integrator.sampler = self.sampler_type
        root = Node("root", children=nodes)
        if camera is None:
            camera = self.default_camera(root)
        name = self.r.path.stem
        return self.guard(self.root, Scene, root, camera, integrator, name=name)

    # ---- shapes
    def shape_node(self, obj: _Obj, in_group: bool = False) -> Node | None:
        try:
            return self._shape(obj, in_group)
        except UnsupportedError as e:
            self.soft(e, "the shape is dropped")
            return None

    def _shape(self, obj: _Obj, in_group: bool) -> Node:
        t = obj.type
        if t == "instance":
            if in_group:
                raise UnsupportedError(f"{obj.loc}: {obj.what()}: an instance inside a shapegroup (nested "
                                       f"instancing) is not supported")
            return self.instance(obj)
        if t == "shapegroup":
            raise UnsupportedError(f"{obj.loc}: {obj.what()}: a shapegroup inside a "
                                   f"{'shapegroup' if in_group else 'shape'} is not supported")
        if t not in ("obj", "ply", "serialized", "rectangle", "cube", "sphere", "disk", "cylinder"):
            raise self.unsupported_type(obj)
        u = _Use(self, obj)
        to_world = self.checked_transform(obj, u.transform("to_world"))
        flip_normals = u.bool("flip_normals", False)
        if t in ("rectangle", "sphere", "disk", "cylinder"):  # analytic (scene/analytic/)
            kernel = self.analytic_kernel(obj, u, flip_normals)
            base = obj.id or t
        elif t == "cube":
            u.bool("face_normals", False)
            kernel = self.builtin_kernel(t, flip_normals)
            base = obj.id or t
        else:
            kernel, base = self.mesh_kernel(obj, u, flip_normals, u.bool("face_normals", False))
        material = self.default_material
        bsdfs = u.objects("bsdf")
        if len(bsdfs) > 1:
            raise SceneError(f"{bsdfs[1].loc}: {obj.what()}: a shape takes one bsdf (the first is at {bsdfs[0].loc})")
        if bsdfs:
            try:
                material = self.material(bsdfs[0])
            except UnsupportedError as e:
                self.soft(e, "the shape gets the default material (diffuse, reflectance 0.5)")
        emitter = None
        ems = u.objects("emitter")
        if len(ems) > 1:
            raise SceneError(f"{ems[1].loc}: {obj.what()}: a shape takes one emitter (the first is at {ems[0].loc})")
        if ems:
            e = ems[0]
            if e.type != "area":
                raise SceneError(f"{e.loc}: {e.what()}: a shape can only carry an 'area' emitter")
            self._attached.add(id(e))
            try:
                if in_group:
                    raise UnsupportedError(f"{e.loc}: {e.what()}: an emitter inside a shapegroup is not supported "
                                           f"(Mitsuba does not instance emitters either)")
                emitter = self.area_emitter(e)
            except UnsupportedError as ex:
                self.soft(ex, "the shape does not emit light")
        for other in ("sensor", "medium"):
            for o in u.objects(other):
                self.soft(UnsupportedError(f"{o.loc}: {obj.what()}: a nested {o.what()} is not supported"), "ignored")
        u.ignore("interior", "exterior")
        u.done()
        return self.guard(obj, Node, self.unique(base), kernel, to_world, material, emitter)

    def checked_transform(self, where: _Obj, m):
        if m is None:
            return None
        if np.linalg.det(m[:3, :3]) == 0:
            raise SceneError(f"{where.loc}: {where.what()}: to_world is singular (a zero scale?); expected an "
                             f"invertible transform")
        return m

    def analytic_kernel(self, obj: _Obj, u: "_Use", flip: bool):
        """Mitsuba's sphere (center, radius), disk, rectangle and cylinder (p0, p1, radius) as
        hybridgi's analytic kernels; to_world stays on the node, as in Mitsuba."""
        from ..scene.analytic.cylinder import CylinderKernel
        from ..scene.analytic.disk import DiskKernel
        from ..scene.analytic.rectangle import RectangleKernel
        from ..scene.analytic.sphere import SphereKernel
        t = obj.type
        if t == "sphere":
            c = u.point("center")
            args = (SphereKernel, tuple(c) if c is not None else (0.0, 0.0, 0.0), u.float("radius", 1.0))
        elif t == "cylinder":
            p0, p1 = u.point("p0"), u.point("p1")
            args = (CylinderKernel, tuple(p0) if p0 is not None else (0.0, 0.0, 0.0),
                    tuple(p1) if p1 is not None else (0.0, 0.0, 1.0), u.float("radius", 1.0))
        else:
            args = ({"disk": DiskKernel, "rectangle": RectangleKernel}[t],)
        key = ("analytic", *args, flip)
        if key not in self._kernels:
            cls, rest = args[0], args[1:]
            self._kernels[key] = self.guard(obj, cls, *rest, flip_normals=flip)
        return self._kernels[key]

    def builtin_kernel(self, t: str, flip: bool) -> MeshKernel:
        key = (t, flip)
        if key not in self._kernels:
            from ..scene import shapes
            k = getattr(shapes, t)()
            if flip:
                k = MeshKernel(k.positions, k.indices[:, ::-1], normals=-k.normals, uvs=k.uvs,
                               source=f"<{t}, flip_normals>")
            self._kernels[key] = k
        return self._kernels[key]

    def mesh_kernel(self, obj: _Obj, u: _Use, flip_normals: bool, face_normals: bool):
        t = obj.type
        fp = obj.props.get("filename")
        fn = u.string("filename", None)
        if fn is None:
            raise SceneError(f"{obj.loc}: {obj.what()}: missing <string name=\"filename\" value=\"...\"/>")
        index = u.int("shape_index", 0) if t == "serialized" else 0
        flip_tex = u.bool("flip_tex_coords", t == "obj") if t != "serialized" else False
        path = self.find_file(fn, fp.x)
        ext = {"obj": ".obj", "ply": ".ply", "serialized": ".serialized"}[t]
        if path.suffix.lower() != ext and t != "serialized":
            self.warn(f"{fp.x.loc}: {obj.what()}: file '{fn}' does not end in {ext}; reading it as {t.upper()}")
        key = (t, str(path), index, flip_normals, face_normals, flip_tex)
        base = obj.id or (path.stem if t != "serialized" else f"{path.stem}-{index}")
        if key in self._kernels:
            return self._kernels[key], base
        try:
            if t == "obj":
                from ..io.obj import load_obj
                with warnings.catch_warnings():  # Mitsuba ignores mtllib: a missing MTL is no news here
                    warnings.simplefilter("ignore", SceneWarning)
                    k = load_obj(path)
            elif t == "ply":
                from ..io.ply import load_ply
                k = load_ply(path)
            else:
                from ..io.serialized import load_serialized
                if index < 0:
                    raise SceneError(f"shape_index must be >= 0, got {index}")
                k = load_serialized(path, index)
                face_normals = face_normals or k.face_normals
        except SceneError as e:
            msg = str(e)
        else:
            msg = None
        if msg is not None:
            raise SceneError(f"{obj.loc}: {obj.what()}: {msg}")
        if flip_tex != (t == "obj") and k.uvs is not None:  # io.obj already flips v, as Mitsuba's default
            k.uvs = np.ascontiguousarray(np.stack([k.uvs[:, 0], 1.0 - k.uvs[:, 1]], axis=1), dtype=np.float32)
        if face_normals:
            k.normals = None
        elif k.normals is None:
            k.compute_vertex_normals()
        if flip_normals:
            k.indices = np.ascontiguousarray(k.indices[:, ::-1])
            if k.normals is not None:
                k.normals = -k.normals
        self._kernels[key] = k
        return k, base

    def find_file(self, fn: str, x: _X) -> Path:
        p = Path(fn)
        if p.is_absolute():
            cands = [p]
        else:
            dirs = list(self.r.path_dirs) + [self.r.main_dir, x.path.parent]
            cands = [d / p for d in dict.fromkeys(dirs)]
        for q in cands:
            if q.is_file():
                return q.resolve()
        raise SceneError(f"{x.loc}: {x.desc()}: file '{fn}' not found (looked for "
                         f"{', '.join(str(q) for q in cands)})")

    def shapegroup(self, obj: _Obj) -> list[tuple]:
        def build(o):
            u = _Use(self, o)
            templates = []
            for name, p in o.props.items():
                if p.kind in ("object", "ref") and self.resolve(p).tag == "shape":
                    u.used.add(name)
                    n = self.shape_node(self.resolve(p), in_group=True)
                    if n is not None:
                        templates.append(n)
            u.done()
            return templates
        return self.cached(obj, build)

    def instance(self, obj: _Obj) -> Node:
        u = _Use(self, obj)
        to_world = self.checked_transform(obj, u.transform("to_world"))
        groups = u.objects("shape")
        if len(groups) != 1 or groups[0].type != "shapegroup":
            raise SceneError(f"{obj.loc}: {obj.what()}: expected exactly one <ref id=\"...\"/> to a shapegroup, "
                             f"got {', '.join(g.what() for g in groups) or 'none'}")
        u.done()
        g = groups[0]
        try:
            templates = self.shapegroup(g)
        except UnsupportedError as e:
            self.soft(e, "the instance is empty")
            templates = []
        name = self.unique(obj.id or f"instance-{g.id}")
        children = [Node(f"{name}/{t.name}", t.kernel, t.transform, t.material) for t in templates]
        return self.guard(obj, Node, name, None, to_world, None, None, children)

    # ---- materials, emitters
    def material(self, obj: _Obj) -> Material:
        return self.cached(obj, self._material)

    def _material(self, obj: _Obj) -> Material:
        if obj.tag != "bsdf":
            raise SceneError(f"{obj.loc}: {obj.what()}: expected a bsdf")
        name = obj.id or f"{obj.type}@{obj.loc}"
        comps, attrs = self.bsdf_parts(obj)
        return self.guard(obj, Material, name, type="bsdf", components=comps, **attrs)

    # Mitsuba's BSDF adapters and the Material attribute each sets.
    _WRAPPERS = {"twosided": "two_sided", "bumpmap": "bump_map", "normalmap": "normal_map", "mask": "alpha"}

    def bsdf_parts(self, obj: _Obj) -> tuple[list, dict]:
        """A bsdf as (components, Material keyword arguments): twosided, bumpmap, normalmap and mask wrap
        one nested bsdf each and set a material attribute; the others are components()."""
        t = obj.type
        if t not in self._WRAPPERS:
            return self.components(obj), {}
        u = _Use(self, obj)
        inner = u.objects("bsdf")
        if t == "twosided" and len(inner) == 2:
            raise UnsupportedError(f"{obj.loc}: {obj.what()} with different front and back BSDFs is not "
                                   f"supported")
        if len(inner) != 1:
            raise SceneError(f"{obj.loc}: {obj.what()}: expected one nested bsdf (or a <ref> to one)")
        comps, attrs = self.bsdf_parts(inner[0])
        attrs = dict(attrs)
        key = self._WRAPPERS[t]
        if attrs.get(key) is not None:
            raise SceneError(f"{inner[0].loc}: {obj.what()}: a {t} bsdf cannot wrap another {t} bsdf")
        if t in ("bumpmap", "normalmap") and (attrs.get("bump_map") or attrs.get("normal_map")) is not None:
            raise UnsupportedError(f"{obj.loc}: {obj.what()}: a bump map and a normal map on one material are "
                                   f"not supported (hybridgi perturbs the normal once)")
        if t == "twosided":
            attrs["two_sided"] = True
        elif t == "mask":
            attrs["alpha"] = self.opacity(u, obj)
        else:
            if t == "bumpmap":
                texs = [self.texture(o) for o in u.objects("texture")]
                if len(texs) != 1:
                    raise SceneError(f"{obj.loc}: {obj.what()}: expected one nested texture (the height field)")
                attrs["bump_map"] = _luminance_texture(texs[0], "height")
                attrs["bump_scale"] = u.float("scale", 1.0)
            else:
                tex = u.texture_of("normalmap")
                if tex is None:
                    raise SceneError(f"{obj.loc}: {obj.what()}: missing the texture 'normalmap'")
                attrs["normal_map"] = tex
            # Mitsuba 3.7+ defaults: both on (shapes/mesh.h implements them)
            attrs["flip_invalid_normals"] = u.bool("flip_invalid_normals", True)
            attrs["shadow_terminator"] = u.bool("use_shadowing_function", True)
        u.done()
        return [_copy_component(c) for c in comps], attrs

    def opacity(self, u: "_Use", obj: _Obj):
        """Mitsuba's mask opacity (a float, default 0.5, or a texture: its luminance) as an alpha Texture."""
        tex = u.texture_of("opacity")
        if tex is not None and getattr(tex, "checkerboard_colors", None) is not None:
            self.warn(f"{obj.props['opacity'].x.loc}: {obj.what()}: a checkerboard opacity: Mitsuba 3 uses color1 "
                      f"where its colour lookups give color0 (its eval_1 swaps them); hybridgi does the same")
        if tex is not None:
            lum = _luminance_texture(tex, "opacity")
            rgba = np.ones_like(lum.texels)
            rgba[..., 3] = lum.texels[..., 0]
            return self.guard(obj, Texture, rgba, filter=tex.filter, wrap=tex.wrap, name=f"{tex.name} opacity",
                              uv_transform=tex.uv_transform)
        p = obj.props.get("opacity")
        if p is not None and p.kind == "rgb":
            u.color("opacity", None)
            raise UnsupportedError(f"{p.x.loc}: {obj.what()}: an RGB opacity is not supported (hybridgi's alpha "
                                   f"is one value; give a <float>)")
        a = u.float("opacity", 0.5)
        if not 0.0 <= a <= 1.0:
            raise SceneError(f"{obj.loc}: {obj.what()}: opacity must be in [0, 1], got {a}")
        return Texture(np.array([[[1.0, 1.0, 1.0, a]]], np.float32), filter="nearest", name="opacity")

    def _ior(self, u: "_Use", obj: _Obj, interior: str = "bk7") -> float:
        """Mitsuba's relative IOR int_ior / ext_ior (numbers or named materials; defaults `interior`
        (bk7, polypropylene for the plastics) / air)."""
        vals = []
        for key, default in (("int_ior", interior), ("ext_ior", "air")):
            p = obj.props.get(key)
            if p is not None and p.kind == "string":
                v = u.string(key, default)
                if v.lower() not in NAMED_IOR:
                    raise SceneError(f"{p.x.loc}: {obj.what()}: {key}: unknown material '{v}' (known: "
                                     f"{', '.join(sorted(NAMED_IOR))})")
                vals.append(NAMED_IOR[v.lower()])
            else:
                vals.append(u.float(key, NAMED_IOR[default]))
        if min(vals) <= 0:
            raise SceneError(f"{obj.loc}: {obj.what()}: int_ior and ext_ior must be positive")
        return vals[0] / vals[1]

    def _alpha(self, u: "_Use", obj: _Obj, anisotropic: bool = True) -> dict:
        """Mitsuba's microfacet parameters: distribution (default beckmann), alpha or alpha_u + alpha_v."""
        dist = u.string("distribution", "beckmann").strip().lower()
        if dist not in ("beckmann", "ggx"):
            p = obj.props["distribution"]
            raise SceneError(f"{p.x.loc}: {obj.what()}: distribution must be 'beckmann' or 'ggx', got '{dist}'")
        u.bool("sample_visible", True)  # visible-normal or classic sampling: the same expected value
        for k in ("alpha", "alpha_u", "alpha_v"):
            p = obj.props.get(k)
            if p is not None and p.kind in ("object", "ref"):
                raise UnsupportedError(f"{p.x.loc}: {obj.what()}: {k} from a texture is not supported yet "
                                       f"(give a <float>)")
        has_uv = "alpha_u" in obj.props or "alpha_v" in obj.props
        if has_uv and "alpha" in obj.props:
            raise SceneError(f"{obj.loc}: {obj.what()}: give either 'alpha' or 'alpha_u' and 'alpha_v', not both")
        if has_uv:
            if not anisotropic:
                raise SceneError(f"{obj.loc}: {obj.what()}: takes an isotropic 'alpha' only (as in Mitsuba)")
            if not ("alpha_u" in obj.props and "alpha_v" in obj.props):
                raise SceneError(f"{obj.loc}: {obj.what()}: give both 'alpha_u' and 'alpha_v'")
            ax, ay = u.float("alpha_u", 0.1), u.float("alpha_v", 0.1)
        else:
            ax = ay = u.float("alpha", 0.1)
        if not (ax > 0 and ay > 0):
            raise SceneError(f"{obj.loc}: {obj.what()}: alpha must be positive, got {ax}, {ay}")
        # Mitsuba clamps alpha to >= 1e-4
        return {"alpha_x": max(ax, 1e-4), "alpha_y": max(ay, 1e-4), "distribution": dist}

    def components(self, obj: _Obj) -> list:
        """A Mitsuba BSDF as hybridgi components (docs/scene-format.md, 'Mitsuba 3 XML')."""
        u = _Use(self, obj)
        t = obj.type
        if t == "diffuse":
            tex = u.texture_of("reflectance")
            comps = [Component("lambert", (1.0, 1.0, 1.0), {}, tex) if tex is not None
                     else Component("lambert", u.color("reflectance", (0.5, 0.5, 0.5)))]
        elif t in ("dielectric", "roughdielectric"):
            eta = self._ior(u, obj)
            for k in ("specular_reflectance", "specular_transmittance"):
                if u.color(k, (1.0, 1.0, 1.0)) != (1.0, 1.0, 1.0):
                    raise UnsupportedError(f"{obj.loc}: {obj.what()}: {k} other than 1 is not supported")
            if t == "dielectric":
                comps = [Component("dielectric", (1.0, 1.0, 1.0), {"eta": eta})]
            else:
                comps = [Component("rough_dielectric", (1.0, 1.0, 1.0), {"eta": eta, **self._alpha(u, obj)})]
        elif t in ("conductor", "roughconductor"):
            spec = u.color("specular_reflectance", (1.0, 1.0, 1.0))
            material = u.string("material", "none")
            has_eta = "eta" in obj.props or "k" in obj.props
            if has_eta:
                eta, k = u.color("eta", (0.0, 0.0, 0.0)), u.color("k", (1.0, 1.0, 1.0))
            elif material != "none":
                raise UnsupportedError(f"{obj.loc}: {obj.what()}: named conductor '{material}' needs spectral data, "
                                       f"not supported (give RGB 'eta' and 'k')")
            if t == "conductor" and not has_eta:  # Mitsuba's 'none': a perfect mirror
                comps = [Component("mirror", spec)]
            elif t == "conductor":
                comps = [Component("conductor", spec, {"eta": eta, "k": k})]
            else:
                if not has_eta:  # 'none' for a rough conductor: F = 1 (eta 0, k 1 is Mitsuba's stand-in)
                    eta, k = (1e-4,) * 3, (1e4,) * 3
                comps = [Component("rough_conductor", spec, {"eta": eta, "k": k, **self._alpha(u, obj)})]
        elif t in ("plastic", "roughplastic"):
            eta = self._ior(u, obj, interior="polypropylene")
            params = {"diffuse_reflectance": u.color("diffuse_reflectance", (0.5, 0.5, 0.5)),
                      "specular_reflectance": u.color("specular_reflectance", (1.0, 1.0, 1.0)),
                      "eta": eta, "nonlinear": u.bool("nonlinear", False)}
            if t == "roughplastic":
                a = self._alpha(u, obj, anisotropic=False)
                params.update(alpha=a["alpha_x"], distribution=a["distribution"])
            comps = [self.guard(obj, Component, "plastic" if t == "plastic" else "rough_plastic", (1.0, 1.0, 1.0),
                                params)]
        elif t == "thindielectric":
            eta = self._ior(u, obj)
            for k in ("specular_reflectance", "specular_transmittance"):
                if u.color(k, (1.0, 1.0, 1.0)) != (1.0, 1.0, 1.0):
                    raise UnsupportedError(f"{obj.loc}: {obj.what()}: {k} other than 1 is not supported")
            comps = [Component("thin_dielectric", (1.0, 1.0, 1.0), {"eta": eta})]
        elif t == "blendbsdf":
            w = u.float("weight", 0.5)
            inner = u.objects("bsdf")
            if len(inner) != 2:
                raise SceneError(f"{obj.loc}: {obj.what()}: expected two nested bsdfs")
            if not 0.0 <= w <= 1.0:
                raise SceneError(f"{obj.loc}: {obj.what()}: weight must be in [0, 1], got {w}")
            comps = []
            for sub, f in zip(inner, (1.0 - w, w)):  # Mitsuba: (1 - weight) * first + weight * second
                sub_comps, attrs = self.bsdf_parts(sub)
                extra = sorted(k for k, v in attrs.items() if k != "two_sided" and v not in (None, False, 1.0))
                if extra:
                    raise UnsupportedError(f"{sub.loc}: {obj.what()}: a nested {sub.what()} is not supported "
                                           f"inside a blendbsdf (hybridgi applies {', '.join(extra)} to a whole "
                                           f"material; put the {sub.type} around the blendbsdf)")
                for c in sub_comps:
                    cc = _copy_component(c)
                    cc.weight = tuple(f * x for x in cc.weight)
                    comps.append(cc)
        else:
            raise self.unsupported_type(obj)
        u.done()
        return comps

    def texture(self, obj: _Obj):
        """Mitsuba's `bitmap` and `checkerboard` as hybridgi Textures (other texture types: not supported yet)."""
        def build(o):
            if o.type == "checkerboard":
                u = _Use(self, o)
                for k in ("color0", "color1"):
                    p = o.props.get(k)
                    if p is not None and p.kind in ("object", "ref"):
                        raise UnsupportedError(f"{p.x.loc}: {o.what()}: {k} from a texture is not supported "
                                               f"(give an <rgb> or <float>)")
                c0, c1 = u.color("color0", (0.4, 0.4, 0.4)), u.color("color1", (0.2, 0.2, 0.2))
                m = _uv_matrix(self.checked_uv(o, u.transform("to_uv")))
                u.done()
                return self.guard(o, Texture.checkerboard, c0, c1, uv_transform=m, name=o.id or "checkerboard")
            if o.type != "bitmap":
                raise self.unsupported_type(o)
            u = _Use(self, o)
            fn = u.string("filename", None)
            if fn is None:
                raise SceneError(f"{o.loc}: {o.what()}: missing 'filename'")
            filt = u.string("filter_type", "bilinear")
            wrap = u.string("wrap_mode", "repeat")
            raw = u.bool("raw", False)
            m = u.transform("to_uv")
            u.done()
            if filt not in ("bilinear", "nearest"):
                raise SceneError(f"{o.loc}: {o.what()}: filter_type must be 'bilinear' or 'nearest', got '{filt}'")
            if wrap not in ("repeat", "clamp"):
                raise UnsupportedError(f"{o.loc}: {o.what()}: wrap_mode '{wrap}' is not supported "
                                       f"(hybridgi has repeat and clamp)")
            path = self.find_file(fn, o.x)
            return self.guard(o, Texture, file=path, filter=filt, wrap=wrap, srgb=not raw, name=path.name,
                              uv_transform=_uv_matrix(self.checked_uv(o, m)))
        return self.cached(obj, build)

    def checked_uv(self, o: _Obj, m):
        """A to_uv transform must map (u, v, 0, 1) affinely in the uv plane (Mitsuba uses its x, y rows and
        the x, y, translation columns)."""
        if m is not None and not (np.allclose(m[3], [0, 0, 0, 1]) and np.all(np.isfinite(m))):
            raise SceneError(f"{o.loc}: {o.what()}: to_uv must be affine")
        return m

    def area_emitter(self, obj: _Obj) -> AreaEmitter:
        def build(o):
            u = _Use(self, o)
            rad = u.color("radiance", (1.0, 1.0, 1.0))
            u.done()
            return self.guard(o, AreaEmitter, radiance=rad)
        return self.cached(obj, build)

    def top_emitter(self, obj: _Obj) -> Node | None:
        try:
            if obj.type not in ("point", "spot", "directional", "constant", "envmap", "sunsky"):
                raise self.unsupported_type(obj)
            u = _Use(self, obj)
            m = u.transform("to_world")
            if obj.type == "sunsky":
                when = [n for n in _SUNSKY_TIME if n in obj.props]
                if "sun_direction" not in obj.props:
                    raise UnsupportedError(f"{obj.loc}: {obj.what()}: the sun position from a location and time "
                                           f"({', '.join(when) or 'Mitsuba defaults to Tokyo, 2010-07-10 15:00'}) "
                                           f"is not supported: give 'sun_direction'")
                if when:
                    raise SceneError(f"{obj.loc}: {obj.what()}: give either 'sun_direction' or the location and "
                                     f"time ({', '.join(when)}), not both")
                args = dict(sun_direction=u.point("sun_direction"), turbidity=u.float("turbidity", 3.0),
                            albedo=u.color("albedo", (0.3, 0.3, 0.3)), sun_scale=u.float("sun_scale", 1.0),
                            sky_scale=u.float("sky_scale", 1.0), sun_aperture=u.float("sun_aperture", 0.5358),
                            sun_model="limb_darkened" if u.bool("complex_sun", False) else "uniform")
                u.done()
                kernel = self.guard(obj, SunskyKernel, **args)
            elif obj.type == "envmap":
                fn = u.string("filename", None)
                scale = u.float("scale", 1.0)
                u.done()
                if fn is None:
                    raise SceneError(f"{obj.loc}: {obj.what()}: missing 'filename'")
                path = self.find_file(fn, obj.x)
                tex = self.guard(obj, Texture, file=path, filter="bilinear", wrap="repeat", name=path.name)
                kernel = self.guard(obj, EnvmapKernel, tex, scale)
            elif obj.type == "constant":
                rad = u.color("radiance", (1.0, 1.0, 1.0))
                u.done()
                kernel = self.guard(obj, ConstantLightKernel, rad)
            elif obj.type == "directional":
                irr = u.color("irradiance", (1.0, 1.0, 1.0))
                d = u.point("direction") if "direction" in obj.props else None
                u.done()
                if d is not None:
                    if m is not None:
                        raise SceneError(f"{obj.loc}: {obj.what()}: give either 'direction' or 'to_world', not both")
                    z = np.asarray(d, float)
                    if not np.linalg.norm(z) > 0:
                        raise SceneError(f"{obj.loc}: {obj.what()}: direction must be non-zero")
                    z = z / np.linalg.norm(z)
                    x = _coordinate_system(z)
                    m = np.eye(4)
                    m[:3, 0], m[:3, 1], m[:3, 2] = x, np.cross(z, x), z
                kernel = self.guard(obj, DirectionalLightKernel, irr)
            else:
                intensity = u.color("intensity", (1.0, 1.0, 1.0))
                pos = u.point("position")
                if obj.type == "spot":
                    cutoff = u.float("cutoff_angle", 20.0)
                    beam = u.float("beam_width", cutoff * 0.75)
                u.done()
                if pos is not None and m is not None:
                    raise SceneError(f"{obj.loc}: {obj.what()}: give either 'position' or 'to_world', not both")
                if pos is not None:
                    m = _translate(pos)
                kernel = (self.guard(obj, PointLightKernel, intensity) if obj.type == "point"
                          else self.guard(obj, SpotLightKernel, intensity, cutoff, beam))
            return self.guard(obj, Node, self.unique(obj.id or obj.type), kernel, m)
        except UnsupportedError as e:
            self.soft(e, "the emitter is dropped")
            return None

    # ---- sensor, film, integrator
    def camera(self, obj: _Obj) -> Camera:
        if obj.type != "perspective":
            raise self.unsupported_type(obj)
        u = _Use(self, obj)
        fov = u.float("fov", None)
        fl = obj.props.get("focal_length")
        u.asked.append("focal_length")
        axis = u.string("fov_axis", "x").strip().lower()
        if fl is not None:
            u.used.add("focal_length")
            if fov is not None:
                raise SceneError(f"{fl.x.loc}: {obj.what()}: give either 'fov' or 'focal_length', not both")
        if fov is None:
            s = "50mm" if fl is None else str(fl.value)
            try:
                f = float(s.strip().lower().removesuffix("mm"))
            except ValueError:
                raise SceneError(f"{fl.x.loc}: {obj.what()}: focal_length must be like \"50mm\", got {s!r}") from None
            if not f > 0:
                raise SceneError(f"{fl.x.loc}: {obj.what()}: focal_length must be positive, got {s!r}")
            fov, axis = math.degrees(2 * math.atan(math.hypot(36, 24) / (2 * f))), "diagonal"
        m = u.transform("to_world")
        m = np.eye(4) if m is None else m
        cols = np.linalg.norm(m[:3, :3], axis=0)
        if np.any(np.abs(cols - 1) > 1e-3) or abs(abs(np.linalg.det(m[:3, :3])) - 1) > 1e-3:
            raise SceneError(f"{obj.loc}: {obj.what()}: to_world must not scale (Mitsuba rejects scale factors "
                             f"in a camera transform)")
        u.ignore("near_clip", "far_clip", "focus_distance", "shutter_open", "shutter_close")
        for k in ("principal_point_offset_x", "principal_point_offset_y"):
            if u.float(k, 0.0) != 0.0:
                self.soft(UnsupportedError(f"{obj.props[k].x.loc}: {obj.what()}: {k} other than 0 is not "
                                           f"supported"), "ignored")
        width, height = _DEFAULT_FILM
        self.film_filter = ("gaussian", None, 0.5)  # Mitsuba's default rfilter
        films = u.objects("film")
        if films:
            try:
                width, height = self.film(films[0])
            except UnsupportedError as e:
                self.soft(e, f"using a {width}x{height} RGB film")
        else:
            self.warn(f"{obj.loc}: {obj.what()} has no film; using Mitsuba's default {width}x{height} "
                      f"with its default gaussian filter")
        for s in u.objects("sampler")[:1]:
            if s.type not in PLUGINS["sampler"]:  # a misspelt type: an error, as in Mitsuba
                raise self.unsupported_type(s)
            su = _Use(self, s)
            su.int("sample_count", 4)  # checked, not used: the spp is render()'s; the rest changes only the noise
            su.ignore(*s.props)
            su.done()
            # Mitsuba's stratified / low-discrepancy samplers -> hybridgi's Owen-scrambled Sobol sampler
            # (the same expected image; only the noise differs).
            self.sampler_type = "independent" if s.type == "independent" else "sobol"
        u.done()
        ft, fr, fs = self.film_filter
        return self.guard(obj, Camera, to_world=m, fov=fov, fov_axis=axis, width=width, height=height,
                          filter=ft, filter_radius=fr, filter_stddev=fs)

    def film(self, obj: _Obj) -> tuple[int, int]:
        if obj.type != "hdrfilm":
            raise self.unsupported_type(obj)
        u = _Use(self, obj)
        w, h = u.int("width", _DEFAULT_FILM[0]), u.int("height", _DEFAULT_FILM[1])
        crop = (u.int("crop_offset_x", 0), u.int("crop_offset_y", 0), u.int("crop_width", w), u.int("crop_height", h))
        if crop != (0, 0, w, h):
            self.soft(UnsupportedError(f"{obj.loc}: {obj.what()}: a crop window is not supported"),
                      "rendering the whole film")
        u.ignore("pixel_format", "component_format", "file_format", "banner", "compensate", "sample_border")
        filters = u.objects("rfilter")
        self.film_filter = ("gaussian", None, 0.5)  # Mitsuba's default rfilter
        for f in filters[:1]:
            fu = _Use(self, f)
            if f.type == "box":
                radius = fu.float("radius", 0.5)
                if radius != 0.5:
                    self.warn(f"{f.loc}: {f.what()}: hybridgi's box filter has radius 0.5 (each pixel averages its "
                              f"own samples), not {radius:g}")
                self.film_filter = ("box", None, 0.5)
            elif f.type == "tent":
                self.film_filter = ("tent", fu.float("radius", 1.0), 0.5)
            elif f.type == "gaussian":
                sd = fu.float("stddev", 0.5)
                self.film_filter = ("gaussian", 4.0 * sd, sd)
            elif f.type not in PLUGINS["rfilter"]:  # a misspelt type: an error, as in Mitsuba
                raise self.unsupported_type(f)
            else:
                fu.ignore(*f.props)
                self.warn(f"{f.loc}: {f.what()}: hybridgi has box, tent and gaussian reconstruction filters "
                          f"(filters with negative lobes cannot be importance sampled); using gaussian")
            fu.done()
        u.done()
        return w, h

    def integrator(self, obj: _Obj) -> Integrator:
        """Mitsuba's `path` -> path; `direct` (emitter and BSDF sampling at the first hit, MIS) -> path
        with max_depth 2, the same estimator (its per-strategy sample counts only change the noise);
        `bdpt` (Mitsuba 0.6's plugin) -> bdpt, which needs a finite max_depth."""
        if obj.type not in SUPPORTED["integrator"]:
            raise self.unsupported_type(obj)
        u = _Use(self, obj)
        if obj.type == "direct":
            max_depth, rr_depth = 2, 5
            u.ignore("shading_samples", "emitter_samples", "bsdf_samples")
        else:
            max_depth, rr_depth = u.int("max_depth", -1), u.int("rr_depth", 5)
        hide = u.bool("hide_emitters", False)
        u.ignore("samples_per_pass", "timeout")
        if obj.type == "bdpt":
            u.ignore("lightImage", "sampleDirect", "light_image", "sample_direct")  # 0.6 options hybridgi always has on
            if max_depth == -1:
                self.soft(UnsupportedError(f"{obj.loc}: {obj.what()}: bdpt needs a finite max_depth (it stores every "
                                           f"path vertex): add <integer name=\"max_depth\" value=\"...\"/>"),
                          f"using max_depth {Integrator.max_depth}")
                max_depth = Integrator.max_depth
        u.done()
        return self.guard(obj, Integrator, type="path" if obj.type == "direct" else obj.type, max_depth=max_depth,
                          rr_depth=rr_depth, hide_emitters=hide)

    def default_camera(self, root: Node) -> Camera:
        """A camera for a scene without a sensor (Mitsuba 3.9 renders nothing then), placed the way
        earlier Mitsuba 3 releases placed their default sensor: fov 45 along x, looking along +z at
        the whole scene from in front of its bounding box, on a 768x576 film."""
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for n in root.walk():
            if isinstance(n.kernel, MeshKernel):
                m = n.world_transform()
                p = n.kernel.positions.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
                lo, hi = np.minimum(lo, p.min(0)), np.maximum(hi, p.max(0))
        self.warn(f"{self.r.display}: the scene has no sensor; using a default camera (fov 45 along x, "
                  f"{_DEFAULT_FILM[0]}x{_DEFAULT_FILM[1]}, framing the scene's bounding box, as earlier Mitsuba 3 "
                  f"releases did)")
        m = np.eye(4)
        if np.all(np.isfinite(lo)):
            c, ext = (lo + hi) / 2, hi - lo
            dist = ext.max() / (2 * math.tan(math.radians(22.5)))
            m[:3, 3] = (c[0], c[1], lo[2] - dist)
        return Camera(to_world=m, fov=45.0, fov_axis="x", width=_DEFAULT_FILM[0], height=_DEFAULT_FILM[1])
