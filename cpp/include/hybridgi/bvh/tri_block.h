// Leaf triangles in blocks of four, structure-of-arrays (cf. Embree's
// triangle4): a leaf's triangles are tested together, four lanes per block, by
// the same watertight test as shapes/triangle.h. The CPU runs a block with
// SIMD vector extensions; CUDA runs the lanes as a scalar loop.
#pragma once
#include "../shapes/triangle.h"

namespace hg {

constexpr u32 kNoPrim = 0xffffffffu;

struct TriBlock4 {
    float v[3][3][4];  // [vertex][axis][lane]
    u32 prim[4];       // original triangle index; kNoPrim for padding lanes
};
static_assert(sizeof(TriBlock4) == 160, "TriBlock4 layout");

HG_HD HG_INLINE Vec3f block_vertex(const TriBlock4& b, int vtx, int lane) {
    return {b.v[vtx][0][lane], b.v[vtx][1][lane], b.v[vtx][2][lane]};
}

// Closest hit among the valid lanes of a block within (0, tmax). Returns the
// lane or -1; fills t, b1, b2.
HG_HD HG_INLINE int intersect_block(const WatertightRay& w, const TriBlock4& b, float tmax, float* t_out,
                                    float* b1_out, float* b2_out) {
#if !HG_DEVICE_CODE && defined(__GNUC__)
    typedef float f4 __attribute__((vector_size(16)));
    typedef int i4 __attribute__((vector_size(16)));
    auto L = [](const float* p) { f4 v; __builtin_memcpy(&v, p, 16); return v; };
    const f4 Az = L(b.v[0][w.kz]) - w.oz, Bz = L(b.v[1][w.kz]) - w.oz, Cz = L(b.v[2][w.kz]) - w.oz;
    const f4 Ax = (L(b.v[0][w.kx]) - w.ox) - w.sx * Az, Ay = (L(b.v[0][w.ky]) - w.oy) - w.sy * Az;
    const f4 Bx = (L(b.v[1][w.kx]) - w.ox) - w.sx * Bz, By = (L(b.v[1][w.ky]) - w.oy) - w.sy * Bz;
    const f4 Cx = (L(b.v[2][w.kx]) - w.ox) - w.sx * Cz, Cy = (L(b.v[2][w.ky]) - w.oy) - w.sy * Cz;
    // Products are rounded separately (-ffp-contract=off): see diff_of_products.
    const f4 U = Cx * By - Cy * Bx, V = Ax * Cy - Ay * Cx, W = Bx * Ay - By * Ax;
    const f4 det = U + V + W;
    const f4 T = (U * Az + V * Bz + W * Cz) * w.sz;
    const f4 zero = {0.f, 0.f, 0.f, 0.f};
    i4 inside = ((U >= zero) & (V >= zero) & (W >= zero)) | ((U <= zero) & (V <= zero) & (W <= zero));
    f4 lim = det * tmax;
    i4 in_range = ((det < zero) & (T < zero) & (T >= lim)) | ((det > zero) & (T > zero) & (T <= lim));
    u32 p[4];
    __builtin_memcpy(p, b.prim, 16);
    i4 valid = {p[0] != kNoPrim ? -1 : 0, p[1] != kNoPrim ? -1 : 0, p[2] != kNoPrim ? -1 : 0, p[3] != kNoPrim ? -1 : 0};
    i4 m = inside & in_range & valid;
    if (!(m[0] | m[1] | m[2] | m[3])) return -1;
    f4 t = T / det;
    int best = -1;
    float bt = tmax;
    for (int i = 0; i < 4; ++i)
        if (m[i] && t[i] <= bt) { bt = t[i]; best = i; }
    if (best < 0) return -1;
    float inv = 1.0f / det[best];
    *t_out = T[best] * inv;
    *b1_out = V[best] * inv;
    *b2_out = W[best] * inv;
    return best;
#else
    int best = -1;
    for (int i = 0; i < 4; ++i) {
        if (b.prim[i] == kNoPrim) continue;
        float t, b1, b2;
        if (intersect_triangle(w, block_vertex(b, 0, i), block_vertex(b, 1, i), block_vertex(b, 2, i), tmax, &t, &b1, &b2)) {
            tmax = t; *t_out = t; *b1_out = b1; *b2_out = b2; best = i;
        }
    }
    return best;
#endif
}

}  // namespace hg
