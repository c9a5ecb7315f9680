// Quadric: the general second-order surface
//   f(p) = A x^2 + B y^2 + C z^2 + D xy + E yz + F xz + G x + H y + I z + J = 0
// clipped to the object box [-1, 1]^3. The host (scene/analytic/quadric.py)
// maps the kernel's clip box onto that box and rewrites the coefficients for
// it (Q' = T^T Q T on the 4x4 symmetric form), normalised to max |coef| = 1,
// so object coordinates and coefficients are O(1) whatever the user's units.
//   data[0..9]  A..J in that object space
//   p[0]        uv mode: 0 planar, 1 cylindrical, 2 spherical
//   p[1..3], p[4..6]  uv frame q = a + s * p (componentwise) in which
//               planar:      uv = (q.x, q.y)
//               cylindrical: uv = (atan2(q.y, q.x) / 2 pi, q.z)
//               spherical:   uv = (atan2(q.y, q.x) / 2 pi, acos(q.z / |q|) / pi)
// Outward normal = grad f (the side where f increases); flip_normals negates it.
// Intersection: f(o + t d) = a t^2 + b t + c solved in double with the stable
// form (Numerical Recipes §5.6), a = 0 handled as the linear case; both roots
// are tried in order against the clip box and the first inside wins. In
// double the root is as exact as the float ray it is given (about 1e-7 of the
// scene size, tests/test_shape_quadric.py), so no Newton step follows, and
// the integrator's default ray offset (1500 float ulps) clears it: eps = 0.
// No area sampling (area 0): the core refuses a quadric as an area light.
#pragma once
#include "shape_common.h"

namespace hg {

struct QuadricShape {
    enum : u32 { kUvPlanar = 0, kUvCylindrical = 1, kUvSpherical = 2 };

    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord&, const float*) { return 1; }

    // World box of the surface inside the clip box, tight to 2^-kBoundsDepth
    // of the clip box: per world axis, a branch-and-bound search over an
    // octree of the object box for the largest (smallest) world coordinate
    // of a leaf cell that the surface may cross. "May cross" is exact
    // interval arithmetic on the Taylor form of the quadratic about the cell
    // centre m: f(m + e) = f(m) + grad f(m) . e + f2(e), |e_i| <= h, so a
    // cell with |f(m)| > h |grad f(m)|_1 + h^2 sum |A..F| holds no surface.
    // Runs on the host at scene build (double).
    static constexpr int kBoundsDepth = 7;

    HG_HD HG_INLINE static bool may_cross(const double* q, const double* m, double h) {
        const double x = m[0], y = m[1], z = m[2];
        const double f = x * (q[0] * x + q[3] * y + q[5] * z + q[6]) + y * (q[1] * y + q[4] * z + q[7]) + z * (q[2] * z + q[8]) + q[9];
        const double gx = 2.0 * q[0] * x + q[3] * y + q[5] * z + q[6], gy = 2.0 * q[1] * y + q[3] * x + q[4] * z + q[7],
                     gz = 2.0 * q[2] * z + q[4] * y + q[5] * x + q[8];
        const double quad = fabs(q[0]) + fabs(q[1]) + fabs(q[2]) + fabs(q[3]) + fabs(q[4]) + fabs(q[5]);
        const double bound = h * (fabs(gx) + fabs(gy) + fabs(gz)) + h * h * quad;
        return fabs(f) <= bound * (1.0 + 1e-9) + 1e-12;  // slack for the rounding of f(m)
    }

