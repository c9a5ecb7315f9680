"""Blinn-Phong glossy reflection (bsdfs/blinn.h)."""
import numpy as np

from .base import register, ComponentType, Positive


@register
class Blinn(ComponentType):
    name = "blinn"
    params = {"exponent": Positive(50.0, "Phong exponent of the half-vector lobe")}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0] = p["exponent"]
        return r
