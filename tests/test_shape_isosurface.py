"""Isosurfaces of trilinear grids (shapes/isosurface.h, scene/analytic/isosurface.py)
against a float64 brute-force reference: dense ray marching of the same
trilinear interpolant (1/16 cell steps) with bisection at the first sign change.
The fields are generated here: a sphere distance field, a torus on a
non-cubic anisotropic rotated grid, a smooth random field, and a small
uint8 'skull-like' shell whose samples often equal iso exactly."""
import json

import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from hybridgi.errors import SceneError
from hybridgi.scene.analytic.isosurface import IsosurfaceKernel
from hybridgi.scene.analytic.sphere import SphereKernel

RAY_EPS = 8.940697e-05  # shapes/mesh.h kRayEpsilon: the integrator's offset rule
SHAPE_PRIM_BIT = 1 << 31  # hits on shape primitives carry this bit in prim


# ---------------------------------------------------------------- fields
def grid_xyz(nx, ny, nz):
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return x.astype(np.float64), y.astype(np.float64), z.astype(np.float64)


def rotation(axis, deg):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    t = np.radians(deg)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K
    return m


def smooth_noise(rng, shape, width):
    """White noise low-passed by a Gaussian in Fourier space, unit variance."""
    w = rng.normal(size=shape)
    k = np.meshgrid(*[np.fft.fftfreq(n) for n in shape], indexing="ij")
    f = np.real(np.fft.ifftn(np.fft.fftn(w) * np.exp(-2 * (np.pi * width) ** 2 * sum(x * x for x in k))))
    return f / f.std()


def skull_like(rng, nx=44, ny=52, nz=40):
    """uint8 'CT' of a thick ellipsoidal shell (bone ~200) with two eye sockets and
    a foramen cut out, soft tissue ~60 inside, air 0, plus noise: a closed surface
    with holes, thin walls and flat-valued plateaus (many samples == iso)."""
    x, y, z = grid_xyz(nx, ny, nz)
    c = np.array([nx, ny, nz]) / 2 - 0.5
    r = np.sqrt(((x - c[0]) / 18) ** 2 + ((y - c[1]) / 22) ** 2 + ((z - c[2]) / 16) ** 2)
    shell = np.clip(1 - np.abs(r - 0.85) / 0.09, 0, 1)
    inner = r < 0.78
    v = 200 * shell + 60 * inner
    for ex in (-7, 7):  # eye sockets
        v[(x - c[0] - ex) ** 2 + (y - c[1] - 19) ** 2 + (z - c[2] - 3) ** 2 < 36] = 0
    v[(x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2] + 14) ** 2 < 25] = 0  # foramen
    v += 12 * smooth_noise(rng, v.shape, 1.5)
    return np.clip(np.round(v), 0, 255).astype(np.uint8)


def make_field(name, rng):
    """(volume (z, y, x), kernel kwargs, node transform)."""
    if name == "sphere":  # distance field, inside below iso: flip_normals
        x, y, z = grid_xyz(29, 29, 29)
        f = np.sqrt((x - 14.2) ** 2 + (y - 13.9) ** 2 + (z - 14.1) ** 2) - 9.3
        return f.astype(np.float32), dict(iso=0.0, flip_normals=True), None
    if name == "torus":  # partial bricks, anisotropic spacing, moved and rotated
        x, y, z = grid_xyz(41, 30, 19)
        q = np.sqrt((x - 20) ** 2 + (y - 14.5) ** 2) - 13.0
        f = 4.5 - np.sqrt(q ** 2 + (z - 9) ** 2)  # positive inside
        m = rotation([1, 2, 0.5], 37.0)
        m[:3, 3] = [0.3, -1.0, 2.0]
        return f.astype(np.float32), dict(iso=0.0, spacing=(0.05, 0.07, 0.11), origin=(-1, -1, -1)), m
    if name == "random":  # many components and saddles
        f = smooth_noise(rng, (34, 36, 33), 2.0)
        return f.astype(np.float32), dict(iso=0.3, brick=4), None
    if name == "skull":  # uint8 with plateaus exactly at iso
        return skull_like(rng), dict(iso=60.0, brick=16, spacing=(1.0, 1.0, 1.2)), None
    raise ValueError(name)


def scene_of(kernel, transform=None, extra=()):
    root = hg.Node("root")
    root.add_child(hg.Node("iso", kernel=kernel, transform=transform, material=hg.Material("m")))
    for n in extra:
        root.add_child(n)
    return hg.Scene(root, camera=hg.Camera(width=8, height=8))


