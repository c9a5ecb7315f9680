"""Node attributes (paper §3.1.1): materials as weighted sums of BxDF components, image textures and
area emitters. scene.graph re-exports them; nodes hold them, the storages pack them."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError
from .bxdfs import COMPONENT_TYPES, component_type
from .bxdfs.base import DISTRIBUTIONS  # noqa: F401  (re-exported)
from .bxdfs.base import CHANNELS, MAX_TEXTURED_COMPONENTS, TexturedParam, is_textured  # noqa: F401  (re-exported)
from .values import rgb as _rgb


# BxDF component types: one module each in scene/bxdfs/ (parameters, defaults, checks, record
# packing), the C++ side in cpp/include/hybridgi/bsdfs/<type>.h. Angles in degrees, IORs as
# interior / exterior ratios. The tables below are views of that registry.
COMPONENT_PARAMS = {n: {k: q.default for k, q in t.params.items()} for n, t in COMPONENT_TYPES.items()}
DELTA_COMPONENTS = tuple(n for n, t in COMPONENT_TYPES.items() if t.delta)  # delta lobes only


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
            from ..codecs.image import read_texture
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
    RGB alpha_i, optionally modulated by `weight_texture` T_i(x) (eq. 13) and by
    `weight_factor`, a TexturedParam F_i(x) = offset + scale * T'(x).channel (squared with
    `square`) of one channel, in [0, 1]: alpha_i(x) = alpha_i T_i(x) F_i(x), a weight that is a
    product of two texture lookups (glTF's base colour x (1 - metallic)), each filtered on its own.
    `params` the type's parameters (its module in scene/bxdfs/). A parameter its type declares
    `textured` may be a Texture or a TexturedParam(texture, channel, scale, offset, square):
    value(x) = offset + scale * T(x).channel (docs/materials.md, "Textured parameters")."""

    type: str
    weight: tuple = (1.0, 1.0, 1.0)
    params: dict = field(default_factory=dict)
    weight_texture: "Texture | None" = None
    weight_factor: "TexturedParam | None" = None

    def __post_init__(self):
        spec = component_type(self.type)
        self.weight = _rgb(self.weight, f"{self.type} component weight")
        self.params = spec.validate(self.params)
        if self.weight_factor is not None:
            self.weight_factor = _weight_factor(self.weight_factor, self.type)

    @property
    def spec(self):
        """The type's declaration (scene/bxdfs/<type>.py)."""
        return component_type(self.type)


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
        n_tex = sum(1 for c in comps if any(is_textured(v) for v in c.params.values()))
        if n_tex > MAX_TEXTURED_COMPONENTS:
            raise SceneError(f"material '{name}': {n_tex} components have textured parameters; at most "
                             f"{MAX_TEXTURED_COMPONENTS} per material can")
        total = np.sum([np.asarray(c.weight) * (1.0 if c.weight_factor is None else c.weight_factor.range[1][0])
                        for c in comps], axis=0)
        if np.any(total > 1 + 1e-6) and (_texel_sum_bounded(comps) or _corners_bounded(comps)):
            total = np.ones(3)  # bounded per texel, hence everywhere (see _texel_sum_bounded)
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


def _weight_factor(v, t: str) -> TexturedParam:
    """A component's weight_factor, checked: a TexturedParam of one channel whose values (offset +
    scale * texel, squared with `square`) lie in [0, 1]; `range` filled in as for parameters."""
    if isinstance(v, Texture):
        v = TexturedParam(v)
    if not is_textured(v) or not isinstance(v.texture, Texture):
        raise SceneError(f"{t} component: weight_factor must be a TexturedParam of a Texture, got {type(v).__name__}")
    ch = "r" if v.channel is None else v.channel
    if ch not in CHANNELS:
        raise SceneError(f"{t} component: weight_factor: channel must be one of {', '.join(CHANNELS)}, got {ch!r}")
    for what in ("scale", "offset"):
        x = getattr(v, what)
        if isinstance(x, bool) or not isinstance(x, (int, float, np.floating, np.integer)) or not np.isfinite(x):
            raise SceneError(f"{t} component: weight_factor: {what} must be a finite number, got {x!r}")
    if not isinstance(v.square, (bool, np.bool_)):
        raise SceneError(f"{t} component: weight_factor: square must be true or false, got {v.square!r}")
    b = TexturedParam(v.texture, ch, float(v.scale), float(v.offset), bool(v.square))
    vals = b.offset + b.scale * b.channel_values(1)[0]
    if b.square:
        vals = vals * vals
    lo, hi = float(vals.min()), float(vals.max())
    if lo < -1e-6 or hi > 1 + 1e-6:
        raise SceneError(f"{t} component: weight_factor from texture '{b.texture.name}' channel {ch} spans "
                         f"[{lo:.6g}, {hi:.6g}]; a weight factor must lie in [0, 1] (eq. 12)")
    b.range = ((lo,), (hi,), (float(vals.mean()),))
    return b


