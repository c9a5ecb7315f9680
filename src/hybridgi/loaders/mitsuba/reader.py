"""Stage 1: Mitsuba XML files -> a tree of objects (`Obj`: tag, type, id and named properties), the way
Mitsuba's parser reads them: `<include>` (relative to the including file's folder, then the folders
its includer searches), `<default>` and `$param` substitution in every attribute (longest name first,
`\\$` escapes a dollar sign; `params=` overrides defaults; an undefined `$name` is an error that names
it), `<alias>`, `<path>`, ids (duplicates are errors), forward references, and the property values
(numbers, colours, points, transforms: ops compose in document order, M = op_n ... op_1, and
`<rotate>` does not normalize its axis, as in Mitsuba 3.9.1).
"""
from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from ...errors import SceneError, SceneWarning
from ...math.transform import look_at as _look_at
from ...math.transform import rodrigues as _rodrigues
from ...math.transform import scale as _scale
from ...math.transform import translate as _translate
from .xml import OBJECT_TAGS, XElement, parse_xml

_PROPERTY_TAGS = {"float", "integer", "boolean", "string", "rgb", "spectrum", "point", "vector", "transform"}
_TRANSFORM_OPS = {"translate", "rotate", "scale", "matrix", "lookat"}
_MAX_INCLUDE_DEPTH = 32


class Prop:
    """A named property: kind is a property tag (float, rgb, transform, ...), 'spectrum_list' /
    'spectrum_file' for spectra hybridgi cannot use, 'object' (value: Obj) or 'ref' (value: id)."""

    __slots__ = ("kind", "value", "x")

    def __init__(self, kind, value, x):
        self.kind, self.value, self.x = kind, value, x


class Obj:
    __slots__ = ("tag", "type", "id", "x", "props")

    def __init__(self, tag, type_, id_, x):
        self.tag, self.type, self.id, self.x = tag, type_, id_, x
        self.props: dict[str, Prop] = {}

    @property
    def loc(self) -> str:
        return self.x.loc

    def what(self) -> str:
        return f"{self.tag} type '{self.type}'" + (f" (id '{self.id}')" if self.id else "")

    def add(self, name: str, prop: Prop) -> None:
        old = self.props.get(name)
        if old is not None:
            raise SceneError(f"{prop.x.loc}: {prop.x.desc()}: {self.what()} already has a parameter '{name}' "
                             f"(at {old.x.loc}); expected each name once")
        self.props[name] = prop


def _tokens(s: str) -> list[str]:
    return [t for t in re.split(r"[\s,;]+", s.strip()) if t]


def _num(s: str, x: XElement, what: str) -> float:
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


