"""Microfacet dielectric, reflection and transmission (bsdfs/rough_dielectric.h)."""
from .base import register, ComponentType, Positive, distribution


@register
class RoughDielectric(ComponentType):
    name = "rough_dielectric"
    params = {"eta": Positive(1.5, "interior / exterior IOR", textured=True),
              "alpha_x": Positive(0.1, "roughness along the tangent", textured=True),
              "alpha_y": Positive(None, "roughness along the bitangent (default: alpha_x)", textured=True),
              "distribution": distribution()}
    slots = {"eta": 0, "alpha_x": 6, "alpha_y": 7}
