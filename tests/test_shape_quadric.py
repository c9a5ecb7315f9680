"""Quadric shape kind (cpp/include/hybridgi/shapes/quadric.h, scene/analytic/quadric.py).

Every named form and random 10-coefficient quadrics, each under a random
affine node transform, against a float64 NumPy reference that solves the same
quadratic (the kernel's own coefficients, in its object space) with the same
clipping: hit distance, point, normal (the float64 gradient), uv and the uv
tangents, on rays from outside, with a short tmax, grazing, starting on the
surface, from inside, and leaving a hit by the integrator's offset.

Conditioning: each ray is also solved in float64 after random perturbations
of its origin and direction (1e-6 of the scene size: ten times float32
rounding). Where all perturbed answers agree on hit/miss, the renderer must
agree too, and its hit distance must be within the perturbed answers' spread
(+ 1e-6 of the scene size). Where they disagree (tangent rays, rays through
the clip rim) its answer must lie within their envelope. A ray whose answer
differs from the reference gets 256 more perturbations before it is judged.
Independently of conditioning, every reported hit must lie on the surface
and in the clip box, with the normal and uv of that point.
"""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from hybridgi.errors import SceneError
from hybridgi.scene.analytic import quadric as Q
from hybridgi.scene.analytic.cylinder import CylinderKernel
from hybridgi.scene.analytic.sphere import SphereKernel
from conftest import iid

RAY_EPS = np.float32(8.940697e-05)  # shapes/mesh.h kRayEpsilon
N = 2000                            # rays per category (6 categories per case)
FLOOR = 1e-6                        # distance tolerance, in units of the scene size
PERTURB = 1e-6                      # conditioning probe, in units of the scene size


# ------------------------------------------------------------------ cases
def random_affine(rng, mirror=False):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    shear = np.eye(3) + np.triu(rng.uniform(-0.4, 0.4, (3, 3)), 1)
    s = np.exp(rng.uniform(np.log(0.3), np.log(3.0), 3))
    M = np.eye(4)
    M[:3, :3] = q @ np.diag(s) @ shear
    if mirror:
        M[:3, 0] *= -1
    M[:3, 3] = rng.uniform(-5, 5, 3)
    return M


def random_quadric(seed):
    rng = np.random.default_rng(seed)
    c = rng.normal(size=10)
    lo = rng.uniform(-2, 1, 3)
    hi = lo + rng.uniform(0.5, 2.5, 3)
    x = rng.uniform(lo, hi)  # the surface passes through a point of the box
    c[9] -= Q.evaluate(c, x)
    return Q.QuadricKernel(c, lo, hi)


NAMED = {
    "ellipsoid": lambda: Q.EllipsoidKernel(center=[0.3, -0.2, 0.5], radii=[1.0, 0.6, 1.7]),
    "elliptic_cylinder": lambda: Q.EllipticCylinderKernel(radius=[0.8, 1.3], z_min=-0.5, z_max=1.5),
    "cone": lambda: Q.ConeKernel(radius=[0.7, 1.1], height=1.5, apex=0.2, z_min=-1.0, z_max=1.5),
    "paraboloid": lambda: Q.ParaboloidKernel(radius=[1.0, 0.5], height=2.0, z_min=0.1, z_max=1.5),
    "hyperboloid1": lambda: Q.Hyperboloid1Kernel(radius=[0.6, 0.9], c=0.7, z_min=-1.2, z_max=0.8),
    "hyperboloid2": lambda: Q.Hyperboloid2Kernel(radius=[0.8, 0.6], c=0.5, z_min=-1.5, z_max=1.5, flip_normals=True),
}
CASES = [(name, make, i) for i, (name, make) in enumerate(NAMED.items())] + \
        [(f"random{k}", (lambda k=k: random_quadric(100 + k)), 10 + k) for k in range(5)]


