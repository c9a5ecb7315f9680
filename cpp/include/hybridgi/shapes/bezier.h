// Bicubic Bezier patches, ray traced directly (no triangulation).
//
// A patch is 16 object-space control points P[4 i + j] (row i, column j),
// S(u, v) = sum_ij B_i(v) B_j(u) P_ij with the cubic Bernstein basis B: u runs
// along a row, v across rows. p[0] = N patches, p[1] = L: each patch is split
// into 4^L sub-patches on a regular uv grid, one BVH primitive each,
// sub = patch * 4^L + iv * 2^L + iu. shape_data holds, per sub-patch in `sub`
// order, its own control net (48 floats) and the net's object-space box (6),
// made on the host by exact subdivision (blossoming in double,
// hybridgi/scene/analytic/bezier.py).
//
// Bounds: the box of the sub-patch's 16 control points (convex hull property),
// mapped to world space point by point.
//
// Intersection: the ray as the intersection of two orthogonal planes
// (Kajiya 1982; Martin et al. 2000, "Practical ray tracing of trimmed NURBS
// surfaces", §3): projecting the control points onto the planes' normals
// turns the ray-patch problem into the 2-D root F(u, v) = 0 of a bicubic
// polynomial; the third coordinate along d gives t. Inside the sub-patch a
// small uv quadtree (as Benthin et al. 2004 and Geimer & Abert 2005 subdivide
// before Newton) culls cells whose projected control net does not straddle the
// ray or lies beyond the nearest hit (children are made by midpoint de
// Casteljau and tested at once, nearest first; a surviving cell's net is
// re-derived by blossoming when it is popped), or whose linear bound
// (linear_bound()) puts every root outside the cell, and runs Newton's method
// (Martin et al. §3.3) from the root of the cell's affine approximation once
// that bound is tight, or at the finest level from there, the centre and the
// corners.
//
// Watertightness: a root is accepted when its local uv lies in the
// sub-patch's [0, 1]^2 grown by kUvTol. Neighbouring sub-patches, of one patch
// or of two patches with a common boundary row, have bitwise identical
// boundary rows (the host's subdivision reproduces boundary points exactly),
// and a bicubic patch's edge curve depends on its boundary row alone: both
// sides meet along the very same curve. A ray through that curve has a root
// on the edge of each side; Newton lands within rounding of it, and the grown
// rectangles make at least one side accept it whichever way rounding falls.
// Unlike a tessellation, there are no T-junction cracks to fall through.
//
// Poles (a row of coinciding control points, as at the teapot's lid and
// bottom): dP/du = 0 along that edge; the normal there is the limit from the
// interior, from second derivatives (normal()). No area sampling (area 0):
// patches cannot be emitters.
#pragma once
#include "shape_common.h"

namespace hg {

struct BezierShape {
    static constexpr int kMaxLevel = 6;   // BVH levels (the host chooses 0..6)
    static constexpr int kRefine = 4;     // extra quadtree levels inside a sub-patch
    static constexpr int kNewtonIters = 8;
    static constexpr float kUvTol = 1.f / 4096.f;  // acceptance margin on the sub-patch's local [0, 1]^2
    static constexpr float kPrecision = 1e-6f;     // projected-position tolerance, relative to the net's size
    static constexpr u32 kStride = 54;             // floats per sub-patch: 16 control points, box lo, box hi

    HG_HD HG_INLINE static int level(const ShapeRecord& r) {
        float l = r.p[1];
        return l >= 1.f ? (l >= (float)kMaxLevel ? kMaxLevel : (int)l) : 0;
    }
    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord& r, const float*) {
        float n = r.p[0];
        if (!(n >= 1.f) || n > 16777216.f) return 0;
        u64 want = (u64)n << (2 * level(r));
        u64 have = r.data_count / kStride;
        return (u32)(want <= have ? want : 0);  // inconsistent data: no primitives (the core rejects it)
    }

