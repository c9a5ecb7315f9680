// Closest-hit and any-hit traversal of the compressed wide BVH (bvh/cwbvh.h),
// after Ylitie, Karras & Laine 2017 (HPG), §4: the stack holds node groups
// (a base index and a hit mask), not single nodes, so a node's hit children
// cost one 8-byte entry; the hit bits are kept in the ray octant's order
// (rank = slot ^ octant, cwbvh.h's slot assignment), so taking the lowest bit
// visits children roughly front-to-back without sorting. Leaf children are
// intersected as soon as their node is (the paper's triangle group, with
// our TriBlock leaves, through the same intersect_leaf as bvh_traverse: the
// same hits and the same alpha cut-out and shape-retry semantics).
//
// Boxes: each plane is dequantized exactly (cw_plane, one rounding, the float
// the conversion checked against the real box), then the robust slab test of
// traverse.h runs on that conservative box, so no ray misses a child the wide
// traversal would hit. Stack: one group per tree level below the current node
// at most, so kCwStackSize entries suffice for wide trees up to that depth
// (ours: about a third of the binary depth, <= 60); should a deeper tree
// overflow, the ray is traced again with the wide traversal (always correct;
// counted in tests). Written for GPUs: no CPU-only branch, so the CPU tests
// run exactly the kernel code (intersect_block has its own CPU SIMD form).
#pragma once
#include "traverse.h"
#include "cwbvh.h"
#if !HG_DEVICE_CODE && defined(__AVX2__)
#include <immintrin.h>
#endif

namespace hg {

constexpr int kCwStackSize = 32;

HG_HD HG_INLINE u32 cw_popc(u32 x) {
#if HG_DEVICE_CODE && defined(__CUDA_ARCH__)
    return (u32)__popc(x);
#else
    return (u32)__builtin_popcount(x);
#endif
}

// Moves bit i of an 8-bit mask to bit i ^ oct (three conditional swaps).
HG_HD HG_INLINE u32 cw_permute(u32 m, u32 oct) {
    if (oct & 1u) m = ((m & 0x55u) << 1) | ((m >> 1) & 0x55u);
    if (oct & 2u) m = ((m & 0x33u) << 2) | ((m >> 2) & 0x33u);
    if (oct & 4u) m = ((m & 0x0fu) << 4) | ((m >> 4) & 0x0fu);
    return m;
}

// Slab test of a node's valid children (interior or leaf); returns the mask of
// slots hit within [0, tmax].
HG_HD HG_INLINE u32 cw_node_test(const CwNode& n, Vec3f o, Vec3f inv_d, float tmax) {
    const float sx = cw_exp2(n.e[0]), sy = cw_exp2(n.e[1]), sz = cw_exp2(n.e[2]);
#if !HG_DEVICE_CODE && defined(__AVX2__)
    // CPU: the eight slots at once. Each plane is the same float as cw_plane's
    // (q * 2^e exact, one rounded add: separate intrinsics never fuse), then the
    // slab test of traverse.h, so the mask equals the loop's below bit for bit.
    static_assert(kBvhWidth == 8, "one AVX register per plane row");
    auto plane = [](const unsigned char* q, float p, float s) {
        const __m256 qf = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64((const __m128i*)q)));
        return _mm256_add_ps(_mm256_set1_ps(p), _mm256_mul_ps(qf, _mm256_set1_ps(s)));
    };
    auto slab = [](__m256 lo, __m256 hi, float o_, float inv, __m256& near, __m256& far) {
        const __m256 a = _mm256_mul_ps(_mm256_sub_ps(lo, _mm256_set1_ps(o_)), _mm256_set1_ps(inv));
        const __m256 b = _mm256_mul_ps(_mm256_sub_ps(hi, _mm256_set1_ps(o_)), _mm256_set1_ps(inv));
        near = _mm256_min_ps(a, b);
        far = _mm256_max_ps(a, b);
    };
    __m256 x0, x1, y0, y1, z0, z1;
    slab(plane(n.qlo[0], n.p[0], sx), plane(n.qhi[0], n.p[0], sx), o.x, inv_d.x, x0, x1);
    slab(plane(n.qlo[1], n.p[1], sy), plane(n.qhi[1], n.p[1], sy), o.y, inv_d.y, y0, y1);
    slab(plane(n.qlo[2], n.p[2], sz), plane(n.qhi[2], n.p[2], sz), o.z, inv_d.z, z0, z1);
    const __m256 t0 = _mm256_max_ps(_mm256_max_ps(x0, y0), _mm256_max_ps(z0, _mm256_setzero_ps()));
    const __m256 t1 = _mm256_min_ps(_mm256_min_ps(x1, y1), _mm256_min_ps(z1, _mm256_set1_ps(tmax)));
    const __m256 hit = _mm256_and_ps(_mm256_cmp_ps(t0, _mm256_mul_ps(t1, _mm256_set1_ps(1.0000004f)), _CMP_LE_OQ),
                                     _mm256_cmp_ps(t0, _mm256_set1_ps(kInf), _CMP_LT_OQ));
    // valid slots: interior (imask) or a leaf (meta != 0)
    const u32 leaf_slots = ~(u32)_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_loadl_epi64((const __m128i*)n.meta),
                                                                  _mm_setzero_si128())) & 0xffu;
    return (u32)_mm256_movemask_ps(hit) & (leaf_slots | n.imask);