# ------------------------------------------------------------------ float64 reference
class Reference:
    """The kernel's quadric f = 0 in its object space, placed by the node transform M."""

    def __init__(self, kernel, M):
        self.k = kernel
        self.c = kernel.coefficient_array
        self.lo, self.hi = kernel.box
        self.M, self.Minv = M, np.linalg.inv(M)
        A, B, C, D, E, F = self.c[:6]
        self.A3 = np.array([[A, D / 2, F / 2], [D / 2, B, E / 2], [F / 2, E / 2, C]])
        corners = np.array([[x, y, z] for x in (self.lo[0], self.hi[0]) for y in (self.lo[1], self.hi[1])
                            for z in (self.lo[2], self.hi[2])])
        w = self.to_world(corners)
        self.scale = float(np.linalg.norm(w.max(0) - w.min(0)))  # world size of the clip box

    def to_object(self, p):
        return p @ self.Minv[:3, :3].T + self.Minv[:3, 3]

    def to_world(self, p):
        return p @ self.M[:3, :3].T + self.M[:3, 3]

    def roots(self, o, d):
        """The two roots (sorted, NaN if none) of f(o + t d) = 0 in object space."""
        a = np.einsum("ni,ij,nj->n", d, self.A3, d)
        b = np.einsum("ni,ni->n", Q.gradient(self.c, o), d)
        c = Q.evaluate(self.c, o)
        with np.errstate(all="ignore"):
            disc = b * b - 4 * a * c
            q = -0.5 * (b + np.copysign(np.sqrt(np.where(disc >= 0, disc, np.nan)), b))
            r0, r1 = q / a, c / q
            r0, r1 = np.where(q == 0, 0.0, r0), np.where(q == 0, 0.0, r1)
            lin = np.where(b != 0, -c / b, np.nan)
            r0, r1 = np.where(a == 0, lin, r0), np.where(a == 0, lin, r1)
        return np.fmin(r0, r1), np.fmax(r0, r1)

    def first(self, o_w, d_w, tmax, tmin=0.0):
        """Nearest t in (tmin, tmax) with the point inside the clip box (inf: none), world ray."""
        o, d = self.to_object(o_w), d_w @ self.Minv[:3, :3].T
        t = np.full(len(o), np.inf)
        for r in reversed(self.roots(o, d)):
            p = o + d * r[:, None]
            ok = np.isfinite(r) & (r > tmin) & (r < tmax) & np.all((p >= self.lo) & (p <= self.hi), axis=1)
            t = np.where(ok, r, t)
        return t

    def normal(self, p_obj):
        """Unit world normal: (M^-1)^T grad f (towards f > 0)."""
        n = Q.gradient(self.c, p_obj) @ self.Minv[:3, :3]
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def perturbed(ref, o, d, tmax, tmin, rng, k):
    """t of k perturbed copies of each ray, (k, n)."""
    dn = np.linalg.norm(d, axis=1, keepdims=True)
    ts = []
    for _ in range(k):
        do = rng.normal(size=o.shape) * PERTURB * (ref.scale + np.linalg.norm(o, axis=1, keepdims=True))
        dd = rng.normal(size=d.shape) * PERTURB * dn
        ts.append(ref.first(o + do, d + dd, tmax, tmin))
    return np.array(ts)


def judge(t, t0, ts, floor, width):
    """Per ray: (hit/miss stable, renderer agrees, spread). See the module doc:
    stable rays must match t0 to within the perturbed spread + floor; others
    must miss where some perturbed copy misses, or hit within `width` of the
    range of the perturbed hits (near tangency the roots move by the square
    root of a perturbation, which a few samples cannot bracket)."""
    stable = np.all(np.isinf(ts) == np.isinf(t0), axis=0)
    all_t = np.concatenate([t0[None], ts])
    fin = np.isfinite(all_t)
    with np.errstate(invalid="ignore"):
        spread = np.where(fin & np.isfinite(t0), np.abs(all_t - t0), 0).max(axis=0)
        agree_stable = np.where(np.isinf(t0), np.isinf(t), np.isfinite(t) & (np.abs(t - t0) <= spread + floor))
    lo = np.where(fin, all_t, np.inf).min(axis=0) - width
    hi = np.where(fin, all_t, -np.inf).max(axis=0) + width
    agree_ill = np.where(np.isinf(t), (~fin).any(axis=0), fin.any(axis=0) & (t >= lo) & (t <= hi))
    return stable, np.where(stable, agree_stable, agree_ill), spread


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_dirs(rng, n):
    return unit(rng.normal(size=(n, 3)))


def surface_points(ref, rng, n):
    """Points of f = 0 inside the clip box (object space): roots of random lines through the box."""
    pts = []
    while sum(len(p) for p in pts) < n:
        o = rng.uniform(ref.lo, ref.hi, (4 * n, 3))
        d = random_dirs(rng, 4 * n)
        for r in ref.roots(o, d):
            p = o + d * r[:, None]
            ok = np.isfinite(r) & np.all((p >= ref.lo) & (p <= ref.hi), axis=1)
            pts.append(p[ok])
    return np.concatenate(pts)[:n]


def session(kernel, M, extra=()):
    """The core of a CPU session: its users test the core's host hooks."""
    root = hg.Node("root")
    root.add_child(hg.Node("q", kernel=kernel, transform=M))
    for n in extra:
        root.add_child(n)
    return hg.Session(hg.Scene(root), device="cpu")._core


def f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


