// Shared by the implicit kinds (sdf.h, julia.h, mandelbulb.h): sphere tracing
// of a function F in object space (F < 0 inside, F > 0 outside, |grad F| <= L)
// after Hart 1996, "Sphere tracing: a geometric method for the antialiased ray
// tracing of implicit surfaces": no surface lies closer to p than |F(p)| / L,
// so that step is safe.
//
// Robustness rules (docs/geometry.md, "Implicit surfaces"):
// - A hit is a sign change of F along the ray, refined by bisection to float
//   precision; a point where |F| is merely small is not a hit. The march works
//   from either side (rays that start inside, e.g. refraction, march on -F).
// - The step is max(|F| / L, delta(s)) with the minimum step
//   delta(s) = delta0 + delta_rel * s growing with the object-space distance s
//   travelled from the ray origin (the hit tolerance, relative to distance):
//   it stops the march from stalling near the surface; only features thinner
//   than delta along the ray can be stepped over.
// - At most max_steps evaluations, and the march always reaches the end of
//   the segment: near a surface at a grazing angle a, sphere tracing shrinks
//   |F| only by (1 - sin a) per step, so once half the budget is spent the
//   minimum step becomes the remaining segment over the remaining steps (a
//   dense march). Such slow rays may then step over features thinner than
//   that step; rays that converge normally never do.
#pragma once
#include "shape_common.h"

