"""Smooth dielectric: delta reflection and refraction with Fresnel (bsdfs/dielectric.h)."""
from .base import register, ComponentType, Positive


@register
class Dielectric(ComponentType):
    name = "dielectric"
    delta = True
    params = {"eta": Positive(1.5, "interior / exterior IOR", textured=True)}
    slots = {"eta": 0}
