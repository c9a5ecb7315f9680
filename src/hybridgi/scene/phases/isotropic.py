"""The isotropic phase function, 1 / (4 pi) (phase/isotropic.h)."""
from .base import PhaseType, register


@register
class Isotropic(PhaseType):
    name = "isotropic"
    doc = "uniform over the sphere"