class Field:
    """A kernel in a (CPU) session plus the float64 reference in its index space: its tests call the
    core's host hooks (surfaces, bvh_arrays) next to the ray queries."""

    def __init__(self, volume, transform=None, **kw):
        self.kernel = IsosurfaceKernel(volume, **kw)
        self.session = hg.Session(scene_of(self.kernel, transform), device="cpu")
        self.M = (np.eye(4) if transform is None else transform) @ self.kernel.object_matrix()
        self.Minv = np.linalg.inv(self.M)
        self.g = volume.astype(np.float32).astype(np.float64) - float(np.float32(kw["iso"]))
        self.flat = self.g.ravel()
        self.n = np.array(self.kernel.dims)
        self.flip = kw.get("flip_normals", False)
        self.scale = float(self.g.max() - self.g.min())
        g = self.g  # the 8 samples of every cell, bit 0 of the column = x, bit 1 = y, bit 2 = z
        self.cellv = np.stack([g[dz:g.shape[0] - 1 + dz, dy:g.shape[1] - 1 + dy, dx:g.shape[2] - 1 + dx].ravel()
                               for dz in (0, 1) for dy in (0, 1) for dx in (0, 1)], axis=1)

    # ---- world <-> index space (t is shared: the map is affine)
    def to_index(self, o, d):
        o = o.astype(np.float64) @ self.Minv[:3, :3].T + self.Minv[:3, 3]
        return o, d.astype(np.float64) @ self.Minv[:3, :3].T

    def to_world(self, p):
        return p @ self.M[:3, :3].T + self.M[:3, 3]

    def cells(self, P):
        P = np.clip(P, 0, self.n - 1)
        c = np.minimum(np.floor(P).astype(np.int64), self.n - 2)
        return c, P - c

    def corners(self, c):
        nx, ny = self.n[0] - 1, self.n[1] - 1
        return self.cellv[c[:, 0] + nx * (c[:, 1] + ny * c[:, 2])].T

    def value(self, P):
        c, l = self.cells(P)
        v = self.corners(c)
        x, y, z = l[:, 0], l[:, 1], l[:, 2]
        ex = [v[k] + x * (v[k + 1] - v[k]) for k in (0, 2, 4, 6)]
        ey = [ex[0] + y * (ex[1] - ex[0]), ex[2] + y * (ex[3] - ex[2])]
        return ey[0] + z * (ey[1] - ey[0])

    def gradient(self, P, cell=None):
        c, l = self.cells(P) if cell is None else (cell, P - cell)
        v = self.corners(c)
        x, y, z = l[:, 0], l[:, 1], l[:, 2]
        lerp = lambda a, b, s: a + s * (b - a)
        gx = lerp(lerp(v[1] - v[0], v[3] - v[2], y), lerp(v[5] - v[4], v[7] - v[6], y), z)
        gy = lerp(lerp(v[2] - v[0], v[3] - v[1], x), lerp(v[6] - v[4], v[7] - v[5], x), z)
        gz = lerp(lerp(v[4] - v[0], v[5] - v[1], x), lerp(v[6] - v[2], v[7] - v[3], x), y)
        return np.stack([gx, gy, gz], axis=1)

    def world_normal(self, P, cell=None):
        n = -self.gradient(P, cell) @ self.Minv[:3, :3]  # inverse transpose
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return -n if self.flip else n

    def box_clip(self, o, d, tmax):
        lo, hi = np.zeros(3), (self.n - 1).astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (lo - o) / d, (hi - o) / d
        tn = np.where(d == 0, np.where((o >= lo) & (o <= hi), -np.inf, np.inf), np.minimum(t0, t1))
        tf = np.where(d == 0, np.where((o >= lo) & (o <= hi), np.inf, -np.inf), np.maximum(t0, t1))
        return np.maximum(tn.max(1), 0), np.minimum(tf.min(1), tmax)

    def reference(self, o, d, tmax=None, t_start=None, step=1 / 16, block=48):
        """First class change (g > 0 or not) along each index-space ray in
        (t_start, tmax): samples every `step` cells, `block` samples at a time
        for the rays still going, then 60 bisections on the first change."""
        n = len(o)
        tmax = np.full(n, np.inf) if tmax is None else np.asarray(tmax, np.float64)
        out = np.full(n, np.inf)
        a, b = self.box_clip(o, d, tmax)
        if t_start is not None:
            a = np.maximum(a, t_start)
        live = np.nonzero(a < b)[0]
        dt = step / np.linalg.norm(d, axis=1)
        c0 = np.zeros(n, bool)
        c0[live] = self.value(o[live] + a[live, None] * d[live]) > 0
        lo_t = a.copy()
        k0 = 0
        while len(live):
            k = np.arange(k0 + 1, k0 + block + 1)
            T = np.minimum(a[live, None] + k[None, :] * dt[live, None], b[live, None])
            P = o[live, None, :] + T[..., None] * d[live, None, :]
            cls = self.value(P.reshape(-1, 3)).reshape(len(live), -1) > 0
            change = cls != c0[live, None]
            has = change.any(1)
            first = np.argmax(change, 1)
            rows = np.nonzero(has)[0]
            r = live[rows]
            lo = np.where(first[rows] > 0, T[rows, first[rows] - 1], lo_t[r])
            hi = T[rows, first[rows]]
            oo, dd, cc = o[r], d[r], c0[r]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                same = (self.value(oo + mid[:, None] * dd) > 0) == cc
                lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
            out[r] = 0.5 * (lo + hi)
            lo_t[live] = T[:, -1]
            live = live[~has & (T[:, -1] < b[live])]
            k0 += block
        return out

    def is_crossing(self, o, d, t, width=1e-4):
        """True where the class changes within +-width cells of t (a real hit)."""
        dt = width / np.linalg.norm(d, axis=1)
        s = np.linspace(-1, 1, 33)
        P = o[:, None, :] + (t[:, None] + s[None, :] * dt[:, None])[..., None] * d[:, None, :]
        cls = self.value(P.reshape(-1, 3)).reshape(len(t), -1) > 0
        return (cls != cls[:, :1]).any(1)

    def surface_distance(self, P):
        """|g| / |grad g|: the distance to the surface to first order (index units)."""
        return np.abs(self.value(P)) / (np.linalg.norm(self.gradient(P), axis=1) + 1e-300)

    def dip_depth(self, o, d, t, length=0.25):
        """How deep (index units) a crossing at t goes: the largest distance to
        the surface over the stretch after t until the class changes back
        (within `length` cells). Thin grazing crossings are shallow."""
        dt = length / np.linalg.norm(d, axis=1)
        s = np.linspace(0, 1, 257)
        P = o[:, None, :] + (t[:, None] + s[None, :] * dt[:, None])[..., None] * d[:, None, :]
        dist = self.surface_distance(P.reshape(-1, 3)).reshape(len(t), -1)
        cls = (self.value(P.reshape(-1, 3)) > 0).reshape(len(t), -1)
        after = cls != (self.value(o + (t - 1e-6 * dt)[:, None] * d) > 0)[:, None]
        back = np.cumprod(after, axis=1).astype(bool)  # until the class returns
        return np.where(back, dist, 0).max(1)

    def cos_at(self, o, d, t):
        """|cos| between the ray and the surface normal at t; the smallest over
        t and +-1e-3 cells, as the normal jumps at cell faces."""
        L = np.linalg.norm(d, axis=1)
        out = np.ones(len(t))
        for s in (-1e-3, 0.0, 1e-3):
            g = self.gradient(o + (t + s / L)[:, None] * d)
            out = np.minimum(out, np.abs(np.sum(g * d, 1)) / (np.linalg.norm(g, axis=1) * L + 1e-300))
        return out


