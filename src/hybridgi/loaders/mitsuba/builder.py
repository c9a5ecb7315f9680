"""Stage 2: the object tree -> hybridgi's scene graph. `Builder` walks the scene and hands each
object to its translator (registry.py); `Use` reads an object's parameters for a translator and
reports what it left unread. Shapes become nodes (a shapegroup one set of kernels shared by the nodes
of every instance), bsdfs Materials, emitters AreaEmitters or light nodes, the sensor the Camera, the
integrator the Integrator.

Errors are SceneError "<file>:<line>: <element>: <what was expected>". Elements that Mitsuba has but
hybridgi cannot render yet raise `UnsupportedError` (a SceneError) "<file>:<line>: <element> type '<x>'
is not supported (hybridgi supports: ...)"; with `lenient=True` each of those becomes a SceneWarning
and the element is skipped (a shape whose bsdf is unsupported gets the default material; an
unsupported shape or emitter is dropped; an unsupported parameter is ignored).
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ...errors import SceneError, SceneWarning
from ...scene.graph import AreaEmitter, Camera, Integrator, Material, MeshKernel, Node, Scene, Texture
from .reader import Obj, Prop, Reader
from .registry import UnsupportedError, lookup, unsupported_type
from .xml import XElement

DEFAULT_FILM = (768, 576)  # Mitsuba's hdrfilm default size


class Use:
    """Reads an object's parameters; what is left unread at `done()` is an unsupported parameter."""

    def __init__(self, b: "Builder", obj: Obj):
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

    def objects(self, tag) -> list[Obj]:
        out = []
        for name, p in self.obj.props.items():
            if p.kind in ("object", "ref"):
                t = self.b.resolve(p)
                if t.tag == tag:
                    self.used.add(name)
                    out.append(t)
        return out

    def medium(self, name):
        """The Medium of a nested or referenced <medium> named `name` (a shape's interior/exterior), else None."""
        p = self.obj.props.get(name)
        if p is None or p.kind not in ("object", "ref"):
            return None
        t = self.b.resolve(p)
        if t.tag != "medium":
            raise SceneError(f"{p.x.loc}: {self.obj.what()}: '{name}' must be a <medium>, got {t.what()}")
        self.used.add(name)
        return self.b.medium(t)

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