#else
    u32 mask = 0;
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
    for (int i = 0; i < kBvhWidth; ++i) {
        if (!((n.imask >> i) & 1u) && n.meta[i] == 0) continue;  // empty slot
        const float tx0 = (cw_plane(n.p[0], n.qlo[0][i], sx) - o.x) * inv_d.x;
        const float tx1 = (cw_plane(n.p[0], n.qhi[0][i], sx) - o.x) * inv_d.x;
        const float ty0 = (cw_plane(n.p[1], n.qlo[1][i], sy) - o.y) * inv_d.y;
        const float ty1 = (cw_plane(n.p[1], n.qhi[1][i], sy) - o.y) * inv_d.y;
        const float tz0 = (cw_plane(n.p[2], n.qlo[2][i], sz) - o.z) * inv_d.z;
        const float tz1 = (cw_plane(n.p[2], n.qhi[2][i], sz) - o.z) * inv_d.z;
        const float t0 = maxf(maxf(minf(tx0, tx1), minf(ty0, ty1)), maxf(minf(tz0, tz1), 0.f));
        const float t1 = minf(minf(maxf(tx0, tx1), maxf(ty0, ty1)), minf(maxf(tz0, tz1), tmax));
        if (t0 <= t1 * 1.0000004f && t0 < kInf) mask |= 1u << i;  // Ize 2013, as slab_test
    }
    return mask;
#endif
}

// StackSize: node-group entries; *overflows (optional) counts rays that fell
// back to the wide traversal.
template <bool AnyHit, int StackSize, LeafIntersector Leaf, class Filter>
HG_HD HG_INLINE bool cwbvh_traverse_sized(const BvhView& bvh, const Leaf& leaf, const Ray& ray, Hit* hit, const Filter& accept,
                                          u32* overflows = nullptr) {
    if (bvh.num_nodes == 0) return false;
    const WatertightRay wr = WatertightRay::make(ray.o, ray.d);
    const Vec3f inv_d = {safe_rcp(ray.d.x), safe_rcp(ray.d.y), safe_rcp(ray.d.z)};
    // Octant: bit a set where the ray runs towards -a (cwbvh.h's slot order).
    const u32 oct = (inv_d.x < 0.f ? 1u : 0u) | (inv_d.y < 0.f ? 2u : 0u) | (inv_d.z < 0.f ? 4u : 0u);
    float tmax = ray.tmax;
    bool found = false;
    struct Group { u32 base, bits; };  // bits: hits in rank order (0-7) | imask << 8
    Group stack[StackSize];
    int sp = 0;
    // The current group: the root, as slot 0 of a group of one.
    u32 base = 0, imask = 1u, hits = 1u << oct;
    for (;;) {
        if (hits == 0) {
            if (sp == 0) break;
            --sp;
            base = stack[sp].base; hits = stack[sp].bits & 0xffu; imask = stack[sp].bits >> 8;
        }
        const u32 slot = (u32)lowest_bit(hits) ^ oct;
        hits &= hits - 1;
        const u32 idx = base + cw_popc(imask & ((1u << slot) - 1u));
        if (hits) {
            if (sp == StackSize) {
                if (overflows) ++*overflows;
                return bvh_traverse<AnyHit>(bvh, leaf, ray, hit, accept);
            }
            stack[sp++] = Group{base, hits | (imask << 8)};
        }
        const CwNode n = bvh.cw_nodes[idx];
        const u32 mask = cw_node_test(n, ray.o, inv_d, tmax);
        u32 leaves = cw_permute(mask & ~(u32)n.imask, oct);
        if (leaves) {
            // Meta bytes in one register (no dynamic indexing of the node, which
            // would move it to local memory on the GPU): blocks per slot, bytewise.
            u64 meta;
            __builtin_memcpy(&meta, n.meta, 8);
            const u64 per_slot = (meta & 0x0f0f0f0f0f0f0f0full) + ((meta >> 4) & 0x0f0f0f0f0f0f0f0full);
            for (; leaves; leaves &= leaves - 1) {
                const u32 ls = (u32)lowest_bit(leaves) ^ oct;
                const u32 m = (u32)(meta >> (8 * ls)) & 0xffu;
                // first block: the byte sum of the lower slots' counts (<= 7 x 30, no carry)
                const u64 below = per_slot & ((1ull << (8 * ls)) - 1ull);
                const u32 first = n.block_base + (u32)((below * 0x0101010101010101ull) >> 56);
                if (intersect_leaf<AnyHit>(leaf, bvh.cw_blocks, first, m & 15u, m >> 4, wr, ray, tmax, found, hit, accept))
                    return true;
            }
        }
        base = n.child_base;
        imask = n.imask;
        hits = cw_permute(mask & n.imask, oct);
    }
    return found;
}

template <bool AnyHit, LeafIntersector Leaf, class Filter>
HG_HD bool cwbvh_traverse(const BvhView& bvh, const Leaf& leaf, const Ray& ray, Hit* hit, const Filter& accept) {
    if (!is_finite(ray.o) || !is_finite(ray.d) || ray.tmax != ray.tmax) return false;  // as bvh_traverse
    return cwbvh_traverse_sized<AnyHit, kCwStackSize>(bvh, leaf, ray, hit, accept);
}

}  // namespace hg
