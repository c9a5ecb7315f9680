"""Keyframed node transforms (dynamic scenes, docs/scene-format.md "animation").

An Animation holds keys at increasing times for translation, rotation and scale
(or whole 4x4 matrices, which are split into those three: translation, the
rotation of the polar decomposition M = R S, and the symmetric stretch S). At a
time t it gives A(t) = T(t) R(t) S(t): translation and stretch interpolate
linearly, rotations by spherical linear interpolation of unit quaternions on
the shorter arc (Shoemake 1985, "Animating rotation with quaternion curves");
"step" holds each key until the next. Outside the key times the first/last key
holds. A node with an animation has the local transform A(t) @ base, `base`
being its static transform (applied first, in the node's own frame).
"""
from __future__ import annotations

import numpy as np

from ..errors import SceneError
from ..math.transform import polar, quat_from_axis_angle, quat_from_matrix, quat_to_matrix, slerp

INTERPOLATIONS = ("linear", "step")


class Animation:
    """Keys of a node's animated transform. `times` strictly increasing (seconds);
    `translate` (K, 3); `rotate` K keys, each {"axis": [x,y,z], "angle": degrees} or a
    quaternion [x, y, z, w]; `scale` K numbers or (K, 3); or `matrix` (K, 4, 4) alone.
    Channels left out stay identity. `where` prefixes error messages."""

    def __init__(self, times, translate=None, rotate=None, scale=None, matrix=None,
                 interpolation: str = "linear", where: str = "animation"):
        self.where = where
        try:
            t = np.asarray(times, np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise SceneError(f"{where}.times: expected a list of numbers, got {times!r}") from None
        if t.size == 0:
            raise SceneError(f"{where}.times: expected at least one key time")
        if not np.all(np.isfinite(t)):
            raise SceneError(f"{where}.times: key times must be finite numbers")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if len(bad):
            i = int(bad[0]) + 1
            raise SceneError(f"{where}.times: key times must increase strictly; times[{i}] = {t[i]:g} follows "
                             f"times[{i - 1}] = {t[i - 1]:g}")
        if interpolation not in INTERPOLATIONS:
            raise SceneError(f"{where}.interpolation: expected 'linear' or 'step', got {interpolation!r}")
        self.times, self.interpolation = t, interpolation
        k = len(t)
        if matrix is not None and any(c is not None for c in (translate, rotate, scale)):
            raise SceneError(f"{where}: give matrix keys or translate/rotate/scale keys, not both")
        if matrix is None and all(c is None for c in (translate, rotate, scale)):
            raise SceneError(f"{where}: no keys (expected translate, rotate, scale or matrix keys)")
        self.from_matrices = matrix is not None
        self.translate = np.zeros((k, 3))
        self.rotate = np.tile([0.0, 0.0, 0.0, 1.0], (k, 1))
        self.stretch = np.tile(np.eye(3), (k, 1, 1))
        if matrix is not None:
            m = self._keys("matrix", matrix, (4, 4))
            for i in range(k):
                if not np.allclose(m[i, 3], [0, 0, 0, 1]):
                    raise SceneError(f"{where}.matrix[{i}]: the last row must be [0, 0, 0, 1] (an affine transform)")
                if abs(np.linalg.det(m[i, :3, :3])) < 1e-12:
                    raise SceneError(f"{where}.matrix[{i}]: the matrix is singular; expected an invertible transform")
                r, s = polar(m[i, :3, :3])
                self.translate[i], self.rotate[i], self.stretch[i] = m[i, :3, 3], quat_from_matrix(r), s
            return
        if translate is not None:
            self.translate = self._keys("translate", translate, (3,))
        if scale is not None:
            s = self._keys("scale", scale, None)
            if s.ndim == 1:
                s = np.repeat(s[:, None], 3, axis=1)
            if s.shape != (k, 3):
                raise SceneError(f"{where}.scale: each key must be a number or a list of 3 numbers")
            z = np.nonzero(np.any(s == 0, axis=1))[0]
            if len(z):
                raise SceneError(f"{where}.scale[{int(z[0])}]: has a zero factor (the transform would be singular)")
            self.stretch = np.stack([np.diag(row) for row in s])
        if rotate is not None:
            if not isinstance(rotate, (list, tuple, np.ndarray)) or len(rotate) != k:
                raise SceneError(f"{where}.rotate: {self._keys_for(self._count(rotate), k)}")
            q = []
            for i, r in enumerate(rotate):
                try:
                    if isinstance(r, dict):
                        if set(r) != {"axis", "angle"}:
                            raise ValueError("expected {\"axis\": [x, y, z], \"angle\": degrees}")
                        q.append(quat_from_axis_angle(r["axis"], r["angle"]))
                    else:
                        a = np.asarray(r, np.float64).reshape(-1)
                        if a.size != 4 or not np.all(np.isfinite(a)) or np.linalg.norm(a) == 0:
                            raise ValueError("expected {\"axis\": [x, y, z], \"angle\": degrees} or a non-zero "
                                             "quaternion [x, y, z, w]")
                        q.append(a / np.linalg.norm(a))
                except (ValueError, TypeError) as e:
                    raise SceneError(f"{where}.rotate[{i}]: {e}") from None
            self.rotate = np.array(q)

    @staticmethod
    def _keys_for(n: int, k: int) -> str:
        return f"{n} key{'' if n == 1 else 's'} for {k} key time{'' if k == 1 else 's'} (expected one key per time)"

    @staticmethod
    def _count(v) -> int:
        try:
            return len(v)
        except TypeError:
            return 1

    def _keys(self, name, v, shape) -> np.ndarray:
        k = len(self.times)
        try:
            a = np.asarray(v, np.float64)
        except (TypeError, ValueError):
            raise SceneError(f"{self.where}.{name}: expected a list of {k} keys") from None
        if a.ndim == 0 or len(a) != k:
            raise SceneError(f"{self.where}.{name}: {self._keys_for(self._count(v) if a.ndim else 1, k)}")
        if shape is not None and a.shape[1:] != shape:
            what = {(3,): "a list of 3 numbers", (4, 4): "a 4x4 matrix"}[shape]
            raise SceneError(f"{self.where}.{name}: each key must be {what}")
        if not np.all(np.isfinite(a)):
            raise SceneError(f"{self.where}.{name}: keys must be finite numbers")
        return a

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def at(self, t: float) -> np.ndarray:
        """A(t) (4x4)."""
        ts = self.times
        if t <= ts[0] or len(ts) == 1:
            i, u = 0, 0.0
        elif t >= ts[-1]:
            i, u = len(ts) - 1, 0.0
        else:
            i = int(np.searchsorted(ts, t, side="right")) - 1
            u = 0.0 if self.interpolation == "step" else (t - ts[i]) / (ts[i + 1] - ts[i])
        if u == 0.0:
            tr, q, s = self.translate[i], self.rotate[i], self.stretch[i]
        else:
            tr = (1 - u) * self.translate[i] + u * self.translate[i + 1]
            q = slerp(self.rotate[i], self.rotate[i + 1], u)
            s = (1 - u) * self.stretch[i] + u * self.stretch[i + 1]
        m = np.eye(4)
        m[:3, :3] = quat_to_matrix(q) @ s
        m[:3, 3] = tr
        return m
