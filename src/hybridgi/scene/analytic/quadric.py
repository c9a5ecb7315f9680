"""Quadric kernels: the general second-order surface

    f(x, y, z) = A x² + B y² + C z² + D xy + E yz + F xz + G x + H y + I z + J = 0

in the kernel's object space, clipped to a box (core: shapes/quadric.h), and
the named forms that map onto it (axis +z, placed by the node transform):

==================== ====================================================== ===================
type                 surface (f > 0 is "outside": the normal's side)         clip box
==================== ====================================================== ===================
``quadric``          the 10 coefficients                                    clip_min..clip_max
``ellipsoid``        Σ ((x - center) / radii)² - 1                           the ellipsoid's box
``elliptic_cylinder`` (x/rx)² + (y/ry)² - 1                                  z_min <= z <= z_max
``cone``             (x/rx)² + (y/ry)² - ((z - apex) / (height - apex))²     z_min <= z <= z_max
``paraboloid``       (x/rx)² + (y/ry)² - z / height                          z_min <= z <= z_max
``hyperboloid1``     (x/rx)² + (y/ry)² - (z/c)² - 1        (one sheet)       z_min <= z <= z_max
``hyperboloid2``     (x/rx)² + (y/ry)² - (z/c)² + 1        (two sheets)      z_min <= z <= z_max
==================== ====================================================== ===================

For the named forms with a height range the x, y extent of the clip box is
the surface's own (its largest radius in the range), so only z clips.

uv: ``quadric`` uses (x, y) normalised to the clip box; the ellipsoid uses
the sphere's (phi / 2 pi, theta / pi) on (x - center) / radii, so it maps like
a sphere kernel scaled by the radii; the others use (phi / 2 pi, (z - z_min) /
(z_max - z_min)) with phi = atan2(y / ry, x / rx), like the cylinder kernel.

None of them can emit (no exact area sampling): area() is 0 in the core.
"""
from __future__ import annotations

import itertools

import numpy as np

from ...errors import SceneError
from .base import ShapeKernel, positive, register, vec3

NAMES = "ABCDEFGHIJ"
UV_PLANAR, UV_CYLINDRICAL, UV_SPHERICAL = 0, 1, 2
_PAD = 1e-5  # relative slack of a named form's x, y box around its largest radius