namespace hg {

struct MarchSettings {
    float inv_lipschitz;  // 1 / L
    float delta0;         // minimum step at the ray origin (object units)
    float delta_rel;      // growth of the minimum step per unit distance
    int max_steps;
};

// Object-space ray (unnormalised d) against a box: [t0, t1] within (0, tmax).
HG_HD HG_INLINE bool clip_to_box(const BBox& b, Vec3f o, Vec3f d, float tmax, float* t0, float* t1) {
    float lo = 0.f, hi = tmax;
    for (int a = 0; a < 3; ++a) {
        float inv = safe_rcp(d[a]);
        float ta = (b.lo[a] - o[a]) * inv, tb = (b.hi[a] - o[a]) * inv;
        lo = maxf(lo, minf(ta, tb));
        hi = minf(hi, maxf(ta, tb));
    }
    *t0 = lo;
    *t1 = hi;
    return lo <= hi;
}

// Object-space ray against the origin-centred sphere of radius R.
HG_HD HG_INLINE bool clip_to_sphere(float R, Vec3f o, Vec3f d, float tmax, float* t0, float* t1) {
    float a = dot(d, d);
    if (!(a > 0.f)) return false;
    float tc = -dot(o, d) / a;  // closest approach, as in sphere.h
    Vec3f v = o + d * tc;
    float h2 = (R - length(v)) * (R + length(v)) / a;
    if (!(h2 >= 0.f)) return false;
    float h = sqrtf(h2);
    *t0 = maxf(0.f, tc - h);
    *t1 = minf(tmax, tc + h);
    return *t0 <= *t1;
}

// First sign change of f along o + d t for t in [t0, t1]; *t_hit on the
// origin's side of the root (within float precision of it).
template <class F>
HG_HD HG_INLINE bool sphere_trace(const F& f, Vec3f o, Vec3f d, float t0, float t1, const MarchSettings& m, float* t_hit) {
    const float dl = length(d);
    if (!(dl > 0.f) || !(t0 <= t1)) return false;
    const float inv_dl = 1.f / dl;
    float t = t0;
    float fa = f(o + d * t);
    const float s = fa < 0.f ? -1.f : 1.f;
    float g = s * fa;  // >= 0: distance-like value on the origin's side
    for (int i = 0; i < m.max_steps; ++i) {
        float safe = g * m.inv_lipschitz;  // no surface within this (object units)
        float step = maxf(safe, m.delta0 + m.delta_rel * t * dl) * inv_dl;
        if (2 * i >= m.max_steps) step = maxf(step, (t1 - t) / (float)(m.max_steps - i));
        float tn = t + step;
        bool last = false;
        if (!(tn < t1)) {
            if (safe * inv_dl >= t1 - t) return false;  // the safe ball reaches t1
            tn = t1;
            last = true;
        }
        float fb = f(o + d * tn);
        if (s * fb <= 0.f) {  // sign change in [t, tn]: bisect
            float ta = t, tb = tn;
            for (int k = 0; k < 48; ++k) {
                float tm = 0.5f * (ta + tb);
                if (!(tm > ta && tm < tb)) break;
                if (s * f(o + d * tm) > 0.f) ta = tm; else tb = tm;
            }
            float th = ta > 0.f ? ta : tb;
            if (!(th > 0.f)) return false;
            *t_hit = th;
            return true;
        }
        if (last) return false;
        t = tn;
        g = s * fb;
    }
    return false;
}

// Tetrahedral differences (four evaluations, O(h^2) like central
// differences): sum_i k_i f(p + h k_i) with k_i the corners of a tetrahedron.
template <class F>
HG_HD HG_INLINE Vec3f tetrahedral_gradient(const F& f, Vec3f p, float h) {
    const Vec3f k0 = {1.f, -1.f, -1.f}, k1 = {-1.f, -1.f, 1.f}, k2 = {-1.f, 1.f, -1.f}, k3 = {1.f, 1.f, 1.f};
    Vec3f g = k0 * f(p + k0 * h) + k1 * f(p + k1 * h) + k2 * f(p + k2 * h) + k3 * f(p + k3 * h);
    return g * (0.25f / h);
}

// uv = spherical angles of p about `c` (u = phi / 2 pi, v = theta / pi from
// +z, as the sphere), for cut-out lookups in intersect().
HG_HD HG_INLINE Vec2f implicit_uv(Vec3f p, Vec3f c) {
    Vec3f w = p - c;
    float r = length(w);
    float phi = atan2f(w.y, w.x);
    if (phi < 0.f) phi += 2.f * kPi;
    return {phi * (0.5f * kInvPi), r > 0.f ? acosf(clamp(w.z / r, -1.f, 1.f)) * kInvPi : 0.f};
}

// The LocalSurface of an implicit surface at p with normal n (any length):
// dp/du and dp/dv are the tangent vectors dual to the projected gradients of
// the spherical uv (so that du(dpdu) = 1, dv(dpdu) = 0, ...); where that
// system is degenerate (near the poles of the uv, or where the surface is
// tangent to the radial direction) an orthonormal tangent frame stands in.
HG_HD HG_INLINE LocalSurface implicit_surface(Vec3f p, Vec3f n, Vec3f c, float eps) {
    LocalSurface s{};
    s.p = p;
    float nl = length(n);
    s.n = nl > 0.f ? n / nl : Vec3f{0.f, 0.f, 1.f};
    s.uv = implicit_uv(p, c);
    s.eps = eps;
    Vec3f w = p - c;
    float rho2 = w.x * w.x + w.y * w.y, r2 = rho2 + w.z * w.z, rho = sqrtf(rho2);
    Frame fr = Frame::from_normal(s.n);
    s.dpdu = fr.s;
    s.dpdv = fr.t;
    if (!(rho2 > 1e-12f * r2) || !(r2 > 0.f)) return s;
    Vec3f gu = Vec3f{-w.y, w.x, 0.f} * (0.5f * kInvPi / rho2);
    Vec3f gv = Vec3f{w.z * w.x / rho, w.z * w.y / rho, -rho} * (kInvPi / r2);
    Vec3f a = gu - s.n * dot(s.n, gu), b = gv - s.n * dot(s.n, gv);
    float aa = dot(a, a), ab = dot(a, b), bb = dot(b, b);
    float det = aa * bb - ab * ab;
    if (!(det > 1e-6f * aa * bb)) return s;
    s.dpdu = (a * bb - b * ab) / det;
    s.dpdv = (b * aa - a * ab) / det;
    return s;
}

// Largest stretch of a 3x3 (row-major in a 3x4) bounded by its Frobenius
// norm: world length >= object length / this, so an object-space distance e
// is at least e * norm in world units.
HG_HD HG_INLINE float frobenius3(const float* m) {
    return sqrtf(m[0] * m[0] + m[1] * m[1] + m[2] * m[2] + m[4] * m[4] + m[5] * m[5] + m[6] * m[6] + m[8] * m[8] +
                 m[9] * m[9] + m[10] * m[10]);
}

// Kinds rendered through a distance estimator de(p) (julia.h, mandelbulb.h):
// the surface is the level set de = threshold (F = de - threshold, one
// surface for every ray, so shadow rays agree with camera rays), bounded by
// an origin-centred sphere. shape_data holds the march settings:
//   [1/L, max steps, delta0, delta_rel, bounding radius, eps (object units), normal step h]
// Normals: the gradient of the potential, i.e. of |z_n| after exactly the n
// iterations the orbit of the hit point takes to escape (its level sets are
// those of the Hubbard-Douady potential log|z_n| / 2^n up to a monotone map),
// by tetrahedral differences with step h. With n fixed this is smooth, where
// de itself jumps between escape counts and vanishes inside.
constexpr u32 kDeDataCount = 7;

struct OrbitState {
    float r, dr;  // |z_n| and |z'_n| (the derivative's norm)
    int n;        // iterations done
    bool escaped;
};

template <class DE>
struct DistanceEstimated {
    // Inside the set (the orbit does not escape) de = 0: the estimator says nothing about the
    // distance to the boundary there, and a ray that starts inside (refraction) steps by
    // threshold / L.
    HG_HD HG_INLINE static float field(const ShapeRecord& r, Vec3f p) { return DE::de(r.p, p) - DE::threshold(r.p); }

    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord&, const float*) { return 1; }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float* data, u32) {
        if (r.data_count < kDeDataCount) return BBox::empty();
        float R = data[4];
        return xform_bounds(r.to_world, BBox{vec3(-R), vec3(R)});
    }

    HG_HD HG_INLINE static bool intersect(const ShapeRecord& r, const float* data, u32, const Ray& ray, float tmax, ShapeHit* h) {
        if (r.data_count < kDeDataCount) return false;
        float t0, t1;
        if (!clip_to_sphere(data[4], ray.o, ray.d, tmax, &t0, &t1)) return false;
        MarchSettings m{data[0], data[2], data[3], (int)data[1]};
        auto f = [&](Vec3f p) { return field(r, p); };
        float t;
        if (!sphere_trace(f, ray.o, ray.d, t0, t1, m, &t) || !(t < tmax)) return false;
        Vec2f uv = implicit_uv(ray.o + ray.d * t, {0.f, 0.f, 0.f});
        h->t = t;
        h->u = uv.x;
        h->v = uv.y;
        return true;
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord& r, const float* data, u32, const Ray& ray, const ShapeHit& h) {
        Vec3f p = ray.o + ray.d * h.t;
        const int n = DE::orbit(r.p, p, DE::iterations(r.p), true).n;
        auto f = [&](Vec3f q) { return DE::orbit(r.p, q, n, false).r; };
        Vec3f g = tetrahedral_gradient(f, p, data[6]);
        return implicit_surface(p, g, {0.f, 0.f, 0.f}, data[5] * frobenius3(r.to_world));
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 0.f; }
    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f) { return {{0.f, 0.f, 0.f}, {0.f, 0.f, 1.f}}; }
};

}  // namespace hg
