// Axis-aligned bounding box.
#pragma once
#include <cstring>

#include "../core/math.h"

namespace hg {

struct BBox {
    Vec3f lo, hi;
    HG_HD HG_INLINE static BBox empty() { return {vec3(kInf), vec3(-kInf)}; }
    HG_HD HG_INLINE void extend(Vec3f p) { lo = vmin(lo, p); hi = vmax(hi, p); }
    HG_HD HG_INLINE void extend(const BBox& b) { lo = vmin(lo, b.lo); hi = vmax(hi, b.hi); }
    HG_HD HG_INLINE bool is_empty() const { return lo.x > hi.x; }
    HG_HD HG_INLINE Vec3f center() const { return (lo + hi) * 0.5f; }
    // Half area of the box scaled by s = area_scale() of the scene's box (the
    // builders' cost measure). Unscaled, in float, e.x * e.y overflows once extents pass ~1.8e19 (and underflows
    // below ~1e-19): every cost became inf or nan and the builders made one
    // leaf. Scaling by a power of two is exact, so where the plain products
    // are finite (and the scaled ones not denormal), every cost is theirs
    // times s^2 and every comparison and ratio to the root's area comes out
    // the same: the same trees, bit for bit.
    HG_HD HG_INLINE float half_area(float s) const {
        if (is_empty()) return 0.f;
        Vec3f e = hi * s - lo * s;  // not (hi - lo) * s: hi - lo itself may overflow
        return e.x * e.y + e.y * e.z + e.z * e.x;
    }
    // The power of two that brings the largest |coordinate| into [0.5, 1)
    // (clamped to a normal float; 1 for an empty, zero or non-finite box).
    HG_HD HG_INLINE float area_scale() const {
        if (is_empty()) return 1.f;
        const Vec3f a = vmax(vmax(lo, -lo), vmax(hi, -hi));  // |lo|, |hi| per axis
        const float m = maxf(a.x, maxf(a.y, a.z));
        u32 u;
        memcpy(&u, &m, 4);
        const int E = (int)((u >> 23) & 0xffu);  // biased exponent: m in [2^(E-127), 2^(E-126))
        if (!(m > 0.f) || E == 0xff) return 1.f;
        int se = 253 - E;  // biased exponent of 2^-(E-126)
        se = se < 1 ? 1 : (se > 253 ? 253 : se);
        const u32 su = (u32)se << 23;
        float s;
        memcpy(&s, &su, 4);
        return s;
    }
    HG_HD HG_INLINE bool contains(const BBox& b) const {
        return b.lo.x >= lo.x && b.lo.y >= lo.y && b.lo.z >= lo.z && b.hi.x <= hi.x && b.hi.y <= hi.y && b.hi.z <= hi.z;
    }
};

}  // namespace hg
