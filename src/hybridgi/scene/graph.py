"""Scene graph (paper §3.1.1).

Nodes only organise: a name, a local transform, an optional material, an
optional emitter, an optional kernel and children. Data lives in kernels
(triangle meshes, point lights, ...). One kernel may be referenced by several
nodes; a node appears in the graph at most once (storages identify data by
node).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from ..errors import SceneError
from ..math.transform import check_matrix, look_at  # look_at: mitsuba_xml still imports it from here
from .integrators import INTEGRATOR_TYPES, integrator_type
from .integrators.bdpt import MAX_DEPTH as BDPT_MAX_DEPTH  # noqa: F401  (re-exported)
from .kernel import Kernel
from .media import Medium
from .lights import LIGHT_TYPES, LightKernel  # noqa: F401  (re-exported)
from .lights.constant import ConstantLightKernel  # noqa: F401
from .lights.directional import DirectionalLightKernel  # noqa: F401
from .lights.envmap import EnvmapKernel  # noqa: F401
from .lights.point import PointLightKernel  # noqa: F401
from .lights.spot import SpotLightKernel  # noqa: F401
from .lights.sunsky import SunskyKernel  # noqa: F401
# The attributes, imported from here by the loaders, storages and the facade:
from .material import (COMPONENT_PARAMS, DELTA_COMPONENTS, DISTRIBUTIONS,  # noqa: F401
                       AreaEmitter, Component, Material, Texture, TexturedParam, _rgb)
from .registry import core_options
from .values import choice

# The renderer's named options, from the core's own tables (cpp/src/bindings/options.h): one list each.
_OPTIONS = core_options()
FILTERS = _OPTIONS["filter"]                  # camera reconstruction filters (camera/filter.h)
MIS_HEURISTICS = _OPTIONS["mis"]
SAMPLERS = _OPTIONS["sampler"]                # the core's SamplerType (core/sampler.h)
LIGHT_SELECTIONS = _OPTIONS["light_selection"]
BVH_BUILDERS = _OPTIONS["bvh_builder"]
BVH_UPDATES = _OPTIONS["bvh_update"]


# --------------------------------------------------------------------------- kernels
class MeshKernel(Kernel):
    """An indexed triangle mesh in object space.

    positions (V,3) float32, indices (T,3) uint32, optional normals (V,3),
    uvs (V,2), face_slots (T,) int32 index into `slot_names` (per-face material
    names from OBJ/MTL; -1 = use the node's material), and `slot_materials`,
    materials that the mesh file itself defines (name -> Material).
    """

    kind = "mesh"

    def __init__(self, positions, indices, normals=None, uvs=None, face_slots=None,
                 slot_names=None, slot_materials=None, source: str = "<memory>"):
        self.source = source
        p = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1, 3)
        i = np.ascontiguousarray(indices, dtype=np.int64).reshape(-1, 3)
        if len(i) == 0:
            raise SceneError(f"{source}: mesh has no triangles")
        if i.min() < 0 or i.max() >= len(p):
            raise SceneError(f"{source}: triangle index out of range (mesh has {len(p)} vertices)")
        if not np.all(np.isfinite(p)):
            raise SceneError(f"{source}: vertex positions contain NaN or infinity")
        self.positions = p
        self.indices = i.astype(np.uint32)
        self.normals = None
        if normals is not None:
            n = np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)
            if len(n) != len(p):
                raise SceneError(f"{source}: {len(n)} normals for {len(p)} vertices")
            self.normals = n
        self.uvs = None
        if uvs is not None:
            t = np.ascontiguousarray(uvs, dtype=np.float32).reshape(-1, 2)
            if len(t) != len(p):
                raise SceneError(f"{source}: {len(t)} uvs for {len(p)} vertices")
            self.uvs = t
        self.face_slots = None if face_slots is None else np.asarray(face_slots, dtype=np.int32)
        self.slot_names = list(slot_names or [])
        self.slot_materials = dict(slot_materials or {})

    def compute_vertex_normals(self) -> np.ndarray:
        """Set `normals` to smooth vertex normals computed from the faces, as Mitsuba 3's
        `Mesh::recompute_vertex_normals` does for meshes without normals: each vertex gets the
        sum of the unit normals of its triangles, each weighted by the triangle's interior
        angle at that vertex (Thürmer & Wüthrich 1998), normalized. Degenerate (zero-area)
        triangles contribute nothing; a vertex with no contribution gets (1, 0, 0) like in
        Mitsuba (it is used by no triangle that can be hit). Returns the normals (V,3) float32."""
        p = self.positions.astype(np.float64)
        v = p[self.indices]                                     # (T, 3 corners, 3)
        fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        ln = np.linalg.norm(fn, axis=1)
        ok = ln > 0
        fn, v, idx = fn[ok] / ln[ok, None], v[ok], self.indices[ok]
        # angle at corner j between the edges to corners j+1 and j+2
        e1 = np.roll(v, -1, axis=1) - v
        e2 = np.roll(v, -2, axis=1) - v
        e1 /= np.linalg.norm(e1, axis=2, keepdims=True)
        e2 /= np.linalg.norm(e2, axis=2, keepdims=True)
        angle = _unit_angle(e1, e2)                             # (T', 3)
        w = (angle[:, :, None] * fn[:, None, :]).reshape(-1, 3)
        flat = idx.reshape(-1).astype(np.int64)
        n = np.stack([np.bincount(flat, w[:, c], minlength=len(p)) for c in range(3)], axis=1)
        nl = np.linalg.norm(n, axis=1)
        good = nl > 0
        n[good] /= nl[good, None]
        n[~good] = (1.0, 0.0, 0.0)
        self.normals = np.ascontiguousarray(n, dtype=np.float32)
        return self.normals

    @property
    def num_triangles(self) -> int:
        return len(self.indices)

    @property
    def num_vertices(self) -> int:
        return len(self.positions)


def _unit_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors along the last axis; Mitsuba's `unit_angle`, accurate near 0 and pi
    (unlike acos of the dot product)."""
    d = np.einsum("...i,...i->...", a, b)
    s = np.where(d >= 0, 1.0, -1.0)[..., None]
    t = 2.0 * np.arcsin(np.clip(0.5 * np.linalg.norm(b - s * a, axis=-1), 0.0, 1.0))
    return np.where(d >= 0, t, np.pi - t)




# --------------------------------------------------------------------------- nodes
class Node:
    """A scene-graph node. `transform` is local (4x4, column vectors: p_world = M p)."""

    def __init__(self, name: str, kernel: Kernel | None = None, transform=None,
                 material: Material | None = None, emitter: AreaEmitter | None = None,
                 children: list["Node"] | None = None, animation=None,
                 interior: Medium | None = None, exterior: Medium | None = None):
        self.name = name
        self.kernel = kernel
        self.transform = np.eye(4) if transform is None else check_matrix(transform, name)
        self.material = material
        self.emitter = emitter
        # Participating media on the two sides of this node's surface (docs/media.md): interior is
        # the side opposite the geometric (outward) normal. Only meaningful on a closed surface.
        self.interior = _medium(interior, f"node '{name}': interior")
        self.exterior = _medium(exterior, f"node '{name}': exterior")
        self.parent: Node | None = None
        self.children: list[Node] = []
        for c in children or []:
            self.add_child(c)
        # Animated nodes (scene/animation.py): local transform = animation.at(t) @ animation_base.
        self.animation = None
        self.animation_base = self.transform.copy()
        if animation is not None:
            self.set_animation(animation)

    def set_animation(self, animation) -> None:
        """Animate this node; its transform (when first animated) becomes the static part, applied first.
        The pose at the scene's time is set by Scene.set_time (Scene.set_animation does both)."""
        from .animation import Animation
        if animation is not None and not isinstance(animation, Animation):
            raise SceneError(f"node '{self.name}': animation must be an Animation, got {type(animation).__name__}")
        if self.animation is None:  # re-animating keeps the static part, not the current pose
            self.animation_base = self.transform.copy()
        self.animation = animation

    def add_child(self, child: "Node") -> "Node":
        if child.parent is not None:
            raise SceneError(f"node '{child.name}' already has a parent: a node appears in the graph at most once")
        child.parent = self
        self.children.append(child)
        return child

    def remove_child(self, child: "Node") -> None:
        self.children.remove(child)
        child.parent = None

    def world_transform(self) -> np.ndarray:
        m = self.transform
        p = self.parent
        while p is not None:
            m = p.transform @ m
            p = p.parent
        return m

    def effective_material(self) -> Material | None:
        n = self
        while n is not None:
            if n.material is not None:
                return n.material
            n = n.parent
        return None

    def walk(self) -> Iterator["Node"]:
        yield self
        for c in self.children:
            yield from c.walk()

    def __repr__(self):
        return f"Node({self.name!r}, kernel={type(self.kernel).__name__ if self.kernel else None})"


def _medium(m, what: str):
    if m is not None and not isinstance(m, Medium):
        raise SceneError(f"{what} must be a Medium or None, got {type(m).__name__}")
    return m


# --------------------------------------------------------------------------- camera, integrator
@dataclass
class Camera:
    """Pinhole perspective camera. `to_world` maps camera space (x left, y up, z forward,
    Mitsuba's convention) to world space. `fov` in degrees along `fov_axis`."""

    to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    fov: float = 39.3077
    fov_axis: str = "smaller"  # x, y, smaller, larger, diagonal
    width: int = 256
    height: int = 256
    # Pixel reconstruction filter (camera/filter.h): "box" (radius 0.5), "tent"
    # (filter_radius, default 1) or "gaussian" (Mitsuba 3's: filter_stddev, radius 4 stddev).
    filter: str = "box"
    filter_radius: float | None = None
    filter_stddev: float = 0.5
    medium: Medium | None = None  # the participating medium the camera sits in (docs/media.md)

    def __post_init__(self):
        self.to_world = check_matrix(self.to_world, "camera")
        if self.filter_radius is None and self.filter in FILTERS and _number(self.filter_stddev):
            self.filter_radius = {"box": 0.5, "tent": 1.0, "gaussian": 4.0 * float(self.filter_stddev)}[self.filter]
        self.check()

    def check(self) -> None:
        """Every field's rule (at construction, and by a Session before each pass: fields may have
        been set since). The core keeps the film size and filter checks only as memory guards."""
        check_matrix(self.to_world, "camera")
        _medium(self.medium, "camera medium")
        choice(self.filter, FILTERS, "camera filter")
        if not (_number(self.filter_stddev) and 0 < float(self.filter_stddev) <= 4):
            raise SceneError(f"camera filter_stddev must be a number in (0, 4] pixels, got {self.filter_stddev!r}")
        if not (_number(self.filter_radius) and 0 < float(self.filter_radius) <= 16):
            raise SceneError(f"camera filter_radius must be a number in (0, 16] pixels, got {self.filter_radius!r}")
        if self.filter == "box" and float(self.filter_radius) != 0.5:
            raise SceneError("camera filter 'box' has radius 0.5 (each pixel averages its own samples)")
        self.filter_radius, self.filter_stddev = float(self.filter_radius), float(self.filter_stddev)
        if not (_number(self.fov) and 0.0 < float(self.fov) < 180.0):
            raise SceneError(f"camera fov must be in (0, 180) degrees, got {self.fov}")
        if self.fov_axis not in ("x", "y", "smaller", "larger", "diagonal"):
            raise SceneError(f"camera fov_axis must be x, y, smaller, larger or diagonal, got {self.fov_axis!r}")
        for k in ("width", "height"):
            v = getattr(self, k)
            if not (_number(v) and int(v) == v and 1 <= int(v) <= 16384):
                raise SceneError(f"camera {k} must be an integer in 1..16384, got {v}")
            setattr(self, k, int(v))

    @staticmethod
    def look_at(origin, target, up, **kw) -> "Camera":
        return Camera(to_world=look_at(origin, target, up), **kw)


# The integrators: configurations of the paper's pipeline (§3, Fig. 1), one module each in
# scene/integrators/; docs/integrators.md.
INTEGRATORS = tuple(INTEGRATOR_TYPES)


def _number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)) \
        and bool(np.isfinite(v))


