"""Cylinder kernel: axis from p0 to p1, radius, open ends (Mitsuba 3's `cylinder`)."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ...math.transform import frame_matrix
from .base import ShapeKernel, positive, register, vec3


@register
class CylinderKernel(ShapeKernel):
    type_name = "cylinder"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "p0": {"$ref": "#/$defs/vec3"},
        "p1": {"$ref": "#/$defs/vec3"},
        "radius": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"}}}
    fields = {"p0": [0.0, 0.0, 0.0], "p1": [0.0, 0.0, 1.0], "radius": 1.0}

    def __init__(self, p0=(0.0, 0.0, 0.0), p1=(0.0, 0.0, 1.0), radius: float = 1.0, flip_normals: bool = False):
        super().__init__(flip_normals)
        self.p0 = vec3(p0, "cylinder p0")
        self.p1 = vec3(p1, "cylinder p1")
        self.radius = positive(radius, "cylinder radius")
        if not np.linalg.norm(self.p1 - self.p0) > 0:
            raise SceneError("cylinder: p0 and p1 must differ")

    def object_matrix(self) -> np.ndarray:
        axis = self.p1 - self.p0
        return frame_matrix(self.p0, axis, self.radius, float(np.linalg.norm(axis)))