def make_rays(ref, rng, core):
    """The six categories of world rays: name -> (o, d, tmax, tmin) in float32."""
    S = ref.scale
    box_w = ref.to_world(rng.uniform(ref.lo, ref.hi, (N, 3)))
    centre = ref.to_world((ref.lo + ref.hi) / 2)
    cats = {}
    # 1. from outside, aimed at points of the clip box
    o = centre + random_dirs(rng, N) * 2 * S
    cats["outside"] = (o, box_w - o, np.full(N, np.inf), 0.0)
    # 2. the same with a random tmax (hits beyond it must be ignored)
    o2 = centre + random_dirs(rng, N) * 2 * S
    d2 = ref.to_world(rng.uniform(ref.lo, ref.hi, (N, 3))) - o2
    cats["tmax"] = (o2, d2, rng.uniform(0.5, 1.5, N), 0.0)
    # 3. grazing: through surface points, nearly tangent (tilt 1e-6..1e-1 rad either way)
    p = ref.to_world(surface_points(ref, rng, N))
    n = ref.normal(ref.to_object(p))
    t = unit(np.cross(n, random_dirs(rng, N)))
    tilt = np.sign(rng.uniform(-1, 1, N)) * 10 ** rng.uniform(-6, -1, N)
    dg = unit(t + n * tilt[:, None])
    cats["grazing"] = (p - dg * S * rng.uniform(0.5, 2, (N, 1)), dg, np.full(N, np.inf), 0.0)
    # 4. starting on the surface (no offset), any direction; the root at t ~ 0 is
    #    the origin's own point, which the integrator's offset removes
    ps = ref.to_world(surface_points(ref, rng, N))
    cats["on_surface"] = (ps, random_dirs(rng, N) * rng.uniform(0.2, 3, (N, 1)), np.full(N, np.inf), None)
    # 5. from inside the clip box, any direction
    cats["inside"] = (ref.to_world(rng.uniform(ref.lo, ref.hi, (N, 3))), random_dirs(rng, N), np.full(N, np.inf), 0.0)
    # 6. leaving hits of category 1 by the integrator's offset (shapes/mesh.h offset_origin)
    o1, d1 = f32(cats["outside"][0]), f32(cats["outside"][1])
    t1, prim1, p1, ng1, _ = testing.surfaces(core, o1, d1, np.full(N, np.inf, np.float32))
    h = prim1 >= 0
    p1, ng1 = p1[h], ng1[h]
    # half in any direction, half nearly tangent (1e-4..1e-1 rad off the tangent plane, either side)
    dl = random_dirs(rng, len(p1))
    m = len(p1) // 2
    tan = unit(np.cross(ng1[:m], random_dirs(rng, m)))
    dl[:m] = unit(tan + ng1[:m] * (np.sign(rng.uniform(-1, 1, m)) * 10 ** rng.uniform(-4, -1, m))[:, None])
    dl = f32(dl)
    mag = (1 + np.abs(p1).max(axis=1)) * RAY_EPS
    side = np.where(np.einsum("ni,ni->n", ng1, dl) >= 0, 1, -1).astype(np.float32)
    cats["offset"] = (p1 + ng1 * (mag * side)[:, None], dl, np.full(len(p1), np.inf), 0.0)
    return {k: (f32(o), f32(d), f32(tm), tmin) for k, (o, d, tm, tmin) in cats.items()}


def uv_distance(a, b, periodic_u):
    du = np.abs(a[:, 0] - b[:, 0])
    if periodic_u:
        du = np.minimum(du, 1 - du)
    return np.maximum(du, np.abs(a[:, 1] - b[:, 1]))


