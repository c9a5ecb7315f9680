// The scene's ray queries: the BVH's traversals (bvh/traverse.h) with the
// shape kinds (shape.h) as the leaves' non-triangle primitives.
#pragma once
#include "../bvh/packet.h"
#include "../bvh/traverse.h"
#include "shape.h"

namespace hg {

// The shape primitives of a BVH view's leaves (BvhView::shapes, shape_prims).
struct ShapeLeaves {
    const BvhView* bvh;
    HG_HD HG_INLINE bool intersect(u32 sp, const Ray& ray, float tmax, float* t, float* u, float* v) const {
        ShapeHit h;
        if (!shape_intersect(*bvh, sp, ray, tmax, &h)) return false;
        *t = h.t; *u = h.u; *v = h.v;
        return true;
    }
};
static_assert(LeafIntersector<ShapeLeaves>);

template <class Filter = AcceptAll>
HG_HD HG_INLINE bool intersect_closest(const BvhView& bvh, const Ray& ray, Hit* hit, const Filter& f = Filter()) {
    return bvh_closest(bvh, ShapeLeaves{&bvh}, ray, hit, f);
}
template <class Filter = AcceptAll>
HG_HD HG_INLINE bool intersect_any(const BvhView& bvh, const Ray& ray, const Filter& f = Filter()) {
    return bvh_any(bvh, ShapeLeaves{&bvh}, ray, f);
}
// A packet of coherent rays (bvh/packet.h); filter_of(k) is ray k's filter. Returns the lanes that hit.
template <class FilterOf>
HG_HD HG_INLINE u32 intersect_closest_packet(const BvhView& bvh, const RayPacket& p, Hit* hits, const FilterOf& filter_of) {
    return bvh_closest_packet(bvh, ShapeLeaves{&bvh}, p, hits, filter_of);
}
template <class FilterOf>
HG_HD HG_INLINE u32 intersect_any_packet(const BvhView& bvh, const RayPacket& p, const FilterOf& filter_of) {
    return bvh_any_packet(bvh, ShapeLeaves{&bvh}, p, filter_of);
}

}  // namespace hg