FIELDS = ["sphere", "torus", "random", "skull"]


@pytest.fixture(scope="module", params=FIELDS)
def field(request):
    rng = np.random.default_rng(7)
    vol, kw, m = make_field(request.param, rng)
    f = Field(vol, m, **kw)
    f.name = request.param
    f.surface = surface_points(f, np.random.default_rng(13), 8000)
    return f


def surface_points(f, rng, n):
    """Reference surface points (index space) from random rays through the box."""
    lo, hi = np.zeros(3), (f.n - 1).astype(float)
    pts = []
    while sum(len(p) for p in pts) < n:
        o = rng.uniform(lo, hi, (2 * n, 3))
        d = rng.normal(size=(2 * n, 3))
        t = f.reference(o, d)
        ok = np.isfinite(t)
        pts.append((o + t[:, None] * d)[ok])
    return np.concatenate(pts)[:n]


def random_rays(f, rng, n):
    """World rays: 40% from outside aimed into the box, 30% from inside in any
    direction, 20% grazing (tangent to the surface at reference points, with
    tiny normal components), 10% starting exactly on the surface."""
    n_out, n_in, n_graze = int(0.4 * n), int(0.3 * n), int(0.2 * n)
    n_on = n - n_out - n_in - n_graze
    hi = (f.n - 1).astype(float)
    c = hi / 2
    u = rng.normal(size=(n_out, 3))
    o_out = c + u / np.linalg.norm(u, axis=1, keepdims=True) * np.linalg.norm(hi) * rng.uniform(0.6, 2.0, (n_out, 1))
    d_out = rng.uniform(0, hi, (n_out, 3)) - o_out
    o_in = rng.uniform(0, hi, (n_in, 3))
    d_in = rng.normal(size=(n_in, 3))
    ps = f.surface[rng.permutation(len(f.surface))[:n_graze + n_on]]
    g = f.gradient(ps[:n_graze])
    nrm = g / np.linalg.norm(g, axis=1, keepdims=True)
    tang = np.cross(nrm, rng.normal(size=(n_graze, 3)))
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    d_g = tang + nrm * (rng.choice([-1, 1], (n_graze, 1)) * 10.0 ** rng.uniform(-7, -2, (n_graze, 1)))
    o_g = ps[:n_graze] - d_g * rng.uniform(0.5, 4.0, (n_graze, 1))
    o_on = ps[n_graze:]
    d_on = rng.normal(size=(len(o_on), 3))
    o = np.concatenate([o_out, o_in, o_g, o_on])
    d = np.concatenate([d_out, d_in, d_g, d_on])
    ow = f.to_world(o)
    dw = d @ f.M[:3, :3].T
    dw /= np.linalg.norm(dw, axis=1, keepdims=True)
    kind = np.repeat(["out", "in", "graze", "on"], [n_out, n_in, n_graze, len(o_on)])
    return ow.astype(np.float32), dw.astype(np.float32), kind


