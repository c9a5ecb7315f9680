// Dispatch over the closed set of non-triangle shape kinds (one file each;
// interface in shape_common.h), and what every kind gets for free from it:
// world-space rays, surfaces, bounds and light sampling through to_world.
#pragma once
#include "../bvh/node.h"
#include <type_traits>
#include <utility>
#include "../core/dispatch.h"
#include "hybridgi/generated/shape_list.h"  // every file with an HG_REGISTER(shape, ...) line

namespace hg {

template <u32... T> constexpr bool all_shape_kinds(std::integer_sequence<u32, T...>) {
    return (ShapeKind<typename ShapeOf<T>::type> && ...);
}
static_assert(all_shape_kinds(std::make_integer_sequence<u32, kShapeTypeCount>{}),
              "a shape kind lacks part of the interface in shapes/shape_common.h (ShapeKind)");

// Solid-angle sampling for kinds that have it (default: none, sample by area).
template <class Kind> struct SolidAngle {
    HG_HD HG_INLINE static bool sample(const ShapeRecord&, Vec3f, Vec2f, Vec3f*, Vec3f*, float*) { return false; }
    HG_HD HG_INLINE static bool pdf(const ShapeRecord&, Vec3f, float*) { return false; }
};
template <> struct SolidAngle<SphereShape> {
    HG_HD HG_INLINE static bool sample(const ShapeRecord& r, Vec3f x, Vec2f u, Vec3f* p, Vec3f* n, float* pdf) {
        return SphereShape::sample_solid_angle(r, x, u, p, n, pdf);
    }
    HG_HD HG_INLINE static bool pdf(const ShapeRecord& r, Vec3f x, float* pdf) { return SphereShape::pdf_solid_angle(r, x, pdf); }
};
template <> struct SolidAngle<RectangleShape> {
    HG_HD HG_INLINE static bool sample(const ShapeRecord& r, Vec3f x, Vec2f u, Vec3f* p, Vec3f* n, float* pdf) {
        return RectangleShape::sample_solid_angle(r, x, u, p, n, pdf);
    }
    HG_HD HG_INLINE static bool pdf(const ShapeRecord& r, Vec3f x, float* pdf) { return RectangleShape::pdf_solid_angle(r, x, pdf); }
};

// GCC does not inline a generic lambda's call operator by itself (it made the
// rectangle test a call per primitive); CUDA inlines device lambdas anyway.
#if HG_DEVICE_CODE
#define HG_LAMBDA_INLINE
#else
#define HG_LAMBDA_INLINE __attribute__((always_inline))
#endif

template <class Fn>
HG_HD HG_INLINE auto shape_dispatch(u32 type, Fn&& fn) {
    return dispatch<kShapeTypeCount>(type, [&](auto tag) HG_LAMBDA_INLINE { return fn(typename ShapeOf<decltype(tag)::value>::type{}); });
}

HG_HD HG_INLINE const float* shape_data_of(const BvhView& b, const ShapeRecord& r) { return b.shape_data + r.data_offset; }

HG_HD HG_INLINE Ray to_object_ray(const ShapeRecord& r, const Ray& ray) {
    return Ray{xform_point(r.to_object, ray.o), xform_vector(r.to_object, ray.d), ray.tmax};
}

// Kinds with a static intersect_world take the world ray themselves (the
// planar kinds: a plane reject before the rest of the transform).
template <class K, class = void> struct HasIntersectWorld : std::false_type {};
template <class K> struct HasIntersectWorld<K, std::void_t<decltype(&K::intersect_world)>> : std::true_type {};

template <class K>
HG_HD HG_INLINE bool kind_intersect(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, float tmax, ShapeHit* h) {
    if constexpr (HasIntersectWorld<K>::value) return K::intersect_world(r, data, sub, ray, tmax, h);
    else return K::intersect(r, data, sub, to_object_ray(r, ray), tmax, h);
}

// Kinds whose intersection is short (a plane or a quadratic) are inlined into
// the traversal loop; the iterative ones (patches, bricks, marching: large
// frames, local stacks) are called out of line on the CPU, where inlining
// them all made the loop spill its registers for every kind.
template <class K> struct InlineIntersect : std::false_type {};
template <> struct InlineIntersect<SphereShape> : std::true_type {};
template <> struct InlineIntersect<DiskShape> : std::true_type {};
template <> struct InlineIntersect<RectangleShape> : std::true_type {};
template <> struct InlineIntersect<CylinderShape> : std::true_type {};

#if HG_DEVICE_CODE
#define HG_SHAPE_OUTLINE HG_INLINE
#else
#define HG_SHAPE_OUTLINE __attribute__((noinline))
#endif
template <class K>
HG_HD HG_SHAPE_OUTLINE bool kind_intersect_outline(const ShapeRecord& r, const float* data, u32 sub, const Ray& ray, float tmax, ShapeHit* h) {
    return kind_intersect<K>(r, data, sub, ray, tmax, h);
}
#undef HG_SHAPE_OUTLINE

// Nearest hit of BVH shape primitive `sp` with 0 < t < tmax (world ray).
HG_HD HG_INLINE bool shape_intersect(const BvhView& b, u32 sp, const Ray& ray, float tmax, ShapeHit* h) {
    const ShapePrim& prim = b.shape_prims[sp];
    const ShapeRecord& r = b.shapes[prim.shape];
    const float* data = shape_data_of(b, r);
    return shape_dispatch(r.type, [&](auto k) HG_LAMBDA_INLINE {
        using K = decltype(k);
        if constexpr (InlineIntersect<K>::value) return kind_intersect<K>(r, data, prim.sub, ray, tmax, h);
        else return kind_intersect_outline<K>(r, data, prim.sub, ray, tmax, h);
    });
}

// The surface at a shape hit, in world space.
struct ShapeSurface {
    Vec3f p, n;  // n: unit geometric (= shading) normal, flipped if the shape says so
    Vec3f dpdu, dpdv;
    Vec2f uv;
    float eps;
    u32 material;
    i32 light;
};

HG_HD HG_INLINE ShapeSurface shape_surface(const BvhView& b, u32 sp, const Ray& ray, const ShapeHit& h) {
    const ShapePrim& prim = b.shape_prims[sp];
    const ShapeRecord& r = b.shapes[prim.shape];
    Ray o = to_object_ray(r, ray);
    const float* data = shape_data_of(b, r);
    LocalSurface ls = shape_dispatch(r.type, [&](auto k) { return decltype(k)::surface(r, data, prim.sub, o, h); });
    ShapeSurface s;
    s.p = xform_point(r.to_world, ls.p);
    s.n = normalize(xform_normal(r.to_object, ls.n));
    if (r.flags & kShapeFlipNormals) s.n = -s.n;
    s.dpdu = xform_vector(r.to_world, ls.dpdu);
    s.dpdv = xform_vector(r.to_world, ls.dpdv);
    s.uv = ls.uv;
    s.eps = ls.eps;
    s.material = r.material;
    s.light = r.light;
    return s;
}

HG_HD HG_INLINE bool shape_type_valid(u32 type) {
    return type < kShapeTypeCount &&
           shape_dispatch(type, [&](auto k) { return !std::is_same<decltype(k), NoShape>::value; });
}

// Host and device: world box of primitive `sub` of shape r.
HG_HD HG_INLINE BBox shape_bounds(const ShapeRecord& r, const float* data, u32 sub) {
    return shape_dispatch(r.type, [&](auto k) { return decltype(k)::bounds(r, data, sub); });
}
HG_HD HG_INLINE u32 shape_num_prims(const ShapeRecord& r, const float* data) {
    return shape_dispatch(r.type, [&](auto k) { return decltype(k)::num_prims(r, data); });
}
HG_HD HG_INLINE float shape_object_area(const ShapeRecord& r, const float* data) {
    return shape_dispatch(r.type, [&](auto k) { return decltype(k)::area(r, data); });
}

// A point on shape r seen from x: solid-angle sampling where the kind has
// it, else uniform by object area mapped through to_world (density exact by
// world_area_pdf). pdf is per solid angle at x; false if nothing to sample.
struct ShapeLightSample {
    Vec3f p, n;
    float pdf;
    Vec2f uv;  // with want_uv: the surface uv at p (as surface() gives it at a hit)
};

// Kinds with area sampling give the uv of a sampled object-space point, uv_at(r, data, p),
// the uv surface() gives at a hit there (textured emitters, lights/shape_area.h).
template <class K>
concept ShapeUvAt = requires(const ShapeRecord& r, const float* data, Vec3f p) {
    { K::uv_at(r, data, p) } -> std::same_as<Vec2f>;
};
template <class K> HG_HD HG_INLINE Vec2f kind_uv_at(const ShapeRecord& r, const float* data, Vec3f p) {
    if constexpr (ShapeUvAt<K>) return K::uv_at(r, data, p);
    else return {0.f, 0.f};
}
HG_HD HG_INLINE bool shape_has_uv_at(u32 type) {
    return type < kShapeTypeCount && shape_dispatch(type, [&](auto k) { return ShapeUvAt<decltype(k)>; });
}

HG_HD HG_INLINE bool shape_sample(const ShapeRecord& r, const float* data, Vec3f x, Vec2f u, ShapeLightSample* out,
                                  bool want_uv = false) {
    return shape_dispatch(r.type, [&](auto k) {
        using K = decltype(k);
        if (SolidAngle<K>::sample(r, x, u, &out->p, &out->n, &out->pdf)) {
            if (r.flags & kShapeFlipNormals) out->n = -out->n;
            if (want_uv) out->uv = kind_uv_at<K>(r, data, xform_point(r.to_object, out->p));
            return out->pdf > 0.f;
        }
        float A = K::area(r, data);
        if (!(A > 0.f)) return false;
        AreaSample as = K::sample_area(r, data, u);
        if (want_uv) out->uv = kind_uv_at<K>(r, data, as.p);
        out->p = xform_point(r.to_world, as.p);
        out->n = normalize(xform_normal(r.to_object, as.n));
        float pa = world_area_pdf(r, A, out->n);
        if (r.flags & kShapeFlipNormals) out->n = -out->n;
        Vec3f d = out->p - x;
        float d2 = dot(d, d);
        float cos_l = fabsf(dot(out->n, d)) / sqrtf(d2);
        if (!(cos_l > 0.f) || !(d2 > 0.f)) return false;
        out->pdf = pa * d2 / cos_l;
        return true;
    });
}

// True where x lies on or behind the plane of a planar kind (one that declares kPlanar: its surface in
// the object's z = 0 plane, facing +z, or -z with kShapeFlipNormals), where a one-sided emitter on it
// cannot light x: a light samples nothing there (lights/shape_area.h) instead of sampling a point whose
// emission is then zero. In object coordinates: any invertible affine map keeps the side of a plane,
// dot(n_world, x - p) = dot(n_object, x_object - p_object) up to a positive factor.
HG_HD HG_INLINE bool shape_behind_plane(const ShapeRecord& r, Vec3f x) {
    return shape_dispatch(r.type, [&](auto k) {
        using K = decltype(k);
        if constexpr (requires { K::kPlanar; }) {
            const float z = xform_point(r.to_object, x).z;
            return (r.flags & kShapeFlipNormals) ? !(z < 0.f) : !(z > 0.f);
        } else {
            return false;
        }
    });
}

// Whether the whole shape lies below the plane through x with normal n
// (dot(p - x, n) < 0 for every point p of it): then a reflection-only BSDF at
// x receives nothing from it. Kinds with a support function (the max of
// dot(m, p) over their object-space shape) answer exactly for any affine
// to_world: max dot(n, L p + c) = dot(n, c) + support(L^T n). Others say false.
// The margin keeps round-off from dropping a light that grazes the plane.
HG_HD HG_INLINE bool shape_below_plane(const ShapeRecord& r, Vec3f x, Vec3f n) {
    return shape_dispatch(r.type, [&](auto k) {
        using K = decltype(k);
        if constexpr (requires { K::support(Vec3f{}); }) {
            const float* m = r.to_world;  // row-major 3 x 4
            const Vec3f c = {m[3], m[7], m[11]};
            // L^T n: the transposed product xform_normal (shape_common.h) computes.
            const float h = dot(n, c - x), sup = K::support(xform_normal(m, n));
            return h + sup < -1e-5f * (fabsf(h) + sup);
        } else {
            return false;
        }
    });
}

// A point uniformly by object area mapped through to_world (light paths):
// pdf_area is its world area density (world_area_pdf). False for kinds
// without area sampling (they cannot emit).
HG_HD HG_INLINE bool shape_sample_area(const ShapeRecord& r, const float* data, Vec2f u, Vec3f* p, Vec3f* n,
                                       float* pdf_area, Vec2f* uv = nullptr) {
    return shape_dispatch(r.type, [&](auto k) {
        using K = decltype(k);
        float A = K::area(r, data);
        if (!(A > 0.f)) return false;
        AreaSample as = K::sample_area(r, data, u);
        if (uv) *uv = kind_uv_at<K>(r, data, as.p);
        *p = xform_point(r.to_world, as.p);
        *n = normalize(xform_normal(r.to_object, as.n));
        *pdf_area = world_area_pdf(r, A, *n);
        if (r.flags & kShapeFlipNormals) *n = -*n;
        return *pdf_area > 0.f;
    });
}
// World area density of shape_sample_area at a point of unit normal n.
HG_HD HG_INLINE float shape_pdf_area(const ShapeRecord& r, const float* data, Vec3f n) {
    return shape_dispatch(r.type, [&](auto k) {
        float A = decltype(k)::area(r, data);
        return A > 0.f ? world_area_pdf(r, A, n) : 0.f;
    });
}

// Solid-angle pdf of shape_sample choosing point p (unit normal n) from x along w.
HG_HD HG_INLINE float shape_pdf(const ShapeRecord& r, const float* data, Vec3f x, Vec3f p, Vec3f n, Vec3f w) {
    return shape_dispatch(r.type, [&](auto k) {
        using K = decltype(k);
        float pdf;
        if (SolidAngle<K>::pdf(r, x, &pdf)) return pdf;
        float A = K::area(r, data);
        if (!(A > 0.f)) return 0.f;
        float cos_l = fabsf(dot(n, w));
        Vec3f d = p - x;
        return cos_l > 0.f ? world_area_pdf(r, A, n) * dot(d, d) / cos_l : 0.f;
    });
}

}  // namespace hg