def _int_field(name, v, ok, expected):
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or not ok(int(v)):
        raise SceneError(f"integrator {name} must be {expected}, got {v!r}")
    return int(v)


@dataclass
class Integrator:
    """Rendering settings: which configuration of the pipeline, and its limits.

    type: one of INTEGRATORS: "raycast" (primary rays + direct lighting, AOVs always on),
    "whitted" (direct lighting + ideal reflection/refraction), "path" (path tracing:
    the light stage off), "bdpt" (bidirectional path tracing: light and view stages).
    max_depth has Mitsuba's meaning (1 = emitters only, 2 = direct lighting, ...;
    -1 = unbounded, not for bdpt). rr_depth: first depth with Russian roulette.
    absorption: the component choice includes eq. 16's absorption event (the
    paper's scheme); False leaves path termination to Russian roulette alone, as
    Mitsuba does (the same expected image, a different cost and variance). None
    (default): the integrator type's choice, `absorbs`: off for the path tracers
    (roulette alone is 1.06-1.38x more efficient there), on for bdpt (1.7-2.2x more
    efficient with it); docs/benchmarks.md, "Default termination".
    direct: the paper's two direct-lighting modes (§3.1.4): "one" treats all
    lights as one logical light (eq. 7), "all" traces a shadow ray to every light
    (raycast, whitted, path).
    light_selection: how `one` picks the light, p_L(k): "uniform" (the paper's) or
    "power" (proportional to emitted power, docs/lights.md); BDPT also starts its
    light subpaths from a light picked this way.
    bdpt only: light_length / eye_length, the most vertices of a light subpath (0 =
    light stage off, i.e. path tracing through the pipeline) / of an eye subpath,
    the camera included (1 = light tracing only); -1 = limited by max_depth alone.
    mis: "power" (beta = 2) or "balance" heuristic (Veach 1997).
    hide_emitters: emitters (and the environment) seen directly by the camera are
    black, as Mitsuba's `hide_emitters`; the light they cast is kept.
    sampler: where the random numbers come from: "sobol" (default: padded
    Owen-scrambled Sobol points, stratified in every pair of dimensions of the
    first bounces; same expected image, less noise) or "independent" (PCG32,
    Mitsuba's default, and what a Mitsuba file without a <sampler> gets). With
    "sobol" the samples of a pixel are not independent, so Session.variance()
    over-estimates the error of the mean (docs/integrators.md).
    moment: also keep the per-pixel moments of the samples (Mitsuba's `moment` integrator
    around this one): Session.moments(), and extra channels in the EXR `hybridgi render`
    writes; the image itself is unchanged.
    step: dvr only, the ray-marching step in voxels of each medium's grid (default half a
    voxel; docs/integrators.md, "Direct volume rendering").

    Fields are checked when set, so `scene.integrator.type = "bdpt"` fails at once
    with a clear message on a bad value."""

    type: str = "path"
    max_depth: int = 8
    rr_depth: int = 5
    absorption: bool | None = None  # None: the integrator type's default (see `absorbs`)
    direct: str = "one"  # "one": one shadow ray per vertex to a light chosen by p_L(k); "all": one per light
    light_selection: str = "uniform"
    light_length: int = -1
    eye_length: int = -1
    mis: str = "power"
    hide_emitters: bool = False
    sampler: str = "sobol"  # randomised QMC: unbiased, less noise (docs/benchmarks.md, "Sample generators")
    moment: bool = False
    step: float = 0.5

    def __setattr__(self, name, value):
        if name == "type":
            integrator_type(value)
        elif name == "max_depth":
            value = _int_field(name, value, lambda v: v == -1 or v >= 1, "-1 or an integer >= 1")
        elif name == "rr_depth":
            value = _int_field(name, value, lambda v: v >= 1, "an integer >= 1")
        elif name == "absorption":
            if value is not None and not isinstance(value, (bool, np.bool_)):
                raise SceneError(f"integrator absorption must be true or false (or None: the integrator's "
                                 f"default), got {value!r}")
            value = None if value is None else bool(value)
        elif name == "direct":
            if value not in ("one", "all"):
                raise SceneError(f"integrator direct must be 'one' or 'all', got {value!r}")
        elif name == "light_selection":
            choice(value, LIGHT_SELECTIONS, "integrator light_selection")
        elif name == "light_length":
            value = _int_field(name, value, lambda v: v >= -1, "-1 (max_depth only), 0 (light stage off) or an integer >= 1")
        elif name == "eye_length":
            value = _int_field(name, value, lambda v: v == -1 or v >= 1, "-1 (max_depth only) or an integer >= 1")
        elif name in ("hide_emitters", "moment"):
            if not isinstance(value, (bool, np.bool_)):
                raise SceneError(f"integrator {name} must be true or false, got {value!r}")
            value = bool(value)
        elif name == "sampler":
            if value not in SAMPLERS:
                raise SceneError(f"integrator sampler must be one of {', '.join(SAMPLERS)}, got {value!r}")
        elif name == "mis":
            choice(value, MIS_HEURISTICS, "integrator mis")
        elif name == "step":
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(value) or not 1e-3 <= value <= 1e3:
                raise SceneError(f"integrator step must be a number of voxels in [0.001, 1000], got {value!r}")
            value = float(value)
        else:
            raise SceneError(f"Integrator has no field {name!r} (fields: type, max_depth, rr_depth, absorption, "
                             f"direct, light_selection, light_length, eye_length, mis, hide_emitters, sampler, "
                             f"moment, step)")
        object.__setattr__(self, name, value)

    def __post_init__(self):
        self.check()

    def check(self) -> None:
        """The rules that involve several fields (also checked before each render)."""
        integrator_type(self.type).check_depth(self.max_depth)

    @property
    def absorbs(self) -> bool:
        """Whether this render uses eq. 16's absorption event: `absorption`, or where that is None
        the integrator type's default."""
        return integrator_type(self.type).absorption if self.absorption is None else self.absorption

    def to_dict(self) -> dict:
        """The fields as the scene format writes them (absorption only where set)."""
        d = {"type": self.type, "max_depth": self.max_depth, "rr_depth": self.rr_depth,
             "absorption": self.absorption, "direct": self.direct, "light_selection": self.light_selection,
             "light_length": self.light_length,
             "eye_length": self.eye_length, "mis": self.mis, "hide_emitters": self.hide_emitters,
             "sampler": self.sampler, "moment": self.moment, "step": self.step}
        if self.absorption is None:
            del d["absorption"]
        return d


