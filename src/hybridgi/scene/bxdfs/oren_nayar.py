"""Oren-Nayar rough diffuse reflection (bsdfs/oren_nayar.h)."""
import numpy as np

from .base import register, Angle, ComponentType


@register
class OrenNayar(ComponentType):
    name = "oren_nayar"
    params = {"sigma": Angle(20.0, "surface roughness (standard deviation of facet angles), degrees")}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0] = np.radians(p["sigma"])
        return r
