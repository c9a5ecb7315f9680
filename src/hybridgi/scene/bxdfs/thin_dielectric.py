"""Mitsuba 3's thindielectric: delta reflection and straight transmission through a thin
slab (bsdfs/thin_dielectric.h). Default: bk7 in air, as Mitsuba."""
import numpy as np

from .base import register, ComponentType, Positive


@register
class ThinDielectric(ComponentType):
    name = "thin_dielectric"
    delta = True
    params = {"eta": Positive(1.5046 / 1.000277, "interior / exterior IOR")}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0] = p["eta"]
        return r
