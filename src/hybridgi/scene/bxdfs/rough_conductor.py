"""Microfacet conductor, GGX or Beckmann, complex IOR (bsdfs/rough_conductor.h)."""
from .base import register, ComponentType, Positive, PositiveRgb, distribution


@register
class RoughConductor(ComponentType):
    name = "rough_conductor"
    params = {"eta": PositiveRgb((0.2, 0.92, 1.1), "real part of the IOR (RGB; default: gold-like)", textured=True),
              "k": PositiveRgb((3.9, 2.45, 2.14), "imaginary part of the IOR (RGB)", textured=True),
              "alpha_x": Positive(0.1, "roughness along the tangent", textured=True),
              "alpha_y": Positive(None, "roughness along the bitangent (default: alpha_x)", textured=True),
              "distribution": distribution()}
    slots = {"eta": (0, 3), "k": (3, 6), "alpha_x": 6, "alpha_y": 7}
