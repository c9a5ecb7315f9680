"""Oren-Nayar rough diffuse reflection (bsdfs/oren_nayar.h)."""
from .base import register, Angle, ComponentType


@register
class OrenNayar(ComponentType):
    name = "oren_nayar"
    params = {"sigma": Angle(20.0, "surface roughness (standard deviation of facet angles), degrees", textured=True)}
    slots = {"sigma": 0}  # radians in the record (Angle.to_record)