def coefficient_vector(v, what: str) -> np.ndarray:
    """10 coefficients A..J from a list of 10 numbers or a dict {"A": ..} (missing keys are 0)."""
    if isinstance(v, dict):
        bad = [k for k in v if k not in NAMES]
        if bad:
            raise SceneError(f"{what}: unknown coefficient name(s) {', '.join(map(str, bad))} (expected some of A..J)")
        v = [v.get(k, 0.0) for k in NAMES]
    if isinstance(v, str):
        raise SceneError(f"{what}: expected 10 numbers A..J or a dict of them, got {v!r}")
    try:
        a = np.asarray(v, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise SceneError(f"{what}: expected 10 numbers A..J or a dict of them, got {v!r}") from None
    if a.size != 10 or not np.all(np.isfinite(a)):
        raise SceneError(f"{what}: expected 10 finite numbers A..J, got {v!r}")
    return a


def symmetric_matrix(c) -> np.ndarray:
    """The 4x4 symmetric Q with f(x) = [x, 1] Q [x, 1]^T."""
    A, B, C, D, E, F, G, H, I, J = c
    return np.array([[A, D / 2, F / 2, G / 2], [D / 2, B, E / 2, H / 2], [F / 2, E / 2, C, I / 2], [G / 2, H / 2, I / 2, J]])


def coefficients_of(Q) -> np.ndarray:
    return np.array([Q[0, 0], Q[1, 1], Q[2, 2], 2 * Q[0, 1], 2 * Q[1, 2], 2 * Q[0, 2], 2 * Q[0, 3], 2 * Q[1, 3], 2 * Q[2, 3], Q[3, 3]])


def evaluate(c, p) -> np.ndarray:
    """f at points p (..., 3), in float64."""
    A, B, C, D, E, F, G, H, I, J = c
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    return A * x * x + B * y * y + C * z * z + D * x * y + E * y * z + F * x * z + G * x + H * y + I * z + J


def gradient(c, p) -> np.ndarray:
    A, B, C, D, E, F, G, H, I, J = c
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    return np.stack([2 * A * x + D * y + F * z + G, 2 * B * y + D * x + E * z + H, 2 * C * z + E * y + F * x + I], -1)


def range_over_cube(c) -> tuple[float, float]:
    """(min, max) of f over [-1, 1]^3: at the stationary points of f restricted
    to the cube's interior, faces, edges and corners (a quadratic's extremes on
    a box are among them; a singular restriction has its extremes on the
    boundary of that face, so it is skipped)."""
    A, B, C, D, E, F, G, H, I, J = c
    Q3 = np.array([[A, D / 2, F / 2], [D / 2, B, E / 2], [F / 2, E / 2, C]])
    g = np.array([G, H, I])
    vals = []
    for fix in itertools.product((None, -1.0, 1.0), repeat=3):
        free = [i for i in range(3) if fix[i] is None]
        x = np.array([0.0 if v is None else v for v in fix])
        if free:
            fixed = [i for i in range(3) if fix[i] is not None]
            Aff = Q3[np.ix_(free, free)]
            rhs = -(g[free] + 2 * Q3[np.ix_(free, fixed)] @ x[fixed]) / 2
            if abs(np.linalg.det(Aff)) <= 1e-12 * max(1.0, np.abs(Aff).max()) ** len(free):
                continue
            x[free] = np.linalg.solve(Aff, rhs)
            if np.any(np.abs(x) > 1):
                continue
        vals.append(float(evaluate(c, x)))
    return min(vals), max(vals)


def radii2(v, what: str) -> np.ndarray:
    """A radius (one positive number) or elliptic radii [rx, ry]."""
    if isinstance(v, (list, tuple, np.ndarray)):
        a = [positive(x, what) for x in v]
        if len(a) != 2:
            raise SceneError(f"{what}: expected a positive number or 2 positive numbers [rx, ry], got {v!r}")
        return np.array(a)
    r = positive(v, what)
    return np.array([r, r])


def finite(v, what: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(v, bool) or not np.isfinite(x):
        raise SceneError(f"{what}: expected a number, got {v!r}")
    return x


def height_range(z_min, z_max, what: str) -> tuple[float, float]:
    lo, hi = finite(z_min, f"{what} z_min"), finite(z_max, f"{what} z_max")
    if not lo < hi:
        raise SceneError(f"{what}: empty height range: z_min ({lo:g}) must be less than z_max ({hi:g})")
    return lo, hi


@register
class QuadricKernel(ShapeKernel):
    """A general quadric f = 0 clipped to [clip_min, clip_max] (object space).

    coefficients: 10 numbers A..J, or a dict of named coefficients
    ({"A": 1, "B": 1, "J": -1}; the missing ones are 0). Orientation: the
    normal is grad f (towards f > 0); flip_normals reverses it. uv: (x, y)
    normalised to the clip box."""

    type_name = "quadric"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "coefficients": {
            "x-expected": "10 numbers [A, B, C, D, E, F, G, H, I, J] or an object of named coefficients {\"A\": ...}",
            "anyOf": [
                {"type": "array", "items": {"type": "number"}, "minItems": 10, "maxItems": 10},
                {
                    "type": "object",
                    "minProperties": 1,
                    "propertyNames": {"enum": ["A", "B", "C", "D", "E", "F", "G", "H", "I", "J"]},
                    "additionalProperties": {"type": "number"}}]},
        "clip_min": {"$ref": "#/$defs/vec3"},
        "clip_max": {"$ref": "#/$defs/vec3"}}, "required": ["coefficients", "clip_min", "clip_max"]}
    core_type = "quadric"
    area_sampling = False
    fields = {"coefficients": None, "clip_min": None, "clip_max": None}

    def __init__(self, coefficients, clip_min, clip_max, flip_normals: bool = False):
        super().__init__(flip_normals)
        c = coefficient_vector(coefficients, f"{self.type_name} coefficients")
        self.coefficients = c
        self.clip_min = vec3(clip_min, f"{self.type_name} clip_min")
        self.clip_max = vec3(clip_max, f"{self.type_name} clip_max")
        ext = self.clip_max - self.clip_min
        self._setup(c, self.clip_min, self.clip_max, UV_PLANAR, -self.clip_min / np.where(ext > 0, ext, 1), 1 / np.where(ext > 0, ext, 1))

    def _setup(self, coef, lo, hi, uv_mode, uv_a, uv_s):
        """Check the clip box and the coefficients; compute the core's object
        space (clip box -> [-1, 1]^3), coefficients and uv frame there."""
        name = self.type_name
        lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        if not np.all(lo < hi):
            axis = "xyz"[int(np.argmin(hi - lo))]
            raise SceneError(f"{name}: empty clip box: clip_min {lo.tolist()} must be below clip_max {hi.tolist()} "
                             f"on every axis (not on {axis})")
        if np.all(coef[:9] == 0):
            raise SceneError(f"{name}: degenerate coefficients {coef.tolist()}: A..I are all 0, so f is constant and "
                             f"has no surface")
        centre, half = (lo + hi) / 2, (hi - lo) / 2
        T = np.eye(4)
        T[:3, :3] = np.diag(half)
        T[:3, 3] = centre
        c = coefficients_of(T.T @ symmetric_matrix(coef) @ T)
        scale = np.abs(c).max()
        if not (np.isfinite(scale) and np.abs(c[:9]).max() > 1e-12 * scale):
            raise SceneError(f"{name}: degenerate coefficients {coef.tolist()}: f is constant to within rounding "
                             f"over the clip box {lo.tolist()}..{hi.tolist()}")
        c = c / scale  # a positive factor: the orientation is kept
        fmin, fmax = range_over_cube(c)
        if not fmin < 0 < fmax:
            raise SceneError(f"{name}: the surface does not cross the clip box {lo.tolist()}..{hi.tolist()}: f is "
                             f"{'>= 0' if fmin >= 0 else '<= 0'} throughout it (coefficients {coef.tolist()})")
        c[np.abs(c) < 1e-30] = 0.0  # (relative to 1) below float32's normal range; f unchanged to rounding
        self._object_coef = np.asarray(coef, np.float64)
        self._box_matrix = T
        self._core_coef = c
        self._uv = np.concatenate([[uv_mode], uv_a + uv_s * centre, uv_s * half, [0.0]])

    # -- core interface
    def object_matrix(self) -> np.ndarray:
        return self._box_matrix.copy()

    def params(self) -> np.ndarray:
        return self._uv.astype(np.float32)

    def data(self) -> np.ndarray:
        return self._core_coef.astype(np.float32)

    # -- float64 reference (tests, tools): the surface in the kernel's object space
    @property
    def coefficient_array(self) -> np.ndarray:
        """A..J of f in the kernel's object space (float64)."""
        return self._object_coef.copy()

    @property
    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """The clip box in the kernel's object space."""
        T = self._box_matrix
        return T[:3, 3] - np.diag(T)[:3], T[:3, 3] + np.diag(T)[:3]

    def uv_frame(self, p) -> np.ndarray:
        """The uv frame q = a + s * p (see the module doc) at object-space points p (..., 3)."""
        a, s = self._uv[1:4], self._uv[4:7]
        T = self._box_matrix
        return a + s * ((np.asarray(p, np.float64) - T[:3, 3]) / np.diag(T)[:3])

    def uv(self, p) -> np.ndarray:
        """uv at object-space points p (..., 3), float64 (as the core computes it)."""
        mode = int(self._uv[0])
        q = self.uv_frame(p)
        if mode == UV_PLANAR:
            return q[..., :2]
        u = np.arctan2(q[..., 1], q[..., 0]) / (2 * np.pi)
        u = np.where(u < 0, u + 1, u)
        if mode == UV_CYLINDRICAL:
            return np.stack([u, q[..., 2]], -1)
        v = np.arccos(np.clip(q[..., 2] / np.linalg.norm(q, axis=-1), -1, 1)) / np.pi
        return np.stack([u, v], -1)