class Reader:
    """XML files -> Obj tree (Mitsuba's parser semantics, see the module docstring)."""

    def __init__(self, path: Path, params: dict):
        self.path, self.display = path, str(path)
        # [key "$name", value, used, given by the caller]; longest key first (Mitsuba's order)
        self.params = [["$" + str(k), _param_text(v), False, True] for k, v in params.items()]
        self._sort_params()
        self.ids: dict[str, Obj] = {}
        self.path_dirs: list[Path] = []
        self.main_dir = path.resolve().parent if path.exists() else path.parent
        self._files: list[Path] = []  # include stack (resolved), for cycle detection
        self._counter = 0

    def _sort_params(self):
        self.params.sort(key=lambda p: -len(p[0]))

    def read(self) -> Obj:
        x = parse_xml(self.path, self.display)
        if x.tag != "scene":
            raise SceneError(f"{x.loc}: root element is <{x.tag}>; expected <scene version=\"3.0.0\">")
        self._files.append(self.path.resolve())
        self._subst(x)
        self._version(x)
        self._attrs(x, {"version"}, set())
        root = Obj("scene", "scene", None, x)
        self._children(x, root, [self.main_dir], is_root=True)
        for k, v, used, given in self.params:
            if given and not used:
                warnings.warn(f"{self.display}: parameter '{k[1:]}' is not used by the scene", SceneWarning,
                              stacklevel=3)
        return root

    # ---- helpers
    def _version(self, x: XElement) -> None:
        v = x.attrs.get("version")
        if v is None:
            raise SceneError(f"{x.loc}: <scene> has no version attribute; expected version=\"3.0.0\"")
        parts = v.strip().split(".")
        if len(parts) != 3 or not all(p.isdigit() for p in parts):
            raise SceneError(f"{x.loc}: <scene>: invalid version {v!r}; expected three numbers like \"3.0.0\"")
        if int(parts[0]) not in (2, 3):
            raise SceneError(f"{x.loc}: <scene>: version {v} is not supported; expected a Mitsuba 2 or 3 scene "
                             f"(version 2.x or 3.x; Mitsuba 0.6 files need Mitsuba's in-memory upgrade)")

    def _attrs(self, x: XElement, required: set, optional: set) -> None:
        for a in x.attrs:
            if a not in required and a not in optional:
                allowed = ", ".join(sorted(required | optional)) or "none"
                raise SceneError(f"{x.loc}: {x.desc()}: unexpected attribute '{a}' (allowed: {allowed})")
        for a in sorted(required):
            if a not in x.attrs:
                raise SceneError(f"{x.loc}: {x.desc()}: missing attribute '{a}'")

    def _subst(self, x: XElement) -> None:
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

    def _name(self, x: XElement, counter: list) -> str:
        n = x.attrs.get("name")
        if n:
            return n
        counter[0] += 1
        return f"_arg_{counter[0] - 1}"

    # ---- elements
    def _children(self, x: XElement, obj: Obj, dirs: list[Path], is_root=False, counter=None):
        counter = counter if counter is not None else [0]
        for c in x.children:
            self._element(c, obj, dirs, counter, is_root)

    def _element(self, c: XElement, parent: Obj, dirs, counter, is_root):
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
            parent.add(self._name(c, counter), Prop("ref", c.attrs["id"], c))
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
        elif tag in OBJECT_TAGS:
            self._object(c, parent, dirs, counter)
        else:
            raise SceneError(f"{c.loc}: unknown element <{tag}> (expected an object such as <shape>, <bsdf>, "
                             f"<emitter>, <sensor>, <integrator>, a property such as <float>, <rgb>, "
                             f"<transform>, or <include>, <default>, <ref>)")

    def _object(self, c: XElement, parent: Obj, dirs, counter):
        self._attrs(c, {"type"}, {"id", "name"})
        oid = c.attrs.get("id")
        obj = Obj(c.tag if c.tag != "spectrum" else "texture", c.attrs["type"], oid, c)
        if oid is not None:
            if oid in self.ids:
                raise SceneError(f"{c.loc}: {obj.what()}: duplicate id '{oid}' (first defined at {self.ids[oid].loc})")
            self.ids[oid] = obj
        parent.add(self._name(c, counter), Prop("object", obj, c))
        self._children(c, obj, list(dirs))

    def _include(self, c: XElement, parent: Obj, dirs, counter, is_root):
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
            elif x.tag in OBJECT_TAGS or x.tag == "spectrum":
                x.attrs.pop("version", None)
                if "name" in c.attrs and "name" not in x.attrs:
                    x.attrs["name"] = c.attrs["name"]
                self._object(x, parent, inc_dirs, counter)
            else:
                raise SceneError(f"{x.loc}: root element <{x.tag}> of an included file must be <scene> or an object")
        finally:
            self._files.pop()

    # ---- properties
    def _property(self, c: XElement) -> Prop:
        tag, a = c.tag, c.attrs
        if tag in ("float", "integer", "boolean", "string"):
            self._attrs(c, {"name", "value"}, set())
            v = a["value"]
            if tag == "float":
                return Prop("float", _num(v, c, "value"), c)
            if tag == "integer":
                try:
                    return Prop("integer", int(v.strip()), c)
                except ValueError:
                    raise SceneError(f"{c.loc}: {c.desc()}: expected an integer, got {v!r}") from None
            if tag == "boolean":
                if v.strip().lower() not in ("true", "false"):
                    raise SceneError(f"{c.loc}: {c.desc()}: expected true or false, got {v!r}")
                return Prop("boolean", v.strip().lower() == "true", c)
            return Prop("string", v, c)
        if tag == "rgb":
            self._attrs(c, {"name", "value"}, set())
            t = _tokens(a["value"])
            if len(t) not in (1, 3):
                raise SceneError(f"{c.loc}: {c.desc()}: expected 1 or 3 numbers, got {a['value']!r}")
            v = [_num(s, c, "value") for s in t]
            return Prop("rgb", tuple(v * 3 if len(v) == 1 else v), c)
        if tag == "spectrum":
            self._attrs(c, {"name"}, {"value", "filename"})
            if ("value" in a) == ("filename" in a):
                raise SceneError(f"{c.loc}: {c.desc()}: expected exactly one of the attributes 'value' or 'filename'")
            if "filename" in a:
                return Prop("spectrum_file", a["filename"], c)
            t = _tokens(a["value"])
            if len(t) == 1 and ":" not in t[0]:
                return Prop("spectrum", _num(t[0], c, "value"), c)
            pairs = []
            for s in t:
                w = s.split(":")
                if len(w) != 2:
                    raise SceneError(f"{c.loc}: {c.desc()}: expected wavelength:value pairs, got {s!r}")
                pairs.append((_num(w[0], c, "wavelength"), _num(w[1], c, "value")))
            return Prop("spectrum_list", pairs, c)
        if tag in ("point", "vector"):
            return Prop(tag, self._xyz(c, 0.0, required=True), c)
        # transform
        self._attrs(c, {"name"}, set())
        m = np.eye(4)
        for op in c.children:
            self._subst(op)
            m = self._op(op) @ m
        if not np.all(np.isfinite(m)):
            raise SceneError(f"{c.loc}: {c.desc()}: the transform is not finite")
        return Prop("transform", m, c)

    def _xyz(self, c: XElement, default: float, required=False, extra=()) -> np.ndarray:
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

    def _op(self, op: XElement) -> np.ndarray:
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
                up = coordinate_system((tg - o) / np.linalg.norm(tg - o))
            if np.linalg.norm(np.cross(up, tg - o)) == 0:
                raise SceneError(f"{op.loc}: <lookat>: 'up' is parallel to the viewing direction")
            return _look_at(o, tg, up)
        raise SceneError(f"{op.loc}: <{t}> cannot appear inside <transform> (expected translate, rotate, "
                         f"scale, matrix or lookat)")



def _mitsuba_rotate(axis, angle_deg) -> np.ndarray:
    """Mitsuba's Transform4f.rotate(axis, angle): the Rodrigues matrix of `axis` as given, *not*
    normalized (checked against Mitsuba 3.9.1); for a unit axis it equals json_scene.rotate."""
    return _rodrigues(axis, angle_deg)


def coordinate_system(n) -> np.ndarray:
    """The first tangent of Mitsuba's coordinate_system(n) (Duff et al. 2017): the `up` Mitsuba's
    <lookat> uses when none is given."""
    x, y, z = n
    sign = 1.0 if z >= 0 else -1.0
    a = -1.0 / (sign + z)
    b = x * y * a
    return np.array([x * x * a * sign + 1.0, b * sign, -x * sign])