class Builder:
    def __init__(self, reader: Reader, root: Obj, lenient: bool):
        self.r, self.root, self.lenient = reader, root, lenient
        self.default_material = Material("default", reflectance=(0.5, 0.5, 0.5))  # Mitsuba's default BSDF
        self.emitter_material = Material("default-emitter", reflectance=(0.0, 0.0, 0.0))  # ... of an emitter
        self.sampler_type = "independent"  # from the first sensor's <sampler>
        self._cache: dict[int, object] = {}      # id(Obj) -> built value or the UnsupportedError it raised
        self._building: list[Obj] = []
        self.attached: set[int] = set()         # area emitters used by a shape
        self.kernels: dict[tuple, MeshKernel] = {}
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

    def resolve(self, p: Prop) -> Obj:
        if p.kind == "object":
            return p.value
        t = self.r.ids.get(p.value)
        if t is None:
            known = ", ".join(sorted(self.r.ids)) or "none"
            raise SceneError(f"{p.x.loc}: <ref id=\"{p.value}\">: no object with id '{p.value}' (defined: {known})")
        return t

    def cached(self, obj: Obj, fn):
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
        where = obj_or_x.loc + ": " + (obj_or_x.what() if isinstance(obj_or_x, Obj) else obj_or_x.desc())
        try:
            return fn(*a, **kw)
        except (SceneError, ValueError) as e:
            msg = str(e)
        raise SceneError(f"{where}: {msg}")

    def unique(self, base: str) -> str:
        n = self._names.get(base, 0) + 1
        self._names[base] = n
        return base if n == 1 else f"{base}-{n}"

    # ---- the scene
    def build(self) -> Scene:
        nodes: list[Node] = []
        camera, integrator, sensors, integrators = None, None, [], []
        deferred: list[Obj] = []
        u = Use(self, self.root)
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
            elif obj.tag in ("bsdf", "texture", "medium"):
                deferred.append(obj)
            elif obj.tag in ("film", "rfilter", "sampler"):
                raise SceneError(f"{obj.loc}: {obj.what()} cannot appear directly inside <scene> "
                                 f"(expected it inside a <sensor>)")
            else:  # media, phase functions, volumes
                self.soft(unsupported_type(obj), "skipped")
        # definitions no shape used are still checked (Mitsuba instantiates them too)
        for obj in deferred:
            if obj.tag == "emitter":
                if id(obj) not in self.attached:
                    raise SceneError(f"{obj.loc}: {obj.what()}: an area emitter must be inside a <shape> or "
                                     f"referenced by one (<ref id=\"...\"/>)")
                continue
            if id(obj) in self._cache:
                continue
            try:
                {"bsdf": self.material, "texture": self.texture, "shape": self.shapegroup,
                 "medium": self.medium}[obj.tag](obj)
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

    def translate(self, obj: Obj, *args):
        """The value of `obj` made by its translator (registry.py); parameters it left unread are
        reported afterwards."""
        fn = lookup(obj)
        u = Use(self, obj)
        value = fn(self, obj, u, *args)
        u.done()
        return value

    # ---- shapes
    def shape_node(self, obj: Obj, in_group: bool = False) -> Node | None:
        try:
            return self._shape(obj, in_group)
        except UnsupportedError as e:
            self.soft(e, "the shape is dropped")
            return None

    def _shape(self, obj: Obj, in_group: bool) -> Node:
        if obj.type == "shapegroup":
            raise UnsupportedError(f"{obj.loc}: {obj.what()}: a shapegroup inside a "
                                   f"{'shapegroup' if in_group else 'shape'} is not supported")
        return self.translate(obj, in_group)

    def shapegroup(self, obj: Obj) -> list[Node]:
        """The template nodes of a shapegroup, built once for all its instances."""
        return self.cached(obj, self.translate)

    def checked_transform(self, where: Obj, m):
        if m is None:
            return None
        if np.linalg.det(m[:3, :3]) == 0:
            raise SceneError(f"{where.loc}: {where.what()}: to_world is singular (a zero scale?); expected an "
                             f"invertible transform")
        return m


    def find_file(self, fn: str, x: XElement) -> Path:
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

    # ---- materials, textures, emitters
    def material(self, obj: Obj) -> Material:
        return self.cached(obj, self._material)

    def _material(self, obj: Obj) -> Material:
        if obj.tag != "bsdf":
            raise SceneError(f"{obj.loc}: {obj.what()}: expected a bsdf")
        name = obj.id or f"{obj.type}@{obj.loc}"
        comps, attrs = self.bsdf_parts(obj)
        return self.guard(obj, Material, name, type="bsdf", components=comps, **attrs)

    # Mitsuba's BSDF adapters and the Material attribute each sets.

    def bsdf_parts(self, obj: Obj) -> tuple[list, dict]:
        """A bsdf as (components, Material keyword arguments), from its translator (bsdfs.py)."""
        return self.translate(obj)

    def texture(self, obj: Obj) -> Texture:
        return self.cached(obj, self.translate)

    def medium(self, obj: Obj):
        return self.cached(obj, self.translate)

    def area_emitter(self, obj: Obj) -> AreaEmitter:
        return self.cached(obj, self.translate)

    def top_emitter(self, obj: Obj) -> Node | None:
        try:
            return self.translate(obj)
        except UnsupportedError as e:
            self.soft(e, "the emitter is dropped")
            return None

    # ---- sensor, integrator
    def camera(self, obj: Obj) -> Camera:
        return self.translate(obj)

    def integrator(self, obj: Obj) -> Integrator:
        return self.translate(obj)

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
                  f"{DEFAULT_FILM[0]}x{DEFAULT_FILM[1]}, framing the scene's bounding box, as earlier Mitsuba 3 "
                  f"releases did)")
        m = np.eye(4)
        if np.all(np.isfinite(lo)):
            c, ext = (lo + hi) / 2, hi - lo
            dist = ext.max() / (2 * math.tan(math.radians(22.5)))
            m[:3, 3] = (c[0], c[1], lo[2] - dist)
        return Camera(to_world=m, fov=45.0, fov_axis="x", width=DEFAULT_FILM[0], height=DEFAULT_FILM[1])
