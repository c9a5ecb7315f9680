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


# --------------------------------------------------------------------------- kernels
class Kernel:
    """Base of all kernel kinds. `kind` is the storage that takes it."""

    kind = "abstract"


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


class PointLightKernel(Kernel):
    """An isotropic point light at the node's origin; intensity in W/sr per RGB channel."""

    kind = "light"

    def __init__(self, intensity):
        self.intensity = _rgb(intensity, "intensity")


class SpotLightKernel(Kernel):
    """Mitsuba's `spot`: intensity I (W/sr) along the node's local +z axis from its
    origin, full inside `beam_width`, falling off linearly in angle to 0 at
    `cutoff_angle` (degrees; beam_width defaults to 3/4 of the cutoff, as Mitsuba)."""

    kind = "light"

    def __init__(self, intensity, cutoff_angle: float = 20.0, beam_width: float | None = None):
        self.intensity = _rgb(intensity, "spot intensity")
        beam = 0.75 * cutoff_angle if beam_width is None else beam_width
        if not (0 < cutoff_angle <= 180) or not (0 <= beam <= cutoff_angle):
            raise SceneError(f"spot light: need 0 < cutoff_angle <= 180 and 0 <= beam_width <= cutoff_angle "
                             f"(degrees), got {cutoff_angle}, {beam}")
        self.cutoff_angle, self.beam_width = float(cutoff_angle), float(beam)


class ConstantLightKernel(Kernel):
    """Mitsuba's `constant`: radiance L (W/(m^2 sr)) arriving from every direction
    at infinity (the node's transform does not matter). At most one per scene."""

    kind = "light"

    def __init__(self, radiance):
        self.radiance = _rgb(radiance, "constant environment radiance")


class EnvmapKernel(Kernel):
    """Mitsuba's `envmap`: radiance from a latitude-longitude image (HDR: .exr, .hdr;
    or any texture file) at infinity, times `scale`. The node's rotation orients it
    (local +y is the map's pole, as in Mitsuba). At most one environment per scene."""

    kind = "light"

    def __init__(self, texture: "Texture", scale: float = 1.0):
        if not isinstance(texture, Texture):
            raise SceneError("envmap: expected a Texture (e.g. Texture(file='sky.hdr'))")
        if not np.isfinite(scale) or scale < 0:
            raise SceneError(f"envmap: scale must be a non-negative number, got {scale!r}")
        self.texture, self.scale = texture, float(scale)


class SunskyKernel(Kernel):
    """Mitsuba's `sunsky`: the Hosek-Wilkie 2012 sky-dome model with the sun of their
    2013 solar radiance function, in Mitsuba 3's RGB units (cpp/include/hybridgi/lights/sky.h,
    docs/lights.md). The node's local +z is the zenith (Mitsuba's convention: rotate the
    node for a y-up scene); nothing arrives from below the horizon, and the whole light is
    black when the sun is below it. At most one environment per scene.

    sun_direction: towards the sun, in world space. turbidity in [1, 10]; albedo: the
    ground's, grey or RGB in [0, 1]; sun_scale, sky_scale: factors (0 turns a part off);
    sun_aperture: the sun's angular diameter in degrees, in (0, 90) (its irradiance is kept);
    sun_model: "limb_darkened" (Mitsuba's complex_sun) or "uniform" (a disk of the same
    mean radiance, Mitsuba's default)."""

    kind = "light"
    SUN_MODELS = ("limb_darkened", "uniform")

    def __init__(self, sun_direction, turbidity: float = 3.0, albedo=0.3, sun_scale: float = 1.0,
                 sky_scale: float = 1.0, sun_aperture: float = 0.5358, sun_model: str = "limb_darkened"):
        d = np.asarray(sun_direction, dtype=np.float64).reshape(-1)
        if d.size != 3 or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
            raise SceneError(f"sunsky: sun_direction must be a non-zero 3-vector, got {sun_direction!r}")
        self.sun_direction = tuple(float(x) for x in d / np.linalg.norm(d))

        def number(name, v, lo, hi, lo_open=False, hi_open=False):
            ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and np.isfinite(v)
            ok = ok and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
            if not ok:
                rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
                raise SceneError(f"sunsky: {name} must be a number in {rng}, got {v!r}")
            return float(v)

        self.turbidity = number("turbidity", turbidity, 1, 10)
        self.sun_scale = number("sun_scale", sun_scale, 0, np.inf, hi_open=True)
        self.sky_scale = number("sky_scale", sky_scale, 0, np.inf, hi_open=True)
        self.sun_aperture = number("sun_aperture", sun_aperture, 0, 90, lo_open=True, hi_open=True)
        a = _rgb(albedo, "sunsky albedo")
        if max(a) > 1:
            raise SceneError(f"sunsky: albedo must be in [0, 1], got {albedo!r}")
        self.albedo = a
        if sun_model not in self.SUN_MODELS:
            raise SceneError(f"sunsky: sun_model must be one of {', '.join(self.SUN_MODELS)}, got {sun_model!r}")
        self.sun_model = sun_model