    // ---- cubic Bernstein basis and a net's polynomial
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
    // The same for the first two coordinates only (Newton's F and Jacobian).
    HG_HD HG_INLINE static void eval2(const Vec3f* P, float u, float v, float F[2], float Fu[2], float Fv[2]) {
        float bu[4], dbu[4], bv[4], dbv[4];
        basis(u, bu, dbu);
        basis(v, bv, dbv);
        float s0 = 0.f, s1 = 0.f, u0 = 0.f, u1 = 0.f, v0 = 0.f, v1 = 0.f;
        for (int i = 0; i < 4; ++i) {
            float r0 = 0.f, r1 = 0.f, q0 = 0.f, q1 = 0.f;
            for (int j = 0; j < 4; ++j) {
                const Vec3f& p = P[4 * i + j];
                r0 += p.x * bu[j]; r1 += p.y * bu[j];
                q0 += p.x * dbu[j]; q1 += p.y * dbu[j];
            }
            s0 += r0 * bv[i]; s1 += r1 * bv[i];
            u0 += q0 * bv[i]; u1 += q1 * bv[i];
            v0 += r0 * dbv[i]; v1 += r1 * dbv[i];
        }
        F[0] = s0; F[1] = s1; Fu[0] = u0; Fu[1] = u1; Fv[0] = v0; Fv[1] = v1;
    }
    HG_HD HG_INLINE static float eval_z(const Vec3f* P, float u, float v) {
        float bu[4], dbu[4], bv[4], dbv[4];
        basis(u, bu, dbu);
        basis(v, bv, dbv);
        float s = 0.f;
        for (int i = 0; i < 4; ++i) {
            float r = 0.f;
            for (int j = 0; j < 4; ++j) r += P[4 * i + j].z * bu[j];
            s += r * bv[i];
        }
        return s;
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

    HG_HD HG_INLINE static void load(const float* data, u32 sub, Vec3f* P) {
        const float* c = data + kStride * sub;
        for (int k = 0; k < 16; ++k) P[k] = {c[3 * k], c[3 * k + 1], c[3 * k + 2]};
    }
    // The sub-patch's rectangle in its patch's uv: [u0, u0 + s] x [v0, v0 + s].
    HG_HD HG_INLINE static void rect(const ShapeRecord& r, u32 sub, float* u0, float* v0, float* s) {
        int L = level(r);
        u32 cell = sub & ((1u << (2 * L)) - 1u);
        *s = 1.f / (float)(1u << L);
        *u0 = (float)(cell & ((1u << L) - 1u)) * *s;
        *v0 = (float)(cell >> L) * *s;
    }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float* data, u32 sub) {
        const float* c = data + kStride * sub;
        BBox b = BBox::empty();
        for (int k = 0; k < 16; ++k) b.extend(xform_point(r.to_world, {c[3 * k], c[3 * k + 1], c[3 * k + 2]}));
        // The map rounds each coordinate by a few ulps.
        Vec3f pad = vec3(1e-6f) * (1.f + max_component(vmax(vabs(b.lo), vabs(b.hi))));
        return {b.lo - pad, b.hi + pad};
    }

    // Newton's method on the projected net R (x, y: signed distances to the
    // two planes) from (u, v), staying within [lo, hi]^2. True when |F| <= eps;
    // the root then gets one more (tiny) step, which quadratic convergence
    // makes nearly exact.
    HG_HD HG_INLINE static bool newton(const Vec3f* R, float u, float v, float lo, float hi, float eps, float* ou, float* ov) {
        for (int it = 0; it <= kNewtonIters; ++it) {
            float F[2], Fu[2], Fv[2];
            eval2(R, u, v, F, Fu, Fv);
            float det = Fu[0] * Fv[1] - Fu[1] * Fv[0];
            float du = (F[0] * Fv[1] - F[1] * Fv[0]) / det, dv = (Fu[0] * F[1] - Fu[1] * F[0]) / det;
            if (fabsf(F[0]) <= eps && fabsf(F[1]) <= eps) {
                if (fabsf(du) + fabsf(dv) < 1e-3f) { u -= du; v -= dv; }  // false for NaN (det = 0 at a pole)
                *ou = u; *ov = v;
                return true;
            }
            if (it == kNewtonIters || !(det != 0.f)) return false;
            u -= du;
            v -= dv;
            if (!(u >= lo && u <= hi && v >= lo && v <= hi)) return false;  // also catches NaN
        }
        return false;
    }

