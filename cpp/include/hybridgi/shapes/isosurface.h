// Isosurface: the level set f = iso of the trilinear interpolant of a scalar
// grid, intersected exactly per cell as the first root of the cubic that f
// restricted to the ray is inside a cell (Marmitt, Kleer, Wald, Friedrich,
// Slusallek 2004, "Fast and Accurate Ray-Voxel Intersection Techniques for
// Iso-Surface Ray Tracing", §3-4): the derivative's roots split the cell's
// segment into monotone pieces, the first piece whose ends differ in sign
// holds the first root, refined by safeguarded Newton (bisection fallback).
//
// Object space is the grid's index space: sample (i, j, k) is at (i, j, k),
// cell (i, j, k) is [i, i+1] x [j, j+1] x [k, k+1]; the host folds spacing and
// origin into to_world. Acceleration (host, scene/analytic/isosurface.py):
// min/max macrocells of B^3 cells ("bricks"); each brick whose range holds
// iso becomes one BVH primitive (sub = its index), shrunk to the box of its
// cells that can hold the surface, so the scene's SAH BVH skips empty space
// and mixes bricks with triangles. Inside a brick a 3-D DDA (Amanatides & Woo
// 1987, "A Fast Voxel Traversal Algorithm for Ray Tracing") walks the cells.
//
// Record: p[0..2] = nx, ny, nz (samples per axis, >= 2), p[3] = iso,
// p[4] = number of bricks; all counts are floats holding exact integers.
// Data: per brick 8 floats: its cell range lo.xyz, hi.xyz (cells lo <= c <
// hi) and the offset of its samples in the data, as off_hi * 65536 + off_lo;
// the samples of [lo, hi] (both ends: neighbours share their face samples)
// follow as one block, x fastest. Only the bricks' samples are stored, each
// block small enough to stay in cache while a ray walks it.
//
// Inside/outside: a point is inside when f > iso (g = f - iso > 0). A hit is
// the first change of that class along the ray. To stay watertight across
// cell and brick faces, the class where the ray crosses a face is one pure
// function of (face, t) (face_value): both cells or bricks that share the face
// evaluate the same expression with the same inputs, and a cell whose cubic
// disagrees with it (rounding) reports the crossing at the face.
// Normal: minus the analytic gradient of the trilinear interpolant in the hit
// cell (outward = towards values below iso; flip_normals for fields whose
// inside is below iso, such as distance fields). It is the exact normal of
// this surface, continuous within a cell and C0 across cell faces.
// uv = (x / (nx-1), y / (ny-1)): the grid box's xy; dp/du, dp/dv follow it.
// No area sampling (area 0): an isosurface cannot be an area light.
#pragma once
#include "shape_common.h"

