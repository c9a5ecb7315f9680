// Interface shared by the non-triangle shape kinds (one file per kind,
// dispatched in shapes/shape.h). A kind is a struct with static members,
// all in object space, where the shape is canonical (unit sphere, unit disk...):
//   num_prims(rec, data)                 BVH primitives of this shape (usually 1)
//   bounds(rec, data, sub)               world-space box of primitive `sub`
//   intersect(rec, data, sub, ray, tmax, &hit)
//                                        nearest hit with 0 < t < tmax; ray.d is
//                                        not unit length (t is the world ray's t);
//                                        hit.u, hit.v are the surface uv
//   or intersect_world(rec, data, sub, world_ray, tmax, &hit)
//                                        the same from the world ray, for kinds
//                                        that need only part of the transform
//   surface(rec, data, sub, ray, hit)    LocalSurface: point, outward normal,
//                                        dp/du, dp/dv (object space), uv
//   area(rec, data)                      object-space area (0: cannot emit)
//   sample_area(rec, data, u)            uniform point and normal on the object
// plus, optionally, a solid-angle sampler (the sphere's cone sampling), and for kinds with area
// sampling uv_at(rec, data, p): the uv surface() gives at object point p (textured emitters, shape.h).
#pragma once
#include <concepts>
#include "../bvh/bbox.h"
#include "../core/records.h"

namespace hg {

struct ShapeHit {
    float t, u, v;
};

struct LocalSurface {
    Vec3f p, n;        // object space; n outward (before kShapeFlipNormals), any length
    Vec3f dpdu, dpdv;  // object space
    Vec2f uv;
    float eps;         // extra ray-offset distance in world units (0: the default rule)
};

struct AreaSample {
    Vec3f p, n;  // object space
};

// ShapeOf<k> for a type number that no kind file claims (core/type_registry.h): no primitives, never hit, area 0;
// the core rejects shape records whose kind yields no primitives.
struct NoShape {
    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord&, const float*) { return 0; }
    HG_HD HG_INLINE static BBox bounds(const ShapeRecord&, const float*, u32) { return BBox::empty(); }
    HG_HD HG_INLINE static bool intersect(const ShapeRecord&, const float*, u32, const Ray&, float, ShapeHit*) { return false; }
    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord&, const float*, u32, const Ray&, const ShapeHit&) { return LocalSurface{}; }
    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 0.f; }
    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f) { return AreaSample{}; }
};

// The interface above as a concept, checked for every kind in shapes/shape.h.
template <class K>
concept ShapeKind = requires(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, float tmax, ShapeHit* h,
                             const ShapeHit& hit, Vec2f u) {
    { K::num_prims(r, data) } -> std::same_as<u32>;
    { K::bounds(r, data, sub) } -> std::same_as<BBox>;
    { K::surface(r, data, sub, ray, hit) } -> std::same_as<LocalSurface>;
    { K::area(r, data) } -> std::same_as<float>;
    { K::sample_area(r, data, u) } -> std::same_as<AreaSample>;
} && (requires(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, float tmax, ShapeHit* h) {
    { K::intersect(r, data, sub, ray, tmax, h) } -> std::same_as<bool>;
} || requires(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, float tmax, ShapeHit* h) {
    { K::intersect_world(r, data, sub, ray, tmax, h) } -> std::same_as<bool>;
});

// 3x4 row-major affine maps: xform_point and xform_vector (core/math.h, shared with media/).
// Normals map by the inverse transpose: n_world = (to_object)^T n_object.
HG_HD HG_INLINE Vec3f xform_normal(const float* to_object, Vec3f n) {
    const float* m = to_object;
    return {m[0] * n.x + m[4] * n.y + m[8] * n.z, m[1] * n.x + m[5] * n.y + m[9] * n.z,
            m[2] * n.x + m[6] * n.y + m[10] * n.z};
}
// (to_world)^T v: maps a world normal back to an object normal (up to length).
HG_HD HG_INLINE Vec3f xform_transpose(const float* m, Vec3f v) {
    return {m[0] * v.x + m[4] * v.y + m[8] * v.z, m[1] * v.x + m[5] * v.y + m[9] * v.z,
            m[2] * v.x + m[6] * v.y + m[10] * v.z};
}
HG_HD HG_INLINE float det3(const float* m) {
    return m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) + m[2] * (m[4] * m[9] - m[5] * m[8]);
}

// The object-z = 0 plane crossing of a world ray, for the planar kinds (disk,
// rectangle), straight from the world ray. Each row of to_object is evaluated
// exactly as xform_point / xform_vector evaluate it, so t and (x, y) are
// bit-identical to moving the whole ray to object space first. No branches: a
// ray meets most planes of a leaf outside (0, tmax) in a pattern the branch
// predictor cannot learn, and the few multiplies cost less than a mispredict;
// the caller tests the returned flag once. dz = 0 gives t = +-inf or NaN,
// which fail the range test (tmax = inf included).
HG_HD HG_INLINE bool plane_z0_hit(const float* m, const Ray& ray, float tmax, float* t_out, float* x, float* y) {
    const Vec3f o = ray.o, d = ray.d;
    float dz = m[8] * d.x + m[9] * d.y + m[10] * d.z;
    float oz = m[8] * o.x + m[9] * o.y + m[10] * o.z + m[11];
    float ox = m[0] * o.x + m[1] * o.y + m[2] * o.z + m[3], dx = m[0] * d.x + m[1] * d.y + m[2] * d.z;
    float oy = m[4] * o.x + m[5] * o.y + m[6] * o.z + m[7], dy = m[4] * d.x + m[5] * d.y + m[6] * d.z;
    float t = -oz / dz;
    *t_out = t;
    *x = ox + dx * t;
    *y = oy + dy * t;
    return (t > 0.f) & (t < tmax);
}

// World box of an object-space box (its 8 corners mapped).
HG_HD HG_INLINE BBox xform_bounds(const float* m, const BBox& b) {
    BBox r = BBox::empty();
    for (int i = 0; i < 8; ++i)
        r.extend(xform_point(m, {(i & 1) ? b.hi.x : b.lo.x, (i & 2) ? b.hi.y : b.lo.y, (i & 4) ? b.hi.z : b.lo.z}));
    return r;
}

// Area density in world space of a point drawn uniformly (density 1/A) on the
// object: an affine map scales area elements by |det M| / |M^T n_world|
// (Nanson's formula, n_world unit), so the density is exact for any to_world.
HG_HD HG_INLINE float world_area_pdf(const ShapeRecord& r, float object_area, Vec3f n_world_unit) {
    float j = fabsf(det3(r.to_world)) / length(xform_transpose(r.to_world, n_world_unit));
    return 1.f / (object_area * j);
}

// Stable real roots of a t^2 + b t + c (Press et al., Numerical Recipes §5.6:
// no cancellation between -b and the square root). False if none.
HG_HD HG_INLINE bool solve_quadratic(float a, float b, float c, float* t0, float* t1) {
    if (a == 0.f) {
        if (b == 0.f) return false;
        *t0 = *t1 = -c / b;
        return true;
    }
    // Discriminant in double: the sphere grazes at |b^2 - 4ac| << b^2, where
    // float loses all digits (cf. pbrt-v4 §6.8.4).
    double disc = (double)b * b - 4.0 * (double)a * c;
    if (disc < 0.0) return false;
    double q = -0.5 * ((double)b + copysign(sqrt(disc), (double)b));
    float r0 = (float)(q / a), r1 = q != 0.0 ? (float)(c / q) : r0;
    *t0 = minf(r0, r1);
    *t1 = maxf(r0, r1);
    return true;
}

}  // namespace hg
