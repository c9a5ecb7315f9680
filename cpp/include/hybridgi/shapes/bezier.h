// Bicubic Bezier patches, ray traced directly (no triangulation).
//
// Data (shape_data): N patches of 16 object-space control points each, 48
// floats per patch, P[4 i + j] = row i, column j. S(u, v) = sum_ij B_i(v) B_j(u) P_ij
// (u runs along a row, v across rows; B the cubic Bernstein basis).
// p[0] = N, p[1] = L: each patch is split into 4^L sub-patches on a regular
// uv grid, one BVH primitive each: sub = patch * 4^L + iv * 2^L + iu.
//
// Bounds: the box of the sub-patch's own 16 control points (convex hull
// property), computed exactly by blossoming (de Casteljau with per-level
// parameters) and mapped to world space point by point.
//
// Intersection: the ray as the intersection of two orthogonal planes
// (Kajiya 1982; Martin et al. 2000, "Practical ray tracing of trimmed NURBS
// surfaces", §3): projecting the control points onto the planes' normals
// turns the ray-patch problem into the 2-D root F(u, v) = 0 of a bicubic
// polynomial; the third coordinate along d gives t. Inside the sub-patch a
// small uv quadtree (Benthin et al. 2004; Geimer & Abert 2005) culls cells whose
// projected control net does not straddle the ray or lies beyond the nearest
// hit, and runs Newton's method (Martin et al. eq. 7) from a cell's centre
// once the cell is nearly affine in the projection (or at the finest level,
// from its corners too). Newton always works on the patch's own 16 points,
// so every cell and every sub-patch solves the same polynomial.
//
// Watertightness: a root is accepted when its uv lies in the BVH sub-patch's
// rectangle grown by kUvTol. Two neighbouring sub-patches of one patch solve the
// same F, so a root on their common edge is inside at least one grown
// rectangle. Two patches that share a boundary row of control points have the
// same boundary curve (a bicubic patch's edge depends only on that row), so a
// ray through the edge has a root at u = 1 of one patch and u = 0 of the other;
// with the grown rectangles at least one accepts it whichever way rounding
// falls. Unlike a tessellation there are no T-junction cracks.
//
// Poles (a row of coinciding control points, as at the teapot's lid and
// bottom): dP/du = 0 along that edge; the normal there is the limit from the
// interior, from second derivatives (see normal()). No area sampling (area 0):
// a patch shape cannot be an emitter.
#pragma once
#include "shape_common.h"

namespace hg {

struct BezierShape {
    static constexpr int kMaxLevel = 6;   // BVH levels (the host chooses 0..6)
    static constexpr int kRefine = 4;     // extra quadtree levels inside a sub-patch
    static constexpr int kNewtonIters = 8;
    static constexpr float kUvTol = 1.f / 65536.f;  // acceptance margin on the sub-patch rectangle
    static constexpr float kPrecision = 1e-6f;      // projected-position tolerance, relative to the net's size

    HG_HD HG_INLINE static u32 patch_count(const ShapeRecord& r) {
        float n = r.p[0];
        u32 cap = r.data_count / 48u;
        if (!(n >= 1.f)) return 0;
        return n >= (float)cap ? cap : (u32)n;
    }
    HG_HD HG_INLINE static int level(const ShapeRecord& r) {
        float l = r.p[1];
        return l >= 1.f ? (l >= (float)kMaxLevel ? kMaxLevel : (int)l) : 0;
    }

    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord& r, const float*) { return patch_count(r) << (2 * level(r)); }

    // ---- cubic Bernstein basis and the patch's polynomial
    HG_HD HG_INLINE static void basis(float t, float b[4], float db[4]) {
        float s = 1.f - t;
        b[0] = s * s * s; b[1] = 3.f * t * s * s; b[2] = 3.f * t * t * s; b[3] = t * t * t;
        db[0] = -3.f * s * s; db[1] = 3.f * s * (s - 2.f * t); db[2] = 3.f * t * (2.f * s - t); db[3] = 3.f * t * t;
    }
    HG_HD HG_INLINE static void basis2(float t, float d2[4]) {
        d2[0] = 6.f * (1.f - t); d2[1] = 6.f * (3.f * t - 2.f); d2[2] = 6.f * (1.f - 3.f * t); d2[3] = 6.f * t;
    }

