"""Index-matched boundary (bsdfs/null.h, Mitsuba 3's `null`): rays pass straight through. A material
of only `null` components gets kMaterialNull: the volpath integrator skips it (the surface of a
medium), shadow rays pass it; no parameters."""
from .base import register, ComponentType


@register
class Null(ComponentType):
    name = "null"
    delta = True
