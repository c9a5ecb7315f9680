"""Mitsuba 3's smooth plastic: a delta coating reflection over a diffuse base
(bsdfs/plastic.h). Defaults: polypropylene in air, as Mitsuba."""
import numpy as np

from .base import register, ComponentType, Flag, Positive, Reflectance


def specular_sampling_weight(p) -> float:
    """Mitsuba's plastic sampling weight mean(s) / (mean(d) + mean(s)) (0.5 when both are black)."""
    d, s = float(np.mean(p["diffuse_reflectance"])), float(np.mean(p["specular_reflectance"]))
    return s / (d + s) if d + s > 0 else 0.5


PLASTIC_PARAMS = {"diffuse_reflectance": Reflectance((0.5, 0.5, 0.5), "base colour", textured=True),
                  "specular_reflectance": Reflectance((1.0, 1.0, 1.0), "coating reflectance factor", textured=True),
                  "eta": Positive(1.49 / 1.000277, "coating interior / exterior IOR", textured=True),
                  "nonlinear": Flag(False, "internal scattering tints the diffuse colour (Mitsuba's nonlinear)")}


@register
class Plastic(ComponentType):
    name = "plastic"
    params = dict(PLASTIC_PARAMS)
    slots = {"diffuse_reflectance": (0, 3), "specular_reflectance": (3, 6), "eta": 6}

    def pack(self, p):
        r = super().pack(p)
        r[7] = specular_sampling_weight(p)  # from the textures' means where textured, as Mitsuba
        return r
