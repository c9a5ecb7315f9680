"""Implicit surfaces (issue #6 items 5 and 6): the `sdf` kind against float64 analytic answers
(sphere, box, torus) and a float64 march of the same SDF (CSG trees), the fractal kinds
(`julia`, `mandelbulb`) against a float64 dense march of the same distance estimator; bounds,
normals, rays that start on the surface, renders and parameter errors."""
import json
import math

import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from hybridgi import sdf
from hybridgi.math.transform import compose

from test_render import block_z
from conftest import iid

RAY_EPS = 8.940697e-05  # kRayEpsilon in shapes/mesh.h: the integrator's offset rule


# ---------------------------------------------------------------- helpers
def session_for(kernel, transform=None):
    """A CPU session: its users test the core's host hooks (surfaces)."""
    root = hg.Node("root")
    root.add_child(hg.Node("shape", kernel=kernel, transform=transform, material=hg.Material("m", reflectance=0.5)))
    return hg.Session(hg.Scene(root), device="cpu")


def query(s, o, d, tmax=None):
    o = np.ascontiguousarray(o, np.float32)
    d = np.ascontiguousarray(d, np.float32)
    tm = np.full(len(o), 1e30, np.float32) if tmax is None else np.asarray(tmax, np.float32)
    t, prim, p, ng, _ = testing.surfaces(s._core, o, d, tm)
    return t.astype(np.float64), prim >= 0, p.astype(np.float64), ng.astype(np.float64)


def root_box(s):
    nodes, _ = testing.bvh_arrays(s._core)
    return nodes[0, 0:3].astype(np.float64), nodes[0, 4:7].astype(np.float64)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_dirs(rng, n):
    return unit(rng.normal(size=(n, 3)))


def similarity(scale, axis, angle, t):
    m = compose([{"translate": list(t)}, {"rotate": {"axis": list(axis), "angle": angle}}, {"scale": scale}])
    return m


def apply(m, p):
    return p @ m[:3, :3].T + m[:3, 3]


def offset_origin(p, n, d, eps_world):
    """The integrator's rule (shapes/mesh.h offset_origin) in float64."""
    mag = (1 + np.abs(p).max(axis=1)) * RAY_EPS + eps_world
    side = np.where(np.sum(n * d, axis=1) >= 0, 1.0, -1.0)
    return p + n * (mag * side)[:, None]


# ---------------------------------------------------------------- float64 reference SDF (from the JSON form)
def _box(q, b):
    e = np.abs(q) - b
    return np.linalg.norm(np.maximum(e, 0), axis=1) + np.minimum(e.max(axis=1), 0)


def _smin(a, b, k):
    h = np.maximum(k - np.abs(a - b), 0) / k
    return np.minimum(a, b) - 0.25 * k * h * h


def _capped_cylinder(p, a, b, r):  # Quilez's exact capped cylinder between a and b
    ba, pa = b - a, p - a
    baba = ba @ ba
    paba = pa @ ba
    x = np.linalg.norm(pa * baba - paba[:, None] * ba, axis=1) - r * baba
    y = np.abs(paba - 0.5 * baba) - 0.5 * baba
    x2, y2 = x * x, y * y * baba
    d = np.where(np.maximum(x, y) < 0, -np.minimum(x2, y2), np.where(x > 0, x2, 0) + np.where(y > 0, y2, 0))
    return np.sign(d) * np.sqrt(np.abs(d)) / baba


def ref_sdf(node):
    """A JSON SDF node as a float64 function of points (N, 3), by its documented semantics: a
    node with transform M is sigma_min(M) * g(M^-1 p)."""
    return ref_compile(json.dumps(node))


_REF_CACHE = {}


def ref_compile(key: str):
    """The JSON node (as a string) as a float64 function of points, built once."""
    if key not in _REF_CACHE:
        _REF_CACHE[key] = _ref_build(json.loads(key))
    return _REF_CACHE[key]


def _ref_build(node):
    m = compose(node["transform"]) if "transform" in node else np.eye(4)
    inv = np.linalg.inv(m)
    A, b = inv[:3, :3].T.copy(), inv[:3, 3].copy()
    c = np.linalg.svd(m[:3, :3], compute_uv=False).min()
    op = node["op"]
    if op == "sphere":
        r = node["radius"]
        g = lambda q: np.linalg.norm(q, axis=1) - r
    elif op == "box":
        hb = np.asarray(node["half_size"], float)
        g = lambda q: _box(q, hb)
    elif op == "round_box":
        r = node["radius"]
        hb = np.asarray(node["half_size"], float) - r
        g = lambda q: _box(q, hb) - r
    elif op == "torus":
        R, r = node["major_radius"], node["minor_radius"]
        g = lambda q: np.hypot(np.hypot(q[:, 0], q[:, 1]) - R, q[:, 2]) - r
    elif op == "capsule":
        a, ba, r = np.asarray(node["a"], float), np.subtract(node["b"], node["a"]), node["radius"]

        def g(q):
            h = np.clip((q - a) @ ba / (ba @ ba), 0, 1)
            return np.linalg.norm(q - a - h[:, None] * ba, axis=1) - r
    elif op == "cylinder":
        a, bb, r = np.asarray(node["a"], float), np.asarray(node["b"], float), node["radius"]
        g = lambda q: _capped_cylinder(q, a, bb, r)
    elif op in ("round", "shell", "displace"):
        ch = _ref_build(node["child"])
        if op == "round":
            g = lambda q, r=node["radius"]: ch(q) - r
        elif op == "shell":
            g = lambda q, t=node["thickness"]: np.abs(ch(q)) - t
        else:
            w, amp = node["frequency"], node["amplitude"]
            g = lambda q: ch(q) + amp * np.sin(w * q[:, 0]) * np.sin(w * q[:, 1]) * np.sin(w * q[:, 2])
    else:
        kids = [_ref_build(ch) for ch in node["children"]]
        k = node.get("k", 0.0)
        comb = {"union": np.minimum, "intersection": np.maximum, "difference": lambda v, b: np.maximum(v, -b),
                "smooth_union": lambda v, b: _smin(v, b, k),
                "smooth_intersection": lambda v, b: -_smin(-v, -b, k),
                "smooth_difference": lambda v, b: -_smin(-v, b, k)}[op]

        def g(q):
            v = kids[0](q)
            for kid in kids[1:]:
                v = comb(v, kid(q))
            return v
    return lambda p: c * g(p @ A + b)


def ref_gradient(f, p, h=1e-6):
    e = np.eye(3) * h
    return np.stack([(f(p + e[i]) - f(p - e[i])) / (2 * h) for i in range(3)], axis=1)


def smooth_normal(f, p):
    """Unit gradient by central differences where it is well defined (two step sizes agree),
    NaN at creases (box edges, CSG seams) where the normal is ambiguous."""
    g1, g2 = ref_gradient(f, p, 1e-5), ref_gradient(f, p, 1e-7)
    ok = np.linalg.norm(g1 - g2, axis=1) < 1e-4 * np.linalg.norm(g1, axis=1)
    n = unit(g1)
    n[~ok] = np.nan
    return n