@dataclass
class BvhSettings:
    """How the renderer builds and updates the BVH (docs/bvh.md).

    builder: "binned" (binned SAH, CPU), "sbvh" (binned SAH with spatial splits, CPU: Embree's
    HIGH quality; faster traversal where large triangles overlap, e.g. Sibenik, slower elsewhere,
    docs/bvh.md) or "ploc" (PLOC + treelet restructuring; the GPU builder, also on the CPU);
    None = "binned" on the CPU, "ploc" with device "cuda".
    update: "auto" (refit when only vertices moved, rebuild when the refit tree's SAH cost
    exceeds refit_limit x the last build's), "refit" (refit whenever the triangles are the
    same ones) or "rebuild" (always build)."""

    builder: str | None = None
    update: str = "auto"
    refit_limit: float = 1.3

    def __post_init__(self):
        if self.builder is not None:
            choice(self.builder, BVH_BUILDERS, "bvh builder")
        choice(self.update, BVH_UPDATES, "bvh update")
        if isinstance(self.refit_limit, bool) or not isinstance(self.refit_limit, (int, float, np.floating)) \
                or not np.isfinite(self.refit_limit) or self.refit_limit < 1:
            raise SceneError(f"bvh refit_limit must be a number >= 1, got {self.refit_limit!r}")
        self.refit_limit = float(self.refit_limit)