def classify(f, o, d, t, t_ref, tol=2e-3):
    """Per-ray verdict against the reference, in index space. Returns a dict of
    boolean masks: agree, ref_missed (ours is a crossing that the march stepped
    over, or a grazing hit within float32 precision `eps` of the surface),
    thin_missed (we missed a grazing crossing less than `eps` deep), bad
    (anything else: a false hit, or a real crossing missed)."""
    L = np.linalg.norm(d, axis=1)
    # float32 rays and transforms place a ray to ~2^-24 of its coordinates,
    # in world space (then scaled to index units) and in index space.
    far = np.where(np.isfinite(t), t, np.where(np.isfinite(t_ref), t_ref, 0))
    p = o + far[:, None] * d
    size_i = np.abs(o).max(1) + np.abs(p).max(1)
    size_w = np.abs(f.to_world(o)).max(1) + np.abs(f.to_world(p)).max(1)
    eps = 1e-7 * (8 + size_i + size_w * np.linalg.norm(f.Minv[:3, :3], 2))
    h, hr = np.isfinite(t), np.isfinite(t_ref)
    with np.errstate(invalid="ignore"):
        dist = np.where(h & hr, np.abs(t - t_ref) * L, np.inf)
    agree = (~h & ~hr) | (dist < tol)
    # A grazing ray meets the surface along a stretch: two hits on it that are
    # joined by a segment within eps of the surface are the same crossing.
    both = ~agree & h & hr
    if both.any():
        m = np.nonzero(both)[0]
        s = np.linspace(0, 1, 65)
        T = t_ref[m, None] + s[None, :] * (t[m] - t_ref[m])[:, None]
        P = o[m, None, :] + T[..., None] * d[m, None, :]
        near = f.surface_distance(P.reshape(-1, 3)).reshape(len(m), -1).max(1) < eps[m]
        agree[m[near]] = True
    ours_first = ~agree & h & (~hr | (t < t_ref))
    ref_first = ~agree & hr & (~h | (t_ref < t))
    real = np.zeros(len(t), bool)
    if ours_first.any():
        m = ours_first
        P = o[m] + t[m, None] * d[m]
        real[m] = f.is_crossing(o[m], d[m], t[m]) | (f.surface_distance(P) < eps[m])
    thin = np.zeros(len(t), bool)
    if ref_first.any():
        m = ref_first
        thin[m] = f.dip_depth(o[m], d[m], t_ref[m]) < eps[m]
    return {"agree": agree, "ref_missed": ours_first & real, "thin_missed": ref_first & thin,
            "bad": (ours_first & ~real) | (ref_first & ~thin), "dist": dist}


# ---------------------------------------------------------------- hit distance and normal vs brute force
def test_hits_and_normals_match_brute_force(field):
    f = field
    rng = np.random.default_rng(11)
    o, d, kind = random_rays(f, rng, 10_000)
    t, prim, p, ng, uv = testing.surfaces(f.session._core, o, d, np.full(len(o), np.inf, np.float32))
    oi, di = f.to_index(o, d)
    on = kind == "on"
    # Rays starting on the surface: a crossing within 2e-3 cells of the origin
    # is the surface itself (the integrator's offset avoids it); beyond, ours
    # must be the reference's first crossing after that.
    t_start = np.where(on, 2e-3 / np.linalg.norm(di, axis=1), 0.0)
    self_hit = on & np.isfinite(t) & (t < t_start)
    t_ref = f.reference(oi, di, t_start=t_start)
    t_cmp = np.where(self_hit, np.inf, t)
    t_ref = np.where(self_hit, np.inf, t_ref)
    r = classify(f, oi, di, t_cmp, t_ref)
    hit = np.isfinite(t_cmp)
    assert hit.sum() > 3000, "the test rays should hit often"
    assert not r["bad"].any(), (f"{f.name}: {r['bad'].sum()} rays disagree with the reference; kinds "
                                f"{dict(zip(*np.unique(kind[r['bad']], return_counts=True)))}")
    # Off grazing rays, the two differ only where the march steps over a thin crossing.
    plain = kind != "graze"
    assert (r["thin_missed"] | r["ref_missed"])[plain].mean() < 1e-3
    assert self_hit.mean() < 0.75 * on.mean()
    # Accuracy where both hit a well-conditioned crossing.
    both = r["agree"] & hit
    cos = np.zeros(len(t))
    cos[both] = f.cos_at(oi[both], di[both], t_ref[both])
    good = both & (cos > 0.05)
    assert np.percentile(r["dist"][good], 99) < 1e-4 and r["dist"][good].max() < 1e-3
    # The reported point is the ray's point at t.
    np.testing.assert_allclose(p[hit], o[hit] + t[hit, None] * d[hit], atol=1e-4 * (1 + np.abs(o).max()))
    # Normal: minus the analytic gradient of the trilinear interpolant, in the
    # hit cell; on a cell face either neighbour's gradient is right (C0 surface).
    P = oi[good] + t_ref[good, None] * di[good]
    best = np.full(good.sum(), -1.0)
    for shift in np.ndindex(3, 3, 3):
        c, _ = f.cells(P + (np.array(shift) - 1) * 1e-3)
        best = np.maximum(best, np.sum(f.world_normal(P, c) * ng[good], 1))
    assert np.percentile(best, 99.9) > 1 - 1e-6 and best.min() > 1 - 1e-4, best.min()
    # uv: the grid box's xy.
    np.testing.assert_allclose(uv[good], (P[:, :2] / (f.n[:2] - 1)), atol=1e-4)
    # Any hit agrees with the closest hit, and nothing lies before it.
    occ = f.session.ray_test(o, d)
    np.testing.assert_array_equal(occ, np.isfinite(t))
    before = t[good] * (1 - 1e-4) - 1e-5 / np.linalg.norm(di[good], axis=1)  # roots are found to 1e-6 cells
    assert not f.session.ray_test(o[good], d[good], before.astype(np.float32)).any()