@pytest.mark.parametrize("name,make,seed", CASES, ids=[c[0] for c in CASES])
def test_rays_against_float64_reference(name, make, seed):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    rng = np.random.default_rng(seed)
    kernel = make()
    M = random_affine(rng, mirror=seed % 3 == 1)
    ref = Reference(kernel, M)
    core = session(kernel, M)
    S = ref.scale
    sign = -1.0 if kernel.flip_normals else 1.0
    mode = int(kernel.params()[0])
    total = 0
    for cat, (o, d, tmax, tmin) in make_rays(ref, rng, core).items():
        o64, d64, tm64 = o.astype(np.float64), d.astype(np.float64), tmax.astype(np.float64)
        dn = np.linalg.norm(d64, axis=1)
        floor = FLOOR * S / dn
        t, prim, p, ng, uv = testing.surfaces(core, o, d, tmax)
        hit = prim >= 0
        t = np.where(hit, t.astype(np.float64), np.inf)
        total += len(o)
        assert np.all(np.isfinite(p[hit])) and np.all(np.isfinite(ng[hit])) and np.all(np.isfinite(uv))
        assert np.all(np.isinf(t) | (t < tm64)), f"{cat}: a hit beyond tmax"
        assert np.all(t > 0), f"{cat}: a hit at t <= 0"

        # Every hit is a point of the surface inside the clip box, with that point's normal and uv.
        po = ref.to_object(p[hit].astype(np.float64))
        g = Q.gradient(ref.c, po)
        gw = np.linalg.norm(g @ ref.Minv[:3, :3], axis=1)
        regular = gw > 1e-3 * np.median(gw)  # not at a singular point (a cone's apex)
        off = np.abs(Q.evaluate(ref.c, po))[regular] / gw[regular]  # world distance to the surface, first order
        assert off.max(initial=0) <= 1e-5 * S, f"{cat}: a hit {off.max() / S:.2e} (of the scene size) off the surface"
        slack = 1e-5 * (ref.hi - ref.lo)
        assert np.all((po >= ref.lo - slack) & (po <= ref.hi + slack)), f"{cat}: a hit outside the clip box"
        cosang = np.einsum("ni,ni->n", ng[hit], sign * ref.normal(po))[regular]
        assert cosang.min(initial=1) > np.cos(1e-3), f"{cat}: normal off by {np.degrees(np.arccos(cosang.min())):.3g} deg"
        if mode == Q.UV_PLANAR:
            away = np.ones(len(po), bool)
        else:  # off the axis and the u seam
            q = kernel.uv_frame(po)
            away = np.hypot(q[:, 0], q[:, 1]) > 1e-3
        duv = uv_distance(uv[hit].astype(np.float64), kernel.uv(po), mode != Q.UV_PLANAR)[away]
        assert duv.max(initial=0) < 1e-4, f"{cat}: uv off by {duv.max():.2e}"

        # The same answer as float64, judged by the ray's conditioning.
        if tmin is None:
            # From the surface: the origin's own root (t ~ 0, which the integrator's
            # offset removes) may be reported; otherwise the next one must be.
            tmin = 1e-4 * S / dn
            own = t < tmin
        else:
            own = np.zeros(len(o), bool)
        t0 = ref.first(o64, d64, tm64, tmin)
        ts = perturbed(ref, o64, d64, tm64, tmin, rng, 6)
        stable, ok, spread = judge(t, t0, ts, floor, 1e-2 * S / dn)
        redo = ~ok & ~own
        if redo.any():  # 256 more perturbations where the renderer disagrees
            tmin_r = tmin[redo] if np.ndim(tmin) else tmin
            ts_r = np.concatenate([ts[:, redo], perturbed(ref, o64[redo], d64[redo], tm64[redo], tmin_r, rng, 256)])
            stable[redo], ok[redo], spread[redo] = judge(t[redo], t0[redo], ts_r, floor[redo], 1e-2 * S / dn[redo])
        ok |= own
        if cat == "offset":  # no spurious re-hit next to the origin
            near = np.isfinite(t) & (t * dn < 1e-3 * S)
            assert np.all(np.isfinite(t0[near]) & (np.abs(t[near] - t0[near]) * dn[near] <= 1e-5 * S)), \
                f"offset: {near.sum()} hits within 1e-3 of the scene size of the offset origin"
        st = stable & ~own
        frac = st.sum() / max((~own).sum(), 1)
        assert frac > (0.2 if cat == "grazing" else 0.9), f"{cat}: only {frac:.2f} of the rays are stable"
        false_hits = ~ok & st & np.isfinite(t) & np.isinf(t0)
        missed = ~ok & st & np.isinf(t) & np.isfinite(t0)
        assert not false_hits.any(), f"{cat}: {false_hits.sum()} false hits, e.g. o={o[false_hits][0]} d={d[false_hits][0]} t={t[false_hits][0]}"
        assert not missed.any(), f"{cat}: {missed.sum()} missed hits, e.g. o={o[missed][0]} d={d[missed][0]} t_ref={t0[missed][0]}"
        assert ok.all(), f"{cat}: {(~ok).sum()} rays disagree with float64 (stable: {(~ok & st).sum()}), " \
                         f"e.g. t={t[~ok][0]} t_ref={t0[~ok][0]}"
    assert total >= 10_000


