// Implicit surface given by a signed distance function (issue #6 item 5):
// primitives combined by CSG, sphere traced (shapes/implicit.h).
//
// shape_data: box lo (3), box hi (3) = object-space bounds of the surface
// (computed on the host from primitive bounds and the CSG rules), then a
// postfix program of p[0] instructions of kSdfStride floats each:
//   [op, a0, a1, a2, a3, c, inv (3x4 row-major)]
// A primitive evaluates c * f_op(inv * p): inv maps the program's object
// space to the primitive's own frame and c is the product of the smallest
// singular values of the transforms above it, so c * f is 1-Lipschitz
// (f_op is an exact Euclidean distance in its frame). A binary op pops two
// values (a1 = 1: operands swapped) and pushes one; a unary op changes the
// top. Smooth ops use the polynomial smooth minimum (Quilez), whose gradient
// is a convex combination of the operands' (weights (1 -+ h/2), h/2): it keeps
// the Lipschitz bound. The host computes the program's bound L (p[1] = 1/L):
// 1 unless displacement adds to it.
//   p[0] instructions, p[1] 1/L, p[2] max steps, p[3] delta0, p[4] delta_rel
//   (minimum step, implicit.h), p[5] eps (object units, > the hit tolerance),
//   p[6] stack depth the program needs (<= kSdfStack, checked by the host).
// Normals: the analytic gradient, carried through the program alongside the
// values (chain rule for transforms, the active operand for min/max, the
// convex weights for smooth ops).
#pragma once
#include "implicit.h"

