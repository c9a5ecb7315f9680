"""Blinn-Phong glossy reflection (bsdfs/blinn.h)."""
from .base import register, ComponentType, Positive


@register
class Blinn(ComponentType):
    name = "blinn"
    params = {"exponent": Positive(50.0, "Phong exponent of the half-vector lobe", textured=True)}
    slots = {"exponent": 0}
