"""Bicubic Bezier patch kernel: N patches of 4x4 control points, ray traced directly
(cpp/include/hybridgi/shapes/bezier.h); the Utah teapot is the classic example.

S(u, v) = sum_ij B_i(v) B_j(u) P[4 i + j] with the cubic Bernstein basis B: u
runs along a row of the 16 points, v across rows. The normal is
cross(dS/du, dS/dv) (``flip_normals`` reverses it). uv is the patch's own (u, v).
"""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from .base import ShapeKernel, register

MAX_LEVEL = 6  # the core's BezierShape::kMaxLevel


def _auto_level(n_patches: int) -> int:
    # Sub-patches are the BVH's primitives: about 2000 of them (teapot: 32 x 4^3)
    # lets the BVH cull well while each stays nearly flat; the core refines
    # further inside a sub-patch (bench/shapes/bezier.py measures the choice).
    level = 0
    while level < 4 and n_patches * 4 ** (level + 1) <= 2048:
        level += 1
    return max(level, 1)


@register
class BezierKernel(ShapeKernel):
    type_name = "bezier"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "file": {
            "type": "string",
            "minLength": 1,
            "x-expected": "a path to a Bezier patch file (teapot or .bpt format)"},
        "patches": {
            "type": "array",
            "minItems": 1,
            "items": {"type": "array", "minItems": 4, "maxItems": 16},
            "x-expected": "a list of patches, each 16 control points [x, y, z] (or 4 rows of 4)"},
        "subdivision": {"type": "integer", "minimum": 0, "maximum": 6, "x-expected": "an integer 0..6"}}}
    area_sampling = False  # no area sampling: emits only where rays hit it
    fields = {"file": None, "patches": None, "subdivision": None}
    path_fields = ("file",)  # resolved against the scene file's folder by the JSON loader

    def __init__(self, control_points, subdivision=None, flip_normals: bool = False, source: str = "bezier"):
        super().__init__(flip_normals)
        try:
            cp = np.asarray(control_points, dtype=np.float64)
        except (TypeError, ValueError):
            raise SceneError(f"{source}: control points must be numbers (N patches of 16 points x, y, z)") from None
        if cp.ndim == 4 and cp.shape[1:] == (4, 4, 3):
            cp = cp.reshape(-1, 16, 3)
        if cp.ndim != 3 or cp.shape[1:] != (16, 3) or len(cp) == 0:
            raise SceneError(f"{source}: expected control points of shape (N, 16, 3) or (N, 4, 4, 3) with N >= 1, "
                             f"got {cp.shape}")
        if not np.all(np.isfinite(cp)) or not np.all(np.abs(cp) < 1e30):
            raise SceneError(f"{source}: control points contain NaN or infinity")
        if subdivision is None:
            subdivision = _auto_level(len(cp))
        if isinstance(subdivision, bool) or not isinstance(subdivision, (int, np.integer)) or not 0 <= subdivision <= MAX_LEVEL:
            raise SceneError(f"{source}: subdivision must be an integer 0..{MAX_LEVEL} (sub-patches per patch: 4^subdivision), "
                             f"got {subdivision!r}")
        if len(cp) * 4 ** int(subdivision) >= 2 ** 30:
            raise SceneError(f"{source}: {len(cp)} patches x 4^{subdivision} sub-patches are too many primitives")
        self.control_points = cp
        self.subdivision = int(subdivision)
        self.source = source

    @classmethod
    def from_file(cls, path, subdivision=None, flip_normals: bool = False) -> "BezierKernel":
        from ...codecs.bezier_patches import read_patches
        return cls(read_patches(path), subdivision, flip_normals, source=str(path))

    @classmethod
    def from_spec(cls, spec: dict, where: str) -> "BezierKernel":
        unknown = set(spec) - set(cls.fields) - {"type", "flip_normals"}
        if unknown:
            raise SceneError(f"{where}: unknown field(s) {', '.join(sorted(unknown))} for a 'bezier' kernel "
                             f"(expected: file or patches, subdivision, flip_normals)")
        if ("file" in spec) == ("patches" in spec):
            raise SceneError(f"{where}: a 'bezier' kernel needs exactly one of 'file' (a patch file) or 'patches' "
                             "(a list of patches, each 16 control points [x, y, z])")
        kw = dict(subdivision=spec.get("subdivision"), flip_normals=spec.get("flip_normals", False))
        if "file" in spec:
            try:
                return cls.from_file(spec["file"], **kw)
            except SceneError as e:
                raise SceneError(f"{where}.file: {e}") from None
        return cls(spec["patches"], source=f"{where}.patches", **kw)

    def spec(self) -> dict:
        d = {"type": self.type_name, "patches": self.control_points.tolist(), "subdivision": self.subdivision}
        if self.flip_normals:
            d["flip_normals"] = True
        return d

    def params(self) -> np.ndarray:
        p = np.zeros(8, np.float32)
        p[0], p[1] = len(self.control_points), self.subdivision
        return p

    def data(self) -> np.ndarray:
        """Per sub-patch in the core's order: its control net (48 floats) and the net's
        box (lo, hi: 6 floats), float32, flat."""
        cp = self.control_points.astype(np.float32).astype(np.float64)  # the surface the core sees
        nets = subdivide(cp, self.subdivision).astype(np.float32)
        return np.concatenate([nets.reshape(-1, 48), nets.min(axis=1), nets.max(axis=1)], axis=1).reshape(-1)

    @property
    def num_patches(self) -> int:
        return len(self.control_points)

    # ------------------------------------------------------------ evaluation (float64, host side)
    def evaluate(self, patch, u, v, derivatives: bool = False):
        """S(u, v) of patches `patch` (arrays broadcast together), float64; with
        derivatives also dS/du and dS/dv."""
        patch, u, v = np.broadcast_arrays(np.asarray(patch), np.asarray(u, np.float64), np.asarray(v, np.float64))
        P = self.control_points[patch].reshape(patch.shape + (4, 4, 3))
        bu, dbu = bernstein(u)
        bv, dbv = bernstein(v)
        S = np.einsum("...i,...j,...ijk->...k", bv, bu, P)
        if not derivatives:
            return S
        return S, np.einsum("...i,...j,...ijk->...k", bv, dbu, P), np.einsum("...i,...j,...ijk->...k", dbv, bu, P)

    def normal(self, patch, u, v):
        """Unit normals cross(dS/du, dS/dv) (flipped with flip_normals); at a pole
        (a collapsed edge) the limit from inside the patch, as the core computes it."""
        patch, u, v = np.broadcast_arrays(np.asarray(patch), np.asarray(u, np.float64), np.asarray(v, np.float64))
        _, su, sv = self.evaluate(patch, u, v, derivatives=True)
        n = np.cross(su, sv)
        scale = (su * su).sum(-1) + (sv * sv).sum(-1)
        bad = (n * n).sum(-1) <= 1e-20 * scale * scale
        if np.any(bad):  # step a little towards the patch centre
            for h in (1e-6, 1e-4):
                pb, ub, vb = patch[bad], u[bad], v[bad]
                _, su2, sv2 = self.evaluate(pb, ub + h * (0.5 - ub), vb + h * (0.5 - vb), derivatives=True)
                n[bad] = np.cross(su2, sv2)
                bad = (n * n).sum(-1) <= 0
                if not np.any(bad):
                    break
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        return -n if self.flip_normals else n

    def tessellate(self, n: int = 16, source: str | None = None):
        """A triangle MeshKernel of the patches: an n x n grid per patch with the
        exact positions, normals and uvs at the grid points; vertices of shared
        edges welded, triangles collapsed at poles dropped."""
        from ..graph import MeshKernel
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise SceneError(f"tessellate: n must be a positive integer, got {n!r}")
        N = self.num_patches
        g = np.linspace(0.0, 1.0, n + 1)
        vv, uu = np.meshgrid(g, g, indexing="ij")           # (n+1, n+1), row = v
        pp = np.repeat(np.arange(N), (n + 1) ** 2).reshape(N, n + 1, n + 1)
        uu, vv = np.broadcast_to(uu, pp.shape), np.broadcast_to(vv, pp.shape)
        pos = self.evaluate(pp, uu, vv).reshape(-1, 3)
        nrm = self.normal(pp, uu, vv).reshape(-1, 3)
        uvs = np.stack([uu, vv], -1).reshape(-1, 2)
        # cells (i, j) -> two triangles, counter-clockwise about cross(Su, Sv)
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        base = (np.arange(N)[:, None, None] * (n + 1) ** 2 + i * (n + 1) + j).reshape(-1)
        a, b, c, d = base, base + 1, base + n + 2, base + n + 1
        tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        # weld: identical points (to ~1e-12 of the object's size) become one vertex
        scale = max(np.abs(pos).max(), 1e-30)
        _, first, inv = np.unique(np.round(pos / scale, 12), axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
        nsum = np.zeros((len(first), 3))
        np.add.at(nsum, inv, nrm)
        nl = np.linalg.norm(nsum, axis=1, keepdims=True)
        nsum = np.where(nl > 0, nsum / np.maximum(nl, 1e-300), nrm[first])
        tris = inv[tris]
        keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
        tris = tris[keep]
        if self.flip_normals:
            tris = tris[:, ::-1]
        return MeshKernel(pos[first], tris, normals=nsum, uvs=uvs[first], source=source or f"{self.source} (tessellated)")


def bernstein(t):
    """Cubic Bernstein basis and its derivative at t (float64), shape t.shape + (4,)."""
    t = np.asarray(t, np.float64)
    s = 1.0 - t
    b = np.stack([s ** 3, 3 * t * s ** 2, 3 * t ** 2 * s, t ** 3], -1)
    db = np.stack([-3 * s ** 2, 3 * s * (s - 2 * t), 3 * t * (2 * s - t), 3 * t ** 2], -1)
    return b, db



def _mix(p, q, t):
    return p * (1.0 - t) + q * t  # exact at t = 0 and 1, so boundary points are reproduced exactly


def _restrict(c, a, b):
    """Control points of the cubics c[..., 4, :] (axis -2) restricted to [a, b] (arrays
    broadcasting over the leading axes): the blossom values f(a,a,a), f(a,a,b), f(a,b,b),
    f(b,b,b) (Ramshaw 1989), as the core's restrict_cubic."""
    a, b = a[..., None, None], b[..., None, None]
    p0, p1, p2, p3 = (c[..., k:k + 1, :] for k in range(4))
    a0, a1, a2 = _mix(p0, p1, a), _mix(p1, p2, a), _mix(p2, p3, a)
    aa0, aa1 = _mix(a0, a1, a), _mix(a1, a2, a)
    b0, b1, b2 = _mix(p0, p1, b), _mix(p1, p2, b), _mix(p2, p3, b)
    bb0, bb1 = _mix(b0, b1, b), _mix(b1, b2, b)
    return np.concatenate([_mix(aa0, aa1, a), _mix(aa0, aa1, b), _mix(bb0, bb1, a), _mix(bb0, bb1, b)], axis=-2)


def subdivide(cp, level: int) -> np.ndarray:
    """Exact control nets (N * 4^level, 16, 3) of the sub-patches of the patches cp
    (N, 16, 3) on the regular 2^level x 2^level uv grid, sub-patch index
    patch * 4^level + iv * 2^level + iu (float64 blossoming)."""
    cp = np.asarray(cp, np.float64)
    n, k = len(cp), 2 ** level
    g = np.arange(k + 1) / k
    iv, iu = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    iv, iu = iv.reshape(-1), iu.reshape(-1)
    P = np.broadcast_to(cp.reshape(n, 1, 4, 4, 3), (n, k * k, 4, 4, 3))
    rows = _restrict(P, np.broadcast_to(g[iu], (n, k * k))[..., None], np.broadcast_to(g[iu + 1], (n, k * k))[..., None])
    cols = _restrict(np.swapaxes(rows, 2, 3), np.broadcast_to(g[iv], (n, k * k))[..., None],
                     np.broadcast_to(g[iv + 1], (n, k * k))[..., None])
    return np.swapaxes(cols, 2, 3).reshape(n * k * k, 16, 3)