# --------------------------------------------------------------------------- scene
class Scene:
    """The host-side scene: a node tree plus camera and integrator settings.

    Rendering serializes it into storages (flat arrays); `set_transform` and
    `set_material` mark a node dirty so only its storage range is rewritten.
    """

    def __init__(self, root: Node | None = None, camera: Camera | None = None,
                 integrator: Integrator | None = None, name: str = "scene", bvh: BvhSettings | None = None):
        self.name = name
        self.root = root if root is not None else Node("root")
        self.camera = camera if camera is not None else Camera()
        self.integrator = integrator if integrator is not None else Integrator()
        self.bvh = bvh if bvh is not None else BvhSettings()
        if not isinstance(self.bvh, BvhSettings):
            raise SceneError(f"bvh must be a BvhSettings, got {type(self.bvh).__name__}")
        self._dirty: set[int] = set()
        self._structure_version = 0
        self.time = 0.0
        self.check()
        self.set_time(0.0)

    # ---- queries
    def nodes(self) -> list[Node]:
        return list(self.root.walk())

    def find(self, name: str) -> Node:
        for n in self.root.walk():
            if n.name == name:
                return n
        raise SceneError(f"no node named '{name}'")

    def check(self) -> None:
        seen = set()
        for n in self.root.walk():
            if id(n) in seen:
                raise SceneError(f"node '{n.name}' appears twice in the graph")
            seen.add(id(n))

    # ---- edits (tracked so that storages rewrite only what changed)
    def set_transform(self, node: Node | str, matrix) -> None:
        node = self.find(node) if isinstance(node, str) else node
        node.transform = check_matrix(matrix, node.name)
        for n in node.walk():  # a node's world transform feeds all its descendants
            self._dirty.add(id(n))

    def set_material(self, node: Node | str, material: Material) -> None:
        node = self.find(node) if isinstance(node, str) else node
        node.material = material
        for n in node.walk():
            self._dirty.add(id(n))

    def set_media(self, node: Node | str, interior: Medium | None = None, exterior: Medium | None = None) -> None:
        """Set the media on both sides of a node's surface (None: vacuum); the node is rewritten."""
        node = self.find(node) if isinstance(node, str) else node
        node.interior = _medium(interior, f"node '{node.name}': interior")
        node.exterior = _medium(exterior, f"node '{node.name}': exterior")
        self._dirty.add(id(node))

    def set_emitter(self, node: Node | str, emitter: AreaEmitter | None) -> None:
        node = self.find(node) if isinstance(node, str) else node
        node.emitter = emitter
        self._dirty.add(id(node))

    def add_node(self, node: Node, parent: Node | str | None = None) -> Node:
        parent = self.root if parent is None else (self.find(parent) if isinstance(parent, str) else parent)
        parent.add_child(node)
        self.check()
        self._structure_version += 1
        return node

    def remove_node(self, node: Node | str) -> None:
        node = self.find(node) if isinstance(node, str) else node
        if node.parent is None:
            raise SceneError("cannot remove the root node")
        node.parent.remove_child(node)
        self._structure_version += 1

    # ---- dynamic scenes: time, vertices (docs/bvh.md "Dynamic scenes")
    def animated_nodes(self) -> list[Node]:
        return [n for n in self.root.walk() if n.animation is not None]

    def time_range(self) -> tuple[float, float] | None:
        """(first, last) key time over all animations, or None if nothing is animated."""
        a = self.animated_nodes()
        if not a:
            return None
        return min(n.animation.start for n in a), max(n.animation.end for n in a)

    def set_time(self, t: float) -> None:
        """Pose every animated node at time t (seconds); marks them dirty."""
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not np.isfinite(t):
            raise SceneError(f"scene time must be a finite number, got {t!r}")
        self.time = float(t)
        for n in self.animated_nodes():
            self.set_transform(n, n.animation.at(self.time) @ n.animation_base)

    def set_animation(self, node: Node | str, animation) -> None:
        """Animate `node` (its current transform becomes the static part) and pose it at the scene's time."""
        node = self.find(node) if isinstance(node, str) else node
        node.set_animation(animation)
        if animation is not None:
            self.set_transform(node, animation.at(self.time) @ node.animation_base)

    def set_vertices(self, node: Node | str, positions, normals=None) -> None:
        """New object-space vertex positions (V, 3) for `node`'s mesh, same count and triangles
        (a deforming mesh). The kernel changes, so every node instancing it follows. normals:
        (V, 3), or None to recompute smooth normals if the mesh has normals (old ones would
        be wrong after the deformation)."""
        node = self.find(node) if isinstance(node, str) else node
        k = node.kernel
        if not isinstance(k, MeshKernel):
            raise SceneError(f"node '{node.name}': set_vertices needs a node with a mesh kernel")
        p = np.asarray(positions, dtype=np.float32)
        if p.shape != k.positions.shape:
            raise SceneError(f"node '{node.name}': set_vertices: expected positions of shape {k.positions.shape} "
                             f"(the mesh's vertex count; triangles stay the same), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise SceneError(f"node '{node.name}': set_vertices: positions contain NaN or infinity")
        if normals is not None:
            nrm = np.asarray(normals, dtype=np.float32)
            if nrm.shape != p.shape or not np.all(np.isfinite(nrm)):
                raise SceneError(f"node '{node.name}': set_vertices: normals must be finite, of shape {p.shape}")
        k.positions = np.ascontiguousarray(p)
        if normals is not None:
            k.normals = np.ascontiguousarray(nrm)
        elif k.normals is not None:
            k.compute_vertex_normals()
        for n in self.root.walk():
            if n.kernel is k:
                self._dirty.add(id(n))

    def update(self, time: float | None = None, transforms: dict | None = None, vertices: dict | None = None) -> None:
        """One frame's changes: `time` poses the animated nodes, then `transforms`
        ({node or name: 4x4}) and `vertices` ({node or name: positions or (positions, normals)})."""
        if time is not None:
            self.set_time(time)
        for node, m in (transforms or {}).items():
            self.set_transform(node, m)
        for node, v in (vertices or {}).items():
            if isinstance(v, tuple) and len(v) == 2:
                self.set_vertices(node, v[0], v[1])
            else:
                self.set_vertices(node, v)

    def take_dirty(self) -> set[int]:
        d, self._dirty = self._dirty, set()
        return d