def test_no_false_hits_from_inside_or_outside(field):
    """Rays whose whole path stays in one class never hit; rays that leave the
    box without a crossing never hit."""
    f = field
    rng = np.random.default_rng(5)
    n = 20_000
    hi = (f.n - 1).astype(float)
    o = rng.uniform(-0.5 * hi, 1.5 * hi, (n, 3))
    d = rng.normal(size=(n, 3))
    ow, dw = f.to_world(o).astype(np.float32), (d @ f.M[:3, :3].T).astype(np.float32)
    oi, di = f.to_index(ow, dw)
    t_ref = f.reference(oi, di)
    t = f.session.ray_intersect(ow, dw)["t"]
    r = classify(f, oi, di, t, t_ref)
    assert not r["bad"].any()
    none = ~np.isfinite(t_ref) & ~r["ref_missed"]
    assert none.sum() > 5000 and not np.isfinite(t[none]).any()
    # Rays that point away from the box never hit.
    far = f.to_world(hi / 2 + rng.normal(size=(2000, 3)) * 0 + np.array([3, 3, 3]) * hi.max())
    away = (np.ones((2000, 3)) + rng.uniform(0, 1, (2000, 3))) @ f.M[:3, :3].T
    assert not np.isfinite(f.session.ray_intersect(far.astype(np.float32), away.astype(np.float32))["t"]).any()


def test_offset_rays_leave_the_surface_cleanly(field):
    """Secondary rays spawned with the integrator's offset rule (towards the
    side they leave by) never re-hit the surface they start on (no acne), and
    find the same next hit as the reference from the offset origin."""
    f = field
    rng = np.random.default_rng(3)
    ps = f.surface[rng.permutation(len(f.surface))[:6000]]
    pw = f.to_world(ps).astype(np.float32)
    # Our hit and normal at those points: aim at them from just outside along the normal.
    nw = f.world_normal(ps)
    o0 = (pw + 0.05 * nw * np.abs(f.M[:3, :3]).max()).astype(np.float32)
    t0, _, p, ng, _ = testing.surfaces(f.session._core, o0, (-nw).astype(np.float32), np.full(len(pw), np.inf, np.float32))
    ok = np.isfinite(t0) & (np.sum(ng * nw, 1) > 0.99)
    p, ng = p[ok], ng[ok]
    d = rng.normal(size=p.shape)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    side = np.sign(np.sum(ng * d, 1))[:, None]
    mag = (1 + np.abs(p).max(1, keepdims=True)) * RAY_EPS
    o = (p + ng * side * mag).astype(np.float32)
    d = d.astype(np.float32)
    t = f.session.ray_intersect(o, d)["t"]
    oi, di = f.to_index(o, d)
    r = classify(f, oi, di, t, f.reference(oi, di))
    L = np.linalg.norm(di, axis=1)
    acne = np.isfinite(t) & (t * L < 1e-2) & ~r["agree"]
    assert not acne.any(), f"{acne.sum()} offset rays re-hit their own surface"
    assert not r["bad"].any()
    assert ok.mean() > 0.95


def test_bricks_and_bounds_contain_the_surface(field):
    f = field
    k = f.kernel
    B = k.brick
    # Primitive count: bricks whose samples' range holds iso, by a direct loop.
    g = f.g
    count = 0
    for bz in range(0, f.n[2] - 1, B):
        for by in range(0, f.n[1] - 1, B):
            for bx in range(0, f.n[0] - 1, B):
                s = g[bz:bz + B + 1, by:by + B + 1, bx:bx + B + 1]
                count += bool(s.min() <= 0 < s.max())
    assert f.session.stats["primitives"] == count == len(k.brick_ranges()) > 0
    # Every surface point lies in some brick's box, and in the box of the BVH
    # leaf that holds that brick (the core's bounds()).
    ps = f.surface
    br = k.brick_ranges()
    inside = np.all((ps[:, None, :] >= br[None, :, :3] - 1e-6) & (ps[:, None, :] <= br[None, :, 3:] + 1e-6), axis=2)
    assert inside.any(1).all()
    nodes, prim_index = testing.bvh_arrays(f.session._core)
    raw = nodes.view(np.uint32)
    leaf_of = np.full(len(br), -1)
    for i in np.nonzero(raw[:, 7])[0]:
        leaf_of[prim_index[raw[i, 3]:raw[i, 3] + raw[i, 7]]] = i
    assert (leaf_of >= 0).all()
    which = leaf_of[np.argmax(inside, 1)]
    pw = f.to_world(ps)
    lo, hi = nodes[which, 0:3], nodes[which, 4:7]
    assert np.all(pw >= lo - 1e-5) and np.all(pw <= hi + 1e-5)
    # Bricks are tight: every face of a brick box touches a cell that can hold the surface.
    assert np.all(br[:, 3:] > br[:, :3]) and np.all(br[:, 3:] - br[:, :3] <= B)