class DirectionalLightKernel(Kernel):
    """Mitsuba's `directional`: parallel light of irradiance E (W/m^2) travelling
    along the node's local +z axis, from infinitely far."""

    kind = "light"

    def __init__(self, irradiance):
        self.irradiance = _rgb(irradiance, "directional irradiance")


# --------------------------------------------------------------------------- attributes
# Component types and their parameters (name -> (count, default)); the C++
# side is cpp/include/hybridgi/bsdfs/<type>.h. Angles in degrees, IORs as
# interior / exterior ratios.
COMPONENT_PARAMS = {
    "lambert": {},
    "oren_nayar": {"sigma": 20.0},                  # surface roughness, degrees
    "ward": {"alpha_x": 0.1, "alpha_y": None},      # alpha_y defaults to alpha_x
    "blinn": {"exponent": 50.0},
    "rough_conductor": {"eta": (0.2, 0.92, 1.1), "k": (3.9, 2.45, 2.14), "alpha_x": 0.1, "alpha_y": None,
                        "distribution": "ggx"},
    "rough_dielectric": {"eta": 1.5, "alpha_x": 0.1, "alpha_y": None, "distribution": "ggx"},
    "mirror": {},
    "dielectric": {"eta": 1.5},
    "conductor": {"eta": (0.2, 0.92, 1.1), "k": (3.9, 2.45, 2.14)},
    # Mitsuba 3's plastic / roughplastic (defaults: polypropylene in air) and thindielectric (bk7 in air)
    "plastic": {"diffuse_reflectance": (0.5, 0.5, 0.5), "specular_reflectance": (1.0, 1.0, 1.0),
                "eta": 1.49 / 1.000277, "nonlinear": False},
    "rough_plastic": {"diffuse_reflectance": (0.5, 0.5, 0.5), "specular_reflectance": (1.0, 1.0, 1.0),
                      "eta": 1.49 / 1.000277, "nonlinear": False, "alpha": 0.1, "distribution": "ggx"},
    "thin_dielectric": {"eta": 1.5046 / 1.000277},
}
DELTA_COMPONENTS = ("mirror", "dielectric", "conductor", "thin_dielectric")  # delta lobes only
REFLECTANCE_PARAMS = ("diffuse_reflectance", "specular_reflectance")  # RGB in [0, 1]
DISTRIBUTIONS = ("ggx", "beckmann")  # microfacet normal distributions (bsdfs/microfacet.h)