    // Halves of a cubic at t = 1/2 (midpoint de Casteljau): out[0..3], out[3..6].
    HG_HD HG_INLINE static void halve(Vec3f p0, Vec3f p1, Vec3f p2, Vec3f p3, Vec3f out[7]) {
        Vec3f a = (p0 + p1) * 0.5f, b = (p1 + p2) * 0.5f, c = (p2 + p3) * 0.5f;
        Vec3f ab = (a + b) * 0.5f, bc = (b + c) * 0.5f;
        out[0] = p0; out[1] = a; out[2] = ab; out[3] = (ab + bc) * 0.5f; out[4] = bc; out[5] = c; out[6] = p3;
    }
    // The 7 x 7 net of the four quadrants of Q (rows: v, columns: u).
    HG_HD HG_INLINE static void quarter(const Vec3f* Q, Vec3f* G) {
        Vec3f T[28];  // 4 rows x 7
        for (int i = 0; i < 4; ++i) halve(Q[4 * i], Q[4 * i + 1], Q[4 * i + 2], Q[4 * i + 3], T + 7 * i);
        Vec3f c[7];
        for (int j = 0; j < 7; ++j) {
            halve(T[j], T[7 + j], T[14 + j], T[21 + j], c);
            for (int i = 0; i < 7; ++i) G[7 * i + j] = c[i];
        }
    }
    // Does the hull of a projected net (given by its points) straddle the ray,
    // within eps, with some of it in [t_lo, t_hi]? The box in the ray's frame
    // and the box rotated by 45 degrees (an octagon around the projection).
    // *tmin gets the net's smallest ray parameter.
    template <class Get>
    HG_HD HG_INLINE static bool hull_hits(const Get& get, float eps, float t_lo, float t_hi, float* tmin) {
        Vec3f p = get(0);
        float x0 = p.x, x1 = p.x, y0 = p.y, y1 = p.y, z0 = p.z, z1 = p.z, a0 = p.x + p.y, a1 = a0, b0 = p.x - p.y, b1 = b0;
        for (int k = 1; k < 16; ++k) {
            p = get(k);
            x0 = minf(x0, p.x); x1 = maxf(x1, p.x); y0 = minf(y0, p.y); y1 = maxf(y1, p.y);
            z0 = minf(z0, p.z); z1 = maxf(z1, p.z);
            float a = p.x + p.y, b = p.x - p.y;
            a0 = minf(a0, a); a1 = maxf(a1, a); b0 = minf(b0, b); b1 = maxf(b1, b);
        }
        *tmin = z0;
        const float e2 = 2.f * eps;  // x + y rounds twice
        return x0 <= eps && x1 >= -eps && y0 <= eps && y1 >= -eps && a0 <= e2 && a1 >= -e2 && b0 <= e2 && b1 >= -e2 &&
               z0 <= t_hi && z1 >= t_lo;
    }

