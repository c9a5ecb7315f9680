"""Mitsuba 3's smooth plastic: a delta coating reflection over a diffuse base
(bsdfs/plastic.h). Defaults: polypropylene in air, as Mitsuba."""
import numpy as np

from .base import register, ComponentType, Flag, Positive, Reflectance, is_textured


def _mean(v) -> float:
    """Mitsuba's Texture::mean(): a constant colour's channel mean, a bitmap's mean luminance."""
    return v.mitsuba_mean() if is_textured(v) else float(np.mean(v))


def specular_sampling_weight(p) -> float:
    """Mitsuba's plastic sampling weight mean(s) / (mean(d) + mean(s)) (0.5 when both are black),
    from the parameters as given (textured ones too)."""
    d, s = _mean(p["diffuse_reflectance"]), _mean(p["specular_reflectance"])
    return s / (d + s) if d + s > 0 else 0.5


class PlasticBase(ComponentType):
    """What plastic and rough_plastic share: the sampling weight among the constants that `pack`
    and `side_data` see (from the textures' means, as Mitsuba)."""

    def constants(self, p: dict) -> dict:
        return {**super().constants(p), "specular_sampling_weight": specular_sampling_weight(p)}


PLASTIC_PARAMS = {"diffuse_reflectance": Reflectance((0.5, 0.5, 0.5), "base colour", textured=True),
                  "specular_reflectance": Reflectance((1.0, 1.0, 1.0), "coating reflectance factor", textured=True),
                  "eta": Positive(1.49 / 1.000277, "coating interior / exterior IOR", textured=True),
                  "nonlinear": Flag(False, "internal scattering tints the diffuse colour (Mitsuba's nonlinear)")}


@register
class Plastic(PlasticBase):
    name = "plastic"
    params = dict(PLASTIC_PARAMS)
    slots = {"diffuse_reflectance": (0, 3), "specular_reflectance": (3, 6), "eta": 6}

    def pack(self, p):
        r = super().pack(p)
        r[7] = p["specular_sampling_weight"]  # (constants)
        return r
