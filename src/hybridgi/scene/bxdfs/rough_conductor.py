"""Microfacet conductor, GGX or Beckmann, complex IOR (bsdfs/rough_conductor.h)."""
import numpy as np

from .base import register, ComponentType, Positive, PositiveRgb, distribution


@register
class RoughConductor(ComponentType):
    name = "rough_conductor"
    params = {"eta": PositiveRgb((0.2, 0.92, 1.1), "real part of the IOR (RGB; default: gold-like)"),
              "k": PositiveRgb((3.9, 2.45, 2.14), "imaginary part of the IOR (RGB)"),
              "alpha_x": Positive(0.1, "roughness along the tangent"),
              "alpha_y": Positive(None, "roughness along the bitangent (default: alpha_x)"),
              "distribution": distribution()}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0:3], r[3:6], r[6], r[7] = p["eta"], p["k"], p["alpha_x"], p["alpha_y"]
        return r