def ref_march(f, o, d, t0, t1, hmin, lipschitz=1.0):
    """First sign change of f along o + t d in [t0, t1] (float64): steps of max(|f| / L, hmin),
    which finds every crossing that a fixed step of hmin finds (|f| / L is a safe step for an
    L-Lipschitz f), then 60 bisections. Returns t (inf: none)."""
    n = len(o)
    dl = np.linalg.norm(d, axis=1)
    t = t0.copy()
    fa = f(o + d * t[:, None])
    s = np.where(fa < 0, -1.0, 1.0)
    out, brack = np.full(n, np.inf), np.full(n, np.inf)
    act = np.nonzero(t <= t1)[0]
    ga = s * fa
    while act.size:
        step = np.maximum(ga[act] / lipschitz, hmin) / dl[act]
        tn = np.minimum(t[act] + step, t1[act])
        fb = f(o[act] + d[act] * tn[:, None])
        cross = s[act] * fb <= 0
        brack[act[cross]] = tn[cross]
        t[act[~cross]], ga[act] = tn[~cross], s[act] * fb
        act = act[~cross & (tn < t1[act])]
    idx = np.nonzero(np.isfinite(brack))[0]  # bisect all brackets [t, brack] at once
    ta, tb = t[idx], brack[idx]
    for _ in range(60):
        tm = 0.5 * (ta + tb)
        pos = s[idx] * f(o[idx] + d[idx] * tm[:, None]) > 0
        ta, tb = np.where(pos, tm, ta), np.where(pos, tb, tm)
    out[idx] = 0.5 * (ta + tb)
    return out


def clip_box(lo, hi, o, d):
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(d == 0, 1e-300, d)
        ta, tb = (lo - o) * inv, (hi - o) * inv
    t0 = np.maximum(np.minimum(ta, tb).max(axis=1), 0.0)
    t1 = np.maximum(ta, tb).min(axis=1)
    return t0, t1


def min_along(f, o, d, t0, t1, n=4000):
    """min f over a dense sampling of each ray's segment (for classifying grazing rays)."""
    out = np.empty(len(o))
    for i in range(len(o)):
        ts = np.linspace(t0[i], t1[i], n)
        out[i] = f(o[i] + d[i] * ts[:, None]).min()
    return out


def compare(f, o, d, ours, t_ref, lo, hi, scale, graze_tol, t_tol=2e-5, normal_tol=1e-4, where="",
            max_graze=None):
    """Check our hits against reference distances t_ref (inf: miss). Disagreements are allowed
    only for grazing rays, classified by the float64 field f along the ray: a hit/miss
    disagreement needs |min f| < graze_tol along the ray (it barely touches or barely misses);
    an earlier hit of ours must lie on the surface (|f| small: the ray touches it there first);
    a later hit of ours may only have skipped a dip of f shallower than graze_tol. Returns counts."""
    t, hit, p, ng = ours
    ref_hit = np.isfinite(t_ref)
    dl = np.linalg.norm(d, axis=1)
    mism = np.nonzero(hit != ref_hit)[0]
    if mism.size:
        t0, t1 = clip_box(lo, hi, o[mism], d[mism])
        fmin = min_along(f, o[mism], d[mism], t0, np.maximum(t1, t0))
        bad = np.abs(fmin) > graze_tol * scale
        assert not bad.any(), (f"{where}: {int(bad.sum())} hit/miss disagreements that are not grazing "
                               f"(ours hit={hit[mism][bad][:5]}, min f along the ray={fmin[bad][:5]})")
    both = np.nonzero(hit & ref_hit)[0]
    # 1. every reported point lies on the surface
    fp = np.abs(f(p[both]))
    assert fp.max(initial=0) < 2e-5 * scale, f"{where}: hit point off the surface by {fp.max():.3g}"
    # 2. distances agree; grazing rays: the error along the ray grows as 1 / cos
    nref = smooth_normal(f, o[both] + d[both] * t_ref[both][:, None])
    cos = np.abs(np.sum(nref * unit(d[both]), axis=1))
    cos = np.where(np.isnan(nref[:, 0]), 1e-2, np.maximum(cos, 1e-6))  # creases: a loose 1e-2
    dt = (t[both] - t_ref[both]) * dl[both]
    off = np.abs(dt) > t_tol * scale / cos
    late = both[off & (dt > 0)]
    if late.size:  # we skipped the reference's crossing: only a shallow dip may be skipped
        tl = t[late] - 1e-3 * scale / dl[late]
        fmin = min_along(f, o[late], d[late], t_ref[late], np.maximum(tl, t_ref[late]))
        bad = fmin < -graze_tol * scale
        assert not bad.any(), f"{where}: {int(bad.sum())} hits skip a real crossing (depth {-fmin[bad][:5]})"
    # 3. normals where the surface is smooth
    npt = smooth_normal(f, p[both])
    ok = ~np.isnan(npt[:, 0])
    dots = np.sum(unit(ng[both][ok]) * npt[ok], axis=1)
    assert dots.min(initial=1) > 1 - normal_tol, \
        f"{where}: normal error {math.degrees(math.acos(min(1, dots.min()))):.3g} deg"
    n_graze = int(mism.size + off.sum())
    if max_graze is not None:
        assert n_graze <= max_graze * len(o), f"{where}: {n_graze} grazing disagreements of {len(o)} rays"
    ok_dt = np.abs(dt[~off])
    return {"rays": len(o), "hits": int(both.size), "grazing_disagreements": n_graze,
            "max_dist_error": float(ok_dt.max(initial=0)), "normals_checked": int(ok.sum())}


def assert_no_self_hits(ours, t_ref, d, scale, where, tol=1e-5):
    """Rays that leave a surface must not hit it again right away, nearer than the reference's
    first hit (a legitimate nearby hit, e.g. the exit next to an edge, is in the reference too)."""
    t, hit = ours[0], ours[1]
    dl = np.linalg.norm(d, axis=1)
    with np.errstate(invalid="ignore"):  # inf - inf where both miss
        near = hit & (t * dl < 1e-3 * scale) & (t * dl < t_ref * dl - tol * scale)
    assert not near.any(), f"{where}: {int(near.sum())} rays re-hit the surface they start on"


# ---------------------------------------------------------------- ray families
def rays_outside(rng, n, center, radius):
    """From a sphere of 3 radii towards random points of the box of 1.2 radii: hits and misses."""
    o = center + random_dirs(rng, n) * 3 * radius
    target = center + rng.uniform(-1.2, 1.2, (n, 3)) * radius
    return o, (target - o) * rng.uniform(0.3, 2.0, (n, 1))  # unnormalised directions


def rays_grazing(rng, p, n_surf, radius):
    """Nearly tangent rays through surface points p (normals n_surf): a random tangent
    direction tilted by at most 1e-3 rad into or out of the surface."""
    m = len(p)
    tang = unit(np.cross(n_surf, random_dirs(rng, m)))
    a = rng.uniform(-1e-3, 1e-3, m)[:, None]
    d = unit(tang * np.cos(a) - n_surf * np.sin(a))
    return p - d * 2 * radius, d


