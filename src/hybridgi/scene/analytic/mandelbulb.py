"""Mandelbulb kernel (issue #6 item 6; core: cpp/include/hybridgi/shapes/mandelbulb.h)."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from .base import register
from ._de import DE_SCHEMA, DistanceEstimatedKernel, integer, number


def mandelbulb_radius(power: float) -> float:
    """2^(1/(n-1)): beyond it the orbit of z -> z^n + c escapes."""
    return 2.0 ** (1.0 / (power - 1.0))


@register
class MandelbulbKernel(DistanceEstimatedKernel):
    """White and Nylander's power-n Mandelbulb; the surface is the level set de = threshold of its
    standard distance estimator 0.5 log(r) r / dr, with `iterations` orbit steps and `bailout`."""

    type_name = "mandelbulb"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "power": {"type": "number", "minimum": 2, "maximum": 32, "x-expected": "a number in 2..32"},
        "iterations": {"type": "integer", "minimum": 1, "maximum": 64, "x-expected": "an integer in 1..64"},
        "bailout": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"},
        **DE_SCHEMA}}
    fields = {"power": 8.0, "iterations": 10, "bailout": 2.0, "threshold": 1e-3, "max_steps": 1024,
              "lipschitz": 1.0}

    def __init__(self, power: float = 8.0, iterations: int = 10, bailout: float = 2.0, threshold: float = 1e-3,
                 max_steps: int = 1024, lipschitz: float = 1.0, flip_normals: bool = False):
        super().__init__(flip_normals)
        self.power = number(power, "mandelbulb power", lo=2, hi=32)
        self.iterations = integer(iterations, "mandelbulb iterations", 1, 64)
        rb = mandelbulb_radius(self.power)
        self.bailout = number(bailout, "mandelbulb bailout", lo=0, lo_open=True)
        if not self.bailout >= rb:
            raise SceneError(f"mandelbulb bailout: must be at least 2^(1/(power-1)) = {rb:.6g}, the radius that "
                             f"holds the set, got {bailout!r}")
        self._march(threshold, max_steps, lipschitz)
        if not self.threshold < 0.1 * rb:
            raise SceneError(f"mandelbulb threshold: expected a small positive distance (< {0.1 * rb:.4g}), "
                             f"got {threshold!r}")

    def bounding_radius(self) -> float:
        return (mandelbulb_radius(self.power) + 4.0 * self.threshold) * (1 + 1e-4)

    def params(self) -> np.ndarray:
        return np.array([self.power, self.iterations, self.bailout, self.threshold, 0, 0, 0, 0], np.float32)