namespace hg {

enum SdfOp : u32 {
    // primitives, each in its own frame
    kSdfSphere = 0,     // a0 radius
    kSdfBox = 1,        // a0..a2 half extents
    kSdfRoundBox = 2,   // a0..a2 half extents, a3 edge radius (<= min half extent)
    kSdfTorus = 3,      // about z: a0 major radius, a1 minor radius
    kSdfCapsule = 4,    // segment (0,0,-a0)..(0,0,a0), radius a1
    kSdfCylinder = 5,   // capped, about z: a0 radius, a1 half height
    kSdfPrimitiveCount,
    // binary: a0 smoothing radius k (smooth ops), a1 = 1 if operands are swapped
    kSdfUnion = 16, kSdfIntersection = 17, kSdfDifference = 18,
    kSdfSmoothUnion = 19, kSdfSmoothIntersection = 20, kSdfSmoothDifference = 21,
    // unary
    kSdfRound = 32,     // f - a0
    kSdfShell = 33,     // |f| - a0
    kSdfDisplace = 34,  // f + c * a0 * sin(a1 q.x) sin(a1 q.y) sin(a1 q.z), q = inv * p
};
constexpr int kSdfStride = 18;
constexpr int kSdfHeader = 6;
constexpr int kSdfStack = 16;

HG_HD HG_INLINE float sgn1(float x) { return x < 0.f ? -1.f : 1.f; }

// Box of half extents b (Quilez's exact form): outside the length of the
// excess, inside the largest (negative) excess.
HG_HD HG_INLINE float sdf_box(Vec3f q, Vec3f b, Vec3f* g) {
    Vec3f e = vabs(q) - b;
    float m = max_component(e);
    if (m > 0.f) {
        Vec3f eo = vmax(e, vec3(0.f));
        float l = length(eo);
        *g = Vec3f{sgn1(q.x) * eo.x, sgn1(q.y) * eo.y, sgn1(q.z) * eo.z} / l;
        return l;
    }
    int ax = e.x >= e.y && e.x >= e.z ? 0 : (e.y >= e.z ? 1 : 2);
    Vec3f gg = {0.f, 0.f, 0.f};
    gg[ax] = sgn1(q[ax]);
    *g = gg;
    return m;
}

// 2-D box (half extents (bx, by)) in the (rho, z) half plane of a solid of
// revolution; returns the gradient in (rho, z).
HG_HD HG_INLINE float sdf_box2(float x, float y, float bx, float by, float* gx, float* gy) {
    float ex = x - bx, ey = fabsf(y) - by;
    if (ex > 0.f || ey > 0.f) {
        float ox = maxf(ex, 0.f), oy = maxf(ey, 0.f);
        float l = sqrtf(ox * ox + oy * oy);
        *gx = ox / l;
        *gy = sgn1(y) * oy / l;
        return l;
    }
    if (ex >= ey) { *gx = 1.f; *gy = 0.f; return ex; }
    *gx = 0.f;
    *gy = sgn1(y);
    return ey;
}

HG_HD HG_INLINE float sdf_primitive(u32 op, const float* a, Vec3f q, Vec3f* g) {
    switch (op) {
    case kSdfSphere: {
        float l = length(q);
        *g = l > 0.f ? q / l : Vec3f{0.f, 0.f, 1.f};
        return l - a[0];
    }
    case kSdfBox: return sdf_box(q, {a[0], a[1], a[2]}, g);
    case kSdfRoundBox: return sdf_box(q, Vec3f{a[0], a[1], a[2]} - vec3(a[3]), g) - a[3];
    case kSdfTorus: {
        float rho = sqrtf(q.x * q.x + q.y * q.y);
        float ux = rho - a[0], l = sqrtf(ux * ux + q.z * q.z);
        float cx = rho > 0.f ? q.x / rho : 1.f, cy = rho > 0.f ? q.y / rho : 0.f;
        *g = l > 0.f ? Vec3f{ux * cx, ux * cy, q.z} / l : Vec3f{0.f, 0.f, 1.f};
        return l - a[1];
    }
    case kSdfCapsule: {
        Vec3f v = {q.x, q.y, q.z - clamp(q.z, -a[0], a[0])};
        float l = length(v);
        *g = l > 0.f ? v / l : Vec3f{0.f, 0.f, 1.f};
        return l - a[1];
    }
    case kSdfCylinder: {
        float rho = sqrtf(q.x * q.x + q.y * q.y), gr, gz;
        float f = sdf_box2(rho, q.z, a[0], a[1], &gr, &gz);
        float cx = rho > 0.f ? q.x / rho : 1.f, cy = rho > 0.f ? q.y / rho : 0.f;
        *g = {gr * cx, gr * cy, gz};
        return f;
    }
    default: *g = {0.f, 0.f, 1.f}; return kInf;
    }
}

// Polynomial smooth minimum (Quilez): min(a, b) - k h^2 / 4 with
// h = max(k - |a - b|, 0) / k; wa, wb its partial derivatives (sum 1).
HG_HD HG_INLINE float smooth_min(float a, float b, float k, float* wa, float* wb) {
    float h = maxf(k - fabsf(a - b), 0.f) / k;
    float w = 0.5f * h;  // weight of the larger operand
    if (a <= b) { *wa = 1.f - w; *wb = w; return a - 0.25f * k * h * h; }
    *wa = w;
    *wb = 1.f - w;
    return b - 0.25f * k * h * h;
}

// Evaluate the program at object point p; with Grad also its gradient.
template <bool Grad>
HG_HD HG_INLINE float sdf_eval(const float* prog, u32 n, Vec3f p, Vec3f* grad) {
    float v[kSdfStack];
    Vec3f g[Grad ? kSdfStack : 1];
    int sp = 0;
    for (u32 i = 0; i < n; ++i) {
        const float* ins = prog + (size_t)i * kSdfStride;
        const u32 op = (u32)ins[0];
        const float* a = ins + 1;
        const float c = ins[5];
        const float* inv = ins + 6;
        if (op < kSdfPrimitiveCount) {
            if (sp >= kSdfStack) return kInf;  // the host never emits this
            Vec3f gl;
            float f = sdf_primitive(op, a, xform_point(inv, p), &gl);
            v[sp] = c * f;
            if constexpr (Grad) g[sp] = xform_transpose(inv, gl) * c;
            ++sp;
        } else if (op >= kSdfUnion && op <= kSdfSmoothDifference) {
            if (sp < 2) return kInf;
            --sp;
            float x = v[sp - 1], y = v[sp];
            Vec3f gx{}, gy{};
            if constexpr (Grad) { gx = g[sp - 1]; gy = g[sp]; }
            if (a[1] != 0.f) {
                float t = x; x = y; y = t;
                Vec3f tg = gx; gx = gy; gy = tg;
            }
            float sy = 1.f;  // -1 for differences: x minus y is max(x, -y)
            if (op == kSdfDifference || op == kSdfSmoothDifference) { y = -y; sy = -1.f; }
            float r, wx, wy;
            if (op == kSdfUnion) { bool l = x <= y; r = l ? x : y; wx = l; wy = !l; }
            else if (op == kSdfIntersection || op == kSdfDifference) { bool l = x >= y; r = l ? x : y; wx = l; wy = !l; }
            else if (op == kSdfSmoothUnion) r = smooth_min(x, y, a[0], &wx, &wy);
            else r = -smooth_min(-x, -y, a[0], &wx, &wy);  // smooth max
            v[sp - 1] = r;
            if constexpr (Grad) g[sp - 1] = gx * wx + gy * (wy * sy);
        } else {
            if (sp < 1) return kInf;
            float& f = v[sp - 1];
            if (op == kSdfRound) {
                f -= a[0];
            } else if (op == kSdfShell) {
                if constexpr (Grad) { if (f < 0.f) g[sp - 1] = -g[sp - 1]; }
                f = fabsf(f) - a[0];
            } else if (op == kSdfDisplace) {
                Vec3f q = xform_point(inv, p) * a[1];
                float sx = sinf(q.x), sy = sinf(q.y), sz = sinf(q.z);
                f += c * a[0] * sx * sy * sz;
                if constexpr (Grad) {
                    Vec3f dq = Vec3f{cosf(q.x) * sy * sz, sx * cosf(q.y) * sz, sx * sy * cosf(q.z)} * (c * a[0] * a[1]);
                    g[sp - 1] += xform_transpose(inv, dq);
                }
            }
        }
    }
    if (sp < 1) return kInf;
    if constexpr (Grad) *grad = g[0];
    return v[0];
}

struct SdfShape {
    HG_HD HG_INLINE static u32 count(const ShapeRecord& r) {
        // Never read past data_count, whatever p[0] says.
        u32 n = (u32)maxf(r.p[0], 0.f);
        u32 room = r.data_count > (u32)kSdfHeader ? (r.data_count - kSdfHeader) / kSdfStride : 0u;
        return n < room ? n : room;
    }
    HG_HD HG_INLINE static BBox object_box(const float* data) {
        return {{data[0], data[1], data[2]}, {data[3], data[4], data[5]}};
    }
    HG_HD HG_INLINE static float eval(const ShapeRecord& r, const float* data, Vec3f p) {
        return sdf_eval<false>(data + kSdfHeader, count(r), p, nullptr);
    }

    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord&, const float*) { return 1; }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float* data, u32) {
        if (r.data_count < (u32)kSdfHeader) return BBox::empty();
        return xform_bounds(r.to_world, object_box(data));
    }

    HG_HD HG_INLINE static bool intersect(const ShapeRecord& r, const float* data, u32, const Ray& ray, float tmax, ShapeHit* h) {
        if (count(r) == 0) return false;
        BBox b = object_box(data);
        float t0, t1;
        if (!clip_to_box(b, ray.o, ray.d, tmax, &t0, &t1)) return false;
        MarchSettings m{r.p[1], r.p[3], r.p[4], (int)r.p[2]};
        auto f = [&](Vec3f p) { return eval(r, data, p); };
        float t;
        if (!sphere_trace(f, ray.o, ray.d, t0, t1, m, &t) || !(t < tmax)) return false;
        Vec2f uv = implicit_uv(ray.o + ray.d * t, b.center());
        h->t = t;
        h->u = uv.x;
        h->v = uv.y;
        return true;
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord& r, const float* data, u32, const Ray& ray, const ShapeHit& h) {
        Vec3f p = ray.o + ray.d * h.t;
        Vec3f g = {0.f, 0.f, 1.f};
        sdf_eval<true>(data + kSdfHeader, count(r), p, &g);
        return implicit_surface(p, g, object_box(data).center(), r.p[5] * frobenius3(r.to_world));
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 0.f; }
    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f) { return {{0.f, 0.f, 0.f}, {0.f, 0.f, 1.f}}; }
};

HG_REGISTER(shape, kShapeSdf, 7, "sdf", SdfShape);

}  // namespace hg
