// Triangle shape: watertight ray intersection (bvh/watertight.h), area sampling.
#pragma once
#include "../bvh/watertight.h"
#include "../core/math.h"
#include "../core/sampling.h"

namespace hg {

// Uniform point on a triangle; pdf with respect to area is 1 / area.
HG_HD HG_INLINE Vec3f sample_triangle(Vec3f v0, Vec3f v1, Vec3f v2, Vec2f u, float* b1, float* b2) {
    Vec2f b = square_to_uniform_triangle(u);
    *b1 = b.x; *b2 = b.y;
    return v0 * (1.f - b.x - b.y) + v1 * b.x + v2 * b.y;
}

HG_HD HG_INLINE float triangle_area(Vec3f v0, Vec3f v1, Vec3f v2) { return 0.5f * length(cross(v1 - v0, v2 - v0)); }

}  // namespace hg
