"""Rectangle kernel: [-1, 1]^2 in the z = 0 plane, normal +z (Mitsuba 3's `rectangle`)."""
from __future__ import annotations

from .base import ShapeKernel, register


@register
class RectangleKernel(ShapeKernel):
    type_name = "rectangle"
    fields = {}