@pytest.mark.parametrize("name,make,seed", CASES[:6] + CASES[6:8], ids=[c[0] for c in CASES[:6] + CASES[6:8]])
def test_tangents_are_uv_derivatives(name, make, seed):
    """dp/du, dp/dv are tangent and dual to grad U, grad V (central differences
    of the float64 uv map); where uv is singular they are still a finite frame."""
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    rng = np.random.default_rng(seed + 50)
    kernel = make()
    M = random_affine(rng)
    ref = Reference(kernel, M)
    core = session(kernel, M)
    pts = surface_points(ref, rng, 4000)
    # Rays along the normal onto each point (from just outside the f > 0 side).
    nw = ref.normal(pts)
    pw = ref.to_world(pts)
    o, d = f32(pw + nw * 1e-2 * ref.scale), f32(-nw)
    tmax = np.full(len(o), 2e-2 * ref.scale, np.float32)
    t, prim, p, ng, uv = testing.surfaces(core, o, d, tmax)
    tu, tv = testing.tangents(core, o, d, tmax)
    hit = prim >= 0
    assert hit.mean() > 0.95
    assert np.all(np.isfinite(tu[hit])) and np.all(np.isfinite(tv[hit]))
    assert np.all(np.linalg.norm(tu[hit], axis=1) > 0) and np.all(np.linalg.norm(tv[hit], axis=1) > 0)
    po = ref.to_object(p[hit].astype(np.float64))
    tu_o, tv_o = tu[hit] @ ref.Minv[:3, :3].T, tv[hit] @ ref.Minv[:3, :3].T
    n = Q.gradient(ref.c, po)
    periodic = int(kernel.params()[0]) != Q.UV_PLANAR

    def grad(fn, x, h):
        g = []
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            a, b = fn(x + e), fn(x - e)
            diff = a - b
            if periodic:
                diff[:, 0] = (diff[:, 0] + 0.5) % 1 - 0.5
            g.append(diff / (2 * h))
        return np.stack(g, 1)  # (n, 3 coords, 2 uv)

    h = 1e-5 * float(np.max(ref.hi - ref.lo))
    G = grad(kernel.uv, po, h)
    gu, gv = G[:, :, 0], G[:, :, 1]
    det = np.einsum("ni,ni->n", gu, np.cross(gv, n))
    regular = np.abs(det) > 0.05 * np.linalg.norm(gu, axis=1) * np.linalg.norm(gv, axis=1) * np.linalg.norm(n, axis=1)
    assert regular.mean() > 0.8
    r = regular
    for tan, want_u, want_v in ((tu_o, 1, 0), (tv_o, 0, 1)):
        scale = np.linalg.norm(tan[r], axis=1) * np.linalg.norm(n[r], axis=1)
        assert np.abs(np.einsum("ni,ni->n", tan[r], n[r]) / scale).max() < 1e-4  # tangent to the surface
        du = np.einsum("ni,ni->n", gu[r], tan[r])
        dv = np.einsum("ni,ni->n", gv[r], tan[r])
        assert np.abs(du - want_u).max() < 2e-3 and np.abs(dv - want_v).max() < 2e-3, \
            (name, np.abs(du - want_u).max(), np.abs(dv - want_v).max())


def extreme_points(ref, rng, w, n=4000, rounds=6):
    """Surface points (object space) maximising w . (M x) over the clipped
    surface, by sampling and resampling lines around the best points."""
    pts = surface_points(ref, rng, n)
    size = np.max(ref.hi - ref.lo)
    for r in range(rounds):
        best = pts[np.argsort(ref.to_world(pts) @ w)[-64:]]
        o = np.repeat(best, 16, axis=0) + rng.normal(size=(64 * 16, 3)) * size * 0.1 ** (r + 1)
        o = np.clip(o, ref.lo, ref.hi)
        d = random_dirs(rng, len(o))
        new = [pts]
        for root in ref.roots(o, d):
            p = o + d * root[:, None]
            ok = np.isfinite(root) & np.all((p >= ref.lo) & (p <= ref.hi), axis=1)
            new.append(p[ok])
        pts = np.concatenate(new)
    return pts


@pytest.mark.parametrize("name,make,seed", CASES, ids=[c[0] for c in CASES])
def test_bounds_contain_surface(name, make, seed):
    """The world box holds every surface point, and is tight: within 3% of the
    clip box's world size of the surface's own extremes (the core searches an
    octree of the clip box 7 levels deep)."""
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    rng = np.random.default_rng(seed + 7)
    kernel = make()
    M = random_affine(rng, mirror=seed % 2 == 0)
    ref = Reference(kernel, M)
    core = session(kernel, M)
    nodes, _ = testing.bvh_arrays(core)
    lo, hi = nodes[0, 0:3].astype(np.float64), nodes[0, 4:7].astype(np.float64)
    pw = ref.to_world(surface_points(ref, rng, 20000))
    assert np.all(pw >= lo) and np.all(pw <= hi)
    for axis in range(3):
        for sgn in (1.0, -1.0):
            w = np.zeros(3)
            w[axis] = sgn
            e = ref.to_world(extreme_points(ref, rng, w)) @ w
            bound = hi[axis] if sgn > 0 else -lo[axis]
            assert e.max() <= bound, "a surface point outside the bounds"
            assert bound - e.max() <= 0.03 * ref.scale, f"bounds loose by {(bound - e.max()) / ref.scale:.3f} of the size"