namespace hg {

namespace iso {

constexpr int kBrickHeader = 8;

HG_HD HG_INLINE u32 count_of(const ShapeRecord& r) { return r.p[4] > 0.f ? (u32)r.p[4] : 0u; }

// One brick: its cell range and its block of samples.
struct Brick {
    const float* v;   // sample (x, y, z) at (x-lo.x) + sy (y-lo.y) + sz (z-lo.z)
    int lo[3], hi[3];
    u64 stride[3];    // 1, sy, sz
    float iso;
    HG_HD HG_INLINE u64 index(int x, int y, int z) const {
        return (u64)(x - lo[0]) + stride[1] * (u64)(y - lo[1]) + stride[2] * (u64)(z - lo[2]);
    }
};

HG_HD HG_INLINE u64 brick_offset(const float* h) { return (u64)h[6] * 65536u + (u64)h[7]; }

HG_HD HG_INLINE Brick brick(const ShapeRecord& r, const float* data, u32 sub) {
    const float* h = data + kBrickHeader * (u64)sub;
    Brick b;
    for (int i = 0; i < 3; ++i) { b.lo[i] = (int)h[i]; b.hi[i] = (int)h[3 + i]; }
    b.v = data + brick_offset(h);
    b.stride[0] = 1;
    b.stride[1] = (u64)(b.hi[0] - b.lo[0] + 1);
    b.stride[2] = b.stride[1] * (u64)(b.hi[1] - b.lo[1] + 1);
    b.iso = r.p[3];
    return b;
}

HG_HD HG_INLINE bool inside(float g) { return g > 0.f; }

// a + s (b - a), kept in the class that a and b share: the values on a face
// whose corners are all on one side then stay on that side under rounding.
HG_HD HG_INLINE float lerp_cls(float a, float b, float s) {
    float r = a + s * (b - a);
    if (inside(a) && inside(b) && !inside(r)) return minf(a, b);
    if (!inside(a) && !inside(b) && inside(r)) return maxf(a, b);
    return r;
}

// t where the ray meets the plane x_axis = plane (inv = 1 / d): the one
// expression used by the brick's slab test and the DDA, so bricks that share
// a face give the same t.
HG_HD HG_INLINE float plane_t(float plane, float o, float inv) { return (plane - o) * inv; }

// g where the ray crosses the face x_axis = plane at t, bilinear in the face's
// four samples (the trilinear interpolant restricted to the face). Bricks
// that share the face hold the same samples, so they get the same value.
HG_HD HG_INLINE float face_value(const Brick& b, const float o[3], const float d[3], int axis, int plane, float t) {
    const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
    float q1 = clamp(o[a1] + d[a1] * t, (float)b.lo[a1], (float)b.hi[a1]);
    float q2 = clamp(o[a2] + d[a2] * t, (float)b.lo[a2], (float)b.hi[a2]);
    int c1 = hg_min((int)q1, b.hi[a1] - 1), c2 = hg_min((int)q2, b.hi[a2] - 1);
    float s1 = q1 - (float)c1, s2 = q2 - (float)c2;
    int c[3];
    c[axis] = plane; c[a1] = c1; c[a2] = c2;
    const float* p = b.v + b.index(c[0], c[1], c[2]);
    const u64 e1 = b.stride[a1], e2 = b.stride[a2];
    float v0 = lerp_cls(p[0] - b.iso, p[e1] - b.iso, s1);
    float v1 = lerp_cls(p[e2] - b.iso, p[e2 + e1] - b.iso, s1);
    return lerp_cls(v0, v1, s2);
}

// The 8 samples of cell c; bit 0 of the index is x, bit 1 y, bit 2 z.
HG_HD HG_INLINE void load_cell(const Brick& b, const int c[3], float v[8]) {
    const float* p = b.v + b.index(c[0], c[1], c[2]);
    const u64 sy = b.stride[1], sz = b.stride[2];
    v[0] = p[0]; v[1] = p[1]; v[2] = p[sy]; v[3] = p[sy + 1];
    v[4] = p[sz]; v[5] = p[sz + 1]; v[6] = p[sz + sy]; v[7] = p[sz + sy + 1];
}

// g(s) = ((A s + B) s + C) s + D along the ray, s from the cell entry.
struct Cubic {
    float A, B, C, D;
    HG_HD HG_INLINE float eval(float s) const { return ((A * s + B) * s + C) * s + D; }
    HG_HD HG_INLINE float deriv(float s) const { return (3.f * A * s + 2.f * B) * s + C; }
};

// Coefficients of the trilinear interpolant on a(s) = a + d s (local cell
// coordinates), interpolated one axis at a time so each stage stays a
// polynomial product of low degree (Marmitt et al. 2004, eq. 3).
HG_HD HG_INLINE Cubic cell_cubic(const float v[8], Vec3f a, Vec3f d) {
    // Along x: four edges e_jk(s) = p + q s.
    float p[4], q[4];
    for (int k = 0; k < 4; ++k) {
        float dv = v[2 * k + 1] - v[2 * k];
        p[k] = v[2 * k] + a.x * dv;
        q[k] = d.x * dv;
    }
    // Along y: two quadratics h_z(s) = h0 + h1 s + h2 s^2.
    float h[2][3];
    for (int z = 0; z < 2; ++z) {
        float P = p[2 * z + 1] - p[2 * z], Q = q[2 * z + 1] - q[2 * z];
        h[z][0] = p[2 * z] + a.y * P;
        h[z][1] = q[2 * z] + a.y * Q + d.y * P;
        h[z][2] = d.y * Q;
    }
    // Along z: the cubic.
    float H0 = h[1][0] - h[0][0], H1 = h[1][1] - h[0][1], H2 = h[1][2] - h[0][2];
    Cubic c;
    c.D = h[0][0] + a.z * H0;
    c.C = h[0][1] + a.z * H1 + d.z * H0;
    c.B = h[0][2] + a.z * H2 + d.z * H1;
    c.A = d.z * H2;
    return c;
}

// The crossing in (lo, hi], where g is monotone, has class c at lo and the
// other class at hi: Newton steps kept inside the shrinking bracket,
// bisection when one leaves it. The result is > lo (a ray starting on the
// surface gets a small positive t, never t = 0).
HG_HD HG_INLINE float refine(const Cubic& q, float lo, float hi, float glo, float ghi, float tol) {
    const bool c = inside(glo);
    const float lo0 = lo;
    float s = lo + (hi - lo) * (glo / (glo - ghi));  // regula falsi start
    if (!(s >= lo && s <= hi)) s = 0.5f * (lo + hi);
    for (int it = 0; it < 32; ++it) {
        float gs = q.eval(s);
        if (inside(gs) == c) lo = s;
        else hi = s;
        if (hi - lo <= tol || (gs == 0.f && hi == s)) break;  // g = 0 is outside: a crossing only coming from inside
        float sn = s - gs / q.deriv(s);
        if (!(sn > lo && sn < hi)) sn = 0.5f * (lo + hi);
        if (fabsf(sn - s) <= tol) { s = sn; break; }
        s = sn;
    }
    return s > lo0 ? s : hi;
}

// First s in [0, L] where the class changes from c_in, or -1. The class at
// s = 0 is c_in (the caller checked D against it).
HG_HD HG_INLINE float first_crossing(const Cubic& q, float L, bool c_in) {
    float xs[3];
    int n = 0;
    float e0, e1;
    if (solve_quadratic(3.f * q.A, 2.f * q.B, q.C, &e0, &e1)) {  // extrema of g
        if (e0 > 0.f && e0 < L) xs[n++] = e0;
        if (e1 > e0 && e1 > 0.f && e1 < L) xs[n++] = e1;
    }
    xs[n++] = L;
    float lo = 0.f, glo = q.D;
    for (int k = 0; k < n; ++k) {
        float gx = q.eval(xs[k]);
        if (inside(gx) != c_in) return refine(q, lo, xs[k], glo, gx, L * 1e-6f);
        lo = xs[k];
        glo = gx;
    }
    return -1.f;
}

}  // namespace iso

struct IsosurfaceShape {
    // The brick table must fit the data and lie inside the grid (the host
    // writes it so; a malformed record yields no primitives, never a bad read).
    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord& r, const float* data) {
        const u32 count = iso::count_of(r);
        if ((u64)iso::kBrickHeader * count > r.data_count) return 0;
        for (u32 k = 0; k < count; ++k) {
            const float* h = data + iso::kBrickHeader * (u64)k;
            u64 size = 1;
            for (int i = 0; i < 3; ++i) {
                if (!(h[i] >= 0.f && h[i] < h[3 + i] && h[3 + i] <= r.p[i] - 1.f)) return 0;
                size *= (u64)(h[3 + i] - h[i] + 1.f);
            }
            u64 off = iso::brick_offset(h);
            if (off < (u64)iso::kBrickHeader * count || off + size > r.data_count) return 0;
        }
        return count;
    }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float* data, u32 sub) {
        const float* h = data + iso::kBrickHeader * (u64)sub;
        BBox b = xform_bounds(r.to_world, BBox{{h[0], h[1], h[2]}, {h[3], h[4], h[5]}});
        Vec3f pad = vec3(1e-6f) * (1.f + max_component(vmax(vabs(b.lo), vabs(b.hi))));
        return {b.lo - pad, b.hi + pad};
    }

    HG_HD HG_INLINE static bool intersect(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, float tmax, ShapeHit* h) {
        using namespace iso;
        const Brick br = brick(r, data, sub);
        const int* lo = br.lo;
        const int* hi = br.hi;
        const float o[3] = {ray.o.x, ray.o.y, ray.o.z}, d[3] = {ray.d.x, ray.d.y, ray.d.z};
        const float inv[3] = {1.f / d[0], 1.f / d[1], 1.f / d[2]};
        // Slab test of the brick box; remember the entry face.
        float t_in = -kInf, t_out = tmax;
        int in_axis = -1, in_plane = 0;
        for (int i = 0; i < 3; ++i) {
            if (d[i] == 0.f) {
                if (!(o[i] >= (float)lo[i] && o[i] <= (float)hi[i])) return false;
                continue;
            }
            int near = d[i] > 0.f ? lo[i] : hi[i], far = d[i] > 0.f ? hi[i] : lo[i];
            float tn = plane_t((float)near, o[i], inv[i]), tf = plane_t((float)far, o[i], inv[i]);
            if (tn > t_in) { t_in = tn; in_axis = i; in_plane = near; }
            t_out = minf(t_out, tf);
        }
        if (!(t_in <= t_out) || !(t_out > 0.f)) return false;
        const bool from_face = in_axis >= 0 && t_in > 0.f;
        float ta = from_face ? t_in : 0.f;
        // Starting cell and the DDA state. The next crossing times advance by
        // 1/|d| per step (Amanatides & Woo); plane_t gives the exact t only
        // where a face value is needed, so neighbours still agree on it.
        int c[3], step[3];
        float tnext[3], tdelta[3];
        int64_t dstride[3];
        for (int i = 0; i < 3; ++i) {
            float x = floorf(o[i] + d[i] * ta);
            c[i] = (int)clamp(x, (float)lo[i], (float)(hi[i] - 1));
        }
        if (from_face) c[in_axis] = d[in_axis] > 0.f ? lo[in_axis] : hi[in_axis] - 1;
        for (int i = 0; i < 3; ++i) {
            step[i] = d[i] > 0.f ? 1 : (d[i] < 0.f ? -1 : 0);
            tnext[i] = step[i] == 0 ? kInf : plane_t((float)(c[i] + (step[i] > 0)), o[i], inv[i]);
            tdelta[i] = step[i] == 0 ? kInf : fabsf(inv[i]);
            dstride[i] = step[i] * (int64_t)br.stride[i];
        }
        const float iso_v = br.iso;
        const float* p = br.v + br.index(c[0], c[1], c[2]);
        const u64 sy = br.stride[1], sz = br.stride[2];
        // The class on the entry side: a uniform first cell has it (its entry
        // face's samples are its own); otherwise the cubic's value there,
        // unless that is within rounding of 0, where the face value decides.
        bool have_cls = false, cls = false, check_entry = from_face;
        float t_hit = -1.f;
        const int max_steps = (hi[0] - lo[0]) + (hi[1] - lo[1]) + (hi[2] - lo[2]);
        for (int it = 0; it <= max_steps; ++it) {
            const int ax = tnext[0] <= tnext[1] ? (tnext[0] <= tnext[2] ? 0 : 2) : (tnext[1] <= tnext[2] ? 1 : 2);
            const float tb = tnext[ax];
            float v[8] = {p[0], p[1], p[sy], p[sy + 1], p[sz], p[sz + 1], p[sz + sy], p[sz + sy + 1]};
            float mn = v[0], mx = v[0];
            for (int k = 1; k < 8; ++k) { mn = minf(mn, v[k]); mx = maxf(mx, v[k]); }
            if (mn > iso_v || !(mx > iso_v)) {
                // All 8 samples on one side: no crossing inside (trilinear
                // values stay within the corners'); the entry face agrees
                // unless rounding.
                const bool all_in = mn > iso_v;
                if (have_cls && cls != all_in) { t_hit = ta; break; }
                cls = all_in;
                have_cls = true;
                check_entry = false;
            } else {
                float vmax = 0.f;
                for (int k = 0; k < 8; ++k) { v[k] -= iso_v; vmax = maxf(vmax, fabsf(v[k])); }
                const Vec3f a = {o[0] + d[0] * ta - (float)c[0], o[1] + d[1] * ta - (float)c[1], o[2] + d[2] * ta - (float)c[2]};
                const Cubic q = cell_cubic(v, a, ray.d);
                if (check_entry) {
                    check_entry = false;
                    if (!(fabsf(q.D) > 1e-4f * vmax)) { cls = inside(face_value(br, o, d, in_axis, in_plane, t_in)); have_cls = true; }
                }
                if (have_cls && inside(q.D) != cls) { t_hit = ta; break; }  // crossing at the entry face
                cls = inside(q.D);
                have_cls = true;
                const float L = minf(tb, tmax) - ta;
                if (L > 0.f) {
                    float s = first_crossing(q, L, cls);
                    if (s >= 0.f) { t_hit = ta + s; break; }
                }
                if (tb >= tmax) return false;
                // The exit face's class, as the next cell or brick will see it;
                // it can differ from the cubic's only where that is within
                // rounding of 0.
                if (!(fabsf(q.eval(maxf(L, 0.f))) > 1e-4f * vmax)) {
                    const int plane = c[ax] + (step[ax] > 0);
                    const float tf = plane_t((float)plane, o[ax], inv[ax]);
                    if (inside(face_value(br, o, d, ax, plane, tf)) != cls) { t_hit = tf; break; }
                }
            }
            if (tb >= tmax) return false;
            c[ax] += step[ax];
            if (c[ax] < lo[ax] || c[ax] >= hi[ax]) return false;
            p += dstride[ax];
            tnext[ax] += tdelta[ax];
            ta = tb;
        }
        if (!(t_hit > 0.f) || !(t_hit < tmax)) return false;
        Vec3f ph = ray.o + ray.d * t_hit;
        h->t = t_hit;
        h->u = ph.x / (r.p[0] - 1.f);
        h->v = ph.y / (r.p[1] - 1.f);
        return true;
    }

    // Gradient of the trilinear interpolant of a cell at local coordinates l.
    HG_HD HG_INLINE static Vec3f gradient(const float v[8], Vec3f l) {
        auto lerp = [](float a, float b, float s) { return a + s * (b - a); };
        float gx = lerp(lerp(v[1] - v[0], v[3] - v[2], l.y), lerp(v[5] - v[4], v[7] - v[6], l.y), l.z);
        float gy = lerp(lerp(v[2] - v[0], v[3] - v[1], l.x), lerp(v[6] - v[4], v[7] - v[5], l.x), l.z);
        float gz = lerp(lerp(v[4] - v[0], v[5] - v[1], l.x), lerp(v[6] - v[2], v[7] - v[3], l.x), l.y);
        return {gx, gy, gz};
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, const ShapeHit& h) {
        const iso::Brick br = iso::brick(r, data, sub);
        LocalSurface s{};
        s.p = ray.o + ray.d * h.t;
        int c[3];
        for (int i = 0; i < 3; ++i) c[i] = (int)clamp(floorf(s.p[i]), (float)br.lo[i], (float)(br.hi[i] - 1));
        float v[8];
        iso::load_cell(br, c, v);
        Vec3f grad = gradient(v, s.p - Vec3f{(float)c[0], (float)c[1], (float)c[2]});
        float gl = length(grad);
        s.n = gl > 0.f ? -grad : -ray.d;
        // uv = (x, y) over the grid box; p(u, v) on the surface has dp/du along
        // the tangent with dy = 0: (1, 0, -gx/gz) (nx-1), and likewise for v.
        float sx = r.p[0] - 1.f, sy = r.p[1] - 1.f;
        if (gl > 0.f) {
            float gz = copysignf(maxf(fabsf(grad.z), 1e-4f * gl), grad.z);
            s.dpdu = Vec3f{1.f, 0.f, -grad.x / gz} * sx;
            s.dpdv = Vec3f{0.f, 1.f, -grad.y / gz} * sy;
        } else {
            s.dpdu = {sx, 0.f, 0.f};
            s.dpdv = {0.f, sy, 0.f};
        }
        s.uv = {h.u, h.v};
        // Extra ray offset where the root is ill-conditioned: the cubic is
        // evaluated to ~16 ulp of the cell's largest |f - iso|, which moves the
        // root by that over |grad f| (index units; at most a quarter cell),
        // scaled by to_world's longest axis. Negligible unless grad f ~ 0.
        float vmax = 0.f;
        for (int k = 0; k < 8; ++k) vmax = maxf(vmax, fabsf(v[k] - br.iso));
        float err = gl > 0.f ? minf(16.f * 5.96e-8f * vmax / gl, 0.25f) : 0.25f;
        const float* m = r.to_world;
        float scale = maxf(length({m[0], m[4], m[8]}), maxf(length({m[1], m[5], m[9]}), length({m[2], m[6], m[10]})));
        s.eps = err * scale;
        return s;
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 0.f; }
    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f) { return {}; }
};

HG_REGISTER(shape, kShapeIsosurface, 6, "isosurface", IsosurfaceShape);

}  // namespace hg