    // max of w . x over the leaf cells the surface may cross (-inf if none).
    HG_HD HG_INLINE static double extreme(const double* q, const double* w) {
        struct Cell { double m[3]; int level; };
        Cell stack[8 * kBoundsDepth + 1];
        int sp = 0;
        stack[sp++] = Cell{{0.0, 0.0, 0.0}, 0};
        const double w1 = fabs(w[0]) + fabs(w[1]) + fabs(w[2]);
        // Cells that could raise the answer by less than a leaf's size are
        // skipped; that leaf size is added back at the end (still conservative).
        const double tol = ldexp(w1, -kBoundsDepth);
        // Children in ascending order of w . centre (the same at every level),
        // pushed so that the most promising one is searched first.
        int order[8];
        double key[8];
        for (int i = 0; i < 8; ++i) {
            key[i] = ((i & 1) ? w[0] : -w[0]) + ((i & 2) ? w[1] : -w[1]) + ((i & 4) ? w[2] : -w[2]);
            order[i] = i;
            for (int j = i; j > 0 && key[order[j - 1]] > key[order[j]]; --j) { int t = order[j]; order[j] = order[j - 1]; order[j - 1] = t; }
        }
        double best = -1e300;
        while (sp > 0) {
            const Cell c = stack[--sp];
            const double h = ldexp(1.0, -c.level);  // half-size
            const double ub = w[0] * c.m[0] + w[1] * c.m[1] + w[2] * c.m[2] + h * w1;
            if (ub <= best + tol || !may_cross(q, c.m, h)) continue;
            if (c.level == kBoundsDepth) { best = ub; continue; }
            const double hh = 0.5 * h;
            for (int k = 0; k < 8; ++k) {
                const int i = order[k];
                stack[sp++] = Cell{{c.m[0] + ((i & 1) ? hh : -hh), c.m[1] + ((i & 2) ? hh : -hh), c.m[2] + ((i & 4) ? hh : -hh)}, c.level + 1};
            }
        }
        return best > -1e300 ? best + tol : best;
    }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float* c, u32) {
        const float* m = r.to_world;
        BBox b = xform_bounds(m, BBox{{-1.f, -1.f, -1.f}, {1.f, 1.f, 1.f}});
        double q[10];
        for (int i = 0; i < 10; ++i) q[i] = c[i];
        float lo[3], hi[3];
        bool found = true;
        for (int i = 0; i < 3 && found; ++i) {
            double w[3] = {m[4 * i], m[4 * i + 1], m[4 * i + 2]};
            double up = extreme(q, w);
            w[0] = -w[0]; w[1] = -w[1]; w[2] = -w[2];
            double dn = -extreme(q, w);
            found = up > -1e300 && dn < 1e300;
            hi[i] = (float)(up + m[4 * i + 3]);
            lo[i] = (float)(dn + m[4 * i + 3]);
        }
        // (No leaf: the surface misses the clip box; the host refuses that, keep the box.)
        if (found) b = BBox{{maxf(b.lo.x, lo[0]), maxf(b.lo.y, lo[1]), maxf(b.lo.z, lo[2])},
                            {minf(b.hi.x, hi[0]), minf(b.hi.y, hi[1]), minf(b.hi.z, hi[2])}};
        Vec3f pad = vec3(1e-6f) * (1.f + max_component(vmax(vabs(b.lo), vabs(b.hi))));
        return {b.lo - pad, b.hi + pad};
    }

    HG_HD HG_INLINE static Vec3f gradient(const float* c, Vec3f p) {
        return {2.f * c[0] * p.x + c[3] * p.y + c[5] * p.z + c[6], 2.f * c[1] * p.y + c[3] * p.x + c[4] * p.z + c[7],
                2.f * c[2] * p.z + c[4] * p.y + c[5] * p.x + c[8]};
    }

    HG_HD HG_INLINE static Vec3f uv_frame(const ShapeRecord& r, Vec3f p) {
        return {r.p[1] + r.p[4] * p.x, r.p[2] + r.p[5] * p.y, r.p[3] + r.p[6] * p.z};
    }

    HG_HD HG_INLINE static Vec2f uv_at(const ShapeRecord& r, Vec3f p) {
        Vec3f q = uv_frame(r, p);
        u32 mode = (u32)r.p[0];
        if (mode == kUvPlanar) return {q.x, q.y};
        float u = atan2f(q.y, q.x) * (0.5f * kInvPi);
        if (u < 0.f) u += 1.f;
        if (mode == kUvCylindrical) return {u, q.z};
        float l = length(q);
        return {u, l > 0.f ? acosf(clamp(q.z / l, -1.f, 1.f)) * kInvPi : 0.f};
    }

    HG_HD HG_INLINE static bool intersect(const ShapeRecord& r, const float* c, u32, const Ray& ray, float tmax, ShapeHit* h) {
        // Cull by the clip box (padded slabs): most rays through the world box
        // of a rotated quadric miss the object box itself.
        float t_in = 0.f, t_out = tmax;
        const float o3[3] = {ray.o.x, ray.o.y, ray.o.z}, d3[3] = {ray.d.x, ray.d.y, ray.d.z};
        for (int i = 0; i < 3; ++i) {
            const float lim = 1.f + 1e-4f;
            if (d3[i] == 0.f) {
                if (fabsf(o3[i]) > lim) return false;
                continue;
            }
            float inv = 1.f / d3[i];
            float ta = (-lim - o3[i]) * inv, tb = (lim - o3[i]) * inv;
            t_in = maxf(t_in, minf(ta, tb));
            t_out = minf(t_out, maxf(ta, tb));
        }
        if (!(t_in <= t_out)) return false;

        // f(o + t d) = a t^2 + b t + c in double: near tangency b^2 - 4ac
        // cancels, and c = f(o) cancels for origins far from the box.
        const double ox = o3[0], oy = o3[1], oz = o3[2], dx = d3[0], dy = d3[1], dz = d3[2];
        const double A = c[0], B = c[1], C = c[2], D = c[3], E = c[4], F = c[5], G = c[6], H = c[7], I = c[8], J = c[9];
        const double a = A * dx * dx + B * dy * dy + C * dz * dz + D * dx * dy + E * dy * dz + F * dx * dz;
        const double gx = 2.0 * A * ox + D * oy + F * oz + G, gy = 2.0 * B * oy + D * ox + E * oz + H,
                     gz = 2.0 * C * oz + E * oy + F * ox + I;
        const double b = gx * dx + gy * dy + gz * dz;  // grad f(o) . d
        const double cc = ox * (A * ox + D * oy + F * oz + G) + oy * (B * oy + E * oz + H) + oz * (C * oz + I) + J;
        double r0, r1;
        if (a == 0.0) {  // linear in t (a plane, or a ray along a paraboloid's axis)
            if (b == 0.0) return false;
            r0 = r1 = -cc / b;
        } else {
            const double disc = b * b - 4.0 * a * cc;
            if (disc < 0.0) return false;
            const double q = -0.5 * (b + copysign(sqrt(disc), b));
            if (q == 0.0) { r0 = r1 = 0.0; }
            else {
                r0 = q / a;
                r1 = cc / q;
                if (r0 > r1) { double x = r0; r0 = r1; r1 = x; }
            }
        }
        for (int k = 0; k < 2; ++k) {
            const double t = k == 0 ? r0 : r1;
            const float tf = (float)t;
            if (!(tf > 0.f) || !(tf < tmax)) continue;
            const double px = ox + dx * t, py = oy + dy * t, pz = oz + dz * t;
            if (fabs(px) > 1.0 || fabs(py) > 1.0 || fabs(pz) > 1.0) continue;
            Vec2f uv = uv_at(r, {(float)px, (float)py, (float)pz});
            h->t = tf;
            h->u = uv.x;
            h->v = uv.y;
            return true;
        }
        return false;
    }

    // dp/du, dp/dv are the exact derivatives of the uv parametrisation: the
    // tangent vectors t_u, t_v with grad U . t_u = 1, grad V . t_u = 0 (and
    // vice versa), i.e. t_u = (grad V x n) / det, t_v = (n x grad U) / det,
    // det = [grad U, grad V, n]. Where the parametrisation is singular (poles,
    // the axis, planar uv at a silhouette) they are an orthonormal frame
    // around the normal instead.
    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord& r, const float* c, u32, const Ray& ray, const ShapeHit& h) {
        LocalSurface s{};
        s.p = ray.o + ray.d * h.t;
        Vec3f n = gradient(c, s.p);
        float n2 = dot(n, n);
        if (!(n2 > 1e-24f) || !is_finite(n)) {  // singular point (a cone's apex): face the ray
            n = -ray.d;
            n2 = dot(n, n);
        }
        s.n = n;
        s.uv = {h.u, h.v};
        s.eps = 0.f;

        Vec3f q = uv_frame(r, s.p);
        Vec3f sc = {r.p[4], r.p[5], r.p[6]};
        u32 mode = (u32)r.p[0];
        Vec3f gu, gv;  // gradients of U and V in the uv frame q
        bool ok = true;
        if (mode == kUvPlanar) {
            gu = {1.f, 0.f, 0.f};
            gv = {0.f, 1.f, 0.f};
        } else {
            float rho2 = q.x * q.x + q.y * q.y;
            ok = rho2 > 1e-12f;
            float k = ok ? 0.5f * kInvPi / rho2 : 0.f;
            gu = {-q.y * k, q.x * k, 0.f};
            if (mode == kUvCylindrical) {
                gv = {0.f, 0.f, 1.f};
            } else {  // V = acos(q.z / |q|) / pi
                float rho = sqrtf(rho2), l2 = rho2 + q.z * q.z;
                float w = ok ? kInvPi / (l2 * rho) : 0.f;
                gv = {q.z * q.x * w, q.z * q.y * w, -rho2 * w};
            }
        }
        gu = gu * sc;  // chain rule: q = a + s * p
        gv = gv * sc;
        Vec3f cu = cross(gv, n), cv = cross(n, gu);
        float det = dot(gu, cu);
        ok = ok && fabsf(det) > 1e-6f * length(gu) * length(gv) * sqrtf(n2);
        if (ok) {
            s.dpdu = cu / det;
            s.dpdv = cv / det;
            ok = is_finite(s.dpdu) && is_finite(s.dpdv);
        }
        if (!ok) {
            Frame f = Frame::from_normal(n / sqrtf(n2));
            s.dpdu = f.s;
            s.dpdv = f.t;
        }
        return s;
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 0.f; }

    // Never called: shape_sample() and the core's light setup check area() > 0 first.
    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f) {
        return {{0.f, 0.f, 0.f}, {0.f, 0.f, 1.f}};
    }
};

HG_REGISTER(shape, kShapeQuadric, 4, "quadric", QuadricShape);

}  // namespace hg
