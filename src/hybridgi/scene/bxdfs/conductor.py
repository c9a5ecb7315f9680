"""Smooth conductor: delta reflection with conductor Fresnel (bsdfs/conductor.h)."""
from .base import register, ComponentType, PositiveRgb


@register
class Conductor(ComponentType):
    name = "conductor"
    delta = True
    params = {"eta": PositiveRgb((0.2, 0.92, 1.1), "real part of the IOR (RGB)", textured=True),
              "k": PositiveRgb((3.9, 2.45, 2.14), "imaginary part of the IOR (RGB)", textured=True)}
    slots = {"eta": (0, 3), "k": (3, 6)}