def _corners_bounded(comps) -> bool:
    """Eq. 12 for weights alpha_i T_i(x) F_i(x) with factors F_i = offset_i + scale_i f_j(x) of texture
    channels f_j (not squared): each term is a product of distinct variables, each entering linearly, so
    per RGB channel the sum is multilinear in the weight textures' values and the f_j, and filtering keeps
    each within its texel range: the sum's maximum over the surface is at a corner of the box of ranges
    (glTF: (1 - m)((1 - F0) c + F0) + m c <= 1)."""
    facs = [c.weight_factor for c in comps if c.weight_factor is not None]
    if not facs or any(f.square for f in facs):
        return False
    tvars, fvars = {}, {}  # id(texture) -> (lo, hi) RGB; (id(texture), channel) -> (lo, hi)
    for c in comps:
        t = c.weight_texture
        if t is not None and id(t) not in tvars:
            tv = t.texels[..., :3].reshape(-1, 3) * np.asarray(t.scale)
            tvars[id(t)] = (tv.min(axis=0), tv.max(axis=0))
        f = c.weight_factor
        if f is not None and (id(f.texture), f.channel) not in fvars:
            v = f.channel_values(1)[0]
            fvars[(id(f.texture), f.channel)] = (float(v.min()), float(v.max()))
    keys = [("t", k) for k in tvars] + [("f", k) for k in fvars]
    if len(keys) > 12:
        return False
    for corner in range(1 << len(keys)):
        pick = {key: (corner >> b) & 1 for b, key in enumerate(keys)}
        total = np.zeros(3)
        for c in comps:
            w = np.asarray(c.weight, np.float64)
            if c.weight_texture is not None:
                w = w * tvars[id(c.weight_texture)][pick[("t", id(c.weight_texture))]]
            f = c.weight_factor
            if f is not None:
                key = (id(f.texture), f.channel)
                w = w * (f.offset + f.scale * fvars[key][pick[("f", key)]])
            total += w
        if np.any(total > 1 + 1e-6):
            return False
    return True


def _texel_sum_bounded(comps) -> bool:
    """Eq. 12 per texel: weight textures that share one texel grid (shape, filter, wrap, uv transform)
    are interpolated with the same coefficients at every point, so sum_i alpha_i T_i(x) <= 1 at all
    texels bounds it everywhere (e.g. glTF's (1 - metallic) and metallic weights)."""
    texs = [c.weight_texture for c in comps if c.weight_texture is not None]
    if not texs:
        return False
    t0 = texs[0]
    if any(t.texels.shape != t0.texels.shape or t.filter != t0.filter or t.wrap != t0.wrap or
           not np.array_equal(t.uv_transform, t0.uv_transform) for t in texs):
        return False
    total = np.zeros(t0.texels.shape[:2] + (3,))
    for c in comps:
        t = c.weight_texture
        total += np.asarray(c.weight) * (1.0 if t is None else t.texels[..., :3] * np.asarray(t.scale))
    return bool(np.all(total <= 1 + 1e-6))


def _component_from_dict(d, material) -> Component:
    if not isinstance(d, dict) or "type" not in d:
        raise SceneError(f"material '{material}': each component needs a 'type'")
    d = dict(d)
    t = d.pop("type")
    w = d.pop("weight", (1.0, 1.0, 1.0))
    tex = d.pop("weight_texture", None)
    fac = d.pop("weight_factor", None)
    return Component(t, w, d, tex, fac)


@dataclass
class AreaEmitter:
    """Diffuse area emission on the front side of a mesh or shape (both with two_sided): radiance
    in W/(m^2 sr), or, with `texture`, radiance x texture(uv) at the emitting point (Mitsuba 3's
    `area` emitter with a textured radiance; `radiance` is then the RGB factor on the texels).
    Points on it are still sampled uniformly by area (as Mitsuba); power-proportional light
    selection takes the texture's mean texel (docs/lights.md)."""

    radiance: tuple = (1.0, 1.0, 1.0)
    two_sided: bool = False
    texture: "Texture | None" = None

    def __post_init__(self):
        self.radiance = _rgb(self.radiance, "emitter radiance")
        if self.texture is not None and not isinstance(self.texture, Texture):
            raise SceneError(f"emitter texture: expected a Texture, got {type(self.texture).__name__}")
