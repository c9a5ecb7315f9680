"""The translators: one function per Mitsuba plugin hybridgi translates, registered by (kind, type).

    @translator("bsdf", "diffuse")
    def diffuse(b, obj, u): ...

`kind` is the XML tag (shape, bsdf, texture, emitter, sensor, film, rfilter, sampler, integrator).
What a translator gets and returns depends on its kind (the modules say it in their docstrings):
most take the builder `b`, the object `obj` and its parameter reader `u` (unread parameters are
reported after the translator returns). What hybridgi supports, and the error that lists it, come
from this registry.
"""
from __future__ import annotations

from ...errors import SceneError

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
# Kinds whose missing types no issue plans: the error says why instead of listing what is supported.
_NO_ISSUE = {"sensor": "hybridgi has only the 'perspective' sensor",
             "film": "hybridgi's film is RGB: use 'hdrfilm'",
             "volume": "grid volumes are not translated yet (docs/media.md)"}

TRANSLATORS: dict[tuple[str, str], object] = {}


class UnsupportedError(SceneError):
    """An element or parameter Mitsuba has and hybridgi cannot render (yet). `lenient=True` turns these
    into SceneWarnings."""


def translator(kind: str, *types: str):
    """Register the decorated function as the translator of Mitsuba's `kind` plugins `types`."""
    def register(fn):
        for t in types:
            if t not in PLUGINS[kind]:
                raise ValueError(f"{kind} type '{t}' is no Mitsuba 3 plugin")
            if (kind, t) in TRANSLATORS:
                raise ValueError(f"{kind} type '{t}' has two translators")
            TRANSLATORS[(kind, t)] = fn
        return fn
    return register


def lookup(obj):
    """The translator of a Mitsuba object; an UnsupportedError for a type hybridgi does not translate."""
    fn = TRANSLATORS.get((obj.tag, obj.type))
    if fn is None:
        raise unsupported_type(obj)
    return fn


def supported(kind: str) -> list[str]:
    """The types of `kind` hybridgi translates, sorted."""
    return sorted(t for k, t in TRANSLATORS if k == kind)


def unsupported_type(obj) -> UnsupportedError:
    have = supported(obj.tag)
    if obj.type not in PLUGINS.get(obj.tag, ()):
        return UnsupportedError(f"{obj.loc}: unknown {obj.tag} type '{obj.type}' (not a Mitsuba 3 plugin; "
                                f"hybridgi supports: {', '.join(have) or 'none'})")
    if have and obj.tag not in _NO_ISSUE:
        return UnsupportedError(f"{obj.loc}: {obj.tag} type '{obj.type}' is not supported "
                                f"(hybridgi supports: {', '.join(have)})")
    return UnsupportedError(f"{obj.loc}: {obj.tag} type '{obj.type}' is not supported "
                            f"({_NO_ISSUE.get(obj.tag, 'no issue plans it')})")