class Texture:
    """An image texture: linear RGBA texels (H, W, 4) float32, row 0 at the top,
    looked up at uv with (0, 0) the top-left corner (Mitsuba's convention).
    filter: "bilinear" or "nearest"; wrap: "repeat" or "clamp"; uv_transform: an affine map
    applied to uv before the lookup (Mitsuba's `to_uv`), a 2x3 or 3x3 matrix M with
    uv' = M (u, v, 1) (default: the identity)."""

    def __init__(self, texels=None, file=None, filter: str = "bilinear", wrap: str = "repeat", srgb=None,
                 scale=1.0, name: str = "texture", uv_transform=None):
        self.name = name
        m = np.eye(3) if uv_transform is None else np.asarray(uv_transform, dtype=np.float64)
        if m.shape not in ((2, 3), (3, 3)) or not np.all(np.isfinite(m)):
            raise SceneError(f"texture '{name}': uv_transform must be a finite 2x3 or 3x3 matrix, got shape "
                             f"{np.shape(uv_transform)}")
        if m.shape == (3, 3) and not np.allclose(m[2], [0, 0, 1]):
            raise SceneError(f"texture '{name}': uv_transform must be affine (last row 0, 0, 1)")
        self.uv_transform = np.array(m[:2], dtype=np.float64)
        if filter not in ("bilinear", "nearest"):
            raise SceneError(f"texture '{name}': filter must be 'bilinear' or 'nearest', got {filter!r}")
        if wrap not in ("repeat", "clamp"):
            raise SceneError(f"texture '{name}': wrap must be 'repeat' or 'clamp', got {wrap!r}")
        if (texels is None) == (file is None):
            raise SceneError(f"texture '{name}': give exactly one of texels or file")
        if file is not None:
            from ..io.image import read_texture
            texels = read_texture(file, srgb=srgb)
        t = np.asarray(texels, dtype=np.float32)
        if t.ndim == 2:
            t = t[..., None]
        if t.ndim != 3 or t.shape[2] not in (1, 3, 4) or t.shape[0] < 1 or t.shape[1] < 1:
            raise SceneError(f"texture '{name}': expected an (H, W, 1|3|4) array, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise SceneError(f"texture '{name}': texels contain NaN or infinity")
        if t.shape[2] == 1:
            t = np.concatenate([np.repeat(t, 3, axis=2), np.ones_like(t)], axis=2)
        elif t.shape[2] == 3:
            t = np.concatenate([t, np.ones(t.shape[:2] + (1,), np.float32)], axis=2)
        self.texels = np.ascontiguousarray(t)
        self.filter, self.wrap = filter, wrap
        self.scale = _rgb(scale, f"texture '{name}' scale")

    @classmethod
    def checkerboard(cls, color0=(0.4, 0.4, 0.4), color1=(0.2, 0.2, 0.2), uv_transform=None,
                     name: str = "checkerboard") -> "Texture":
        """Mitsuba 3's `checkerboard`: color0 where the fractional parts of u' and v' (after
        uv_transform) are both below or both above 1/2, else color1. Exactly a 2x2 texel texture with
        nearest filtering and repeat addressing (only the lines frac = 1/2 themselves, a set of
        measure zero, fall to the other colour)."""
        c0, c1 = _rgb(color0, "checkerboard color0"), _rgb(color1, "checkerboard color1")
        texels = np.array([[c0, c1], [c1, c0]], np.float32)
        t = cls(texels, filter="nearest", wrap="repeat", name=name, uv_transform=uv_transform)
        t.checkerboard_colors = (c0, c1)
        return t


@dataclass
class Component:
    """One BxDF term alpha_i f_i of a material (paper eq. 11). `weight` is the
    RGB alpha_i, optionally modulated by `weight_texture` T_i(x) (eq. 13);
    `params` the type's parameters (COMPONENT_PARAMS)."""

    type: str
    weight: tuple = (1.0, 1.0, 1.0)
    params: dict = field(default_factory=dict)
    weight_texture: "Texture | None" = None

    def __post_init__(self):
        if self.type not in COMPONENT_PARAMS:
            raise SceneError(f"component type '{self.type}' is unknown (expected one of: "
                             f"{', '.join(COMPONENT_PARAMS)})")
        self.weight = _rgb(self.weight, f"{self.type} component weight")
        spec = COMPONENT_PARAMS[self.type]
        extra = set(self.params) - set(spec)
        if extra:
            raise SceneError(f"{self.type} component: unknown parameter(s) {sorted(extra)} "
                             f"(expected: {', '.join(spec) or 'none'})")
        p = {k: self.params.get(k, v) for k, v in spec.items()}
        if "alpha_y" in p and p["alpha_y"] is None:
            p["alpha_y"] = p["alpha_x"]
        if "distribution" in p and p["distribution"] not in DISTRIBUTIONS:
            raise SceneError(f"{self.type} component: distribution must be one of {', '.join(DISTRIBUTIONS)}, "
                             f"got {p['distribution']!r}")
        for k, v in p.items():
            if k == "distribution":
                continue
            if k == "nonlinear":
                if not isinstance(v, (bool, np.bool_)):
                    raise SceneError(f"{self.type} component: nonlinear must be true or false, got {v!r}")
                p[k] = bool(v)
                continue
            if k in REFLECTANCE_PARAMS:
                p[k] = _rgb(v, f"{self.type} component {k}")
                if not all(0.0 <= x <= 1.0 for x in p[k]):
                    raise SceneError(f"{self.type} component: {k} must be in [0, 1] per channel, got {v!r}")
                continue
            a = np.asarray(v, dtype=np.float64).reshape(-1)
            if not np.all(np.isfinite(a)) or np.any(a <= 0 if k != "sigma" else a < 0):
                raise SceneError(f"{self.type} component: {k} must be {'non-negative' if k == 'sigma' else 'positive'} "
                                 f"and finite, got {v!r}")
        if "alpha_x" in p and not (1e-4 <= p["alpha_x"] <= 4 and 1e-4 <= p["alpha_y"] <= 4):
            raise SceneError(f"{self.type} component: alpha must be in [1e-4, 4], got {p['alpha_x']}, {p['alpha_y']}")
        if "alpha" in p and not 1e-4 <= p["alpha"] <= 4:
            raise SceneError(f"{self.type} component: alpha must be in [1e-4, 4], got {p['alpha']}")
        if self.type in ("rough_conductor", "conductor"):
            p["eta"], p["k"] = _rgb(p["eta"], "conductor eta"), _rgb(p["k"], "conductor k")
        self.params = p


class Material:
    """A surface material: a weighted sum of BxDF components (paper eqs. 11-13).

    Material("white", reflectance=0.8) is one Lambert component (Mitsuba's
    `diffuse`). Material("m", components=[Component(...), ...]) is the general
    form; the weights must satisfy sum_i alpha_i <= 1 per channel (eq. 12), or
    `normalize=True` scales them down. `selection` picks the component
    sampling rule: "throughput" (eq. 16, default) or "weight".
    """

    def __init__(self, name: str, type: str = "diffuse", reflectance=(0.5, 0.5, 0.5), two_sided: bool = False,
                 components=None, normalize: bool = False, selection: str = "throughput", alpha=None,
                 normal_map=None, bump_map=None, bump_scale: float = 1.0, flip_invalid_normals: bool = False,
                 shadow_terminator: bool = False):
        self.name = name
        for what, t in (("alpha", alpha), ("normal_map", normal_map), ("bump_map", bump_map)):
            if t is not None and not isinstance(t, Texture):
                raise SceneError(f"material '{name}': {what} must be a Texture")
        if normal_map is not None and bump_map is not None:
            raise SceneError(f"material '{name}': give a normal_map or a bump_map, not both")
        if not np.isfinite(bump_scale):
            raise SceneError(f"material '{name}': bump_scale must be finite")
        self.alpha, self.normal_map, self.bump_map, self.bump_scale = alpha, normal_map, bump_map, float(bump_scale)
        # normal/bump maps as Mitsuba 3's bumpmap/normalmap options (shapes/mesh.h): mirror perturbed
        # normals that face away from the viewer; Conty Estevez et al.'s shadow-terminator term
        self.flip_invalid_normals, self.shadow_terminator = bool(flip_invalid_normals), bool(shadow_terminator)
        self.two_sided = bool(two_sided)
        if selection not in ("throughput", "weight"):
            raise SceneError(f"material '{name}': selection must be 'throughput' or 'weight', got {selection!r}")
        self.selection = selection
        if type == "diffuse":
            if components is not None:
                raise SceneError(f"material '{name}': a 'diffuse' material takes reflectance, not components")
            comps = [Component("lambert", _rgb(reflectance, f"material '{name}' reflectance"))]
        elif type == "bsdf":
            if not components:
                raise SceneError(f"material '{name}': type 'bsdf' needs a non-empty list of components")
            comps = [c if isinstance(c, Component) else _component_from_dict(c, name) for c in components]
        else:
            raise SceneError(f"material '{name}': unsupported type '{type}' (supported: diffuse, bsdf)")
        if len(comps) > 8:
            raise SceneError(f"material '{name}': at most 8 components, got {len(comps)}")
        # Textured weights are alpha_i T_i(x) with T_i <= 1 assumed per texel
        # (checked for the texture's maximum below), so eq. 12 bounds alpha_i.
        for c in comps:
            if c.weight_texture is not None and np.max(c.weight_texture.texels[..., :3]) * \
                    max(c.weight_texture.scale) > 1 + 1e-6:
                raise SceneError(f"material '{name}': texture '{c.weight_texture.name}' on a {c.type} weight has "
                                 f"values above 1; eq. 12 needs weights <= 1 (scale it down)")
        total = np.sum([c.weight for c in comps], axis=0)
        if np.any(total > 1 + 1e-6):
            if not normalize:
                raise SceneError(f"material '{name}': component weights sum to {tuple(np.round(total, 4))} > 1 in "
                                 f"some channel (eq. 12 requires <= 1 for energy conservation); lower them or set "
                                 f"normalize: true")
            scale = np.where(total > 1, 1 / total, 1.0)
            for c in comps:
                c.weight = tuple(float(w) for w in np.asarray(c.weight) * scale)
        self.type = type
        self.components = comps

    @property
    def reflectance(self) -> tuple:
        """The Lambert weight of a 'diffuse' material (its RGB reflectance)."""
        return self.components[0].weight

    def __repr__(self):
        return f"Material({self.name!r}, {[c.type for c in self.components]})"


def _component_from_dict(d, material) -> Component:
    if not isinstance(d, dict) or "type" not in d:
        raise SceneError(f"material '{material}': each component needs a 'type'")
    d = dict(d)
    t = d.pop("type")
    w = d.pop("weight", (1.0, 1.0, 1.0))
    tex = d.pop("weight_texture", None)
    return Component(t, w, d, tex)


@dataclass
class AreaEmitter:
    """Diffuse area emission on the front side of a mesh (radiance, W/(m^2 sr))."""

    radiance: tuple = (1.0, 1.0, 1.0)
    two_sided: bool = False

    def __post_init__(self):
        self.radiance = _rgb(self.radiance, "emitter radiance")


def _rgb(v, what) -> tuple:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.size == 1:
        a = np.repeat(a, 3)
    if a.size != 3 or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise SceneError(f"{what}: expected a non-negative RGB triple, got {v!r}")
    return tuple(float(x) for x in a)


# --------------------------------------------------------------------------- nodes
class Node:
    """A scene-graph node. `transform` is local (4x4, column vectors: p_world = M p)."""

    def __init__(self, name: str, kernel: Kernel | None = None, transform=None,
                 material: Material | None = None, emitter: AreaEmitter | None = None,
                 children: list["Node"] | None = None, animation=None):
        self.name = name
        self.kernel = kernel
        self.transform = np.eye(4) if transform is None else _matrix(transform, name)
        self.material = material
        self.emitter = emitter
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


def _matrix(m, name) -> np.ndarray:
    a = np.asarray(m, dtype=np.float64)
    if a.shape != (4, 4) or not np.all(np.isfinite(a)):
        raise SceneError(f"node '{name}': transform must be a finite 4x4 matrix")
    return a.copy()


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

    def __post_init__(self):
        self.to_world = _matrix(self.to_world, "camera")
        if self.filter not in ("box", "tent", "gaussian"):
            raise SceneError(f"camera filter must be 'box', 'tent' or 'gaussian', got {self.filter!r}")
        if not (isinstance(self.filter_stddev, (int, float)) and 0 < float(self.filter_stddev) <= 4):
            raise SceneError(f"camera filter_stddev must be a number in (0, 4] pixels, got {self.filter_stddev!r}")
        if self.filter_radius is None:
            self.filter_radius = {"box": 0.5, "tent": 1.0, "gaussian": 4.0 * float(self.filter_stddev)}[self.filter]
        if not (isinstance(self.filter_radius, (int, float)) and 0 < float(self.filter_radius) <= 16):
            raise SceneError(f"camera filter_radius must be a number in (0, 16] pixels, got {self.filter_radius!r}")
        if self.filter == "box" and float(self.filter_radius) != 0.5:
            raise SceneError("camera filter 'box' has radius 0.5 (each pixel averages its own samples)")
        self.filter_radius, self.filter_stddev = float(self.filter_radius), float(self.filter_stddev)
        if not (0.0 < float(self.fov) < 180.0):
            raise SceneError(f"camera fov must be in (0, 180) degrees, got {self.fov}")
        if self.fov_axis not in ("x", "y", "smaller", "larger", "diagonal"):
            raise SceneError(f"camera fov_axis must be x, y, smaller, larger or diagonal, got {self.fov_axis!r}")
        for k in ("width", "height"):
            v = getattr(self, k)
            if int(v) != v or not (1 <= int(v) <= 16384):
                raise SceneError(f"camera {k} must be an integer in 1..16384, got {v}")
            setattr(self, k, int(v))

    @staticmethod
    def look_at(origin, target, up, **kw) -> "Camera":
        return Camera(to_world=look_at(origin, target, up), **kw)


def look_at(origin, target, up) -> np.ndarray:
    """Mitsuba's Transform4f.look_at: camera z towards target, x = up × z (left-handed screen)."""
    o = np.asarray(origin, float)
    d = np.asarray(target, float) - o
    if np.linalg.norm(d) == 0:
        raise SceneError("look_at: origin and target coincide")
    d /= np.linalg.norm(d)
    left = np.cross(np.asarray(up, float), d)
    if np.linalg.norm(left) < 1e-12:
        raise SceneError("look_at: up is parallel to the viewing direction")
    left /= np.linalg.norm(left)
    new_up = np.cross(d, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, d, o
    return m


# The integrators: configurations of the paper's pipeline (§3, Fig. 1); docs/integrators.md.
def _core_integrators() -> tuple:
    """The core's integrator names in tag order (kIntegratorNames, core/records.h): the one map."""
    from .. import _core
    return tuple(_core.record_layouts()["integrators"])


INTEGRATORS = _core_integrators()
MIS_HEURISTICS = ("power", "balance")
SAMPLERS = ("independent", "sobol")  # the core's SamplerType (core/sampler.h)
BDPT_MAX_DEPTH = 64  # the core's kBdptMaxDepth: BDPT stores every vertex of its paths


def _int_field(name, v, ok, expected):
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or not ok(int(v)):
        raise SceneError(f"integrator {name} must be {expected}, got {v!r}")
    return int(v)


@dataclass
class Integrator:
    """Rendering settings: which configuration of the pipeline, and its limits.

    type: one of INTEGRATORS: "raycast" (primary rays + direct lighting, AOVs),
    "whitted" (direct lighting + ideal reflection/refraction), "path" (path tracing:
    the light stage off), "bdpt" (bidirectional path tracing: light and view stages).
    max_depth has Mitsuba's meaning (1 = emitters only, 2 = direct lighting, ...;
    -1 = unbounded, not for bdpt). rr_depth: first depth with Russian roulette.
    absorption: the component choice includes eq. 16's absorption event (the
    paper's scheme, default); False leaves path termination to Russian roulette
    alone, as Mitsuba does (same expected image, different cost and variance).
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
    sampler: where the random numbers come from: "independent" (PCG32, Mitsuba's
    default) or "sobol" (padded Owen-scrambled Sobol points, stratified in every
    pair of dimensions of the first bounces; same expected image, less noise;
    docs/integrators.md).

    Fields are checked when set, so `scene.integrator.type = "bdpt"` fails at once
    with a clear message on a bad value."""

    type: str = "path"
    max_depth: int = 8
    rr_depth: int = 5
    absorption: bool = True
    direct: str = "one"  # "one": one shadow ray per vertex to a light chosen by p_L(k); "all": one per light
    light_selection: str = "uniform"
    light_length: int = -1
    eye_length: int = -1
    mis: str = "power"
    hide_emitters: bool = False
    sampler: str = "independent"

    def __setattr__(self, name, value):
        if name == "type":
            if value not in INTEGRATORS:
                raise SceneError(f"integrator type must be one of {', '.join(INTEGRATORS)}, got {value!r}")
        elif name == "max_depth":
            value = _int_field(name, value, lambda v: v == -1 or v >= 1, "-1 or an integer >= 1")
        elif name == "rr_depth":
            value = _int_field(name, value, lambda v: v >= 1, "an integer >= 1")
        elif name == "absorption":
            if not isinstance(value, (bool, np.bool_)):
                raise SceneError(f"integrator absorption must be true or false, got {value!r}")
            value = bool(value)
        elif name == "direct":
            if value not in ("one", "all"):
                raise SceneError(f"integrator direct must be 'one' or 'all', got {value!r}")
        elif name == "light_selection":
            if value not in ("uniform", "power"):
                raise SceneError(f"integrator light_selection must be 'uniform' or 'power', got {value!r}")
        elif name == "light_length":
            value = _int_field(name, value, lambda v: v >= -1, "-1 (max_depth only), 0 (light stage off) or an integer >= 1")
        elif name == "eye_length":
            value = _int_field(name, value, lambda v: v == -1 or v >= 1, "-1 (max_depth only) or an integer >= 1")
        elif name == "hide_emitters":
            if not isinstance(value, (bool, np.bool_)):
                raise SceneError(f"integrator hide_emitters must be true or false, got {value!r}")
            value = bool(value)
        elif name == "sampler":
            if value not in SAMPLERS:
                raise SceneError(f"integrator sampler must be one of {', '.join(SAMPLERS)}, got {value!r}")
        elif name == "mis":
            if value not in MIS_HEURISTICS:
                raise SceneError(f"integrator mis must be 'power' or 'balance', got {value!r}")
        else:
            raise SceneError(f"Integrator has no field {name!r} (fields: type, max_depth, rr_depth, absorption, "
                             f"direct, light_selection, light_length, eye_length, mis, hide_emitters, sampler)")
        object.__setattr__(self, name, value)

    def __post_init__(self):
        self.check()

    def check(self) -> None:
        """The rules that involve several fields (also checked before each render)."""
        if self.type == "bdpt" and not (1 <= self.max_depth <= BDPT_MAX_DEPTH):
            raise SceneError(f"integrator bdpt needs a finite max_depth in 1..{BDPT_MAX_DEPTH} "
                             f"(it stores every path vertex), got {self.max_depth}")

    def to_dict(self) -> dict:
        return {"type": self.type, "max_depth": self.max_depth, "rr_depth": self.rr_depth,
                "absorption": self.absorption, "direct": self.direct, "light_selection": self.light_selection,
                "light_length": self.light_length,
                "eye_length": self.eye_length, "mis": self.mis, "hide_emitters": self.hide_emitters,
                "sampler": self.sampler}


@dataclass
class BvhSettings:
    """How the renderer builds and updates the BVH (docs/bvh.md).

    builder: "binned" (binned SAH, CPU) or "ploc" (PLOC + treelet restructuring; the GPU
    builder, also on the CPU); None = "binned" on the CPU, "ploc" with device "cuda".
    update: "auto" (refit when only vertices moved, rebuild when the refit tree's SAH cost
    exceeds refit_limit x the last build's), "refit" (refit whenever the triangles are the
    same ones) or "rebuild" (always build)."""

    builder: str | None = None
    update: str = "auto"
    refit_limit: float = 1.3

    def __post_init__(self):
        if self.builder not in (None, "binned", "ploc"):
            raise SceneError(f"bvh builder must be 'binned' or 'ploc', got {self.builder!r}")
        if self.update not in ("auto", "refit", "rebuild"):
            raise SceneError(f"bvh update must be 'auto', 'refit' or 'rebuild', got {self.update!r}")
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
        node.transform = _matrix(matrix, node.name)
        for n in node.walk():  # a node's world transform feeds all its descendants
            self._dirty.add(id(n))

    def set_material(self, node: Node | str, material: Material) -> None:
        node = self.find(node) if isinstance(node, str) else node
        node.material = material
        for n in node.walk():
            self._dirty.add(id(n))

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
