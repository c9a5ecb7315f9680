// Rectangle: [-1, 1]^2 in the object's z = 0 plane, normal +z (Mitsuba 3's
// `rectangle`); uv = ((x + 1) / 2, (y + 1) / 2). Area sampling is uniform.
#pragma once
#include "shape_common.h"

namespace hg {

struct RectangleShape {
    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord&, const float*) { return 1; }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float*, u32) {
        BBox b = xform_bounds(r.to_world, {{-1.f, -1.f, 0.f}, {1.f, 1.f, 0.f}});
        Vec3f pad = vec3(1e-7f) * (1.f + max_component(vmax(vabs(b.lo), vabs(b.hi))));
        return {b.lo - pad, b.hi + pad};
    }

    // From the world ray (shape.h picks intersect_world over intersect),
    // branch-free up to the one hit/miss test (plane_z0_hit).
    HG_HD HG_INLINE static bool intersect_world(const ShapeRecord& r, const float*, u32, const Ray& ray, float tmax, ShapeHit* h) {
        float t, x, y;
        bool in = plane_z0_hit(r.to_object, ray, tmax, &t, &x, &y);
        if (!(in & (fabsf(x) <= 1.f) & (fabsf(y) <= 1.f))) return false;
        h->t = t;
        h->u = 0.5f * (x + 1.f);
        h->v = 0.5f * (y + 1.f);
        return true;
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord&, const float*, u32, const Ray&, const ShapeHit& h) {
        LocalSurface s{};
        s.p = {2.f * h.u - 1.f, 2.f * h.v - 1.f, 0.f};
        s.n = {0.f, 0.f, 1.f};
        s.dpdu = {2.f, 0.f, 0.f};
        s.dpdv = {0.f, 2.f, 0.f};
        s.uv = {h.u, h.v};
        return s;
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 4.f; }

    // The uv intersect gives at object point p (textured emitters' sampled points).
    HG_HD HG_INLINE static Vec2f uv_at(const ShapeRecord&, const float*, Vec3f p) {
        return {0.5f * (p.x + 1.f), 0.5f * (p.y + 1.f)};
    }

    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f u) {
        return {{2.f * u.x - 1.f, 2.f * u.y - 1.f, 0.f}, {0.f, 0.f, 1.f}};
    }
};

HG_REGISTER(shape, kShapeRectangle, 2, "rectangle", RectangleShape);

}  // namespace hg