    // Linear bound on a cell's roots. With A the affine map through the net's
    // corner averages (centre c, edge vectors eu, ev over the cell's local
    // [0, 1]^2) and delta >= max |Q_ij - A(j/3, i/3)| per coordinate, the
    // convex hull property bounds |F - A| <= delta on the cell (Bernstein
    // polynomials reproduce affine maps), so every root x of F in the cell has
    // |x - x_A|_inf <= r = ||J^-1||_inf delta, x_A the root of A, J = [eu ev].
    // (The same idea as the linear bounds of Bezier clipping, Nishita et al. 1990.)
    struct Linear { float u, v, r; };
    HG_HD HG_INLINE static bool linear_bound(const Vec3f* Q, float eps, Linear* out) {
        Vec3f c00 = Q[0], c03 = Q[3], c30 = Q[12], c33 = Q[15];
        float cx = 0.25f * (c00.x + c03.x + c30.x + c33.x), cy = 0.25f * (c00.y + c03.y + c30.y + c33.y);
        float eux = 0.5f * (c03.x - c00.x + c33.x - c30.x), euy = 0.5f * (c03.y - c00.y + c33.y - c30.y);
        float evx = 0.5f * (c30.x - c00.x + c33.x - c03.x), evy = 0.5f * (c30.y - c00.y + c33.y - c03.y);
        float det = eux * evy - euy * evx;
        if (!(fabsf(det) > 0.f)) return false;
        float delta = 0.f;
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                float a = j / 3.f - 0.5f, b = i / 3.f - 0.5f;
                const Vec3f& q = Q[4 * i + j];
                delta = maxf(delta, maxf(fabsf(q.x - (cx + eux * a + evx * b)), fabsf(q.y - (cy + euy * a + evy * b))));
            }
        delta += 2.f * eps;  // rounding of Q and of the fit
        float inv = 1.f / det;
        out->u = 0.5f - (evy * cx - evx * cy) * inv;
        out->v = 0.5f - (eux * cy - euy * cx) * inv;
        out->r = delta * maxf(fabsf(evx) + fabsf(evy), fabsf(eux) + fabsf(euy)) * fabsf(inv);
        return out->u - out->u == 0.f && out->v - out->v == 0.f && out->r - out->r == 0.f;  // finite
    }

    // Object-space slab test against the sub-patch's stored box: rejects most
    // of a leaf's sub-patches before their nets are projected.
    HG_HD HG_INLINE static bool box_hit(const float* c, const Ray& ray, float tmax) {
        float t0 = 0.f, t1 = tmax;
        for (int a = 0; a < 3; ++a) {
            float inv = safe_rcp(ray.d[a]), o = ray.o[a];
            float n = (c[48 + a] - o) * inv, f = (c[51 + a] - o) * inv;
            t0 = maxf(t0, minf(n, f));
            t1 = minf(t1, maxf(n, f));
        }
        return t0 <= t1 * (1.f + 2e-6f) + 1e-30f;  // rounding of the slab distances (pbrt-v4 §6.1.2: 1 + 2 gamma(3), with margin)
    }

    HG_HD HG_INLINE static bool intersect(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, float tmax, ShapeHit* h) {
        const float* c = data + kStride * sub;
        if (!box_hit(c, ray, tmax)) return false;
        float dd = dot(ray.d, ray.d);
        if (!(dd > 0.f)) return false;
        Frame f = Frame::from_normal(ray.d * (1.f / sqrtf(dd)));
        // The net in the ray's frame: x, y signed distances to the two planes
        // through the ray (normals f.s, f.t), z the ray parameter of the projection.
        Vec3f R[16];
        float M = 0.f;
        for (int k = 0; k < 16; ++k) {
            Vec3f p = Vec3f{c[3 * k], c[3 * k + 1], c[3 * k + 2]} - ray.o;
            R[k] = {dot(p, f.s), dot(p, f.t), dot(p, ray.d) / dd};
            M = maxf(M, fabsf(p.x) + fabsf(p.y) + fabsf(p.z));
        }
        // Rounding of p (|p| <= M) bounds what "on the ray" can mean: roots
        // within eps of the ray are hits, hulls are grown by eps, and hits
        // nearer the origin than a few eps are the origin's own surface.
        const float eps = kPrecision * M, eps_t = eps / sqrtf(dd), t_min = 4.f * eps_t;
        const float acc_lo = -kUvTol, acc_hi = 1.f + kUvTol;
        float best = tmax, bu = 0.f, bv = 0.f, tz;
        if (!hull_hits([&](int k) { return R[k]; }, eps, t_min, best + eps_t, &tz)) return false;

        struct Cell { float u, v, s, tz; int depth; };
        Cell stack[3 * kRefine + 1];
        int sp = 0;
        stack[sp++] = Cell{0.f, 0.f, 1.f, tz, 0};
        bool found = false;
        while (sp > 0) {
            Cell cell = stack[--sp];
            if (cell.tz > best + eps_t) continue;  // a nearer hit was found since the push
            Vec3f Qs[16];
            const Vec3f* Q = R;
            if (cell.depth > 0) { sub_net(R, cell.u, cell.u + cell.s, cell.v, cell.v + cell.s, Qs); Q = Qs; }
            const bool finest = cell.depth >= kRefine;
            bool done = false;
            Linear lin;
            const bool has_lin = linear_bound(Q, eps, &lin);
            if (has_lin) {  // no root can lie outside [u - r, u + r] x [v - r, v + r] (cell units)
                float m = lin.r + kUvTol / cell.s;
                if (lin.u + m < 0.f || lin.u - m > 1.f || lin.v + m < 0.f || lin.v - m > 1.f) continue;
            }
            // Nearly affine (the bound is a quarter of the cell): Newton from the
            // affine root converges to the cell's root; at the finest level try
            // the centre and the corners as well.
            if (finest || (has_lin && lin.r <= 0.25f)) {
                const float margin = cell.s;  // Newton may roam one cell beyond its own
                const int seeds = finest ? 6 : 1;
                for (int k = 0; k < seeds && !done; ++k) {
                    float lu, lv;
                    if (k == 0) {
                        if (!has_lin) continue;
                        lu = clamp(lin.u, 0.f, 1.f); lv = clamp(lin.v, 0.f, 1.f);
                    } else if (k == 1) { lu = lv = 0.5f; }
                    else { lu = (k & 1) ? 0.f : 1.f; lv = k < 4 ? 0.f : 1.f; }
                    float u, v;
                    if (!newton(R, cell.u + cell.s * lu, cell.v + cell.s * lv, -margin, 1.f + margin, eps, &u, &v)) continue;
                    if (!(u >= acc_lo && u <= acc_hi && v >= acc_lo && v <= acc_hi)) continue;
                    float t = eval_z(R, u, v);
                    if (t > t_min && t < best) { best = t; bu = u; bv = v; found = true; }
                    // The cell is done once Newton lands inside it.
                    done = u >= cell.u - kUvTol && u <= cell.u + cell.s + kUvTol && v >= cell.v - kUvTol &&
                           v <= cell.v + cell.s + kUvTol;
                }
            }
            if (done || finest) continue;
            // Split: test the four quadrants now, push the survivors farthest first.
            Vec3f G[49];
            quarter(Q, G);
            float hs = 0.5f * cell.s;
            Cell kids[4];
            int nk = 0;
            for (int q = 0; q < 4; ++q) {
                const int base = (q & 2 ? 21 : 0) + (q & 1 ? 3 : 0);
                float kz;
                if (!hull_hits([&](int k) { return G[base + 7 * (k >> 2) + (k & 3)]; }, eps, t_min, best + eps_t, &kz)) continue;
                Cell kid{cell.u + (q & 1 ? hs : 0.f), cell.v + (q & 2 ? hs : 0.f), hs, kz, cell.depth + 1};
                int i = nk++;
                for (; i > 0 && kids[i - 1].tz < kz; --i) kids[i] = kids[i - 1];  // descending tz
                kids[i] = kid;
            }
            for (int i = 0; i < nk; ++i) stack[sp++] = kids[i];
        }
        if (!found) return false;
        float u0, v0, s;
        rect(r, sub, &u0, &v0, &s);
        h->t = best;
        h->u = u0 + s * bu;  // the patch's own uv (up to kUvTol * s outside the rectangle: not clamped,
        h->v = v0 + s * bv;  // so that surface() lands on the root itself)
        return true;
    }

    // Outward normal cross(Su, Sv). On a degenerate edge (a pole: Su = 0 or
    // Sv = 0) it is the limit from inside: moving by h (a, b) towards the net's
    // centre, cross(Su + h (a Suu + b Suv), Sv + h (a Suv + b Svv))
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
        // Both first derivatives vanish (two collapsed edges meet): the normal
        // at a point slightly inside.
        Vec3f S2, Su2, Sv2;
        eval(P, u + 1e-3f * a, v + 1e-3f * b, &S2, &Su2, &Sv2);
        return cross(Su2, Sv2);
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord& r, const float* data, u32 sub, const Ray&, const ShapeHit& h) {
        LocalSurface ls{};
        float u0, v0, s;
        rect(r, sub, &u0, &v0, &s);
        float inv_s = 1.f / s;  // a power of two: exact
        float lu = (h.u - u0) * inv_s, lv = (h.v - v0) * inv_s;
        Vec3f P[16];
        load(data, sub, P);
        Vec3f S, Su, Sv;
        eval(P, lu, lv, &S, &Su, &Sv);
        ls.p = S;  // on the patch itself, so the spawn offset starts from the surface
        ls.n = normal(P, lu, lv, Su, Sv);
        ls.dpdu = Su * inv_s;  // chain rule: local uv = (uv - uv0) / s
        ls.dpdv = Sv * inv_s;
        ls.uv = {clamp(h.u, 0.f, 1.f), clamp(h.v, 0.f, 1.f)};
        ls.eps = 0.f;  // hits are exact to ~1e-6 relative, far below the default offset
        return ls;
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 0.f; }
    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f) { return {vec3(0.f), {0.f, 0.f, 1.f}}; }
};

HG_REGISTER(shape, kShapeBezier, 5, "bezier", BezierShape);

}  // namespace hg