class _NamedQuadric(QuadricKernel):
    """A named quadric: builds f and the clip box from its parameters."""

    def _named(self, coef, lo, hi, uv_mode, uv_a, uv_s):
        self._setup(np.asarray(coef, np.float64), lo, hi, uv_mode, np.asarray(uv_a, np.float64), np.asarray(uv_s, np.float64))

    def _height_uv(self, r):
        """Cylindrical uv frame: (x / rx, y / ry, (z - z_min) / (z_max - z_min))."""
        dz = self.z_max - self.z_min
        return UV_CYLINDRICAL, [0.0, 0.0, -self.z_min / dz], [1 / r[0], 1 / r[1], 1 / dz]

    def _axial(self, r, k2, k1, k0, rho_max):
        """f = (x/rx)² + (y/ry)² + k2 z² + k1 z + k0 clipped to the height range
        and to the surface's own x, y extent rho_max (in units of r)."""
        coef = [1 / r[0] ** 2, 1 / r[1] ** 2, k2, 0, 0, 0, 0, 0, k1, k0]
        e = r * rho_max * (1 + _PAD)
        self._named(coef, [-e[0], -e[1], self.z_min], [e[0], e[1], self.z_max], *self._height_uv(r))


# Schema fragments the named quadrics share: radii (one, or rx and ry) and the z range they are cut to.
_RADII = {"x-expected": "a positive number or 2 positive numbers [rx, ry]",
          "anyOf": [{"type": "number", "exclusiveMinimum": 0},
                    {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 2, "maxItems": 2}]}