    // S, dS/du, dS/dv at (u, v) of a net P[16].
    HG_HD HG_INLINE static void eval(const Vec3f* P, float u, float v, Vec3f* S, Vec3f* Su, Vec3f* Sv) {
        float bu[4], dbu[4], bv[4], dbv[4];
        basis(u, bu, dbu);
        basis(v, bv, dbv);
        Vec3f s = vec3(0.f), su = vec3(0.f), sv = vec3(0.f);
        for (int i = 0; i < 4; ++i) {
            Vec3f r = vec3(0.f), ru = vec3(0.f);
            for (int j = 0; j < 4; ++j) {
                r += P[4 * i + j] * bu[j];
                ru += P[4 * i + j] * dbu[j];
            }
            s += r * bv[i];
            su += ru * bv[i];
            sv += r * dbv[i];
        }
        *S = s; *Su = su; *Sv = sv;
    }

    // ---- blossoming: the control points of a cubic restricted to [a, b]
    // are its blossom values f(a,a,a), f(a,a,b), f(a,b,b), f(b,b,b)
    // (Ramshaw 1989): de Casteljau with the parameter changing per level.
    HG_HD HG_INLINE static Vec3f mix(Vec3f p, Vec3f q, float t) { return p * (1.f - t) + q * t; }  // exact at t = 0, 1
    HG_HD HG_INLINE static void restrict_cubic(Vec3f p0, Vec3f p1, Vec3f p2, Vec3f p3, float a, float b, Vec3f out[4]) {
        Vec3f a0 = mix(p0, p1, a), a1 = mix(p1, p2, a), a2 = mix(p2, p3, a);
        Vec3f aa0 = mix(a0, a1, a), aa1 = mix(a1, a2, a);
        Vec3f b0 = mix(p0, p1, b), b1 = mix(p1, p2, b), b2 = mix(p2, p3, b);
        Vec3f bb0 = mix(b0, b1, b), bb1 = mix(b1, b2, b);
        out[0] = mix(aa0, aa1, a);
        out[1] = mix(aa0, aa1, b);
        out[2] = mix(bb0, bb1, a);
        out[3] = mix(bb0, bb1, b);
    }
    // Control net of P over [u0, u1] x [v0, v1].
    HG_HD HG_INLINE static void sub_net(const Vec3f* P, float u0, float u1, float v0, float v1, Vec3f* Q) {
        Vec3f T[16], c[4];
        for (int i = 0; i < 4; ++i) restrict_cubic(P[4 * i], P[4 * i + 1], P[4 * i + 2], P[4 * i + 3], u0, u1, T + 4 * i);
        for (int j = 0; j < 4; ++j) {
            restrict_cubic(T[j], T[4 + j], T[8 + j], T[12 + j], v0, v1, c);
            for (int i = 0; i < 4; ++i) Q[4 * i + j] = c[i];
        }
    }

