"""Rectangle kernel: [-1, 1]^2 in the z = 0 plane, normal +z (Mitsuba 3's `rectangle`)."""
from __future__ import annotations

from .base import ShapeKernel, register


@register
class RectangleKernel(ShapeKernel):
    type_name = "rectangle"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {}}
    fields = {}
