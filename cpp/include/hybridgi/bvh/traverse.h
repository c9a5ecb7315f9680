// Closest-hit and any-hit traversal of the wide BVH (bvh/wide.h).
// Each node's child boxes are tested together; hit children are pushed
// far-to-near so the nearest is processed first and the closest hit shrinks
// tmax early; popped entries farther than the current hit are skipped
// (ordered traversal, cf. Aila & Laine 2009). Allocation-free: a fixed stack.
// The BVH knows only its own leaf layout (triangle blocks, tri_block.h); the
// other leaf primitives are intersected by a LeafIntersector the caller passes
// (shapes/trace.h binds the shape kinds), so bvh/ includes nothing from shapes/.
#pragma once
#include <concepts>
#include <cstddef>
#include "wide.h"
#include "watertight.h"
#if !HG_DEVICE_CODE && defined(__SSE__)
#include <immintrin.h>
#endif

namespace hg {

struct Hit {
    float t;
    float b1, b2;  // triangles: barycentrics; shapes: the surface uv
    u32 prim;      // triangle index, or kShapePrimBit | shape primitive index; kInvalidPrim if no hit
    // A triangle hit's leaf block | its lane (TriBlocks are 4-byte aligned): mesh_surface reads the
    // vertices there, in cache since the test, instead of through the index and position arrays
    // (their loads were 8% of a Sibenik render). 0: not known (shapes; hits made elsewhere).
    uintptr_t block;
};
// Hit::block's encoding: the block's address with the lane in its two low bits, and back.
HG_HD HG_INLINE uintptr_t block_ref(const TriBlock* b, int lane) { return reinterpret_cast<uintptr_t>(b) | (uintptr_t)lane; }
HG_HD HG_INLINE const TriBlock* hit_block(const Hit& h, int* lane) {
    *lane = (int)(h.block & 3);
    return reinterpret_cast<const TriBlock*>(h.block & ~(uintptr_t)3);
}
constexpr u32 kInvalidPrim = 0xffffffffu;
constexpr u32 kShapePrimBit = 0x80000000u;
HG_HD HG_INLINE bool is_shape_prim(u32 prim) { return (prim & kShapePrimBit) != 0; }
constexpr int kBvhStackSize = (kBvhWidth - 1) * 60 + kBvhWidth;  // >= (W-1) * max depth + W

// Per ray: origin, reciprocal direction, and for each axis which plane of the
// node's boxes the ray enters first (lo for a positive direction, hi for a
// negative one), as float offsets into BvhWideNode. Selecting the planes once
// per ray (Williams et al. 2005, "An Efficient and Robust Ray-Box Intersection
// Algorithm") spares the slab test the min/max that orders each slab's two
// distances: 6 of its 24 vector operations.
struct NodeRay {
    Vec3f o, inv_d;
    int near[3], far[3];
    HG_HD HG_INLINE static NodeRay make(Vec3f o, Vec3f d) {
        NodeRay r;
        r.o = o;
        r.inv_d = {safe_rcp(d.x), safe_rcp(d.y), safe_rcp(d.z)};
        const float inv[3] = {r.inv_d.x, r.inv_d.y, r.inv_d.z};
        for (int a = 0; a < 3; ++a) {  // lo_a at a * W floats, hi_a at (3 + a) * W
            const int lo = a * kBvhWidth, hi = (3 + a) * kBvhWidth;
            r.near[a] = inv[a] < 0.f ? hi : lo;
            r.far[a] = inv[a] < 0.f ? lo : hi;
        }
        return r;
    }
};

// Robust slab test of a node's boxes (Ize 2013, "Robust BVH Ray Traversal",
// JCGT 2(2)): (lo - o) * (1/d) has at most 2 ulp relative error, so widening the
// far distance by 1 + 2 gamma(3) never loses a ray grazing a box boundary.
// Returns the mask of lanes hit; out[i] is the entry distance of lane i.
// Empty lanes are boxes at +infinity: their entry distance is +inf (a positive
// direction) or their exit distance -inf (a negative one), so they miss.
HG_HD HG_INLINE u32 slab_test(const BvhWideNode& n, const NodeRay& r, float tmax, float out[kBvhWidth]) {
    const float* p = n.lo_x;  // the six plane arrays are contiguous (static_assert below)
    static_assert(offsetof(BvhWideNode, hi_z) == 5 * kBvhWidth * sizeof(float), "BvhWideNode plane layout");
#if !HG_DEVICE_CODE && defined(__GNUC__)
    // CPU: all lanes at once with GCC/Clang vector extensions (one AVX
    // instruction per step for 8 lanes; the auto-vectoriser does not find this).
    typedef float fw __attribute__((vector_size(4 * kBvhWidth)));
    typedef int iw __attribute__((vector_size(4 * kBvhWidth)));
    auto load = [](const float* q) { fw v; __builtin_memcpy(&v, q, sizeof(fw)); return v; };
    auto vmin = [](fw a, fw b) { return a < b ? a : b; };
    auto vmax = [](fw a, fw b) { return a > b ? a : b; };
    const fw zero = {};
    const fw tnx = (load(p + r.near[0]) - r.o.x) * r.inv_d.x, tfx = (load(p + r.far[0]) - r.o.x) * r.inv_d.x;
    const fw tny = (load(p + r.near[1]) - r.o.y) * r.inv_d.y, tfy = (load(p + r.far[1]) - r.o.y) * r.inv_d.y;
    const fw tnz = (load(p + r.near[2]) - r.o.z) * r.inv_d.z, tfz = (load(p + r.far[2]) - r.o.z) * r.inv_d.z;
    const fw tmin_ = vmax(vmax(tnx, tny), vmax(tnz, zero));
    const fw tmax_ = vmin(vmin(tfx, tfy), vmin(tfz, zero + tmax));
    const iw hit = (tmin_ <= tmax_ * 1.0000004f) & (tmin_ < kInf);
    __builtin_memcpy(out, &tmin_, sizeof(fw));
#if defined(__AVX__)
    static_assert(kBvhWidth == 8, "movemask below assumes 8 lanes");
    return (u32)_mm256_movemask_ps((__m256)hit);
#else
    u32 mask = 0;
    for (int i = 0; i < kBvhWidth; ++i) mask |= hit[i] ? 1u << i : 0u;
    return mask;
#endif
#else
    u32 mask = 0;
    for (int i = 0; i < kBvhWidth; ++i) {
        const float tnx = (p[r.near[0] + i] - r.o.x) * r.inv_d.x, tfx = (p[r.far[0] + i] - r.o.x) * r.inv_d.x;
        const float tny = (p[r.near[1] + i] - r.o.y) * r.inv_d.y, tfy = (p[r.far[1] + i] - r.o.y) * r.inv_d.y;
        const float tnz = (p[r.near[2] + i] - r.o.z) * r.inv_d.z, tfz = (p[r.far[2] + i] - r.o.z) * r.inv_d.z;
        const float tmin_ = maxf(maxf(tnx, tny), maxf(tnz, 0.f));
        const float tmax_ = minf(minf(tfx, tfy), minf(tfz, tmax));
        out[i] = tmin_;
        if (tmin_ <= tmax_ * 1.0000004f && tmin_ < kInf) mask |= 1u << i;
    }
    return mask;
#endif
}

// A leaf's non-triangle primitives (ids without kShapePrimBit, as stored in
// the shape blocks): nearest hit with 0 < t < tmax of a world ray, and its
// surface parameters (u, v), which the hit records as b1, b2.
template <class L>
concept LeafIntersector = requires(const L& leaf, u32 prim, const Ray& ray, float tmax, float* t, float* u, float* v) {
    { leaf.intersect(prim, ray, tmax, t, u, v) } -> std::same_as<bool>;
};

// Accepts every hit (opaque geometry).
struct AcceptAll {
    HG_HD HG_INLINE bool operator()(u32, float, float) const { return true; }
};

// One leaf: n_tri blocks of triangles from blocks[first], then n_shape blocks
// of shape primitives (bvh/wide.h). Filter(prim, b1, b2) may reject a
// candidate hit (alpha cut-outs); the block is then searched again without
// that lane, and a shape is asked again beyond the rejected point. Shared by
// both traversals (this file and bvh/cwbvh_traverse.h), so their hits and
// cut-out semantics are the same. Returns true when an any-hit query is done.
template <bool AnyHit, LeafIntersector Leaf, class Filter>
HG_HD HG_INLINE bool intersect_leaf(const Leaf& leaf, const TriBlock* blocks, u32 first, u32 n_tri, u32 n_shape,
                                    const WatertightRay& wr, const Ray& ray, float& tmax, bool& found, Hit* hit,
                                    const Filter& accept) {
    for (u32 i = first, end = first + n_tri; i < end; ++i) {
        float t, b1, b2;
        u32 lanes = 0xffffffffu;
        for (;;) {
            int lane = intersect_block(wr, blocks[i], tmax, &t, &b1, &b2, lanes);
            if (lane < 0) break;
            u32 prim = blocks[i].prim[lane];
            if (!accept(prim, b1, b2)) { lanes &= ~(1u << lane); continue; }
            found = true;
            hit->t = t; hit->b1 = b1; hit->b2 = b2; hit->prim = prim;
            hit->block = block_ref(&blocks[i], lane);
            if (AnyHit) return true;
            tmax = t;
            break;
        }
    }
    for (u32 i = first + n_tri, end = i + n_shape; i < end; ++i) {
        for (int lane = 0; lane < kTriBlockWidth; ++lane) {
            u32 sp = blocks[i].prim[lane];
            if (sp == kNoPrim) continue;
            float st, su, sv;
            Ray r = ray;
            float t_base = 0.f;
            // A rejected hit (cut-out) is skipped by restarting just past it.
            for (int tries = 0; tries < 8; ++tries) {
                if (!leaf.intersect(sp, r, tmax - t_base, &st, &su, &sv)) break;
                float t = t_base + st;
                if (accept(sp | kShapePrimBit, su, sv)) {
                    found = true;
                    hit->t = t; hit->b1 = su; hit->b2 = sv; hit->prim = sp | kShapePrimBit; hit->block = 0;
                    if (AnyHit) return true;
                    tmax = t;
                    break;
                }
                float step = st + (1.f + t) * 1e-5f;
                r.o = r.o + r.d * step;
                t_base += step;
            }
        }
    }
    return false;
}

template <bool AnyHit, LeafIntersector Leaf, class Filter = AcceptAll>
HG_HD HG_INLINE bool bvh_traverse(const BvhView& bvh, const Leaf& leaf, const Ray& ray, Hit* hit, const Filter& accept = Filter()) {
    if (bvh.num_nodes == 0) return false;
    // A ray with a NaN or infinite origin or direction (a frame made from an overflowed normal, e.g. on
    // a triangle with 1e20 coordinates; found by fuzzing, issue #20) hits nothing. The slab test below
    // would pass it through every lane, empty ones too: their count kEmptySlot reads as a leaf of 65535
    // blocks, far past the block array (a segfault).
    if (!is_finite(ray.o) || !is_finite(ray.d) || ray.tmax != ray.tmax) return false;
    WatertightRay wr = WatertightRay::make(ray.o, ray.d);
    const NodeRay nr = NodeRay::make(ray.o, ray.d);
    float tmax = ray.tmax;
    bool found = false;
    // The node in hand stays in registers (Embree's `cur`): after a node test
    // the nearest hit child is taken directly and only the others are pushed,
    // so the node-to-child chain does not go through the stack's memory.
    struct Entry { u32 ref, count; float t; };
    Entry stack[kBvhStackSize];
    int sp = 0;
    u32 ref = 0, count = 0;  // the root is an interior node
    for (;;) {
        if (count != 0) {  // leaf: triangle blocks, then shape blocks (bvh/wide.h)
            if (intersect_leaf<AnyHit>(leaf, bvh.blocks, ref, blocks_for(leaf_triangles(count)),
                                       blocks_for(leaf_shapes(count)), wr, ray, tmax, found, hit, accept))
                return true;
        } else {
            const BvhWideNode& n = bvh.nodes[ref];
            float d[kBvhWidth];
            u32 mask = slab_test(n, nr, tmax, d);
            if (mask != 0) {
                int i = lowest_bit(mask);
                mask &= mask - 1;
                if (mask == 0) {  // one child: the common case
                    ref = n.child[i]; count = n.count[i];
                    continue;
                }
                // Several: the nearest is next (any order for any hit), the rest
                // are pushed far-to-near so the nearest of them is popped first.
                Entry hits[kBvhWidth];
                hits[0] = Entry{n.child[i], n.count[i], d[i]};
                int nh = 1;
                for (; mask; mask &= mask - 1) {
                    i = lowest_bit(mask);
                    Entry c{n.child[i], n.count[i], d[i]};
                    int j = nh++;
                    if (!AnyHit)
                        while (j > 0 && hits[j - 1].t < c.t) { hits[j] = hits[j - 1]; --j; }
                    hits[j] = c;
                }
                for (int k = 0; k < nh - 1 && sp < kBvhStackSize; ++k) stack[sp++] = hits[k];
                ref = hits[nh - 1].ref; count = hits[nh - 1].count;
                continue;
            }
        }
        // pop the next entry not farther than the closest hit so far
        for (;;) {
            if (sp == 0) return found;
            const Entry& e = stack[--sp];
            if (e.t <= tmax) { ref = e.ref; count = e.count; break; }
        }
    }
}

// The compressed wide BVH's traversal (bvh/cwbvh_traverse.h, included below).
template <bool AnyHit, LeafIntersector Leaf, class Filter>
HG_HD bool cwbvh_traverse(const BvhView& bvh, const Leaf& leaf, const Ray& ray, Hit* hit, const Filter& accept);

// The kernels' ray queries: the compressed traversal when the view has a
// compressed tree (BvhView::cw_nodes), else the wide one.
template <LeafIntersector Leaf, class Filter = AcceptAll>
HG_HD HG_INLINE bool bvh_closest(const BvhView& bvh, const Leaf& leaf, const Ray& ray, Hit* hit, const Filter& f = Filter()) {
    hit->prim = kInvalidPrim;
    if (bvh.cw_nodes) return cwbvh_traverse<false>(bvh, leaf, ray, hit, f);
    return bvh_traverse<false>(bvh, leaf, ray, hit, f);
}
template <LeafIntersector Leaf, class Filter = AcceptAll>
HG_HD HG_INLINE bool bvh_any(const BvhView& bvh, const Leaf& leaf, const Ray& ray, const Filter& f = Filter()) {
    Hit h;
    if (bvh.cw_nodes) return cwbvh_traverse<true>(bvh, leaf, ray, &h, f);
    return bvh_traverse<true>(bvh, leaf, ray, &h, f);
}

}  // namespace hg

#include "cwbvh_traverse.h"
