"""Smooth dielectric: delta reflection and refraction with Fresnel (bsdfs/dielectric.h)."""
import numpy as np

from .base import register, ComponentType, Positive


@register
class Dielectric(ComponentType):
    name = "dielectric"
    delta = True
    params = {"eta": Positive(1.5, "interior / exterior IOR")}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0] = p["eta"]
        return r
