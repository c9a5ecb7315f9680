"""4x4 affine transforms (column vectors: p' = M p), quaternions and vector rotations: the one place
for them, shared by the scene graph, the storages, the loaders and the viewer.

Conventions are Mitsuba 3's: `rotate` is right-handed in degrees, `look_at` puts the camera's z axis
towards the target and x = up x z. Each function keeps the float64 operations, and their order, that
its callers had before it moved here, so images stay bit-identical.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import SceneError


# --------------------------------------------------------------------------- matrices
def translate(v) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = v
    return m


def scale(s) -> np.ndarray:
    return np.diag(list(np.broadcast_to(np.asarray(s, np.float64), (3,))) + [1.0])


def rotate(axis, angle_deg) -> np.ndarray:
    """Mitsuba's Transform4f.rotate: right-handed rotation by `angle_deg` degrees about `axis` through the origin."""
    a = np.asarray(axis, np.float64)
    n = np.linalg.norm(a)
    if n == 0:
        raise ValueError("rotation axis must not be zero")
    return rodrigues(a / n, angle_deg)


def rodrigues(axis, angle_deg) -> np.ndarray:
    """4x4 Rodrigues rotation matrix about `axis` as given (callers normalise)."""
    x, y, z = (float(v) for v in axis)
    s, c = math.sin(math.radians(angle_deg)), math.cos(math.radians(angle_deg))
    t = 1 - c
    m = np.eye(4)
    m[:3, :3] = [[x * x * t + c, x * y * t - z * s, x * z * t + y * s],
                 [x * y * t + z * s, y * y * t + c, y * z * t - x * s],
                 [x * z * t - y * s, y * z * t + x * s, z * z * t + c]]
    return m


def look_at(origin, target, up) -> np.ndarray:
    """Mitsuba's Transform4f.look_at: camera z towards target, x = up × z (left-handed screen)."""
    o = np.asarray(origin, float)
    d = np.asarray(target, float) - o
    if np.linalg.norm(d) == 0:
        raise SceneError("look_at: origin and target coincide")
    d /= np.linalg.norm(d)
    left = np.cross(np.asarray(up, float), d)
    if np.linalg.norm(left) < 1e-12:
        raise SceneError("look_at: up is parallel to the viewing direction")
    left /= np.linalg.norm(left)
    new_up = np.cross(d, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, d, o
    return m


def frame_matrix(origin, axis, scale_xy: float, scale_z: float) -> np.ndarray:
    """Translate to origin, rotate +z onto axis (unit), scale (xy, xy, z)."""
    z = axis / np.linalg.norm(axis)
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x * scale_xy, y * scale_xy, z * scale_z, origin
    return m


def compose(ops) -> np.ndarray:
    """The scene format's <transform>: a 4x4 matrix, or ops composed left to right (M = op1 @ op2 @ ...);
    each op is {"translate"|"scale"|"rotate"|"matrix"|"look_at": argument} (checked by the schema)."""
    if len(ops) and not isinstance(ops[0], dict):
        return np.asarray(ops, dtype=np.float64)
    m = np.eye(4)
    for op in ops:
        (name, arg), = op.items()
        m = m @ _op(name, arg)
    return m


def _op(name, arg) -> np.ndarray:
    if name == "translate":
        return translate(arg)
    if name == "scale":
        return scale(arg)
    if name == "rotate":
        return rotate(arg["axis"], arg["angle"])
    if name == "matrix":
        return np.asarray(arg, np.float64)
    return look_at(arg["origin"], arg["target"], arg["up"])  # name == "look_at" (schema-checked)


def check_matrix(m, name) -> np.ndarray:
    """A copy of `m` as a finite 4x4 float64 matrix, or a SceneError naming node `name`."""
    a = np.asarray(m, dtype=np.float64)
    if a.shape != (4, 4) or not np.all(np.isfinite(a)):
        raise SceneError(f"node '{name}': transform must be a finite 4x4 matrix")
    return a.copy()


# --------------------------------------------------------------------------- applying and decomposing
def apply_linear(m3: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v @ m3.T by columns. Deliberately not `@`: a large matmul wakes OpenBLAS's
    thread pool, whose spinning threads then steal cores from the renderer."""
    v = v.astype(np.float64)
    return v[:, 0:1] * m3[:, 0] + v[:, 1:2] * m3[:, 1] + v[:, 2:3] * m3[:, 2]


def transform_bounds(p: np.ndarray, m: np.ndarray):
    """World bounds (lo, hi) of the box around points `p` mapped by the 4x4 `m` (its 8 corners)."""
    lo, hi = p.min(axis=0).astype(np.float64), p.max(axis=0).astype(np.float64)
    corners = np.array([[(lo, hi)[a][0], (lo, hi)[b][1], (lo, hi)[c][2]]
                        for a in (0, 1) for b in (0, 1) for c in (0, 1)])
    w = corners @ m[:3, :3].T + m[:3, 3]
    return w.min(axis=0), w.max(axis=0)


def rotation_part(m: np.ndarray) -> np.ndarray:
    """The rotation part of a transform (Gram-Schmidt of its axes), for infinite lights."""
    q, rr = np.linalg.qr(m[:3, :3])
    return q * np.sign(np.diag(rr))[None, :]


def polar(m3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M = R S with R a proper rotation and S symmetric (an improper M gives a negative S)."""
    u, _, vt = np.linalg.svd(m3)
    r = u @ vt
    if np.linalg.det(r) < 0:
        r = -r
    return r, r.T @ m3


# --------------------------------------------------------------------------- quaternions (x, y, z, w)
def quat_from_axis_angle(axis, angle_deg) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a right-handed rotation by angle_deg about axis
    (the same rotation as `rotate`)."""
    a = np.asarray(axis, np.float64).reshape(-1)
    n = np.linalg.norm(a)
    if a.size != 3 or not np.all(np.isfinite(a)) or n == 0:
        raise ValueError(f"rotation axis must be 3 finite numbers, not all zero, got {axis!r}")
    if not math.isfinite(float(angle_deg)):
        raise ValueError(f"rotation angle must be finite, got {angle_deg!r}")
    h = math.radians(float(angle_deg)) / 2
    return np.array([*(a / n * math.sin(h)), math.cos(h)])


def quat_to_matrix(q) -> np.ndarray:
    """The 3x3 rotation of a unit quaternion (x, y, z, w), glTF's order too."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def quat_from_matrix(r) -> np.ndarray:
    """Unit quaternion of a proper rotation matrix (Shepperd's method: the largest
    diagonal term picks the stable formula)."""
    m = np.asarray(r, np.float64)
    tr = np.trace(m)
    if tr > 0:
        s = 2 * math.sqrt(tr + 1)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(max(1 + m[i, i] - m[j, j] - m[k, k], 0.0))
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def slerp(a, b, u: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions on the shorter arc."""
    d = float(np.dot(a, b))
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:  # nearly equal: lerp (slerp's sin ratio loses precision)
        q = a + u * (b - a)
        return q / np.linalg.norm(q)
    th = math.acos(min(d, 1.0))
    return (math.sin((1 - u) * th) * a + math.sin(u * th) * b) / math.sin(th)


# --------------------------------------------------------------------------- vectors
def unit(v):
    """v / |v|, or v itself when it is zero."""
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def rotate_vector(v, axis, angle):
    """Rodrigues' rotation of v about the unit axis by `angle` radians."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * np.dot(axis, v) * (1.0 - c)
