"""Quaternion Julia set kernel (issue #6 item 6; core: cpp/include/hybridgi/shapes/julia.h)."""
from __future__ import annotations

import math

import numpy as np

from ...errors import SceneError
from .base import register
from ._de import DE_SCHEMA, DistanceEstimatedKernel, integer, number


def julia_radius(c) -> float:
    """r* = (1 + sqrt(1 + 4|c|)) / 2: the filled Julia set of z^2 + c lies in |q| <= r*."""
    return 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * float(np.linalg.norm(c))))


@register
class JuliaKernel(DistanceEstimatedKernel):
    """The 3-D slice w = slice_w of the quaternion Julia set of z -> z^2 + c, object point
    (x, y, z) = quaternion x + y i + z j + slice_w k. The surface is the level set
    de = threshold of the Hart-Sandin-Kauffman distance estimator, computed with `iterations`
    orbit steps and the given escape radius."""

    type_name = "julia"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "c": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 4,
            "maxItems": 4,
            "x-expected": "a quaternion: a list of 4 numbers (1, i, j, k)"},
        "slice_w": {"type": "number", "x-expected": "a number"},
        "iterations": {"type": "integer", "minimum": 1, "maximum": 64, "x-expected": "an integer in 1..64"},
        "escape_radius": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"},
        **DE_SCHEMA}}
    fields = {"c": [-0.2, 0.6, 0.2, 0.2], "slice_w": 0.0, "iterations": 12, "escape_radius": 4.0,
              "threshold": 1e-3, "max_steps": 1024, "lipschitz": 1.0}

    def __init__(self, c=(-0.2, 0.6, 0.2, 0.2), slice_w: float = 0.0, iterations: int = 12,
                 escape_radius: float = 4.0, threshold: float = 1e-3, max_steps: int = 1024,
                 lipschitz: float = 1.0, flip_normals: bool = False):
        super().__init__(flip_normals)
        a = np.asarray(c, np.float64).reshape(-1) if not isinstance(c, (str, bytes, dict)) else np.zeros(0)
        if a.size != 4 or not np.all(np.isfinite(a)):
            raise SceneError(f"julia c: expected 4 finite numbers (a quaternion 1, i, j, k), got {c!r}")
        self.c = a
        self.slice_w = number(slice_w, "julia slice_w")
        self.iterations = integer(iterations, "julia iterations", 1, 64)
        rs = julia_radius(a)
        self.escape_radius = number(escape_radius, "julia escape_radius", lo=0, lo_open=True)
        if not self.escape_radius > rs:
            raise SceneError(f"julia escape_radius: must exceed (1 + sqrt(1 + 4|c|)) / 2 = {rs:.6g}, the radius "
                             f"that holds the set (else the distance estimate is meaningless), got {escape_radius!r}")
        if not abs(self.slice_w) < rs:
            raise SceneError(f"julia slice_w: the slice w = {self.slice_w:g} misses the set (|w| must be < {rs:.6g})")
        self._march(threshold, max_steps, lipschitz)
        if not self.threshold < 0.1 * rs:
            raise SceneError(f"julia threshold: expected a small positive distance (< {0.1 * rs:.4g}), "
                             f"got {threshold!r}")

    def bounding_radius(self) -> float:
        # The set in |q| <= r*; the shell de <= threshold reaches about 2 threshold beyond it
        # (exactly so for c = 0, where de = |q| log|q| / 2); 4 threshold, checked by the tests.
        r = julia_radius(self.c) + 4.0 * self.threshold
        return math.sqrt(r * r - self.slice_w ** 2) * (1 + 1e-4)

    def params(self) -> np.ndarray:
        return np.array([*self.c, self.slice_w, self.iterations, self.escape_radius, self.threshold],
                        np.float32)
