// Cylinder: radius 1 around the object's z axis, 0 <= z <= 1, open ends
// (Mitsuba 3's `cylinder`; p0, p1 and radius become to_world on the host).
// uv = (phi / 2 pi, z). Area sampling is uniform (z and phi uniform).
#pragma once
#include "shape_common.h"

namespace hg {

struct CylinderShape {
    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord&, const float*) { return 1; }

    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float*, u32) {
        // Union of the two end circles' exact boxes.
        const float* m = r.to_world;
        Vec3f e = {sqrtf(m[0] * m[0] + m[1] * m[1]), sqrtf(m[4] * m[4] + m[5] * m[5]), sqrtf(m[8] * m[8] + m[9] * m[9])};
        e = e * (1.f + 1e-6f);
        Vec3f c0 = {m[3], m[7], m[11]}, c1 = c0 + Vec3f{m[2], m[6], m[10]};
        BBox b{vmin(c0, c1) - e, vmax(c0, c1) + e};
        Vec3f pad = vec3(1e-7f) * (1.f + max_component(vmax(vabs(b.lo), vabs(b.hi))));
        return {b.lo - pad, b.hi + pad};
    }

    HG_HD HG_INLINE static bool intersect(const ShapeRecord&, const float*, u32, const Ray& ray, float tmax, ShapeHit* h) {
        const Vec3f o = ray.o, d = ray.d;
        float a = d.x * d.x + d.y * d.y;
        if (!(a > 0.f)) return false;
        // Closest approach in the xy plane, as for the sphere.
        float tc = -(o.x * d.x + o.y * d.y) / a;
        float vx = o.x + d.x * tc, vy = o.y + d.y * tc;
        float l = sqrtf(vx * vx + vy * vy);
        if (l > 1.f) return false;
        float half = sqrtf((1.f - l) * (1.f + l) / a);
        float c = o.x * o.x + o.y * o.y - 1.f;
        float t0, t1;
        if (tc > 0.f) { t1 = tc + half; t0 = (c / a) / t1; }
        else { t0 = tc - half; t1 = (c / a) / t0; }
        if (t0 > t1) { float x = t0; t0 = t1; t1 = x; }
        for (int i = 0; i < 2; ++i) {
            float t = i == 0 ? t0 : t1;
            if (!(t > 0.f) || !(t < tmax)) continue;
            float z = o.z + d.z * t;
            if (z < 0.f || z > 1.f) continue;
            float x = o.x + d.x * t, y = o.y + d.y * t;
            float phi = atan2f(y, x);
            if (phi < 0.f) phi += 2.f * kPi;
            h->t = t;
            h->u = phi * (0.5f * kInvPi);
            h->v = z;
            return true;
        }
        return false;
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord&, const float*, u32, const Ray&, const ShapeHit& h) {
        LocalSurface s{};
        float phi = h.u * 2.f * kPi;
        float cp = cosf(phi), sp = sinf(phi);
        s.p = {cp, sp, h.v};
        s.n = {cp, sp, 0.f};
        s.dpdu = {-2.f * kPi * sp, 2.f * kPi * cp, 0.f};
        s.dpdv = {0.f, 0.f, 1.f};
        s.uv = {h.u, h.v};
        return s;
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 2.f * kPi; }

    // The uv intersect gives at object point p (textured emitters' sampled points).
    HG_HD HG_INLINE static Vec2f uv_at(const ShapeRecord&, const float*, Vec3f p) {
        float phi = atan2f(p.y, p.x);
        if (phi < 0.f) phi += 2.f * kPi;
        return {phi * (0.5f * kInvPi), p.z};
    }

    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f u) {
        float phi = 2.f * kPi * u.y;
        return {{cosf(phi), sinf(phi), u.x}, {cosf(phi), sinf(phi), 0.f}};
    }
};

HG_REGISTER(shape, kShapeCylinder, 3, "cylinder", CylinderShape);

}  // namespace hg
