// Leaf triangles in blocks of kTriBlockWidth, structure-of-arrays (cf.
// Embree's triangle4/8): a leaf's triangles are tested together by the same
// watertight test as shapes/triangle.h. The CPU runs a block with SIMD vector
// extensions; CUDA runs the lanes as a scalar loop.
#pragma once
#include "watertight.h"
#if !HG_DEVICE_CODE && defined(__SSE__)
#include <immintrin.h>
#endif

namespace hg {

constexpr u32 kNoPrim = 0xffffffffu;
constexpr int kTriBlockWidth = 4;

struct TriBlock {
    float v[3][3][kTriBlockWidth];  // [vertex][axis][lane]
    u32 prim[kTriBlockWidth];       // original triangle index; kNoPrim for padding lanes
};
static_assert(sizeof(TriBlock) == 40 * kTriBlockWidth, "TriBlock layout");
static_assert(alignof(TriBlock) >= 4, "Hit::block keeps the lane in the address's two low bits");

HG_HD HG_INLINE u32 blocks_for(u32 triangles) { return (triangles + kTriBlockWidth - 1) / kTriBlockWidth; }

HG_HD HG_INLINE Vec3f block_vertex(const TriBlock& b, int vtx, int lane) {
    return {b.v[vtx][0][lane], b.v[vtx][1][lane], b.v[vtx][2][lane]};
}

// Closest hit among the valid lanes of a block within (0, tmax), considering
// only the lanes set in `lanes` (a filter may reject a hit and ask again).
// Returns the lane or -1; fills t, b1, b2.
HG_HD HG_INLINE int intersect_block(const WatertightRay& w, const TriBlock& b, float tmax, float* t_out,
                                    float* b1_out, float* b2_out, u32 lanes = 0xffffffffu) {
#if !HG_DEVICE_CODE && defined(__GNUC__)
    constexpr int N = kTriBlockWidth;
    typedef float fw __attribute__((vector_size(4 * N)));
    typedef int iw __attribute__((vector_size(4 * N)));
    typedef unsigned uw __attribute__((vector_size(4 * N)));
    auto L = [](const float* p) { fw v; __builtin_memcpy(&v, p, sizeof(fw)); return v; };
    const fw Az = L(b.v[0][w.kz]) - w.oz, Bz = L(b.v[1][w.kz]) - w.oz, Cz = L(b.v[2][w.kz]) - w.oz;
    // Every product rounded alone, as intersect_triangle (bvh/watertight.h) does and for its reasons.
    const fw Ax = (L(b.v[0][w.kx]) - w.ox) - rounded(w.sx * Az), Ay = (L(b.v[0][w.ky]) - w.oy) - rounded(w.sy * Az);
    const fw Bx = (L(b.v[1][w.kx]) - w.ox) - rounded(w.sx * Bz), By = (L(b.v[1][w.ky]) - w.oy) - rounded(w.sy * Bz);
    const fw Cx = (L(b.v[2][w.kx]) - w.ox) - rounded(w.sx * Cz), Cy = (L(b.v[2][w.ky]) - w.oy) - rounded(w.sy * Cz);
    const fw U = rounded(Cx * By) - rounded(Cy * Bx), V = rounded(Ax * Cy) - rounded(Ay * Cx),
             W = rounded(Bx * Ay) - rounded(By * Ax);
    const fw det = U + V + W;
    const fw T = (rounded(rounded(U * Az) + rounded(V * Bz)) + rounded(W * Cz)) * w.sz;
    const fw zero = {};
    iw inside = ((U >= zero) & (V >= zero) & (W >= zero)) | ((U <= zero) & (V <= zero) & (W <= zero));
    fw lim = det * tmax;
    iw in_range = ((det < zero) & (T < zero) & (T >= lim)) | ((det > zero) & (T > zero) & (T <= lim));
    uw prim;
    __builtin_memcpy(&prim, b.prim, sizeof(uw));
    const iw m = inside & in_range & (prim != kNoPrim);
#if defined(__SSE__)
    static_assert(kTriBlockWidth == 4, "movemask below assumes 4 lanes");
    u32 bits = (u32)_mm_movemask_ps((__m128)m) & lanes;
#else
    u32 bits = 0;
    for (int i = 0; i < N; ++i) bits |= m[i] ? 1u << i : 0u;
    bits &= lanes;
#endif
    if (bits == 0) return -1;  // the common case: no lane hit, no division
    const fw t = T / det;
    int best = -1;
    float bt = tmax;
    for (; bits; bits &= bits - 1) {  // the nearest; the last lane on ties
        const int i = lowest_bit(bits);
        if (t[i] <= bt) { bt = t[i]; best = i; }
    }
    if (best < 0) return -1;
    float inv = 1.0f / det[best];
    *t_out = T[best] * inv;
    *b1_out = V[best] * inv;
    *b2_out = W[best] * inv;
    return best;
#else
    int best = -1;
    for (int i = 0; i < kTriBlockWidth; ++i) {
        if (b.prim[i] == kNoPrim || !((lanes >> i) & 1u)) continue;
        float t, b1, b2;
        if (intersect_triangle(w, block_vertex(b, 0, i), block_vertex(b, 1, i), block_vertex(b, 2, i), tmax, &t, &b1, &b2)) {
            tmax = t; *t_out = t; *b1_out = b1; *b2_out = b2; best = i;
        }
    }
    return best;
#endif
}

}  // namespace hg
