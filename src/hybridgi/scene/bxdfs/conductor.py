"""Smooth conductor: delta reflection with conductor Fresnel (bsdfs/conductor.h)."""
import numpy as np

from .base import register, ComponentType, PositiveRgb


@register
class Conductor(ComponentType):
    name = "conductor"
    delta = True
    params = {"eta": PositiveRgb((0.2, 0.92, 1.1), "real part of the IOR (RGB)"),
              "k": PositiveRgb((3.9, 2.45, 2.14), "imaginary part of the IOR (RGB)")}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0:3], r[3:6] = p["eta"], p["k"]
        return r
