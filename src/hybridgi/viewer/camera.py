"""Viewer camera rig: orbit, pan, zoom and fly on a Mitsuba-convention camera matrix.

`to_world` columns are the camera's left (x), up (y) and forward (z) axes and its origin (graph.Camera).
The rig keeps a pivot `distance` ahead of the camera to orbit around and a fixed world `up` (the
initial camera's up), and re-derives the matrix with `look_at` after every move. Whatever the
initial matrix has beyond a look-at frame (a scale, a mirror) is kept as `residual`, so a rig
that has not moved reproduces the scene's camera exactly.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import SceneError
from ..math.transform import look_at, rotate_vector, unit

_MIN_POLE = math.radians(0.5)  # orbiting stops this close to straight up/down (look_at degenerates there)


class CameraRig:
    def __init__(self, to_world, distance: float, extent: float | None = None):
        if not (math.isfinite(distance) and distance > 0):
            raise SceneError(f"camera rig: pivot distance must be positive, got {distance}")
        self._home = (np.array(to_world, dtype=np.float64), float(distance))
        self.extent = float(extent if extent is not None else distance)  # scene size: fly speed, zoom limits
        self._set(self._home[0], self._home[1])

    def _set(self, m, distance):
        m = np.array(m, dtype=np.float64)
        self.origin = m[:3, 3].copy()
        self.forward = unit(m[:3, 2].copy())
        self.up = unit(m[:3, 1].copy())
        if np.linalg.norm(self.forward) == 0 or np.linalg.norm(self.up) == 0:
            raise SceneError("camera: to_world has a zero forward or up axis")
        frame = look_at(self.origin, self.origin + self.forward, self.up)
        self.residual = np.linalg.inv(frame) @ m  # scale / mirror the scene's camera has beyond look_at
        self.residual[:3, 3] = 0.0
        self.distance = float(distance)

    # ------------------------------------------------------------------ queries
    @property
    def target(self) -> np.ndarray:
        return self.origin + self.forward * self.distance

    def matrix(self) -> np.ndarray:
        m = look_at(self.origin, self.target, self.up) @ self.residual
        m[3] = (0.0, 0.0, 0.0, 1.0)  # affine by construction; no rounding residue in the last row
        return m

    def _left(self):
        return unit(np.cross(self.up, self.forward))

    # ------------------------------------------------------------------ moves
    def orbit(self, dx: float, dy: float) -> None:
        """Turn around the pivot: dx (radians) about the world up, dy about the camera's left axis.
        Positive dx moves the camera to its left (the scene turns right, following a drag to the right);
        positive dy moves it up."""
        t = self.target
        off = rotate_vector(self.origin - t, self.up, -dx)
        left = unit(np.cross(self.up, -off))
        pitched = rotate_vector(off, left, dy)
        # keep away from the poles, where the up vector and the view direction become parallel
        if math.acos(np.clip(np.dot(unit(-pitched), self.up), -1, 1)) > _MIN_POLE and \
                math.acos(np.clip(np.dot(unit(-pitched), -self.up), -1, 1)) > _MIN_POLE:
            off = pitched
        self.origin = t + off
        self.forward = unit(-off)

    def pan(self, dx: float, dy: float, tan_half_y: float) -> None:
        """Slide camera and pivot sideways: dx, dy in fractions of the image height at the pivot, so the
        point under the mouse follows it (dx > 0: scene moves right; dy > 0: scene moves down)."""
        s = 2.0 * tan_half_y * self.distance
        cam_up = np.cross(self.forward, self._left())
        move = self._left() * dx * s + cam_up * dy * s
        self.origin = self.origin + move

    def zoom(self, amount: float) -> None:
        """Dolly towards the pivot: the distance shrinks by exp(amount)."""
        t = self.target
        d = min(max(self.distance * math.exp(-amount), self.extent * 1e-4), self.extent * 1e3)
        self.origin = t - self.forward * d
        self.distance = d

    def fly(self, forward: float, right: float, up: float, dt: float, speed: float = 0.5) -> None:
        """Move camera and pivot together (WASD + QE): `speed` scene extents per second."""
        step = self.extent * speed * dt
        move = self.forward * forward - self._left() * right + self.up * up
        self.origin = self.origin + move * step

    def set_matrix(self, m) -> None:
        """A full camera from the client (row-major 4x4); keeps the pivot distance."""
        self._set(np.asarray(m, dtype=np.float64).reshape(4, 4), self.distance)

    def home(self) -> None:
        self._set(self._home[0], self._home[1])
