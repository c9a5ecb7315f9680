"""Henyey-Greenstein (phase/henyey_greenstein.h)."""
from .base import Asymmetry, PhaseType, register


@register
class HenyeyGreenstein(PhaseType):
    name = "henyey_greenstein"
    doc = "one lobe of mean cosine g (g > 0 forward)"
    params = {"g": Asymmetry(0.0, "mean cosine of the scattering angle, in (-1, 1)")}