def test_linear_cases_and_root_order():
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    # A plane (A..F = 0: the quadratic is linear in t) clipped to a box.
    k = Q.QuadricKernel({"G": 1.0, "H": 1.0, "J": -0.5}, [-1, -1, -1], [1, 1, 1])
    core = session(k, np.eye(4))
    o = f32([[3, 3, 0], [3, 3, 5], [-3, -3, 0.2], [0, 0, 0.5]])
    d = f32([[-1, -1, 0], [-1, -1, 0], [1, 1, 0], [0, 0, 1]])
    t, prim, p, ng, uv = testing.surfaces(core, o, d, np.full(4, np.inf, np.float32))
    np.testing.assert_allclose(t[[0, 2]], [2.75, 3.25], rtol=1e-6)  # x + y = 0.5
    assert prim[1] < 0  # z = 5 is outside the clip box
    assert prim[3] < 0  # parallel to the plane (a = b = 0)
    np.testing.assert_allclose(ng[[0, 2]], [[np.sqrt(0.5), np.sqrt(0.5), 0]] * 2, atol=1e-6)  # grad f, to f > 0
    np.testing.assert_allclose(uv[0], [0.625, 0.625], atol=1e-6)  # (x, y) = (0.25, 0.25) in the clip box
    # Rays along a paraboloid's axis: a = 0 exactly in the core's object space.
    par = Q.ParaboloidKernel(radius=1.0, height=1.0, z_min=0.0, z_max=1.0)
    core = session(par, np.eye(4))
    t, prim, p, ng, uv = testing.surfaces(core, f32([[0, 0, -2], [0.5, 0, 3]]), f32([[0, 0, 1], [0, 0, -1]]), f32([np.inf] * 2))
    np.testing.assert_allclose(t, [2.0, 2.75], rtol=1e-6)  # the apex; z = 0.25
    np.testing.assert_allclose(ng[0], [0, 0, -1], atol=1e-6)
    # The second root wins when the first lies outside the clip box; the
    # normal stays outward (flipped by flip_normals) whichever side is hit.
    for flip in (False, True):
        cyl = Q.EllipticCylinderKernel(radius=1.0, z_min=0.0, z_max=1.0, flip_normals=flip)
        core = session(cyl, np.eye(4))
        t, prim, p, ng, uv = testing.surfaces(core, f32([[-3, 0, -0.7]]), f32([[1, 0, 0.25]]), f32([np.inf]))
        np.testing.assert_allclose(t, [4.0], rtol=1e-6)  # x = -1 at z = -0.2 is clipped; x = 1 at z = 0.3
        np.testing.assert_allclose(ng[0], [-1 if flip else 1, 0, 0], atol=1e-6)
        np.testing.assert_allclose(uv[0], [0.0, 0.3], atol=1e-6)


# ------------------------------------------------------------------ renders
def _checker(n=8):
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    c = np.where((i + j) % 2 == 0, 0.9, 0.1)[..., None] * np.array([1.0, 0.8, 0.6])
    return hg.Texture(texels=c, filter="nearest", name="checker")


def _object_scene(kernel, M, material):
    floor = hg.MeshKernel([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]], [[0, 1, 2], [0, 2, 3]])
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=floor, material=hg.Material("grey", reflectance=0.5),
                           transform=np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.6], [0, 0, 0, 1.0]])))
    root.add_child(hg.Node("object", kernel=kernel, material=material, transform=M))
    lamp = np.eye(4)
    lamp[:3, 3] = [2, -3, 4]
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(25.0), transform=lamp))
    root.add_child(hg.Node("sky", kernel=hg.ConstantLightKernel(0.3)))
    cam = hg.Camera.look_at([0.5, -6, 2.5], [0, 0, 0.4], [0, 0, 1], fov=35, width=48, height=48)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=4))


