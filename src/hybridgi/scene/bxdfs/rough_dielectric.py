"""Microfacet dielectric, reflection and transmission (bsdfs/rough_dielectric.h)."""
import numpy as np

from .base import register, ComponentType, Positive, distribution


@register
class RoughDielectric(ComponentType):
    name = "rough_dielectric"
    params = {"eta": Positive(1.5, "interior / exterior IOR"),
              "alpha_x": Positive(0.1, "roughness along the tangent"),
              "alpha_y": Positive(None, "roughness along the bitangent (default: alpha_x)"),
              "distribution": distribution()}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0], r[6], r[7] = p["eta"], p["alpha_x"], p["alpha_y"]
        return r