def rays_from_surface(rng, p, n_surf, eps_world):
    """Rays leaving surface points as the integrator starts them: half outwards (reflection),
    half inwards (transmission), origins offset by the integrator's rule."""
    m = len(p)
    d = random_dirs(rng, m)
    flip = np.sum(d * n_surf, axis=1) < 0
    d[flip] *= -1  # outward
    inward = rng.random(m) < 0.5
    d[inward] *= -1
    return offset_origin(p, n_surf, d, eps_world), d


def eps_world(kernel, m):
    return float(kernel.params()[5] if isinstance(kernel, sdf.SdfKernel) else kernel.data()[5]) * np.linalg.norm(m[:3, :3])


# ---------------------------------------------------------------- single primitives vs analytic answers
def analytic_sphere(c, r, o, d):
    oc = o - c
    a = np.sum(d * d, axis=1)
    b = np.sum(oc * d, axis=1)
    cc = np.sum(oc * oc, axis=1) - r * r
    disc = b * b - a * cc
    sq = np.sqrt(np.maximum(disc, 0))
    t0, t1 = (-b - sq) / a, (-b + sq) / a
    t = np.where(t0 > 0, t0, np.where(t1 > 0, t1, np.inf))
    return np.where(disc >= 0, t, np.inf)


def analytic_box(m, half, o, d):
    """Box [-half, half] placed by the affine m (any), slab test in its frame."""
    inv = np.linalg.inv(m)
    ol, dl = apply(inv, o), d @ inv[:3, :3].T
    with np.errstate(divide="ignore", invalid="ignore"):
        iv = 1.0 / np.where(dl == 0, 1e-300, dl)
        ta, tb = (-half - ol) * iv, (half - ol) * iv
    tn, tf = np.minimum(ta, tb).max(axis=1), np.maximum(ta, tb).min(axis=1)
    t = np.where(tn > 0, tn, tf)
    return np.where((tn <= tf) & (tf > 0), t, np.inf)


def analytic_torus(m, R, r, o, d):
    """Torus about z in the frame of the rigid m: smallest positive root of the quartic
    (|p|^2 + R^2 - r^2)^2 = 4 R^2 (x^2 + y^2), companion-matrix eigenvalues, Newton-polished."""
    inv = np.linalg.inv(m)
    ol, dl = apply(inv, o), d @ inv[:3, :3].T
    a = np.sum(dl * dl, 1)
    b = 2 * np.sum(ol * dl, 1)
    c = np.sum(ol * ol, 1) + R * R - r * r
    co = np.stack([a * a, 2 * a * b, b * b + 2 * a * c - 4 * R * R * (dl[:, 0] ** 2 + dl[:, 1] ** 2),
                   2 * b * c - 8 * R * R * (ol[:, 0] * dl[:, 0] + ol[:, 1] * dl[:, 1]),
                   c * c - 4 * R * R * (ol[:, 0] ** 2 + ol[:, 1] ** 2)], 1)
    co = co / co[:, :1]
    comp = np.zeros((len(o), 4, 4))
    comp[:, 0, :] = -co[:, 1:]
    comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1
    roots = np.linalg.eigvals(comp)
    cand = np.where(np.abs(roots.imag) < 1e-3 * (1 + np.abs(roots.real)), roots.real, np.nan)

    def f(t):
        p = ol[:, None, :] + dl[:, None, :] * t[..., None]
        return np.hypot(np.hypot(p[..., 0], p[..., 1]) - R, p[..., 2]) - r

    for _ in range(8):  # Newton on the distance along the ray
        h = 1e-7
        fd = (f(cand + h) - f(cand - h)) / (2 * h)
        cand = cand - f(cand) / np.where(np.abs(fd) > 1e-12, fd, np.nan)
    good = (np.abs(f(cand)) < 1e-10) & (cand > 0)
    return np.where(good, cand, np.inf).min(axis=1)


def _primitive_case(name, rng):
    """(kernel, node transform, JSON node of the whole SDF in world space, analytic t function)."""
    if name == "sphere":
        c, r = np.array([0.3, -0.2, 0.5]), 0.8
        k = sdf.SdfKernel(sdf.sphere(r).translate(c))
        return k, None, k.program.to_json(), (lambda o, d: analytic_sphere(c, r, o, d)), 0.8, c
    if name == "box":
        half = np.array([0.5, 0.3, 0.8])
        inner = sdf.box(half).scale([1.2, 0.7, 1.0])  # a non-uniform scale: still a box
        world = similarity(1.5, [1, 2, 0.5], 33.0, [0.1, 0.2, -0.3])
        k = sdf.SdfKernel(inner)
        spec = {"op": "box", "half_size": list(half), "transform": (world @ inner.matrix).tolist()}
        m = world @ np.diag([1.2, 0.7, 1.0, 1.0])
        return k, world, spec, (lambda o, d: analytic_box(m, half, o, d)), 1.5, world[:3, 3]
    R, r = 0.7, 0.25
    world = similarity(1.3, [1, 0, 1], 60.0, [-0.2, 0.1, 0.4])
    k = sdf.SdfKernel(sdf.torus(R, r))
    spec = {"op": "torus", "major_radius": R, "minor_radius": r, "transform": world.tolist()}
    sm = world.copy()
    sm[:3, :3] /= 1.3  # rigid part; the scale goes into R, r
    return k, world, spec, (lambda o, d: analytic_torus(sm, 1.3 * R, 1.3 * r, o, d)), 1.3 * (R + r), world[:3, 3]