def _render(scene, device, spp=32):
    s = hg.Session(iid(scene), seed=11, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(spp)
    return s.image().astype(np.float64), s.variance().astype(np.float64)


def _textured_anisotropic():
    # A checker texture (uv) plus an anisotropic lobe oriented by dp/du.
    return hg.Material("m", type="bsdf", components=[
        hg.Component("lambert", (0.6, 0.6, 0.6), {}, _checker()),
        hg.Component("ward", (0.4, 0.4, 0.4), {"alpha_x": 0.05, "alpha_y": 0.4})])


@pytest.mark.parametrize("which", ["ellipsoid", "elliptic_cylinder"])
def test_renders_like_the_equivalent_kernel(which, device):
    """An ellipsoid quadric renders like a sphere kernel scaled by the same
    transform (and an elliptic cylinder like the cylinder kernel): same
    silhouette, normals, uv (a checker texture) and dp/du (an anisotropic
    lobe). Same seed, so the images agree far inside the noise."""
    rng = np.random.default_rng(4)
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    M = np.eye(4)
    M[:3, :3] = q * np.sign(np.diag(r)) @ (np.eye(3) + np.triu(rng.uniform(-0.2, 0.2, (3, 3)), 1))
    M[:3, 3] = [0.1, 0.2, 0.5]
    if which == "ellipsoid":
        c, rad = np.array([0.2, -0.1, 0.3]), np.array([0.9, 0.6, 0.7])
        quad = Q.EllipsoidKernel(center=c, radii=rad)
        other, Mo = SphereKernel(), M @ np.block([[np.diag(rad), c[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    else:
        quad = Q.EllipticCylinderKernel(radius=0.8, z_min=-0.5, z_max=0.7)
        other = CylinderKernel(p0=[0, 0, -0.5], p1=[0, 0, 0.7], radius=0.8)
        Mo = M
    a, va = _render(_object_scene(quad, M, _textured_anisotropic()), device)
    b, vb = _render(_object_scene(other, Mo, _textured_anisotropic()), device)
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    # the object covers a good part of the image, and it is not black
    sa, _ = _render(_object_scene(quad, M, hg.Material("black", reflectance=0.0)), device, spp=4)
    assert (np.abs(sa - a).max(axis=-1) > 0.05).mean() > 0.1
    diff = np.abs(a - b).max(axis=-1)
    assert (diff > 1e-3 * a.max()).mean() < 0.01, f"{(diff > 1e-3 * a.max()).mean():.3f} of the pixels differ"
    z = (a - b).sum(axis=(0, 1)) / np.sqrt((va + vb).sum(axis=(0, 1)))
    assert np.all(np.abs(z) < 1.0), z  # identical up to a handful of diverging paths
    assert np.abs(a.mean() - b.mean()) < 1e-3 * a.mean()


def test_mixed_scene_with_triangles_renders_finite(device):
    """Every named quadric and a random one, with different materials, among
    the Cornell box's triangles and lit by its area light."""
    scene = hg.cornell_box()
    scene.camera.width = scene.camera.height = 48
    mats = [hg.Material("white", reflectance=0.8),
            hg.Material("glass", type="bsdf", components=[hg.Component("dielectric")]),
            hg.Material("gold", type="bsdf", components=[hg.Component("rough_conductor", params={"alpha_x": 0.2})]),
            hg.Material("mirror", type="bsdf", components=[hg.Component("mirror")]),
            hg.Material("plastic", type="bsdf", components=[hg.Component("lambert", (0.5, 0.2, 0.2)),
                                                             hg.Component("blinn", (0.4, 0.4, 0.4))]),
            _textured_anisotropic(),
            hg.Material("rough", type="bsdf", components=[hg.Component("oren_nayar", (0.7, 0.7, 0.3))])]
    kernels = [make() for make in NAMED.values()] + [random_quadric(100)]
    for i, k in enumerate(kernels):
        ref = Reference(k, np.eye(4))
        size = np.max(ref.hi - ref.lo)
        M = np.eye(4)
        M[:3, :3] *= 0.35 / size
        M[:3, 3] = [-0.6 + 0.4 * (i % 4), -0.5 + 0.5 * (i // 4), 0.0]
        M[:3, 3] -= M[:3, :3] @ ((ref.lo + ref.hi) / 2)
        scene.root.add_child(hg.Node(f"q{i}", kernel=k, material=mats[i % len(mats)], transform=M))
    s = hg.Session(scene, seed=2, device=device)
    s.render_pass(8)
    img = s.image()
    assert img.shape == (48, 48, 3)
    assert np.all(np.isfinite(img)) and np.all(img >= 0)
    base = hg.Session(_cornell_small(), seed=2, device=device)
    base.render_pass(8)
    assert np.abs(img - base.image()).max(axis=-1).mean() > 0.01  # the quadrics are visible


def _cornell_small():
    scene = hg.cornell_box()
    scene.camera.width = scene.camera.height = 48
    return scene


def test_json_scene_and_errors():
    # CPU only: loading and the scene's validation run on the host.
    kernels = {
        "q": {"type": "quadric", "coefficients": {"A": 1, "B": 1, "I": -1}, "clip_min": [-1, -1, 0], "clip_max": [1, 1, 1]},
        "e": {"type": "ellipsoid", "center": [0, 0, 1], "radii": [1, 2, 0.5], "flip_normals": True},
        "c": {"type": "elliptic_cylinder", "radius": [1, 2], "z_min": -1, "z_max": 1},
        "k": {"type": "cone", "radius": 0.5, "height": 2, "apex": 0, "z_min": 0, "z_max": 2},
        "p": {"type": "paraboloid", "radius": 1, "height": 1, "z_min": 0, "z_max": 2},
        "h1": {"type": "hyperboloid1", "radius": [1, 0.5], "c": 2, "z_min": -1, "z_max": 1},
        "h2": {"type": "hyperboloid2", "radius": 1, "c": 0.5, "z_min": 0, "z_max": 2},
    }
    scene = hg.load_dict({"kernels": kernels, "nodes": [{"name": n, "kernel": n} for n in kernels]})
    ks = {n: scene.find(n).kernel for n in kernels}
    assert type(ks["q"]) is Q.QuadricKernel and type(ks["h2"]) is Q.Hyperboloid2Kernel and ks["e"].flip_normals
    np.testing.assert_array_equal(ks["q"].coefficients, [1, 1, 0, 0, 0, 0, 0, 0, -1, 0])
    # spec() round trip (hybridgi convert writes it)
    again = hg.load_dict({"kernels": {n: k.spec() for n, k in ks.items()}, "nodes": [{"name": n, "kernel": n} for n in ks]})
    for n, k in ks.items():
        k2 = again.find(n).kernel
        np.testing.assert_allclose(k2.data(), k.data())
        np.testing.assert_allclose(k2.object_matrix(), k.object_matrix())
        np.testing.assert_allclose(k2.params(), k.params())
    hg.Session(scene, device="cpu")._core  # the core accepts all of them

    bad = [
        ({"type": "quadric", "coefficients": [1, 2, 3], "clip_min": [-1, -1, -1], "clip_max": [1, 1, 1]}, "coefficients"),
        ({"type": "quadric", "coefficients": {"A": 1, "Z": 2}, "clip_min": [-1, -1, -1], "clip_max": [1, 1, 1]}, "coefficients"),
        ({"type": "quadric", "coefficients": [0] * 9 + [1], "clip_min": [-1, -1, -1], "clip_max": [1, 1, 1]}, "degenerate"),
        ({"type": "quadric", "coefficients": [1] * 10, "clip_min": [-1, -1, 1], "clip_max": [1, 1, 1]}, "empty clip box"),
        ({"type": "quadric", "coefficients": [1] * 10, "clip_min": [-1, -1, -1]}, "clip_max"),
        ({"type": "quadric", "coefficients": {"A": 1, "B": 1, "C": 1, "J": -1}, "clip_min": [2, 2, 2],
          "clip_max": [3, 3, 3]}, "does not cross the clip box"),
        ({"type": "quadric", "coefficients": {"A": 1}, "clip_min": [-1, -1, -1], "clip_max": [1, 1, 1]},
         "does not cross"),  # x^2 = 0 only touches 0
        ({"type": "ellipsoid", "radii": [1, -1, 1]}, "radii"),
        ({"type": "elliptic_cylinder", "z_min": 2, "z_max": 1}, "empty height range"),
        ({"type": "cone", "height": 1, "apex": 1}, "must differ from apex"),
        ({"type": "paraboloid", "z_min": -1}, "z_min"),
        ({"type": "hyperboloid2", "c": 1, "z_min": -0.5, "z_max": 0.9}, "holds no surface"),
        ({"type": "hyperboloid1", "radius": [1, 2, 3]}, "radius"),
        ({"type": "cone", "slope": 1}, "unknown field"),
    ]
    for spec, words in bad:
        with pytest.raises(SceneError, match=words):
            hg.load_dict({"kernels": {"x": spec}, "nodes": [{"name": "n", "kernel": "x"}]})
    # no area sampling: an emitter found only where rays hit it (tests/test_hit_only_emitters.py)
    s = hg.load_dict({"kernels": {"x": kernels["e"]}, "nodes": [{"name": "n", "kernel": "x",
                                                                   "emitter": {"type": "area", "radiance": 1}}]})
    with pytest.warns(hg.SceneWarning, match="no area sampling"):
        hg.Session(s, device="cpu").render_pass(1)  # host-side check before any backend
    # Python API errors name the field
    with pytest.raises(SceneError, match="quadric coefficients"):
        Q.QuadricKernel([1, 2, np.nan, 0, 0, 0, 0, 0, 0, 0], [-1] * 3, [1] * 3)
    with pytest.raises(SceneError, match="clip_min"):
        Q.QuadricKernel([1] * 10, [-1, -1], [1] * 3)