# ---------------------------------------------------------------- exact cases
def test_linear_field_gives_an_exact_plane():
    """The trilinear interpolant of samples of x + y + z is that linear function,
    so the isosurface is exactly the plane x + y + z = iso (world space)."""
    # CPU only: the core's surfaces hook runs on the host.
    nx, ny, nz = 23, 33, 12
    spacing, origin = np.array([0.5, 0.25, 1.0]), np.array([-3.0, -2.0, -1.0])
    x, y, z = grid_xyz(nx, ny, nz)
    w = origin + spacing * np.stack([x, y, z], -1)
    iso = 0.3
    k = IsosurfaceKernel(w.sum(-1).astype(np.float32), iso, spacing=spacing, origin=origin, brick=4)
    s = hg.Session(scene_of(k), device="cpu")
    rng = np.random.default_rng(1)
    n = 10_000
    lo, hi = origin, origin + spacing * (np.array([nx, ny, nz]) - 1)
    o = rng.uniform(lo - 2, hi + 2, (n, 3)).astype(np.float32)
    u = np.ones(3) / np.sqrt(3)
    q = rng.uniform(lo, hi, (n, 3))
    q -= ((q @ u) - iso / np.sqrt(3))[:, None] * u  # onto the plane (often inside the box)
    d = q - o
    d[: n // 2] = rng.normal(size=(n // 2, 3))  # and random directions
    d[: n // 10] = np.cross(d[: n // 10], u) + 1e-3 * u  # near-grazing
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    t, prim, p, ng, uv = testing.surfaces(s._core, o, d, np.full(n, np.inf, np.float32))
    o64, d64 = o.astype(np.float64), d.astype(np.float64)
    with np.errstate(divide="ignore"):
        te = (iso - o64.sum(1)) / d64.sum(1)
    pe = o64 + te[:, None] * d64
    margin = np.min(np.minimum(pe - lo, hi - pe), axis=1)
    expect = (te > 0) & (margin > 1e-4)
    clear = (te <= 0) | (margin < -1e-4)
    assert expect.sum() > 2000
    assert np.isfinite(t[expect]).all() and not np.isfinite(t[clear]).any()
    cosv = np.abs(d64.sum(1)) / np.sqrt(3)
    err = np.abs(t[expect] - te[expect]) * cosv[expect]  # distance off the plane
    assert err.max() < 2e-6 * (1 + np.abs(o).max()), err.max()
    np.testing.assert_allclose(ng[expect], np.broadcast_to(-np.ones(3) / np.sqrt(3), ng[expect].shape), atol=1e-5)


def test_watertight_where_the_surface_lies_on_cell_and_brick_faces(device):
    """f = x + y/2 at iso 8: the surface runs through grid samples, cell edges and
    the brick face x = 8 (brick 4). Rays that travel in cell-face planes (integer z),
    along and across them, through samples, must all hit the plane exactly."""
    nx, ny, nz = 17, 13, 9
    x, y, z = grid_xyz(nx, ny, nz)
    k = IsosurfaceKernel((x + 0.5 * y).astype(np.float32), 8.0, brick=4)
    s = hg.Session(scene_of(k), device=device)
    rng = np.random.default_rng(8)
    n = 20_000
    o = np.stack([rng.integers(-3, 5, n) + rng.choice([0, 0.5], n), rng.integers(0, ny, n) + rng.choice([0, 0.5], n),
                  rng.integers(0, nz, n).astype(float)], 1)
    dirs = np.array([[1, 0, 0], [1, 1, 0], [1, -1, 0], [2, 1, 0], [1, 0, 1], [1, 1, 1], [1, -2, 0], [1, 0.5, 0]], float)
    d = dirs[rng.integers(0, len(dirs), n)]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        te = (8.0 - o[:, 0] - 0.5 * o[:, 1]) / (d[:, 0] + 0.5 * d[:, 1])
        pe = o + te[:, None] * d
    # (a crossing exactly on the grid box's boundary is no class change inside it)
    inside_box = np.all((pe > 1e-6) & (pe < np.array([nx, ny, nz]) - 1 - 1e-6), axis=1) & (te > 0)
    t = s.ray_intersect(o.astype(np.float32), d.astype(np.float32))["t"]
    assert inside_box.sum() > 8000
    leaks = inside_box & ~np.isfinite(t)
    assert not leaks.any(), f"{leaks.sum()} rays leaked, e.g. o={o[leaks][:3]}, d={d[leaks][:3]}"
    np.testing.assert_allclose(t[inside_box], te[inside_box], atol=2e-5)


def test_constant_and_out_of_range_iso_have_no_surface(device):
    v = np.full((6, 7, 8), 5.0, np.float32)
    for iso in (5.0, 4.0, 9.0):  # class f > iso is uniform everywhere
        k = IsosurfaceKernel(v, iso)
        s = hg.Session(scene_of(k), device=device)
        assert s.stats["primitives"] == 0
        o = np.array([[3.5, 3, -5]], np.float32)
        assert not np.isfinite(s.ray_intersect(o, np.array([[0, 0, 1]], np.float32))["t"]).any()
    # One sample above iso: a tiny closed surface around it.
    v[3, 3, 4] = 6.0
    k = IsosurfaceKernel(v, 5.5)
    s = hg.Session(scene_of(k), device=device)
    t = s.ray_intersect(np.array([[4, 3, -5]], np.float32), np.array([[0, 0, 1]], np.float32))["t"]
    np.testing.assert_allclose(t, [5 + 3 - 0.5], rtol=1e-6)  # f = 5 + (1 - |dz|): iso 5.5 at dz = -0.5


# ---------------------------------------------------------------- files and the scene format
def test_raw_npy_and_gz_volumes_load_like_arrays(tmp_path, rng, device):
    vol = (rng.uniform(0, 1, (9, 8, 7)) * 65535).astype(np.uint16)
    vol.tofile(tmp_path / "v16.raw")
    vol.astype(">u2").tofile(tmp_path / "v16be.raw")
    np.save(tmp_path / "v.npy", vol)
    import gzip
    (tmp_path / "v8.raw.gz").write_bytes(gzip.compress(b"\0" * 5 + (vol >> 8).astype(np.uint8).tobytes()))
    (vol.astype(np.float32) / 65535).tofile(tmp_path / "vf.raw")
    kernels = {
        "a": {"type": "isosurface", "file": "v16.raw", "dims": [7, 8, 9], "dtype": "uint16", "iso": 30000},
        "b": {"type": "isosurface", "file": "v16be.raw", "dims": [7, 8, 9], "dtype": "uint16", "endian": "big",
              "iso": 30000, "spacing": [0.1, 0.2, 0.3], "origin": [1, 2, 3], "brick": 2},
        "c": {"type": "isosurface", "file": "v.npy", "iso": 30000, "flip_normals": True},
        "d": {"type": "isosurface", "file": "v8.raw.gz", "offset": 5, "dims": [7, 8, 9], "dtype": "uint8",
              "iso": 117.5},
        "e": {"type": "isosurface", "file": "vf.raw", "dims": [7, 8, 9], "dtype": "float32", "iso": 0.5},
    }
    doc = {"version": 1, "materials": {"m": {"type": "diffuse"}}, "kernels": kernels,
           "nodes": [{"kernel": k, "material": "m"} for k in kernels]}
    (tmp_path / "s.json").write_text(json.dumps(doc))
    scene = hg.load_file(tmp_path / "s.json")
    ks = {n.kernel.file[0].name: n.kernel for n in scene.nodes() if n.kernel is not None}
    np.testing.assert_array_equal(ks["v16.raw"].volume, vol)
    np.testing.assert_array_equal(ks["v16be.raw"].volume, vol)
    np.testing.assert_array_equal(ks["v.npy"].volume, vol)
    np.testing.assert_array_equal(ks["v8.raw.gz"].volume, vol >> 8)
    assert ks["v16.raw"].dtype == "uint16" and ks["v16.raw"].value_range == (vol.min(), vol.max())
    ref = IsosurfaceKernel(vol, 30000, spacing=(0.1, 0.2, 0.3), origin=(1, 2, 3), brick=2)
    np.testing.assert_array_equal(ks["v16be.raw"].data(), ref.data())
    np.testing.assert_array_equal(ks["v16be.raw"].params(), ref.params())
    np.testing.assert_allclose(ks["v16be.raw"].object_matrix(), ref.object_matrix())
    assert ks["v.npy"].flip_normals
    hg.Session(scene, device=device)  # all five go through the core
    # convert writes the volumes' files relative to the new scene (or a .npy for arrays).
    from hybridgi.loaders.json_writer import write_file
    out = tmp_path / "out"
    out.mkdir()
    write_file(scene, out / "copy.json")
    again = hg.load_file(out / "copy.json")
    for a, b in zip([n.kernel for n in scene.nodes() if n.kernel], [n.kernel for n in again.nodes() if n.kernel]):
        np.testing.assert_array_equal(a.data(), b.data())
        np.testing.assert_array_equal(a.params(), b.params())
    mem = scene_of(IsosurfaceKernel(vol, 100.0, spacing=(1, 2, 3)))
    write_file(mem, out / "mem.json")
    back = hg.load_file(out / "mem.json")
    k2 = [n.kernel for n in back.nodes() if n.kernel][0]
    np.testing.assert_array_equal(k2.volume, vol)
    np.testing.assert_allclose(k2.spacing, [1, 2, 3])


@pytest.mark.parametrize("spec, message", [
    ({"file": "v.raw", "dims": [7, 8, 10], "dtype": "uint8", "iso": 1}, "size mismatch: dims 7 x 8 x 10 of uint8 need 560 bytes"),
    ({"file": "v.raw", "dims": [7, 8, 9], "dtype": "uint16", "iso": 1}, "need 1008 bytes, the file has 504"),
    ({"file": "v.raw", "dims": [7, 8, 9], "dtype": "uint8", "offset": 10, "iso": 1}, "after the 10-byte header"),
    ({"file": "v.raw", "dtype": "uint8", "iso": 1}, "a raw volume needs dims"),
    ({"file": "v.raw", "dims": [7, 8, 9], "dtype": "int32", "iso": 1}, "dtype"),
    ({"file": "v.raw", "dims": [7, 8, 1], "dtype": "uint8", "iso": 1}, "dims"),
    ({"file": "missing.raw", "dims": [7, 8, 9], "dtype": "uint8", "iso": 1}, "not found"),
    ({"file": "v.npy", "dims": [7, 8, 9], "iso": 1}, "carries its own shape"),
    ({"file": "flat.npy", "iso": 1}, "expected a 3-D array"),
    ({"file": "nan.npy", "iso": 1}, "NaN"),
    ({"file": "v.raw", "dims": [7, 8, 9], "dtype": "uint8"}, "missing required field 'iso'"),
    ({"file": "v.raw", "dims": [7, 8, 9], "dtype": "uint8", "iso": 1, "brick": 1}, "brick"),
    ({"file": "v.raw", "dims": [7, 8, 9], "dtype": "uint8", "iso": 1, "spacing": [1, 0, 1]}, "spacing"),
])
def test_bad_volume_files_name_the_problem(tmp_path, spec, message):
    (tmp_path / "v.raw").write_bytes(bytes(504))
    np.save(tmp_path / "v.npy", np.zeros((9, 8, 7), np.uint8))
    np.save(tmp_path / "flat.npy", np.zeros((9, 8), np.uint8))
    np.save(tmp_path / "nan.npy", np.full((3, 3, 3), np.nan, np.float32))
    doc = {"version": 1, "kernels": {"vol": {"type": "isosurface", **spec}}, "nodes": [{"kernel": "vol"}]}
    (tmp_path / "s.json").write_text(json.dumps(doc))
    with pytest.raises(SceneError) as e:
        hg.load_file(tmp_path / "s.json")
    assert message in str(e.value) and "s.json" in str(e.value), str(e.value)


def test_isosurface_emits_only_where_hit(tmp_path):
    v = np.zeros((3, 3, 3), np.float32)
    v[1, 1, 1] = 1.0
    np.save(tmp_path / "v.npy", v)
    doc = {"version": 1, "kernels": {"vol": {"type": "isosurface", "file": "v.npy", "iso": 0.5}},
           "nodes": [{"kernel": "vol", "emitter": {"type": "area", "radiance": [1, 1, 1]}}]}
    (tmp_path / "s.json").write_text(json.dumps(doc))
    with pytest.warns(hg.SceneWarning, match="isosurface has no area sampling"):
        hg.Session(hg.load_file(tmp_path / "s.json"))


# ---------------------------------------------------------------- rendering
def lit_scene(obj_node, width=64, height=48):
    """obj_node above a triangle floor, lit by a rectangle light, with a camera."""
    from hybridgi.scene import shapes
    root = hg.Node("root")
    floor = shapes.rectangle()
    root.add_child(hg.Node("floor", kernel=floor, transform=np.diag([4.0, 4.0, 1.0, 1.0]) @ _translate(0, 0, -1.0),
                           material=hg.Material("floor", reflectance=(0.6, 0.6, 0.6))))
    light = _translate(0, 0, 3.0) @ np.diag([0.7, 0.7, 1.0, 1.0]) @ _flip_z()
    root.add_child(hg.Node("light", kernel=shapes.rectangle(), transform=light,
                           material=hg.Material("black", reflectance=(0, 0, 0)),
                           emitter=hg.AreaEmitter(radiance=(8, 8, 8))))
    root.add_child(obj_node)
    cam = hg.Camera.look_at([0, -5.5, 1.6], [0, 0, -0.1], [0, 0, 1], fov=40, width=width, height=height)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=3))


