"""A mixture of two Henyey-Greenstein lobes (phase/two_lobe_hg.h)."""
from .base import Asymmetry, Fraction, PhaseType, register


@register
class TwoLobeHg(PhaseType):
    name = "two_lobe_hg"
    doc = "weight * HG(g1) + (1 - weight) * HG(g2): forward and back scattering together"
    params = {"g1": Asymmetry(0.8, "first lobe's mean cosine, in (-1, 1)"),
              "g2": Asymmetry(-0.3, "second lobe's mean cosine, in (-1, 1)"),
              "weight": Fraction(0.8, "the first lobe's weight, in [0, 1]")}