_Z_RANGE = {"z_min": {"$ref": "#/$defs/number"}, "z_max": {"$ref": "#/$defs/number"}}


@register
class EllipsoidKernel(_NamedQuadric):
    type_name = "ellipsoid"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "center": {"$ref": "#/$defs/vec3"},
        "radii": {
            "type": "array",
            "items": {"type": "number", "exclusiveMinimum": 0},
            "minItems": 3,
            "maxItems": 3,
            "x-expected": "3 positive numbers"}}}
    fields = {"center": [0.0, 0.0, 0.0], "radii": [1.0, 1.0, 1.0]}

    def __init__(self, center=(0.0, 0.0, 0.0), radii=(1.0, 1.0, 1.0), flip_normals: bool = False):
        ShapeKernel.__init__(self, flip_normals)
        self.center = vec3(center, "ellipsoid center")
        r = vec3(radii, "ellipsoid radii")
        if not np.all(r > 0):
            raise SceneError(f"ellipsoid radii: expected 3 positive numbers, got {radii!r}")
        self.radii = r
        c = self.center
        inv2 = 1 / r ** 2
        coef = [inv2[0], inv2[1], inv2[2], 0, 0, 0, -2 * c[0] * inv2[0], -2 * c[1] * inv2[1], -2 * c[2] * inv2[2],
                float(np.sum(c * c * inv2)) - 1]
        e = r * (1 + _PAD)
        self._named(coef, c - e, c + e, UV_SPHERICAL, -c / r, 1 / r)


@register
class EllipticCylinderKernel(_NamedQuadric):
    type_name = "elliptic_cylinder"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "radius": _RADII,
        **_Z_RANGE}}
    fields = {"radius": 1.0, "z_min": 0.0, "z_max": 1.0}

    def __init__(self, radius=1.0, z_min=0.0, z_max=1.0, flip_normals: bool = False):
        ShapeKernel.__init__(self, flip_normals)
        r = radii2(radius, "elliptic_cylinder radius")
        self.radius = radius if isinstance(radius, (int, float)) else r
        self.z_min, self.z_max = height_range(z_min, z_max, "elliptic_cylinder")
        self._axial(r, 0.0, 0.0, -1.0, 1.0)