@pytest.mark.parametrize("name", ["sphere", "box", "torus"])
def test_sdf_primitive_matches_analytic(name, rng):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    k, world, spec, t_exact, radius, center = _primitive_case(name, rng)
    s = session_for(k, world)
    f = ref_sdf(spec)
    lo, hi = root_box(s)
    # 1. from outside: hits and misses (6000)
    o, d = rays_outside(rng, 6000, center, radius)
    o, d = o.astype(np.float32).astype(float), d.astype(np.float32).astype(float)
    t_ref = t_exact(o, d)
    ours = query(s, o, d)
    stats = {"outside": compare(f, o, d, ours, t_ref, lo, hi, radius, 1e-4, where=f"{name} outside", max_graze=0.01)}
    assert 0.2 < np.isfinite(t_ref).mean() < 0.9
    # surface points and normals from those hits
    hit = np.isfinite(t_ref)
    ps = (o + d * t_ref[:, None])[hit][:2500]
    ns = smooth_normal(f, ps)
    keep = ~np.isnan(ns[:, 0])
    ps, ns = ps[keep], ns[keep]
    # 2. grazing (2500)
    o2, d2 = rays_grazing(rng, ps, ns, radius)
    o2, d2 = o2.astype(np.float32).astype(float), d2.astype(np.float32).astype(float)
    stats["grazing"] = compare(f, o2, d2, query(s, o2, d2), t_exact(o2, d2), lo, hi, radius, 1e-4,
                               where=f"{name} grazing")
    # 3. starting on the surface, offset as the integrator does (2500)
    o3, d3 = rays_from_surface(rng, ps, ns, eps_world(k, np.eye(4) if world is None else world))
    o3, d3 = o3.astype(np.float32).astype(float), d3.astype(np.float32).astype(float)
    t3 = t_exact(o3, d3)
    ours3 = query(s, o3, d3)
    stats["from_surface"] = compare(f, o3, d3, ours3, t3, lo, hi, radius, 1e-4, where=f"{name} from surface", max_graze=0.01)
    assert_no_self_hits(ours3, t3, d3, radius, name)
    # 4. from inside (1000)
    pin = center + rng.uniform(-1, 1, (4000, 3)) * radius
    pin = pin[f(pin) < -1e-3 * radius][:1000]
    d4 = random_dirs(rng, len(pin))
    o4, d4 = pin.astype(np.float32).astype(float), d4.astype(np.float32).astype(float)
    t4 = t_exact(o4, d4)
    assert np.isfinite(t4).all()
    stats["inside"] = compare(f, o4, d4, query(s, o4, d4), t4, lo, hi, radius, 1e-4, where=f"{name} inside", max_graze=0.01)
    assert sum(v["rays"] for v in stats.values()) >= 10_000
    print(name, json.dumps(stats))
    # bounds contain the surface
    assert np.all(ps >= lo) and np.all(ps <= hi)


# ---------------------------------------------------------------- CSG trees vs a float64 march of the same SDF
def csg_trees():
    blob = sdf.smooth_union(sdf.sphere(0.45), sdf.box([0.3, 0.3, 0.3]).rotate([1, 1, 0], 30).translate([0.5, 0, 0]),
                            sdf.capsule([-0.6, -0.3, 0], [-0.2, 0.5, 0.2], 0.15), k=0.2)
    cut = (sdf.round_box([0.6, 0.4, 0.4], 0.1) - sdf.cylinder([0, 0, -1], [0, 0, 1], 0.25)
           - sdf.sphere(0.3).translate([0.6, 0.4, 0.4])) & sdf.sphere(0.72)
    ring = (sdf.torus(0.5, 0.12).scale([1.0, 0.6, 1.5]) | sdf.cylinder([0.3, -0.6, -0.3], [-0.3, 0.6, 0.3], 0.1)
            ).rotate([0, 1, 0], 40)
    fancy = sdf.smooth_difference(sdf.sphere(0.6).displace(0.03, 12.0), sdf.box([0.8, 0.15, 0.15]), k=0.05) \
        .shell(0.03) & sdf.box([1, 1, 0.3]).translate([0, 0, 0.2])
    inter = sdf.smooth_intersection(sdf.sphere(0.6), sdf.box([0.45, 0.45, 0.45]), k=0.1).round(0.05)
    return {"smooth_union": blob, "difference": cut, "union_nonuniform": ring, "shell_displace": fancy,
            "smooth_intersection_round": inter}


@pytest.mark.parametrize("name", list(csg_trees()))
def test_sdf_csg_matches_float64_march(name, rng):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    tree = csg_trees()[name]
    k = sdf.SdfKernel(tree)
    world = similarity(1.2, [0.3, 1, 0.2], 25.0, [0.2, -0.1, 0.3])
    s = session_for(k, world)
    g, winv = ref_sdf(tree.to_json()), np.linalg.inv(world)
    f = lambda p: 1.2 * g(apply(winv, p))  # the world-space field (zero set: the surface)
    lo, hi = root_box(s)
    center, radius = 0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo)
    L = k.lipschitz

    def t_ref(o, d):
        t0, t1 = clip_box(lo - 0.1, hi + 0.1, o, d)
        return ref_march(f, o, d, t0, np.where(t1 >= t0, t1, t0 - 1), 1e-3 * radius, L)

    o, d = rays_outside(rng, 8000, center, 0.6 * radius)
    o, d = o.astype(np.float32).astype(float), d.astype(np.float32).astype(float)
    tr = t_ref(o, d)
    assert np.isfinite(tr).mean() > 0.15
    stats = {"outside": compare(f, o, d, query(s, o, d), tr, lo, hi, radius, 2e-4, t_tol=5e-5, normal_tol=3e-4,
                                where=f"{name} outside", max_graze=0.01)}
    hit = np.isfinite(tr)
    ps = (o + d * tr[:, None])[hit][:2500]
    ns = smooth_normal(f, ps)
    keep = ~np.isnan(ns[:, 0])
    ps, ns = ps[keep], ns[keep]
    o2, d2 = rays_grazing(rng, ps, ns, radius)
    o2, d2 = o2.astype(np.float32).astype(float), d2.astype(np.float32).astype(float)
    stats["grazing"] = compare(f, o2, d2, query(s, o2, d2), t_ref(o2, d2), lo, hi, radius, 2e-4, t_tol=5e-5,
                               normal_tol=3e-4, where=f"{name} grazing")
    o3, d3 = rays_from_surface(rng, ps, ns, eps_world(k, world))
    o3, d3 = o3.astype(np.float32).astype(float), d3.astype(np.float32).astype(float)
    ours3, t3 = query(s, o3, d3), t_ref(o3, d3)
    stats["from_surface"] = compare(f, o3, d3, ours3, t3, lo, hi, radius, 2e-4, t_tol=5e-5,
                                    normal_tol=3e-4, where=f"{name} from surface", max_graze=0.01)
    assert_no_self_hits(ours3, t3, d3, radius, name)
    assert sum(v["rays"] for v in stats.values()) >= 10_000
    print(name, json.dumps(stats))
    assert np.all(ps >= lo) and np.all(ps <= hi)


# ---------------------------------------------------------------- fractals vs a float64 dense march of the same estimator
def julia_orbit64(k, p, fixed=None):
    """Orbit of z -> z^2 + c (JuliaKernel k) from points p (N, 3), float64: (|z|, |z'|, iterations
    done, escaped). Stops at escape, or after exactly fixed[i] iterations."""
    x, y, z = p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy()
    w = np.full(len(p), k.slice_w)
    c, R2 = k.c, k.escape_radius ** 2
    md, n = np.ones(len(p)), np.zeros(len(p), int)
    r2 = x * x + y * y + z * z + w * w
    for i in range(k.iterations):
        a = (r2 <= R2) if fixed is None else (i < fixed)
        md[a] *= 2 * np.sqrt(r2[a])
        xa, ya, za, wa = x[a], y[a], z[a], w[a]
        x[a], y[a], z[a], w[a] = (xa * xa - ya * ya - za * za - wa * wa + c[0], 2 * xa * ya + c[1],
                                  2 * xa * za + c[2], 2 * xa * wa + c[3])
        r2[a] = x[a] ** 2 + y[a] ** 2 + z[a] ** 2 + w[a] ** 2
        n[a] += 1
    return np.sqrt(r2), md, n, r2 > R2


