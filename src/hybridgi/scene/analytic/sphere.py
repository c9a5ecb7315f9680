"""Sphere kernel: centre and radius (Mitsuba 3's `sphere`); ellipsoids by node transforms."""
from __future__ import annotations

import numpy as np

from .base import ShapeKernel, positive, register, vec3


@register
class SphereKernel(ShapeKernel):
    type_name = "sphere"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "center": {"$ref": "#/$defs/vec3"},
        "radius": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"}}}
    fields = {"center": [0.0, 0.0, 0.0], "radius": 1.0}

    def __init__(self, center=(0.0, 0.0, 0.0), radius: float = 1.0, flip_normals: bool = False):
        super().__init__(flip_normals)
        self.center = vec3(center, "sphere center")
        self.radius = positive(radius, "sphere radius")

    def object_matrix(self) -> np.ndarray:
        m = np.diag([self.radius, self.radius, self.radius, 1.0])
        m[:3, 3] = self.center
        return m
