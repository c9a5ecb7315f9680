"""Ray sets for bench/suite.py's traversal comparison, and the ray file that hands them to the Embree side
(bench/embree/embree_rays.cpp). Generated in NumPy and by hybridgi's host ray queries, never timed.

Per scene (the same arrays go to both sides):
  primary    camera rays through the pixel centres of the scene camera (800x600 unless --rays asks for
             fewer; the resolution shrinks, keeping the aspect), ordered in 4x2 pixel tiles so that 8
             consecutive rays are neighbours (Embree's 8-ray packets);
  secondary  diffuse second-bounce rays: at each primary hit, a cosine-distributed direction (Malley's
             method) around the geometric normal turned towards the viewer, the origin offset along it;
  shadow     segments from the same offset hit points to points sampled uniformly by area on the
             scene's emitters (rectangles, spheres, disks, triangle meshes), tmax = (1 - 1e-3) x the
             distance, so the light itself is not hit; any-hit query.

Ray file (little-endian; magic + version "HGRAYS01"):
  char magic[8]; u64 nverts; u64 ntris; u32 nsets; u32 reserved (0)
  f32 positions[nverts][3]; u32 indices[ntris][3]
  per set: char name[16] (NUL-padded ASCII); u32 flags (FLAG_COHERENT = 1: also timed as 8-ray
           packets; FLAG_ANY = 2: any-hit query, else closest hit); u32 reserved (0); u64 nrays;
           f32 origins[n][3]; f32 directions[n][3] (unit length); f32 tmax[n] (inf: unbounded)
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAGIC = b"HGRAYS01"
FLAG_COHERENT, FLAG_ANY = 1, 2
_HEADER = struct.Struct("<8sQQII")
_SET = struct.Struct("<16sIIQ")


@dataclass
class RaySet:
    name: str
    origins: np.ndarray
    directions: np.ndarray
    tmax: np.ndarray
    flags: int = 0

    def __post_init__(self):
        self.origins = np.ascontiguousarray(self.origins, np.float32).reshape(-1, 3)
        self.directions = np.ascontiguousarray(self.directions, np.float32).reshape(-1, 3)
        self.tmax = np.ascontiguousarray(np.broadcast_to(np.asarray(self.tmax, np.float32), (len(self.origins),)))
        if len(self.directions) != len(self.origins):
            raise ValueError(f"ray set {self.name!r}: {len(self.origins)} origins, {len(self.directions)} directions")
        if len(self.name.encode("ascii")) > 16:
            raise ValueError(f"ray set name {self.name!r}: at most 16 ASCII characters")

    @property
    def query(self) -> str:
        return "any" if self.flags & FLAG_ANY else "closest"


@dataclass
class RayFile:
    positions: np.ndarray
    indices: np.ndarray
    sets: list[RaySet] = field(default_factory=list)


def write_rays(path, positions, indices, sets) -> None:
    positions = np.ascontiguousarray(positions, np.float32).reshape(-1, 3)
    indices = np.ascontiguousarray(indices, np.uint32).reshape(-1, 3)
    if len(indices) and int(indices.max()) >= len(positions):
        raise ValueError(f"{path}: triangle index {int(indices.max())} out of range ({len(positions)} vertices)")
    with open(path, "wb") as f:
        f.write(_HEADER.pack(MAGIC, len(positions), len(indices), len(sets), 0))
        f.write(positions.tobytes())
        f.write(indices.tobytes())
        for s in sets:
            f.write(_SET.pack(s.name.encode("ascii"), s.flags, 0, len(s.origins)))
            f.write(s.origins.tobytes())
            f.write(s.directions.tobytes())
            f.write(s.tmax.tobytes())


def read_rays(path) -> RayFile:
    """The reader of the same format (embree_rays.cpp has its own in C++); errors name the file."""
    data = Path(path).read_bytes()
    pos = 0

    def take(nbytes):
        nonlocal pos
        if pos + nbytes > len(data):
            raise ValueError(f"{path}: file ends early at byte {len(data)} (needs {pos + nbytes})")
        b = data[pos:pos + nbytes]
        pos += nbytes
        return b

    magic, nv, nt, nsets, _ = _HEADER.unpack(take(_HEADER.size))
    if magic != MAGIC:
        raise ValueError(f"{path}: not a HGRAYS01 ray file (magic {magic!r})")
    p = np.frombuffer(take(12 * nv), np.float32).reshape(-1, 3)
    i = np.frombuffer(take(12 * nt), np.uint32).reshape(-1, 3)
    sets = []
    for _ in range(nsets):
        name, flags, _, n = _SET.unpack(take(_SET.size))
        o = np.frombuffer(take(12 * n), np.float32).reshape(-1, 3)
        d = np.frombuffer(take(12 * n), np.float32).reshape(-1, 3)
        t = np.frombuffer(take(4 * n), np.float32)
        sets.append(RaySet(name.rstrip(b"\0").decode("ascii"), o, d, t, flags))
    if pos != len(data):
        raise ValueError(f"{path}: {len(data) - pos} bytes after the last ray set")
    return RayFile(p, i, sets)


# ------------------------------------------------------------------ generation
def tile_order(width: int, height: int, tw: int = 4, th: int = 2) -> np.ndarray:
    """Pixel indices (row-major y * width + x) in tw x th tiles, tiles row by row."""
    y, x = np.divmod(np.arange(width * height), width)
    key = ((y // th) * ((width + tw - 1) // tw) + x // tw) * (tw * th) + (y % th) * tw + x % tw
    return np.argsort(key, kind="stable")


def camera_rays(cam, width: int, height: int):
    """Rays through the pixel centres (camera/perspective.h's convention, as tests/test_fig8.py), tiled."""
    from types import SimpleNamespace

    from hybridgi.render import camera_tangents
    tx, ty = camera_tangents(SimpleNamespace(width=width, height=height, fov=cam.fov, fov_axis=cam.fov_axis))
    fy, fx = np.meshgrid((np.arange(height) + 0.5) / height, (np.arange(width) + 0.5) / width, indexing="ij")
    dc = np.stack([(1 - 2 * fx) * tx, (1 - 2 * fy) * ty, np.ones_like(fx)], -1).reshape(-1, 3)
    d = dc @ np.asarray(cam.to_world, np.float64)[:3, :3].T
    d /= np.linalg.norm(d, axis=1)[:, None]
    o = np.broadcast_to(np.asarray(cam.to_world, np.float64)[:3, 3], d.shape)
    order = tile_order(width, height)
    return o[order].astype(np.float32), d[order].astype(np.float32)


def cosine_around(n: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Cosine-distributed unit directions about unit normals n (N, 3) from uniforms u (N, 2): Malley's
    method (a uniform disk point lifted to the hemisphere), the frame of Duff et al. 2017."""
    n = np.asarray(n, np.float64).reshape(-1, 3)
    u1, u2 = np.asarray(u, np.float64)[:, 0], np.asarray(u, np.float64)[:, 1]
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    lx, ly, lz = r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0.0, 1 - u1))
    s = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (s + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1 + s * n[:, 0] ** 2 * a, s * b, -s * n[:, 0]], -1)
    bt = np.stack([b, s + n[:, 1] ** 2 * a, -n[:, 1]], -1)
    d = lx[:, None] * t + ly[:, None] * bt + lz[:, None] * n
    return d / np.linalg.norm(d, axis=1)[:, None]


def _emitter_samples(scene, n: int, rng) -> np.ndarray:
    """n points uniform by area over the scene's area emitters (a light chosen in proportion to its area)."""
    pieces = []  # (area, sampler(k) -> (k, 3) points)
    for node in scene.nodes():
        if getattr(node, "emitter", None) is None or node.kernel is None:
            continue
        k = node.kernel
        kind = getattr(k, "type_name", None)
        if hasattr(k, "positions") and hasattr(k, "indices"):  # a triangle mesh
            M = node.world_transform()
            P = np.asarray(k.positions, np.float64) @ M[:3, :3].T + M[:3, 3]
            tri = P[np.asarray(k.indices, np.int64)]
            areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)

            def mesh(m, tri=tri, cdf=np.cumsum(areas) / areas.sum()):
                t = tri[np.minimum(np.searchsorted(cdf, rng.random(m)), len(tri) - 1)]
                u, v = rng.random(m), rng.random(m)
                flip = u + v > 1
                u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
                return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
            pieces.append((areas.sum(), mesh))
            continue
        M = node.world_transform() @ k.object_matrix()
        if kind == "rectangle":  # object space [-1, 1]^2 at z = 0
            def sample(m, M=M):
                q = np.stack([rng.uniform(-1, 1, m), rng.uniform(-1, 1, m), np.zeros(m)], -1)
                return q @ M[:3, :3].T + M[:3, 3]
            area = 4 * np.linalg.norm(np.cross(M[:3, 0], M[:3, 1]))
        elif kind == "disk":  # unit disk at z = 0
            def sample(m, M=M):
                r, phi = np.sqrt(rng.random(m)), 2 * np.pi * rng.random(m)
                q = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros(m)], -1)
                return q @ M[:3, :3].T + M[:3, 3]
            area = math.pi * np.linalg.norm(np.cross(M[:3, 0], M[:3, 1]))
        elif kind == "sphere":  # unit sphere; area exact for a uniform scale
            def sample(m, M=M):
                q = rng.normal(size=(m, 3))
                q /= np.linalg.norm(q, axis=1)[:, None]
                return q @ M[:3, :3].T + M[:3, 3]
            area = 4 * math.pi * abs(np.linalg.det(M[:3, :3])) ** (2 / 3)
        else:
            raise ValueError(f"emitter '{node.name}': no area sampling here for kind {kind!r}")
        pieces.append((area, sample))
    if not pieces:
        raise ValueError(f"scene '{scene.name}': no area emitter to aim shadow rays at")
    areas = np.array([a for a, _ in pieces])
    counts = rng.multinomial(n, areas / areas.sum())
    pts = np.concatenate([s(int(c)) for (_, s), c in zip(pieces, counts) if c] or [np.zeros((0, 3))])
    return pts[rng.permutation(len(pts))] if len(pieces) > 1 else pts