def mandelbulb_orbit64(k, c, fixed=None):
    """Orbit of the triplex z -> z^n + c (MandelbulbKernel k), float64, as julia_orbit64."""
    pw = k.power
    z, dr, n = c.copy(), np.ones(len(c)), np.zeros(len(c), int)
    r = np.linalg.norm(z, axis=1)
    for i in range(k.iterations):
        a = (r <= k.bailout) if fixed is None else (i < fixed)
        zero, a = a & (r == 0), a & (r > 0)
        za, ra = z[a], r[a]
        th = np.arccos(np.clip(za[:, 2] / ra, -1, 1)) * pw
        ph = np.arctan2(za[:, 1], za[:, 0]) * pw
        dr[a] = pw * ra ** (pw - 1) * dr[a] + 1
        z[a] = (ra ** pw)[:, None] * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], 1) + c[a]
        z[zero], dr[zero] = c[zero], 1.0
        n[a | zero] += 1
        r = np.linalg.norm(z, axis=1)
    return r, dr, n, r > k.bailout


def julia_de64(k, p):
    """The Hart-Sandin-Kauffman estimator |z| log|z| / (2 |z'|) (0 inside), float64."""
    r, md, _, esc = julia_orbit64(k, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(esc, 0.5 * r * np.log(r) / md, 0.0)


def mandelbulb_de64(k, c):
    """The standard Mandelbulb estimator 0.5 log(r) r / dr (0 inside), float64."""
    r, dr, _, esc = mandelbulb_orbit64(k, c)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(esc, 0.5 * np.log(r) * r / dr, 0.0)


def dense_march(F, o, d, t0, t1, h):
    """First sign change of F along each ray in [t0, t1] by fixed steps of h (object units),
    then 50 bisections (float64). inf: none."""
    n, dl = len(o), np.linalg.norm(d, axis=1)
    t = t0.copy()
    s = np.where(F(o + d * t[:, None]) < 0, -1.0, 1.0)
    brack = np.full(n, np.inf)
    act = np.nonzero(t0 <= t1)[0]
    while act.size:
        tn = np.minimum(t[act] + h / dl[act], t1[act])
        cr = s[act] * F(o[act] + d[act] * tn[:, None]) <= 0
        brack[act[cr]] = tn[cr]
        t[act[~cr]] = tn[~cr]
        act = act[~cr & (tn < t1[act])]
    out, idx = np.full(n, np.inf), np.nonzero(np.isfinite(brack))[0]
    ta, tb = t[idx], brack[idx]
    for _ in range(50):
        tm = 0.5 * (ta + tb)
        pos = s[idx] * F(o[idx] + d[idx] * tm[:, None]) > 0
        ta, tb = np.where(pos, tm, ta), np.where(pos, tb, tm)
    out[idx] = 0.5 * (ta + tb)
    return out


def clip_sphere(R, o, d):
    a, b, c = np.sum(d * d, 1), np.sum(o * d, 1), np.sum(o * o, 1) - R * R
    disc = b * b - a * c
    sq = np.sqrt(np.maximum(disc, 0))
    return np.maximum((-b - sq) / a, 0), np.where(disc >= 0, (-b + sq) / a, -1.0)


FRACTALS = {  # kernel, float64 orbit, rays from outside (grazing and from-surface: a third each)
    "julia": (lambda: hg.JuliaKernel(c=(-0.2, 0.6, 0.2, 0.2), slice_w=0.0, iterations=12, escape_radius=4.0),
              julia_orbit64, 6000),
    "julia_slice": (lambda: hg.JuliaKernel(c=(-0.45, 0.45, 0.3, -0.1), slice_w=0.25, iterations=10,
                                           escape_radius=3.0, threshold=2e-3), julia_orbit64, 1500),
    "mandelbulb": (lambda: hg.MandelbulbKernel(power=8, iterations=8, bailout=2.0), mandelbulb_orbit64, 6000),
}


@pytest.mark.parametrize("name", list(FRACTALS))
def test_fractal_matches_float64_dense_march(name, rng):
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    make, orbit64, n_out = FRACTALS[name]
    k = make()
    de64 = julia_de64 if orbit64 is julia_orbit64 else mandelbulb_de64
    world = similarity(0.7, [1, -0.5, 0.2], 50.0, [0.3, 0.2, -0.1])
    winv = np.linalg.inv(world)
    s = session_for(k, world)
    Rb = k.bounding_radius()
    F = lambda p: de64(k, p) - k.threshold  # object space

    def reference(o, d):  # world rays -> object space, dense march in a sphere 10% beyond our bound
        ol, dlc = apply(winv, o), d @ winv[:3, :3].T
        t0, t1 = clip_sphere(1.1 * Rb, ol, dlc)
        return dense_march(F, ol, dlc, t0, t1, 3e-3 * Rb), ol, dlc

    def check(o, d, where):
        o, d = o.astype(np.float32).astype(float), d.astype(np.float32).astype(float)
        t, hit, p, ng = query(s, o, d)
        tr, ol, dlc = reference(o, d)
        dl = np.linalg.norm(dlc, axis=1)
        # rays where the coarse reference disagrees are marched again 15x finer
        with np.errstate(invalid="ignore"):
            off = (hit != np.isfinite(tr)) | (hit & (np.abs(t - tr) * dl > 1e-3 * Rb))
        coarse_rate = 1 - off.mean()
        idx = np.nonzero(off)[0]
        if idx.size:
            t0, t1 = clip_sphere(1.1 * Rb, ol[idx], dlc[idx])
            tr[idx] = dense_march(F, ol[idx], dlc[idx], t0, t1, 2e-4 * Rb)
        rh = np.isfinite(tr)
        with np.errstate(invalid="ignore"):
            agree = (hit == rh) & (~hit | (np.abs(t - tr) * dl <= 1e-3 * Rb))
        # no false hits: the float64 field changes sign within 1e-4 Rb of each of our hits (on the
        # level set de = threshold; the estimator jumps a little where the escape iteration
        # changes, so float32 and float64 may place the crossing a few 1e-5 apart)
        ph = ol[hit] + dlc[hit] * t[hit][:, None]
        ts = t[hit][:, None] + np.linspace(-1, 1, 9)[None, :] * (1e-4 * Rb / dl[hit])[:, None]
        fs = F((ol[hit][:, None, :] + dlc[hit][:, None, :] * ts[..., None]).reshape(-1, 3)).reshape(ts.shape)
        sign_change = float(np.mean((fs.min(1) <= 0) & (fs.max(1) >= 0)))
        assert sign_change > 0.995, f"{name} {where}: {1 - sign_change:.2%} of hits without a sign change"
        # normals: the gradient of the potential, |z_n| with n the hit point's escape count
        # (float64 central differences)
        nfix = orbit64(k, ph)[2]
        h = 1e-6
        g = np.stack([(orbit64(k, ph + e, nfix)[0] - orbit64(k, ph - e, nfix)[0]) / (2 * h) for e in np.eye(3) * h], 1)
        n_obj = unit(g)
        n_world = unit(n_obj @ winv[:3, :3])  # normals map by the inverse transpose
        dots = np.sum(unit(ng[hit]) * n_world, 1)
        with np.errstate(invalid="ignore"):
            earlier = int(np.sum(~agree & (t < tr)))  # ours nearer: a feature the reference stepped over
        return {"rays": len(o), "hits": int(hit.sum()), "coarse_agreement": float(coarse_rate),
                "disagree_ours_nearer": earlier, "disagree_ours_farther": int((~agree).sum()) - earlier,
                "sign_change": sign_change,
                "agreement": float(agree.mean()), "normal_p99_deg": float(np.degrees(np.arccos(
                    np.clip(np.quantile(dots, 0.01), -1, 1)))), "normal_median_deg": float(np.degrees(
                        np.arccos(np.clip(np.median(dots), -1, 1))))}, t, hit, p, ng, tr

    c = world[:3, 3]
    R = 0.7 * Rb
    o = c + random_dirs(rng, n_out) * 3 * R
    d = c + rng.uniform(-0.8, 0.8, (n_out, 3)) * R - o
    st1, t, hit, p, ng, tr = check(o, d, "outside")
    assert 0.2 < st1["hits"] / n_out
    # grazing: tangent to our normal at our hit points; from the surface: the integrator's offset
    ps, ns = p[hit][:n_out // 3], unit(ng[hit][:n_out // 3])
    o2, d2 = rays_grazing(rng, ps, ns, R)
    st2 = check(o2, d2, "grazing")[0]
    o3, d3 = rays_from_surface(rng, ps, ns, eps_world(k, world))
    inward = np.sum(d3 * ns, axis=1) < 0  # transmission: these start inside the set
    st3, t3, hit3, _, _, tr3 = check(o3, d3, "from surface")
    st3_out = check(o3[~inward], d3[~inward], "from surface, outwards")[0]
    st3_in = check(o3[inward], d3[inward], "from surface, inwards")[0]
    # hits right next to the origin: resolve the reference 20x finer still there (fractal detail
    # reaches below the threshold scale), then no re-hit may be spurious
    o3l, d3l = apply(winv, o3.astype(np.float32).astype(float)), d3.astype(np.float32).astype(float) @ winv[:3, :3].T
    dl3 = np.linalg.norm(d3l, axis=1)
    near = np.nonzero(hit3 & (t3 * dl3 < 1e-3 * Rb))[0]
    if near.size:
        t0, _ = clip_sphere(1.1 * Rb, o3l[near], d3l[near])
        tr3[near] = dense_march(F, o3l[near], d3l[near], t0, t0 + 2e-3 * Rb / dl3[near], 1e-5 * Rb)
    assert_no_self_hits((t3, hit3), tr3, d3l, Rb, name, tol=1e-4)
    stats = {"outside": st1, "grazing": st2, "from_surface_out": st3_out, "from_surface_in": st3_in}
    print(name, json.dumps(stats))
    assert st1["rays"] + st2["rays"] + st3["rays"] >= min(10_000, 1.6 * n_out)
    # Inside the set the estimator is 0 and gives no distance: rays that start there step by
    # threshold / L and may pass gaps thinner than that (docs/geometry.md).
    need = {"outside": 0.995, "grazing": 0.985, "from_surface_out": 0.995, "from_surface_in": 0.98}
    for fam, v in stats.items():
        assert v["agreement"] >= need[fam], (fam, v)
        # exits from inside lie where the escape count changes: normals are noisier there
        assert v["normal_median_deg"] < 2.0 and v["normal_p99_deg"] < (20.0 if fam == "from_surface_in" else 10.0), \
            (fam, v)
    # bounds: the reference finds no surface beyond our bounding sphere (it searched 10% beyond)
    ref_pts = (apply(winv, o) + (d @ winv[:3, :3].T) * tr[:, None])[np.isfinite(tr)]
    assert np.linalg.norm(ref_pts, axis=1).max() < Rb
    # ... nor does a dense sampling of the shell just outside it
    q = random_dirs(rng, 100_000) * (Rb * rng.uniform(1.0, 1.5, (100_000, 1)))
    assert F(q).min() > 0, f"{name}: the level set reaches beyond the bounding radius {Rb}"
    lo, hi = root_box(s)
    pw = apply(world, ref_pts)
    assert np.all(pw >= lo) and np.all(pw <= hi)


# ---------------------------------------------------------------- host-side bounds and Lipschitz rules
def test_sdf_bounds_follow_the_csg_rules():
    def box_of(e):
        return e.bounds()

    a, b = sdf.sphere(0.5), sdf.box([0.2, 0.3, 0.4]).translate([1, 0, 0])
    np.testing.assert_allclose(box_of(a), [[-0.5] * 3, [0.5] * 3], atol=1e-12)
    np.testing.assert_allclose(box_of(a | b), [[-0.5, -0.5, -0.5], [1.2, 0.5, 0.5]], atol=1e-12)
    np.testing.assert_allclose(box_of(a - b), box_of(a), atol=1e-12)  # difference: the left box
    k = 0.2  # smooth union: smin >= min - k/4, so the boxes grow by k/4 first
    np.testing.assert_allclose(box_of(sdf.smooth_union(a, b, k=k)), [[-0.55, -0.55, -0.55], [1.25, 0.55, 0.55]],
                               atol=1e-12)
    c = sdf.sphere(0.5).translate([0.6, 0, 0])
    np.testing.assert_allclose(box_of(a & c), [[0.1, -0.5, -0.5], [0.5, 0.5, 0.5]], atol=1e-12)
    np.testing.assert_allclose(box_of(sdf.smooth_intersection(a, c, k=0.3)), box_of(a & c), atol=1e-12)
    np.testing.assert_allclose(box_of(a.round(0.1)), [[-0.6] * 3, [0.6] * 3], atol=1e-12)
    np.testing.assert_allclose(box_of(a.shell(0.05)), [[-0.55] * 3, [0.55] * 3], atol=1e-12)
    np.testing.assert_allclose(box_of(a.displace(0.02, 10)), [[-0.52] * 3, [0.52] * 3], atol=1e-12)
    # transforms: a scaled node's values are sigma_min * f, so its offsets scale too
    np.testing.assert_allclose(box_of(a.round(0.1).scale(2)), [[-1.2] * 3, [1.2] * 3], atol=1e-12)
    np.testing.assert_allclose(box_of(a.scale([1, 2, 3])), [[-0.5, -1, -1.5], [0.5, 1, 1.5]], atol=1e-12)
    with pytest.raises(hg.SceneError, match="empty"):
        sdf.SdfKernel(a & b)
    # Lipschitz bound: 1 for CSG of exact distances, + amplitude * frequency for displacement
    assert sdf.SdfKernel(sdf.smooth_union(a, b, k=0.1) - c.scale([1, 3, 1])).lipschitz <= 1 + 1e-12
    assert sdf.SdfKernel(a.displace(0.02, 10)).lipschitz == pytest.approx(1.2)
    assert sdf.SdfKernel(a.displace(0.02, 10).scale(2)).lipschitz == pytest.approx(1.2)


def test_sdf_bounds_contain_the_surface_of_random_trees(rng):
    """Random CSG trees: every surface point (where |f| ~ 0) lies inside the computed box."""
    prims = [lambda: sdf.sphere(rng.uniform(0.1, 0.5)), lambda: sdf.box(rng.uniform(0.1, 0.4, 3)),
             lambda: sdf.torus(rng.uniform(0.2, 0.4), rng.uniform(0.05, 0.1)),
             lambda: sdf.capsule(rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3), rng.uniform(0.05, 0.2)),
             lambda: sdf.cylinder(rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3) + 0.05, rng.uniform(0.05, 0.2)),
             lambda: sdf.round_box(rng.uniform(0.2, 0.4, 3), 0.05)]

    def tree(depth):
        if depth == 0:
            p = prims[rng.integers(len(prims))]()
            return p.rotate(rng.normal(size=3), rng.uniform(0, 180)).scale(rng.uniform(0.6, 1.4, 3)) \
                .translate(rng.uniform(-0.4, 0.4, 3))
        a, b = tree(depth - 1), tree(depth - 1)
        op = rng.integers(5)
        e = [a | b, sdf.smooth_union(a, b, k=0.15), a - b, sdf.smooth_difference(a, b, k=0.1),
             sdf.smooth_union(a, b, k=0.3).round(0.05)][op]
        return e.scale(rng.uniform(0.8, 1.2)) if rng.random() < 0.5 else e

    checked = 0
    for _ in range(12):
        e = tree(3)
        lo, hi = e.bounds()
        f = ref_sdf(e.to_json())
        pts = rng.uniform(-1.5, 1.5, (200_000, 3))
        v = f(pts)
        near = pts[np.abs(v) < 2e-3]
        # Newton-project onto the surface (the field is 1-Lipschitz, |grad| <= 1)
        for _ in range(4):
            g = ref_gradient(f, near)
            near = near - (f(near) / np.maximum(np.sum(g * g, 1), 1e-6))[:, None] * g
        near = near[np.abs(f(near)) < 1e-9]
        assert np.all(near >= lo) and np.all(near <= hi)
        checked += len(near)
    assert checked > 1000


