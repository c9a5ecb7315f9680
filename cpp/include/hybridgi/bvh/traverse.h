// Stack-based BVH2 traversal, closest hit and any hit (shadow rays).
// Children are visited near-first by their slab entry distance so the closest
// hit shrinks tmax early (Kay & Kajiya 1986 slabs; ordered traversal as in
// Aila & Laine 2009). Allocation-free: a fixed stack in registers/local memory.
#pragma once
#include "node.h"
#include "../shapes/triangle.h"

namespace hg {

struct Hit {
    float t;
    float b1, b2;
    u32 prim;  // original triangle index; kInvalidPrim if no hit
};
constexpr u32 kInvalidPrim = 0xffffffffu;
constexpr int kBvhStackSize = 64;

// Robust slab test (Ize 2013, "Robust BVH Ray Traversal", JCGT 2(2)): (lo - o)
// times 1/d has a relative error of at most 2 ulp, so widening the far
// distance by 1 + 2 gamma(3) never loses a ray that grazes a box boundary
// (a fused lo * inv_d - o * inv_d would not have that bound).
HG_HD HG_INLINE float slab_entry(const BvhNode& n, Vec3f o, Vec3f inv_d, float tmax) {
    float tx0 = (n.lo[0] - o.x) * inv_d.x, tx1 = (n.hi[0] - o.x) * inv_d.x;
    float ty0 = (n.lo[1] - o.y) * inv_d.y, ty1 = (n.hi[1] - o.y) * inv_d.y;
    float tz0 = (n.lo[2] - o.z) * inv_d.z, tz1 = (n.hi[2] - o.z) * inv_d.z;
    float tmin_ = maxf(maxf(minf(tx0, tx1), minf(ty0, ty1)), maxf(minf(tz0, tz1), 0.f));
    float tmax_ = minf(minf(maxf(tx0, tx1), maxf(ty0, ty1)), minf(maxf(tz0, tz1), tmax));
    return tmin_ <= tmax_ * 1.0000004f ? tmin_ : kInf;
}

template <bool AnyHit>
HG_HD HG_INLINE bool bvh_traverse(const BvhView& bvh, const Ray& ray, Hit* hit) {
    if (bvh.num_nodes == 0) return false;
    WatertightRay wr = WatertightRay::make(ray.d);
    // Zero components get a tiny stand-in so slab products never form 0 * inf = NaN.
    auto safe_inv = [](float d) HG_HD { return 1.f / (fabsf(d) > 1e-20f ? d : copysignf(1e-20f, d)); };
    Vec3f inv_d = {safe_inv(ray.d.x), safe_inv(ray.d.y), safe_inv(ray.d.z)};
    float tmax = ray.tmax;
    bool found = false;
    u32 stack[kBvhStackSize];
    int sp = 0;
    u32 node = 0;
    if (slab_entry(bvh.nodes[0], ray.o, inv_d, tmax) == kInf) return false;
    while (true) {
        const BvhNode& n = bvh.nodes[node];
        if (n.is_leaf()) {
            for (u32 i = n.first, e = n.first + n.count; i < e; ++i) {
                const BvhTri& tri = bvh.tris[i];
                float t, b1, b2;
                if (intersect_triangle(wr, ray.o, tri.v0, tri.v1, tri.v2, tmax, &t, &b1, &b2)) {
                    found = true;
                    if (AnyHit) { hit->prim = tri.prim; hit->t = t; return true; }
                    tmax = t;
                    hit->t = t; hit->b1 = b1; hit->b2 = b2; hit->prim = tri.prim;
                }
            }
        } else {
            u32 l = n.first, r = n.first + 1;
            float dl = slab_entry(bvh.nodes[l], ray.o, inv_d, tmax);
            float dr = slab_entry(bvh.nodes[r], ray.o, inv_d, tmax);
            if (dl != kInf || dr != kInf) {
                if (dl == kInf) { node = r; continue; }
                if (dr == kInf) { node = l; continue; }
                if (dr < dl) { u32 t = l; l = r; r = t; }
                if (sp < kBvhStackSize) stack[sp++] = r;
                node = l;
                continue;
            }
        }
        // Pop, skipping nodes whose entry is now beyond the closest hit.
        bool popped = false;
        while (sp > 0) {
            u32 c = stack[--sp];
            if (AnyHit || slab_entry(bvh.nodes[c], ray.o, inv_d, tmax) != kInf) { node = c; popped = true; break; }
        }
        if (!popped) break;
    }
    return found;
}

HG_HD HG_INLINE bool intersect_closest(const BvhView& bvh, const Ray& ray, Hit* hit) {
    hit->prim = kInvalidPrim;
    return bvh_traverse<false>(bvh, ray, hit);
}
HG_HD HG_INLINE bool intersect_any(const BvhView& bvh, const Ray& ray) {
    Hit h;
    return bvh_traverse<true>(bvh, ray, &h);
}

}  // namespace hg
