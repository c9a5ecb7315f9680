"""BSDF translators: `fn(b, obj, u) -> (components, Material keyword arguments)`.

The adapters (twosided, bumpmap, normalmap, mask) wrap one nested bsdf each and set a Material
attribute; the others are hybridgi components (docs/scene-format.md, "Mitsuba 3 XML"). One bsdf
object is one Material (Builder.material), shared by all shapes that use it.
"""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ...scene.graph import Component, Texture, TexturedParam
from .registry import UnsupportedError, translator
from .textures import luminance_texture

# Mitsuba 3's named indices of refraction (its ior.h table), for int_ior / ext_ior strings.
NAMED_IOR = {"vacuum": 1.0, "helium": 1.000036, "hydrogen": 1.000132, "air": 1.000277, "carbon dioxide": 1.00045,
             "water": 1.3330, "acetone": 1.36, "ethanol": 1.361, "carbon tetrachloride": 1.461, "glycerol": 1.4729,
             "benzene": 1.501, "silicone oil": 1.52045, "bromine": 1.661, "water ice": 1.31, "fused quartz": 1.458,
             "pyrex": 1.470, "acrylic glass": 1.49, "polypropylene": 1.49, "bk7": 1.5046, "sodium chloride": 1.544,
             "amber": 1.55, "pet": 1.5750, "diamond": 2.419}


def copy_component(c):
    return Component(c.type, c.weight, dict(c.params), c.weight_texture)


# ---- adapters
def _wrapped(b, obj, u, inner, key):
    """(components, attributes) of the one bsdf an adapter wraps; `key` is the attribute it sets."""
    t = obj.type
    if len(inner) != 1:
        raise SceneError(f"{obj.loc}: {obj.what()}: expected one nested bsdf (or a <ref> to one)")
    comps, attrs = b.bsdf_parts(inner[0])
    attrs = dict(attrs)
    if attrs.get(key) is not None:
        raise SceneError(f"{inner[0].loc}: {obj.what()}: a {t} bsdf cannot wrap another {t} bsdf")
    if t in ("bumpmap", "normalmap") and (attrs.get("bump_map") or attrs.get("normal_map")) is not None:
        raise UnsupportedError(f"{obj.loc}: {obj.what()}: a bump map and a normal map on one material are "
                               f"not supported (hybridgi perturbs the normal once)")
    return [copy_component(c) for c in comps], attrs


def _normal_options(u, attrs):
    # Mitsuba 3.7+ defaults: both on (shapes/mesh.h implements them)
    attrs["flip_invalid_normals"] = u.bool("flip_invalid_normals", True)
    attrs["shadow_terminator"] = u.bool("use_shadowing_function", True)


@translator("bsdf", "twosided")
def twosided(b, obj, u):
    inner = u.objects("bsdf")
    if len(inner) == 2:
        raise UnsupportedError(f"{obj.loc}: {obj.what()} with different front and back BSDFs is not "
                               f"supported")
    comps, attrs = _wrapped(b, obj, u, inner, "two_sided")
    attrs["two_sided"] = True
    return comps, attrs


@translator("bsdf", "bumpmap")
def bumpmap(b, obj, u):
    """The height field's luminance (Mitsuba's eval_1) as the material's bump map."""
    comps, attrs = _wrapped(b, obj, u, u.objects("bsdf"), "bump_map")
    texs = [b.texture(o) for o in u.objects("texture")]
    if len(texs) != 1:
        raise SceneError(f"{obj.loc}: {obj.what()}: expected one nested texture (the height field)")
    attrs["bump_map"] = luminance_texture(texs[0], "height")
    attrs["bump_scale"] = u.float("scale", 1.0)
    _normal_options(u, attrs)
    return comps, attrs


@translator("bsdf", "normalmap")
def normalmap(b, obj, u):
    comps, attrs = _wrapped(b, obj, u, u.objects("bsdf"), "normal_map")
    tex = u.texture_of("normalmap")
    if tex is None:
        raise SceneError(f"{obj.loc}: {obj.what()}: missing the texture 'normalmap'")
    attrs["normal_map"] = tex
    _normal_options(u, attrs)
    return comps, attrs


@translator("bsdf", "mask")
def mask(b, obj, u):
    """Mitsuba's opacity (a float, default 0.5, or a texture: its luminance) as an alpha Texture."""
    comps, attrs = _wrapped(b, obj, u, u.objects("bsdf"), "alpha")
    attrs["alpha"] = _opacity(b, u, obj)
    return comps, attrs


