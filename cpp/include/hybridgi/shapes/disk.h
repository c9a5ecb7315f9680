// Disk: the unit disk in the object's z = 0 plane, normal +z. uv as Mitsuba 3:
// u = radius, v = phi / 2 pi. Area sampling by the concentric map (Shirley &
// Chiu 1997).
#pragma once
#include "../core/sampling.h"
#include "shape_common.h"

namespace hg {

struct DiskShape {
    static constexpr bool kPlanar = true;  // in the object's z = 0 plane, facing +z (shape.h: shape_behind_plane)
    // max of dot(m, p) over the object-space unit disk in z = 0 (shape.h: shape_below_plane)
    HG_HD HG_INLINE static float support(Vec3f m) { return sqrtf(m.x * m.x + m.y * m.y); }
    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord&, const float*) { return 1; }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float*, u32) {
        // Exact for any affine image of the disk: half-extent |(m_i0, m_i1)|.
        const float* m = r.to_world;
        Vec3f c = {m[3], m[7], m[11]};
        Vec3f e = {sqrtf(m[0] * m[0] + m[1] * m[1]), sqrtf(m[4] * m[4] + m[5] * m[5]), sqrtf(m[8] * m[8] + m[9] * m[9])};
        e = e * (1.f + 1e-6f) + vec3(1e-7f) * (1.f + max_component(vabs(c)));
        return {c - e, c + e};
    }

    // From the world ray (shape.h picks intersect_world over intersect),
    // branch-free up to the one hit/miss test (plane_z0_hit).
    HG_HD HG_INLINE static bool intersect_world(const ShapeRecord& r, const float*, u32, const Ray& ray, float tmax, ShapeHit* h) {
        float t, x, y;
        bool in = plane_z0_hit(r.to_object, ray, tmax, &t, &x, &y);
        float r2 = x * x + y * y;
        if (!(in & (r2 <= 1.f))) return false;
        float phi = atan2f(y, x);
        if (phi < 0.f) phi += 2.f * kPi;
        h->t = t;
        h->u = sqrtf(r2);
        h->v = phi * (0.5f * kInvPi);
        return true;
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord&, const float*, u32, const Ray& ray, const ShapeHit& h) {
        LocalSurface s{};
        s.p = ray.o + ray.d * h.t;
        s.p.z = 0.f;
        s.n = {0.f, 0.f, 1.f};
        float phi = h.v * 2.f * kPi;
        s.dpdu = {cosf(phi), sinf(phi), 0.f};
        s.dpdv = Vec3f{-s.p.y, s.p.x, 0.f} * (2.f * kPi);
        if (h.u == 0.f) s.dpdv = {0.f, 2.f * kPi * 1e-6f, 0.f};  // centre: keep a usable tangent
        s.uv = {h.u, h.v};
        return s;
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return kPi; }

    // The uv intersect_world() gives at object point p (textured emitters' sampled points).
    HG_HD HG_INLINE static Vec2f uv_at(const ShapeRecord&, const float*, Vec3f p) {
        float phi = atan2f(p.y, p.x);
        if (phi < 0.f) phi += 2.f * kPi;
        return {sqrtf(p.x * p.x + p.y * p.y), phi * (0.5f * kInvPi)};
    }

    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f u) {
        Vec2f d = square_to_uniform_disk_concentric(u);
        return {{d.x, d.y, 0.f}, {0.f, 0.f, 1.f}};
    }
};

HG_REGISTER(shape, kShapeDisk, 1, "disk", DiskShape);

}  // namespace hg
