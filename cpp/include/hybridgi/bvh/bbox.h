// Axis-aligned bounding box.
#pragma once
#include "../core/math.h"

namespace hg {

struct BBox {
    Vec3f lo, hi;
    HG_HD HG_INLINE static BBox empty() { return {vec3(kInf), vec3(-kInf)}; }
    HG_HD HG_INLINE void extend(Vec3f p) { lo = vmin(lo, p); hi = vmax(hi, p); }
    HG_HD HG_INLINE void extend(const BBox& b) { lo = vmin(lo, b.lo); hi = vmax(hi, b.hi); }
    HG_HD HG_INLINE bool is_empty() const { return lo.x > hi.x; }
    HG_HD HG_INLINE Vec3f center() const { return (lo + hi) * 0.5f; }
    HG_HD HG_INLINE float half_area() const {
        if (is_empty()) return 0.f;
        Vec3f e = hi - lo;
        return e.x * e.y + e.y * e.z + e.z * e.x;
    }
    HG_HD HG_INLINE bool contains(const BBox& b) const {
        return b.lo.x >= lo.x && b.lo.y >= lo.y && b.lo.z >= lo.z && b.hi.x <= hi.x && b.hi.y <= hi.y && b.hi.z <= hi.z;
    }
};

}  // namespace hg
