"""Mitsuba 3's thindielectric: delta reflection and straight transmission through a thin
slab (bsdfs/thin_dielectric.h). Default: bk7 in air, as Mitsuba."""
from .base import register, ComponentType, Positive


@register
class ThinDielectric(ComponentType):
    name = "thin_dielectric"
    delta = True
    params = {"eta": Positive(1.5046 / 1.000277, "interior / exterior IOR", textured=True)}
    slots = {"eta": 0}