def make_ray_sets(session, scene, n_primary: int = 800 * 600, seed: int = 1) -> tuple[list[RaySet], dict]:
    """The three ray sets of a scene through `session` (its host hooks give hit points and geometric
    normals of any shape kind); returns them and a dict of what was made (resolution, hits)."""
    from hybridgi._core import testing
    rng = np.random.default_rng(seed)
    aspect = 800 / 600
    h = max(2, 2 * int(round(math.sqrt(n_primary / aspect) / 2)))  # whole 4x2 tiles: packets of 8 neighbours
    w = max(4, 4 * int(round(h * aspect / 4)))
    if n_primary >= 800 * 600:
        w, h = 800, 600
    o, d = camera_rays(scene.camera, w, h)
    t, _, p, ng = testing.surfaces(session._core, o, d, np.full(len(o), np.inf, np.float32))[:4]
    hit = np.isfinite(t)
    p, ng, dh = p[hit].astype(np.float64), ng[hit].astype(np.float64), d[hit].astype(np.float64)
    ng /= np.maximum(np.linalg.norm(ng, axis=1), 1e-30)[:, None]
    ng *= np.where(np.einsum("ij,ij->i", ng, dh) > 0, -1.0, 1.0)[:, None]  # towards the viewer
    lo, hi = p.min(0) if len(p) else np.zeros(3), p.max(0) if len(p) else np.ones(3)
    eps = 1e-4 * max(float(np.linalg.norm(hi - lo)), 1e-3)  # scale-aware offset along the normal
    org = p + eps * ng
    sec_d = cosine_around(ng, rng.random((len(ng), 2)))
    target = _emitter_samples(scene, len(org), rng)
    seg = target - org
    dist = np.linalg.norm(seg, axis=1)
    ok = dist > 10 * eps
    sd = seg[ok] / dist[ok, None]
    sets = [RaySet("primary", o, d, np.inf, FLAG_COHERENT),
            RaySet("secondary", org, sec_d, np.inf, 0),
            RaySet("shadow", org[ok], sd, (1 - 1e-3) * dist[ok], FLAG_COHERENT | FLAG_ANY)]
    return sets, {"width": w, "height": h, "primary_hits": int(hit.sum())}