def _translate(x, y, z):
    m = np.eye(4)
    m[:3, 3] = [x, y, z]
    return m


def _flip_z():
    return np.diag([1.0, -1.0, -1.0, 1.0])


def test_render_sphere_field_matches_analytic_sphere(device):
    """A sphere's distance field on a 49^3 grid renders like the analytic sphere
    (same seed, same scene, floor and light are triangles)."""
    n, R = 49, 0.8
    x, y, z = grid_xyz(n, n, n)
    h = 2.0 / (n - 1)
    f = np.sqrt(((x * h - 1) ** 2 + (y * h - 1) ** 2 + (z * h - 1) ** 2)) - R
    iso = IsosurfaceKernel(f.astype(np.float32), 0.0, spacing=(h, h, h), origin=(-1, -1, -1), flip_normals=True)
    mat = hg.Material("red", reflectance=(0.7, 0.2, 0.15))
    a = lit_scene(hg.Node("obj", kernel=iso, material=mat))
    b = lit_scene(hg.Node("obj", kernel=SphereKernel(radius=R), material=mat))
    img_a = hg.render(a, device=device, spp=64, seed=3)
    img_b = hg.render(b, device=device, spp=64, seed=3)
    assert np.all(np.isfinite(img_a)) and img_a.min() >= 0
    # Plausible: the sphere is red and lit where it faces the light.
    s = hg.Session(a, device=device)
    hits = s.ray_intersect(np.array([[0, -5.5, 1.6]], np.float32), np.array([[0, 5.5, -1.7]], np.float32) / 5.76)
    assert np.isfinite(hits["t"]).all() and hits["prim"][0] >= SHAPE_PRIM_BIT  # a shape primitive, not a triangle
    # Same seed: the paths differ only where the geometry does, so the two
    # images agree far below the noise of one render (a wrong normal
    # orientation, a leak or a misplaced surface gives > 1e-2).
    rel = np.mean((img_a - img_b) ** 2) / np.mean(img_b ** 2)
    sa = hg.render(b, device=device, spp=64, seed=4)
    noise = np.mean((sa - img_b) ** 2) / np.mean(img_b ** 2)  # two seeds of the same scene
    assert rel < 2e-4 and rel < 0.1 * noise, (rel, noise)
    np.testing.assert_allclose(img_a.mean((0, 1)), img_b.mean((0, 1)), rtol=0.02)


def test_render_skull_like_uint8_volume_with_triangles(device):
    rng = np.random.default_rng(4)
    vol = skull_like(rng)
    k = IsosurfaceKernel(vol, 100.0, spacing=(0.04, 0.04, 0.04), origin=(-0.9, -1.05, -0.8))
    scene = lit_scene(hg.Node("skull", kernel=k, transform=rotation([0, 0, 1], 180),  # eye sockets to the camera
                              material=hg.Material("bone", reflectance=(0.8, 0.75, 0.6))))
    img = hg.render(scene, device=device, spp=16, seed=1)
    assert np.all(np.isfinite(img)) and img.min() >= 0
    s = hg.Session(scene, device=device)
    # The skull covers the centre of the image and is lit; the floor is behind it.
    cam = scene.camera
    hit = s.ray_intersect(np.array([[0, -5.5, 1.6]], np.float32), np.array([[0, 0.95, -0.3]], np.float32))
    assert np.isfinite(hit["t"][0]) and hit["prim"][0] >= SHAPE_PRIM_BIT
    centre = img[cam.height // 2 - 4: cam.height // 2 + 4, cam.width // 2 - 4: cam.width // 2 + 4]
    assert centre.mean() > 0.02 and img.mean() > 0.02