@register
class ConeKernel(_NamedQuadric):
    """Double cone with its apex at (0, 0, apex), radius `radius` at z = height."""
    type_name = "cone"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "radius": _RADII,
        "height": {"$ref": "#/$defs/number"},
        "apex": {"$ref": "#/$defs/number"},
        **_Z_RANGE}}
    fields = {"radius": 1.0, "height": 1.0, "apex": 0.0, "z_min": 0.0, "z_max": 1.0}

    def __init__(self, radius=1.0, height=1.0, apex=0.0, z_min=0.0, z_max=1.0, flip_normals: bool = False):
        ShapeKernel.__init__(self, flip_normals)
        r = radii2(radius, "cone radius")
        self.radius = radius if isinstance(radius, (int, float)) else r
        self.height, self.apex = finite(height, "cone height"), finite(apex, "cone apex")
        if self.height == self.apex:
            raise SceneError(f"cone: height ({self.height:g}) must differ from apex ({self.apex:g}): the radius is "
                             f"given at that height")
        self.z_min, self.z_max = height_range(z_min, z_max, "cone")
        k = 1 / (self.height - self.apex) ** 2
        a = self.apex
        rho = np.sqrt(k) * max(abs(self.z_min - a), abs(self.z_max - a))
        self._axial(r, -k, 2 * a * k, -a * a * k, rho)


@register
class ParaboloidKernel(_NamedQuadric):
    """Apex at the origin, opening towards +z, radius `radius` at z = height."""
    type_name = "paraboloid"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "radius": _RADII,
        "height": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"},
        **_Z_RANGE}}
    fields = {"radius": 1.0, "height": 1.0, "z_min": 0.0, "z_max": 1.0}

    def __init__(self, radius=1.0, height=1.0, z_min=0.0, z_max=1.0, flip_normals: bool = False):
        ShapeKernel.__init__(self, flip_normals)
        r = radii2(radius, "paraboloid radius")
        self.radius = radius if isinstance(radius, (int, float)) else r
        self.height = positive(height, "paraboloid height")
        self.z_min, self.z_max = height_range(z_min, z_max, "paraboloid")
        if self.z_min < 0:
            raise SceneError(f"paraboloid: z_min ({self.z_min:g}) must be >= 0: the surface lies in z >= 0 "
                             f"(apex at the origin)")
        self._axial(r, 0.0, -1 / self.height, 0.0, np.sqrt(self.z_max / self.height))


@register
class Hyperboloid1Kernel(_NamedQuadric):
    """One sheet: (x/rx)² + (y/ry)² - (z/c)² = 1 (waist radius `radius` at z = 0)."""
    type_name = "hyperboloid1"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "radius": _RADII,
        "c": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"},
        **_Z_RANGE}}
    fields = {"radius": 1.0, "c": 1.0, "z_min": -1.0, "z_max": 1.0}

    def __init__(self, radius=1.0, c=1.0, z_min=-1.0, z_max=1.0, flip_normals: bool = False):
        ShapeKernel.__init__(self, flip_normals)
        r = radii2(radius, "hyperboloid1 radius")
        self.radius = radius if isinstance(radius, (int, float)) else r
        self.c = positive(c, "hyperboloid1 c")
        self.z_min, self.z_max = height_range(z_min, z_max, "hyperboloid1")
        zm = max(abs(self.z_min), abs(self.z_max))
        self._axial(r, -1 / self.c ** 2, 0.0, -1.0, np.sqrt(1 + (zm / self.c) ** 2))


@register
class Hyperboloid2Kernel(_NamedQuadric):
    """Two sheets: (z/c)² - (x/rx)² - (y/ry)² = 1 (apexes at z = ±c)."""
    type_name = "hyperboloid2"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "radius": _RADII,
        "c": {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"},
        **_Z_RANGE}}
    fields = {"radius": 1.0, "c": 1.0, "z_min": -2.0, "z_max": 2.0}

    def __init__(self, radius=1.0, c=1.0, z_min=-2.0, z_max=2.0, flip_normals: bool = False):
        ShapeKernel.__init__(self, flip_normals)
        r = radii2(radius, "hyperboloid2 radius")
        self.radius = radius if isinstance(radius, (int, float)) else r
        self.c = positive(c, "hyperboloid2 c")
        self.z_min, self.z_max = height_range(z_min, z_max, "hyperboloid2")
        zm = max(abs(self.z_min), abs(self.z_max))
        if zm <= self.c:
            raise SceneError(f"hyperboloid2: the height range [{self.z_min:g}, {self.z_max:g}] holds no surface: "
                             f"the sheets lie at |z| >= c = {self.c:g}")
        self._axial(r, -1 / self.c ** 2, 0.0, 1.0, np.sqrt((zm / self.c) ** 2 - 1))
