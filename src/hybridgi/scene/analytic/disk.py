"""Disk kernel: the unit disk in the z = 0 plane, normal +z (Mitsuba 3's `disk`); place it by the node transform."""
from __future__ import annotations

from .base import ShapeKernel, register


@register
class DiskKernel(ShapeKernel):
    type_name = "disk"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {}}
    fields = {}
