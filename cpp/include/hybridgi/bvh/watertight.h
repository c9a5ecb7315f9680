// The BVH's own leaf primitive: watertight ray/triangle intersection, used by
// the triangle blocks (tri_block.h) and by shapes/triangle.h.
#pragma once
#include "../core/math.h"

namespace hg {

// Per-ray constants of the watertight test (Woop, Benthin, Wald 2013,
// "Watertight Ray/Triangle Intersection", JCGT 2(1)): shear the ray to +z so
// edge functions are evaluated exactly alike for triangles sharing an edge.
// The axis permutation is applied by indexed loads (vertex components are
// contiguous floats), which is much cheaper than selecting in registers.
struct WatertightRay {
    int kx, ky, kz;
    float sx, sy, sz;
    float ox, oy, oz;  // origin, permuted
    HG_HD HG_INLINE static WatertightRay make(Vec3f o, Vec3f d) {
        WatertightRay w;
        Vec3f a = vabs(d);
        w.kz = (a.x > a.y) ? (a.x > a.z ? 0 : 2) : (a.y > a.z ? 1 : 2);
        w.kx = w.kz == 2 ? 0 : w.kz + 1;
        w.ky = w.kx == 2 ? 0 : w.kx + 1;
        if (d[w.kz] < 0.f) { int t = w.kx; w.kx = w.ky; w.ky = t; }
        w.sx = d[w.kx] / d[w.kz];
        w.sy = d[w.ky] / d[w.kz];
        w.sz = 1.0f / d[w.kz];
        w.ox = o[w.kx]; w.oy = o[w.ky]; w.oz = o[w.kz];
        return w;
    }
};

// a*b - c*d with both products rounded before the subtraction, so swapping the
// pairs negates the result exactly (an FMA would round only one of them). On the
// CPU `rounded` keeps the products apart (core/device.h); on CUDA the _rn
// intrinsics are never contracted into FMAs.
HG_HD HG_INLINE float diff_of_products(float a, float b, float c, float d) {
#if HG_DEVICE_CODE && defined(__CUDA_ARCH__)
    return __fsub_rn(__fmul_rn(a, b), __fmul_rn(c, d));
#else
    return rounded(a * b) - rounded(c * d);
#endif
}

// Returns true and fills t, b1, b2 (barycentrics of v1 and v2) for a hit in (0, tmax).
HG_HD HG_INLINE bool intersect_triangle(const WatertightRay& w, const Vec3f& v0, const Vec3f& v1, const Vec3f& v2,
                                        float tmax, float* t_out, float* b1_out, float* b2_out) {
    const float* p0 = &v0.x;
    const float* p1 = &v1.x;
    const float* p2 = &v2.x;
    // Every product is rounded alone (`rounded`, core/device.h): the shared edge of two neighbours
    // must give exactly negated edge functions, so no ray slips between them (see diff_of_products),
    // and the test must give the same bits in every unit, whatever its FMA contraction (the CPU
    // passes are built with -ffp-contract=fast, the ray queries without: CMakeLists.txt).
    float Az = p0[w.kz] - w.oz, Bz = p1[w.kz] - w.oz, Cz = p2[w.kz] - w.oz;
    float Ax = (p0[w.kx] - w.ox) - rounded(w.sx * Az), Ay = (p0[w.ky] - w.oy) - rounded(w.sy * Az);
    float Bx = (p1[w.kx] - w.ox) - rounded(w.sx * Bz), By = (p1[w.ky] - w.oy) - rounded(w.sy * Bz);
    float Cx = (p2[w.kx] - w.ox) - rounded(w.sx * Cz), Cy = (p2[w.ky] - w.oy) - rounded(w.sy * Cz);
    float U = diff_of_products(Cx, By, Cy, Bx);
    float V = diff_of_products(Ax, Cy, Ay, Cx);
    float W = diff_of_products(Bx, Ay, By, Ax);
    float det = U + V + W;
    float T = (rounded(rounded(U * Az) + rounded(V * Bz)) + rounded(W * Cz)) * w.sz;
    // One combined test with non-short-circuit & / |: random rays make each
    // partial test a coin flip, and mispredicted branches cost more than the
    // arithmetic. Sign-aware range test of T/det against (0, tmax).
    bool inside = ((U >= 0.f) & (V >= 0.f) & (W >= 0.f)) | ((U <= 0.f) & (V <= 0.f) & (W <= 0.f));
    bool in_range = det < 0.f ? ((T < 0.f) & (T >= tmax * det)) : ((T > 0.f) & (T <= tmax * det));
    if (!(inside & (det != 0.f) & in_range)) return false;
    float inv = 1.0f / det;
    *t_out = T * inv;
    *b1_out = V * inv;
    *b2_out = W * inv;
    return true;
}

}  // namespace hg