def test_sdf_program_keeps_the_stack_small():
    # CPU only: the core's host hooks (surfaces, intersect, occluded, bvh_arrays) are tested.
    # A chain of 200 differences and a balanced union of 1024 spheres: Sethi-Ullman ordering
    # keeps the stack within a few slots; the compiled program evaluates like the tree.
    chain = sdf.sphere(1.0)
    for i in range(200):
        chain = sdf.sphere(0.05).translate([np.cos(i), np.sin(i), 0.3 * np.sin(3 * i)]) - chain
    k = sdf.SdfKernel(chain)
    assert k.params()[6] <= 3
    leaves = [sdf.sphere(0.02).translate([i % 32 / 16 - 1, i // 32 / 16 - 1, 0]) for i in range(1024)]
    while len(leaves) > 1:
        leaves = [leaves[i] | leaves[i + 1] for i in range(0, len(leaves), 2)]
    kb = sdf.SdfKernel(leaves[0])
    assert kb.params()[6] == 11
    s = session_for(kb)
    o = np.array([[i % 32 / 16 - 1, i // 32 / 16 - 1, 1] for i in range(0, 1024, 37)])
    t, hit, _, _ = query(s, o, np.tile([0.0, 0.0, -1.0], (len(o), 1)))
    assert hit.all()
    np.testing.assert_allclose(t, 0.98, atol=1e-5)


# ---------------------------------------------------------------- renders
def _lit_scene(kernel, transform=None, width=48, height=48):
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=hg.scene.shapes.rectangle(), transform=compose(
        [{"translate": [0, -1, 0]}, {"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 4}]),
        material=hg.Material("floor", reflectance=(0.6, 0.6, 0.6))))
    root.add_child(hg.Node("obj", kernel=kernel, transform=transform,
                           material=hg.Material("obj", reflectance=(0.7, 0.4, 0.2))))
    root.add_child(hg.Node("light", kernel=hg.scene.shapes.rectangle(), transform=compose(
        [{"translate": [0.5, 2.5, 1.0]}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"scale": 0.6}]),
        material=hg.Material("l", reflectance=0.0), emitter=hg.AreaEmitter(radiance=(8, 8, 8))))
    cam = hg.Camera.look_at([0, 0.6, 4.0], [0, -0.2, 0], [0, 1, 0], fov=40, width=width, height=height)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=4))


def test_sdf_sphere_renders_like_the_sphere_kernel(device):
    from hybridgi.scene.analytic.sphere import SphereKernel
    spp = 64
    imgs = []
    for seed, kern in ((1, SphereKernel(center=(0.1, -0.2, 0.0), radius=0.8)),
                       (2, sdf.SdfKernel(sdf.sphere(0.8).translate([0.1, -0.2, 0.0])))):
        # i.i.d. samples: the statistic uses Session.variance()
        s = hg.Session(iid(_lit_scene(kern)), seed=seed, device=device)
        s.render_pass(spp)
        imgs.append((s.image(), s.variance()))
    (a, va), (b, vb) = imgs
    assert np.all(np.isfinite(b)) and b.mean() > 0.05
    z = block_z(a, b, va + vb, b=8)
    from scipy import stats
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size, np.abs(z).max()
    np.testing.assert_allclose(a.mean(), b.mean(), rtol=0.02)
    # the comparison can fail: a sphere 3% larger is caught
    # i.i.d. samples: the statistic uses Session.variance()
    s = hg.Session(iid(_lit_scene(sdf.SdfKernel(sdf.sphere(0.824).translate([0.1, -0.2, 0.0])))), seed=3, device=device)
    s.render_pass(spp)
    z = block_z(a, s.image(), va + s.variance(), b=8)
    assert (2 * stats.norm.sf(np.abs(z))).min() < 0.01 / z.size


@pytest.mark.parametrize("kernel", [hg.JuliaKernel(), hg.MandelbulbKernel(),
                                    sdf.SdfKernel(csg_trees()["shell_displace"])], ids=["julia", "mandelbulb", "sdf"])
def test_implicit_renders_are_finite_and_lit(kernel, device):
    s = hg.Session(_lit_scene(kernel, transform=compose([{"rotate": {"axis": [0, 1, 0], "angle": 30}}]),
                              width=32, height=32), seed=5, device=device)
    s.render_pass(16)
    img = s.image()
    assert np.all(np.isfinite(img))
    # the object covers the image centre and is lit there
    centre = img[12:20, 12:20].mean(axis=(0, 1))
    assert centre.min() > 0.003 and centre[0] > 2 * centre[2]  # its orange albedo


# ---------------------------------------------------------------- scene format and errors
def test_sdf_and_fractals_load_from_json_and_round_trip(tmp_path):
    tree = csg_trees()["difference"]
    d = {"version": 1, "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
         "kernels": {"blob": {"type": "sdf", "program": tree.to_json(), "max_steps": 300},
                     "j": {"type": "julia", "c": [-0.2, 0.6, 0.2, 0.2], "slice_w": 0.1, "iterations": 9,
                           "escape_radius": 5, "threshold": 0.002},
                     "mb": {"type": "mandelbulb", "power": 6, "iterations": 7, "bailout": 2.5}},
         "nodes": [{"name": "b", "kernel": "blob", "material": "m"},
                   {"name": "j", "kernel": "j", "material": "m", "transform": [{"translate": [2, 0, 0]}]},
                   {"name": "mb", "kernel": "mb", "material": "m", "transform": [{"translate": [-2, 0, 0]}]}]}
    sc = hg.load_dict(d)
    kb, kj, km = (sc.find(n).kernel for n in ("b", "j", "mb"))
    np.testing.assert_array_equal(kb.data(), sdf.SdfKernel(tree, max_steps=300).data())
    assert kb.max_steps == 300 and kj.iterations == 9 and kj.slice_w == 0.1 and km.power == 6
    # through `hybridgi convert` and back: the same arrays
    from hybridgi.loaders.json_writer import write_file
    out = tmp_path / "s.json"
    write_file(sc, out)
    sc2 = hg.load_file(out)
    for n in ("b", "j", "mb"):
        k1, k2 = sc.find(n).kernel, sc2.find(n).kernel
        np.testing.assert_array_equal(k1.data(), k2.data())
        np.testing.assert_array_equal(k1.params(), k2.params())
    # the from_json form of the expression API is the same tree
    assert sdf.from_json(json.loads(json.dumps(tree.to_json()))).to_json() == tree.to_json()


@pytest.mark.parametrize("program,match", [
    ({"op": "spheer", "radius": 1}, r"program\.op: expected one of"),
    ({"op": "sphere"}, r"program: missing required field 'radius'"),
    ({"op": "sphere", "radius": -1}, r"program\.radius: expected a positive number"),
    ({"op": "box", "half_size": [1, 1]}, r"program\.half_size: expected a list of 3 numbers"),
    ({"op": "union", "children": [{"op": "sphere", "radius": 1}]}, r"program\.children: expected a list of at least 2"),
    ({"op": "smooth_union", "children": [{"op": "sphere", "radius": 1}, {"op": "sphere", "radius": 1}]},
     r"program: missing required field 'k'"),
    ({"op": "round", "radius": 0.1, "child": {"op": "torus", "major_radius": 1}},
     r"program\.child: missing required field 'minor_radius'"),
    ({"op": "sphere", "radius": 1, "transform": [{"scale": 0}]}, r"singular"),
    ({"op": "round_box", "half_size": [0.2, 0.5, 0.5], "radius": 0.3}, r"must not exceed the smallest half size"),
    ({"op": "intersection", "children": [{"op": "sphere", "radius": 1},
                                         {"op": "sphere", "radius": 1, "transform": [{"translate": [3, 0, 0]}]}]},
     r"the shape is empty"),
    ({"op": "cylinder", "a": [0, 0, 0], "b": [0, 0, 0], "radius": 1}, r"a and b must differ"),
])
def test_sdf_json_errors_name_the_field(program, match):
    d = {"version": 1, "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
         "kernels": {"blob": {"type": "sdf", "program": program}}, "nodes": [{"kernel": "blob", "material": "m"}]}
    with pytest.raises(hg.SceneError, match=r"\$\.kernels\.blob") as e:
        hg.load_dict(d)
    assert e.match(match), str(e.value)


@pytest.mark.parametrize("make,match", [
    (lambda: sdf.sphere("big"), r"sdf sphere radius: expected a positive number, got 'big'"),
    (lambda: sdf.box([1, -1, 1]), r"sdf box half_size: expected 3 finite positive numbers"),
    (lambda: sdf.sphere(1) | 3, r"operands must be SDF expressions"),
    (lambda: sdf.smooth_union(sdf.sphere(1), sdf.sphere(1), k=0), r"sdf smooth_union k: expected a positive"),
    (lambda: sdf.sphere(1).scale(0), r"sdf scale: expected non-zero"),
    (lambda: sdf.sphere(1).rotate([0, 0, 0], 10), r"sdf rotate axis: must not be zero"),
    (lambda: sdf.sphere(1).transform(np.ones((3, 3))), r"sdf transform: expected a finite 4x4"),
    (lambda: sdf.sphere(1).displace(0.1, float("nan")), r"sdf displace frequency"),
    (lambda: sdf.SdfKernel({"op": "sphere"}), r"SDF op 'sphere' needs 'radius'"),
    (lambda: sdf.SdfKernel(sdf.sphere(1), max_steps=0), r"sdf max_steps: expected an integer in 1..100000"),
    (lambda: sdf.SdfKernel("sphere"), r"expected an SDF node"),
    (lambda: hg.JuliaKernel(c=(0, 0, 0)), r"julia c: expected 4 finite numbers"),
    (lambda: hg.JuliaKernel(escape_radius=1.2), r"julia escape_radius: must exceed"),
    (lambda: hg.JuliaKernel(iterations=0), r"julia iterations: expected an integer in 1..64"),
    (lambda: hg.JuliaKernel(iterations=2.5), r"julia iterations: expected an integer"),
    (lambda: hg.JuliaKernel(slice_w=3.0), r"julia slice_w: the slice w = 3 misses the set"),
    (lambda: hg.JuliaKernel(threshold=0), r"julia threshold: expected a finite number > 0"),
    (lambda: hg.JuliaKernel(threshold=1.0), r"julia threshold: expected a small positive distance"),
    (lambda: hg.JuliaKernel(lipschitz=-1), r"julia lipschitz"),
    (lambda: hg.MandelbulbKernel(power=1), r"mandelbulb power: expected a finite number >= 2"),
    (lambda: hg.MandelbulbKernel(bailout=1.05), r"mandelbulb bailout: must be at least"),
    (lambda: hg.MandelbulbKernel(max_steps=True), r"mandelbulb max_steps"),
])
def test_parameter_errors_are_clear(make, match):
    with pytest.raises(hg.SceneError, match=match):
        make()


def test_implicit_kinds_emit_only_where_hit():
    # No area sampling: an emitter on them is found by rays that hit it (tests/test_hit_only_emitters.py).
    for k in (sdf.SdfKernel(sdf.sphere(1)), hg.JuliaKernel(), hg.MandelbulbKernel()):
        assert k.area_sampling is False
    d = {"version": 1, "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
         "kernels": {"j": {"type": "julia"}},
         "nodes": [{"kernel": "j", "material": "m", "emitter": {"type": "area", "radiance": [1, 1, 1]}}]}
    s = hg.load_dict(d)
    with pytest.warns(hg.SceneWarning, match="julia has no area sampling"):
        hg.Session(s)