    HG_HD HG_INLINE static void load(const float* data, u32 patch, Vec3f* P) {
        const float* c = data + 48u * patch;
        for (int k = 0; k < 16; ++k) P[k] = {c[3 * k], c[3 * k + 1], c[3 * k + 2]};
    }
    // Sub-patch `sub` -> patch index and its uv rectangle [u0, u0 + s] x [v0, v0 + s].
    HG_HD HG_INLINE static u32 decode(const ShapeRecord& r, u32 sub, float* u0, float* v0, float* s) {
        int L = level(r);
        u32 cell = sub & ((1u << (2 * L)) - 1u);
        *s = 1.f / (float)(1u << L);
        *u0 = (float)(cell & ((1u << L) - 1u)) * *s;
        *v0 = (float)(cell >> L) * *s;
        return sub >> (2 * L);
    }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float* data, u32 sub) {
        float u0, v0, s;
        u32 patch = decode(r, sub, &u0, &v0, &s);
        if (patch >= patch_count(r)) return BBox::empty();
        Vec3f P[16], Q[16];
        load(data, patch, P);
        sub_net(P, u0, u0 + s, v0, v0 + s, Q);
        BBox b = BBox::empty();
        for (int k = 0; k < 16; ++k) b.extend(xform_point(r.to_world, Q[k]));
        // Rounding of the blossom and of the map: a few ulps of the coordinates.
        Vec3f pad = vec3(1e-6f) * (1.f + max_component(vmax(vabs(b.lo), vabs(b.hi))));
        return {b.lo - pad, b.hi + pad};
    }

    // Newton's method on the projected patch R (x, y: distances to the two
    // planes) from (u, v), staying within [lo, hi]^2 in uv. True when |F| <= eps.
    HG_HD HG_INLINE static bool newton(const Vec3f* R, float u, float v, Vec2f lo, Vec2f hi, float eps, float* ou, float* ov) {
        for (int it = 0; it <= kNewtonIters; ++it) {
            Vec3f S, Su, Sv;
            eval(R, u, v, &S, &Su, &Sv);
            if (fabsf(S.x) <= eps && fabsf(S.y) <= eps) { *ou = u; *ov = v; return true; }
            if (it == kNewtonIters) break;
            float det = Su.x * Sv.y - Su.y * Sv.x;
            if (!(fabsf(det) > 0.f)) return false;
            float du = (S.x * Sv.y - S.y * Sv.x) / det, dv = (Su.x * S.y - Su.y * S.x) / det;
            u -= du;
            v -= dv;
            if (!(u >= lo.x && u <= hi.x && v >= lo.y && v <= hi.y)) return false;  // also catches NaN
        }
        return false;
    }

    // A cell of the uv quadtree is nearly affine in the projection when its
    // net deviates from the bilinear net of its corners by under a tenth of
    // its narrowest width (then the map is one-to-one and Newton converges
    // from the centre; a fold near a silhouette is not affine and is split).
    HG_HD HG_INLINE static bool nearly_affine(const Vec3f* Q, float eps) {
        Vec3f c00 = Q[0], c03 = Q[3], c30 = Q[12], c33 = Q[15];
        float dev = 0.f;
        for (int i = 0; i < 4; ++i) {
            Vec3f a = mix(c00, c30, i / 3.f), b = mix(c03, c33, i / 3.f);
            for (int j = 0; j < 4; ++j) {
                Vec3f d = Q[4 * i + j] - mix(a, b, j / 3.f);
                dev = maxf(dev, maxf(fabsf(d.x), fabsf(d.y)));
            }
        }
        float eux = 0.5f * (c03.x - c00.x + c33.x - c30.x), euy = 0.5f * (c03.y - c00.y + c33.y - c30.y);
        float evx = 0.5f * (c30.x - c00.x + c33.x - c03.x), evy = 0.5f * (c30.y - c00.y + c33.y - c03.y);
        float area = fabsf(eux * evy - euy * evx);
        float longest = sqrtf(maxf(eux * eux + euy * euy, evx * evx + evy * evy));
        if (longest <= 4.f * eps) return true;  // below the precision: nothing left to split
        return dev <= 0.1f * (area / longest);
    }

    HG_HD HG_INLINE static bool intersect(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, float tmax, ShapeHit* h) {
        float u0, v0, s;
        u32 patch = decode(r, sub, &u0, &v0, &s);
        if (patch >= patch_count(r)) return false;
        float dd = dot(ray.d, ray.d);
        if (!(dd > 0.f)) return false;
        float inv_len = 1.f / sqrtf(dd);
        Frame f = Frame::from_normal(ray.d * inv_len);
        // The net in the ray's frame: x, y distances to the two planes through
        // the ray (normals f.s, f.t), z the ray parameter t of the projection.
        Vec3f R[16];
        float M = 0.f;
        const float* c = data + 48u * patch;
        for (int k = 0; k < 16; ++k) {
            Vec3f p = Vec3f{c[3 * k], c[3 * k + 1], c[3 * k + 2]} - ray.o;
            R[k] = {dot(p, f.s), dot(p, f.t), dot(p, ray.d) / dd};
            M = maxf(M, fabsf(p.x) + fabsf(p.y) + fabsf(p.z));
        }
        // Rounding of |p| ~ M bounds what "on the ray" can mean: roots within
        // eps of the ray are hits, hulls are grown by eps, and hits nearer the
        // origin than a few eps are the origin's own surface (rays leaving it).
        const float eps = kPrecision * M, eps_t = eps * inv_len, t_min = 4.f * eps_t;
        const Vec2f acc_lo = {u0 - kUvTol, v0 - kUvTol}, acc_hi = {u0 + s + kUvTol, v0 + s + kUvTol};

        struct Cell { float u, v, s; int depth; };
        Cell stack[3 * kRefine + 1];
        int sp = 0;
        stack[sp++] = Cell{u0, v0, s, 0};
        float best = tmax;
        bool found = false;
        while (sp > 0) {
            Cell cell = stack[--sp];
            Vec3f Q[16];
            sub_net(R, cell.u, cell.u + cell.s, cell.v, cell.v + cell.s, Q);
            Vec3f lo = Q[0], hi = Q[0];
            for (int k = 1; k < 16; ++k) { lo = vmin(lo, Q[k]); hi = vmax(hi, Q[k]); }
            if (lo.x > eps || hi.x < -eps || lo.y > eps || hi.y < -eps) continue;  // hull misses the ray
            if (lo.z > best + eps_t || hi.z < t_min) continue;                     // hull behind or beyond
            const bool finest = cell.depth >= kRefine;
            bool done = false;
            if (finest || nearly_affine(Q, eps)) {
                const Vec2f wlo = {cell.u - cell.s, cell.v - cell.s}, whi = {cell.u + 2.f * cell.s, cell.v + 2.f * cell.s};
                const int seeds = finest ? 5 : 1;  // centre, then corners at the finest level
                for (int k = 0; k < seeds && !done; ++k) {
                    float su = cell.u + cell.s * (k == 0 ? 0.5f : (k & 1 ? 0.f : 1.f));
                    float sv = cell.v + cell.s * (k == 0 ? 0.5f : (k < 3 ? 0.f : 1.f));
                    float u, v;
                    if (!newton(R, su, sv, wlo, whi, eps, &u, &v)) continue;
                    if (!(u >= acc_lo.x && u <= acc_hi.x && v >= acc_lo.y && v <= acc_hi.y)) continue;
                    Vec3f S, Su, Sv;
                    eval(R, u, v, &S, &Su, &Sv);
                    float t = S.z;
                    if (t > t_min && t < best) { best = t; h->t = t; h->u = u; h->v = v; found = true; }
                    // This cell's root is found once Newton lands inside the cell.
                    done = u >= cell.u - kUvTol && u <= cell.u + cell.s + kUvTol && v >= cell.v - kUvTol &&
                           v <= cell.v + cell.s + kUvTol;
                }
            }
            if (done || finest) continue;
            float hs = 0.5f * cell.s;
            for (int k = 0; k < 4; ++k)
                stack[sp++] = Cell{cell.u + (k & 1 ? hs : 0.f), cell.v + (k & 2 ? hs : 0.f), hs, cell.depth + 1};
        }
        return found;
    }

    // Outward normal cross(Su, Sv). On a degenerate edge (a pole: Su = 0 or
    // Sv = 0) it is the limit from inside the patch: moving by h (a, b) towards
    // the patch centre, cross(Su + h (a Suu + b Suv), Sv + h (a Suv + b Svv))
    // = cross(Su, Sv) + h (cross(a Suu + b Suv, Sv) + cross(Su, a Suv + b Svv)) + O(h^2),
    // so the first-order term gives the direction where cross(Su, Sv) vanishes.
    HG_HD HG_INLINE static Vec3f normal(const Vec3f* P, float u, float v, Vec3f Su, Vec3f Sv) {
        Vec3f n = cross(Su, Sv);
        float scale = dot(Su, Su) + dot(Sv, Sv);
        if (dot(n, n) > 1e-12f * scale * scale) return n;
        float bu[4], dbu[4], d2u[4], bv[4], dbv[4], d2v[4];
        basis(u, bu, dbu); basis2(u, d2u);
        basis(v, bv, dbv); basis2(v, d2v);
        Vec3f Suu = vec3(0.f), Suv = vec3(0.f), Svv = vec3(0.f);
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                Suu += P[4 * i + j] * (bv[i] * d2u[j]);
                Suv += P[4 * i + j] * (dbv[i] * dbu[j]);
                Svv += P[4 * i + j] * (d2v[i] * bu[j]);
            }
        float a = 0.5f - u, b = 0.5f - v;
        Vec3f m = cross(Suu * a + Suv * b, Sv) + cross(Su, Suv * a + Svv * b);
        if (dot(m, m) > 0.f) return m;
        // Both first derivatives vanish (a corner where two edges collapse): the
        // normal at a point slightly inside.
        Vec3f S2, Su2, Sv2;
        eval(P, u + 1e-3f * a, v + 1e-3f * b, &S2, &Su2, &Sv2);
        return cross(Su2, Sv2);
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord& r, const float* data, u32 sub, const Ray&, const ShapeHit& h) {
        LocalSurface ls{};
        float u0, v0, s;
        u32 patch = decode(r, sub, &u0, &v0, &s);
        Vec3f P[16];
        load(data, patch, P);
        Vec3f S, Su, Sv;
        eval(P, h.u, h.v, &S, &Su, &Sv);
        ls.p = S;  // on the patch itself, so the spawn offset starts from the surface
        ls.n = normal(P, h.u, h.v, Su, Sv);
        ls.dpdu = Su;
        ls.dpdv = Sv;
        ls.uv = {h.u, h.v};
        ls.eps = 0.f;  // hits are exact to ~1e-6 relative, far below the default offset
        return ls;
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 0.f; }
    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f) { return {vec3(0.f), {0.f, 0.f, 1.f}}; }
};

template <> struct ShapeOf<kShapeBezier> { using type = BezierShape; };

}  // namespace hg
