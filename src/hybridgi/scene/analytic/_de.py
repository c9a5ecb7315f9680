"""Shared base of the distance-estimated fractal kernels (julia.py, mandelbulb.py; core:
shapes/implicit.h DistanceEstimated): the surface is the level set de = threshold, sphere traced
with step de / lipschitz inside an origin-centred bounding sphere."""
from __future__ import annotations

import math

import numpy as np

from ...errors import SceneError
from .base import ShapeKernel

TOLERANCE = 2.0 ** -16  # minimum step per unit of bounding radius and of distance (as the sdf kind)


def number(v, what: str, lo=None, hi=None, lo_open=False) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = float("nan")
    bad = isinstance(v, (bool, np.bool_)) or not math.isfinite(x)
    if not bad and lo is not None:
        bad = x <= lo if lo_open else x < lo
    if not bad and hi is not None:
        bad = x > hi
    if bad:
        rng = ""
        if lo is not None:
            rng = f" {'>' if lo_open else '>='} {lo:g}"
        if hi is not None:
            rng += f"{' and' if rng else ''} <= {hi:g}"
        raise SceneError(f"{what}: expected a finite number{rng}, got {v!r}")
    return x


def integer(v, what: str, lo: int, hi: int) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
        raise SceneError(f"{what}: expected an integer in {lo}..{hi}, got {v!r}")
    return int(v)


class DistanceEstimatedKernel(ShapeKernel):
    area_sampling = False

    def _march(self, threshold, max_steps, lipschitz):
        self.threshold = number(threshold, f"{self.type_name} threshold", lo=0, lo_open=True)
        self.max_steps = integer(max_steps, f"{self.type_name} max_steps", 1, 100000)
        self.lipschitz = number(lipschitz, f"{self.type_name} lipschitz", lo=0, lo_open=True)

    def bounding_radius(self) -> float:  # object-space radius of a sphere that holds the surface
        raise NotImplementedError

    def march_data(self) -> np.ndarray:
        R = self.bounding_radius()
        delta0 = TOLERANCE * R
        eps = max(2.0 * delta0, 0.05 * self.threshold)
        h = max(0.01 * self.threshold, 2 * delta0)  # normal step (shapes/implicit.h)
        return np.array([1.0 / self.lipschitz, self.max_steps, delta0, TOLERANCE, R, eps, h], np.float32)

    def data(self) -> np.ndarray:
        return self.march_data()


# The JSON Schema of the fields every distance-estimated kind has (their modules add their own).
DE_SCHEMA = {
    "threshold": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"},
    "max_steps": {"type": "integer", "minimum": 1, "maximum": 100000, "x-expected": "an integer in 1..100000"},
    "lipschitz": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"},
}
