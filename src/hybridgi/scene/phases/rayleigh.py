"""Rayleigh scattering, 3 / (16 pi) (1 + cos^2 theta) (phase/rayleigh.h)."""
from .base import PhaseType, register


@register
class Rayleigh(PhaseType):
    name = "rayleigh"
    doc = "scattering by particles much smaller than the wavelength"
