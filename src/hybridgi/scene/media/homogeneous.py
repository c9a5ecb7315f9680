"""A homogeneous medium (media/homogeneous.h): constant RGB sigma_t (times scale), albedo or
sigma_s, and emitted radiance."""
from __future__ import annotations

from ..values import rgb
from .base import MediumType, optical, register


@register
class Homogeneous(MediumType):
    name = "homogeneous"
    doc = "constant coefficients"
    params = {"sigma_t": 1.0, "albedo": None, "sigma_s": None, "scale": 1.0, "emission": 0.0}

    def check(self, what, p):
        p = optical(p, what)
        p["emission"] = rgb(p["emission"], f"{what}: emission")
        return p

    def fill(self, r, p, data):
        r["sigma_t"] = [p["scale"] * s for s in p["sigma_t"]]
        r["albedo"] = p["albedo"]
        r["emission"] = p["emission"]