def _opacity(b, u, obj):
    tex = u.texture_of("opacity")
    if tex is not None and getattr(tex, "checkerboard_colors", None) is not None:
        b.warn(f"{obj.props['opacity'].x.loc}: {obj.what()}: a checkerboard opacity: Mitsuba 3 uses color1 "
               f"where its colour lookups give color0 (its eval_1 swaps them); hybridgi does the same")
    if tex is not None:
        lum = luminance_texture(tex, "opacity")
        rgba = np.ones_like(lum.texels)
        rgba[..., 3] = lum.texels[..., 0]
        return b.guard(obj, Texture, rgba, filter=tex.filter, wrap=tex.wrap, name=f"{tex.name} opacity",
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


# ---- shared parameters
def _ior(u, obj, interior: str = "bk7") -> float:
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


def _alpha(u, obj, anisotropic: bool = True) -> dict:
    """Mitsuba's microfacet parameters: distribution (default beckmann), alpha or alpha_u + alpha_v."""
    dist = u.string("distribution", "beckmann").strip().lower()
    if dist not in ("beckmann", "ggx"):
        p = obj.props["distribution"]
        raise SceneError(f"{p.x.loc}: {obj.what()}: distribution must be 'beckmann' or 'ggx', got '{dist}'")
    u.bool("sample_visible", True)  # visible-normal or classic sampling: the same expected value
    textured = {}
    for k in ("alpha", "alpha_u", "alpha_v"):
        p = obj.props.get(k)
        if p is not None and p.kind in ("object", "ref"):
            if not anisotropic:
                raise UnsupportedError(f"{p.x.loc}: {obj.what()}: {k} from a texture: Mitsuba's roughplastic "
                                       f"takes a <float> alpha (its coating table is precomputed)")
            tex = u.texture_of(k)
            if tex is None:
                raise SceneError(f"{p.x.loc}: {obj.what()}: {k}: expected a <float> or a <texture>")
            textured[k] = _texture_alpha(tex, k)
    has_uv = "alpha_u" in obj.props or "alpha_v" in obj.props
    if has_uv and "alpha" in obj.props:
        raise SceneError(f"{obj.loc}: {obj.what()}: give either 'alpha' or 'alpha_u' and 'alpha_v', not both")
    if has_uv:
        if not anisotropic:
            raise SceneError(f"{obj.loc}: {obj.what()}: takes an isotropic 'alpha' only (as in Mitsuba)")
        if not ("alpha_u" in obj.props and "alpha_v" in obj.props):
            raise SceneError(f"{obj.loc}: {obj.what()}: give both 'alpha_u' and 'alpha_v'")
        ax = textured.get("alpha_u") or u.float("alpha_u", 0.1)
        ay = textured.get("alpha_v") or u.float("alpha_v", 0.1)
    else:
        ax = ay = textured.get("alpha") or u.float("alpha", 0.1)
    for a in (ax, ay):
        if not isinstance(a, TexturedParam) and not a > 0:
            raise SceneError(f"{obj.loc}: {obj.what()}: alpha must be positive, got {ax}, {ay}")
    # Mitsuba clamps alpha to >= 1e-4 (a texture: per texel, _texture_alpha)
    return {"alpha_x": ax if isinstance(ax, TexturedParam) else max(ax, 1e-4),
            "alpha_y": ay if isinstance(ay, TexturedParam) else max(ay, 1e-4), "distribution": dist}


def _texture_alpha(tex, what) -> TexturedParam:
    """A textured roughness as Mitsuba looks it up (eval_1: the luminance of an RGB texture), bound to
    the alpha slot. Mitsuba clamps the looked-up alpha to >= 1e-4; here texels below it are raised
    to it before filtering (the same wherever a texel's neighbours are above it too)."""
    lum = luminance_texture(tex, what)
    if float(lum.texels[..., 0].min()) < 1e-4:
        t = lum.texels.copy()
        t[..., :3] = np.maximum(t[..., :3], np.nextafter(np.float32(1e-4), np.float32(1)))  # (float32 >= 1e-4)
        lum = Texture(t, filter=lum.filter, wrap=lum.wrap, name=lum.name, uv_transform=lum.uv_transform)
    return TexturedParam(lum, "r")


def _white_specular(u, obj):
    for k in ("specular_reflectance", "specular_transmittance"):
        if u.color(k, (1.0, 1.0, 1.0)) != (1.0, 1.0, 1.0):
            raise UnsupportedError(f"{obj.loc}: {obj.what()}: {k} other than 1 is not supported")


# ---- components
@translator("bsdf", "diffuse")
def diffuse(b, obj, u):
    """A Lambert component; a texture on `reflectance` modulates its weight."""
    tex = u.texture_of("reflectance")
    if tex is not None:
        return [Component("lambert", (1.0, 1.0, 1.0), {}, tex)], {}
    return [Component("lambert", u.color("reflectance", (0.5, 0.5, 0.5)))], {}


@translator("bsdf", "dielectric")
def dielectric(b, obj, u):
    eta = _ior(u, obj)
    _white_specular(u, obj)
    return [Component("dielectric", (1.0, 1.0, 1.0), {"eta": eta})], {}


@translator("bsdf", "roughdielectric")
def roughdielectric(b, obj, u):
    eta = _ior(u, obj)
    _white_specular(u, obj)
    return [Component("rough_dielectric", (1.0, 1.0, 1.0), {"eta": eta, **_alpha(u, obj)})], {}


def _conductor_eta(u, obj):
    """(specular_reflectance, (eta, k) or None for Mitsuba's material 'none', a perfect reflector)."""
    spec = u.color("specular_reflectance", (1.0, 1.0, 1.0))
    material = u.string("material", "none")
    if "eta" in obj.props or "k" in obj.props:
        return spec, (u.color("eta", (0.0, 0.0, 0.0)), u.color("k", (1.0, 1.0, 1.0)))
    if material != "none":
        raise UnsupportedError(f"{obj.loc}: {obj.what()}: named conductor '{material}' needs spectral data, "
                               f"not supported (give RGB 'eta' and 'k')")
    return spec, None


@translator("bsdf", "conductor")
def conductor(b, obj, u):
    spec, ek = _conductor_eta(u, obj)
    if ek is None:
        return [Component("mirror", spec)], {}
    return [Component("conductor", spec, {"eta": ek[0], "k": ek[1]})], {}


@translator("bsdf", "roughconductor")
def roughconductor(b, obj, u):
    spec, ek = _conductor_eta(u, obj)
    eta, k = ek if ek is not None else ((1e-4,) * 3, (1e4,) * 3)  # 'none': F = 1
    return [Component("rough_conductor", spec, {"eta": eta, "k": k, **_alpha(u, obj)})], {}


def _plastic(b, obj, u, rough: bool):
    eta = _ior(u, obj, interior="polypropylene")
    def reflectance(k, default):  # a texture on either plastic's reflectances: a textured parameter
        t = u.texture_of(k)
        return TexturedParam(t, "rgb") if t is not None else u.color(k, default)

    params = {"diffuse_reflectance": reflectance("diffuse_reflectance", (0.5, 0.5, 0.5)),
              "specular_reflectance": reflectance("specular_reflectance", (1.0, 1.0, 1.0)),
              "eta": eta, "nonlinear": u.bool("nonlinear", False)}
    if rough:
        a = _alpha(u, obj, anisotropic=False)
        params.update(alpha=a["alpha_x"], distribution=a["distribution"])
    return [b.guard(obj, Component, "rough_plastic" if rough else "plastic", (1.0, 1.0, 1.0), params)], {}


@translator("bsdf", "plastic")
def plastic(b, obj, u):
    return _plastic(b, obj, u, rough=False)


@translator("bsdf", "roughplastic")
def roughplastic(b, obj, u):
    return _plastic(b, obj, u, rough=True)


@translator("bsdf", "null")
def null(b, obj, u):
    """An index-matched boundary (bsdfs/null.h): the surface of a medium."""
    return [Component("null", (1.0, 1.0, 1.0))], {}


@translator("bsdf", "thindielectric")
def thindielectric(b, obj, u):
    eta = _ior(u, obj)
    _white_specular(u, obj)
    return [Component("thin_dielectric", (1.0, 1.0, 1.0), {"eta": eta})], {}


@translator("bsdf", "blendbsdf")
def blendbsdf(b, obj, u):
    """(1 - weight) * first + weight * second, as a weighted sum of their components (eq. 11)."""
    w = u.float("weight", None)
    if w is None:
        raise SceneError(f"{obj.loc}: {obj.what()}: missing <float name=\"weight\" value=\"...\"/> (Mitsuba has no "
                         f"default for it)")
    inner = u.objects("bsdf")
    if len(inner) != 2:
        raise SceneError(f"{obj.loc}: {obj.what()}: expected two nested bsdfs")
    if not 0.0 <= w <= 1.0:
        raise SceneError(f"{obj.loc}: {obj.what()}: weight must be in [0, 1], got {w}")
    comps = []
    for sub, f in zip(inner, (1.0 - w, w)):
        sub_comps, attrs = b.bsdf_parts(sub)
        extra = sorted(k for k, v in attrs.items() if k != "two_sided" and v not in (None, False, 1.0))
        if extra:
            raise UnsupportedError(f"{sub.loc}: {obj.what()}: a nested {sub.what()} is not supported "
                                   f"inside a blendbsdf (hybridgi applies {', '.join(extra)} to a whole "
                                   f"material; put the {sub.type} around the blendbsdf)")
        for c in sub_comps:
            cc = copy_component(c)
            cc.weight = tuple(f * x for x in cc.weight)
            comps.append(cc)
    return comps, {}
