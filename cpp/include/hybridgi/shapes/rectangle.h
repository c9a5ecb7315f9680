// Rectangle: [-1, 1]^2 in the object's z = 0 plane, normal +z (Mitsuba 3's
// `rectangle`); uv = ((x + 1) / 2, (y + 1) / 2). Area sampling is uniform; as a
// light it is sampled uniformly in the solid angle it subtends (below).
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

    // The spherical rectangle the world rectangle subtends at x (Urena, Fajardo & King 2013, "An
    // Area-Preserving Parametrization for Spherical Rectangles", EGSR; section 3): a frame at x with z
    // along the rectangle's normal (pointing away from it), the rectangle's extents x0..x1, y0..y1 at
    // height z0 < 0, and the constants of the inverse (b0, b1, k) and the solid angle S.
    static constexpr float kMinSolidAngle = 0.1f;
    struct SphericalRect {
        Vec3f o, ex, ey, ez;
        float x0, x1, y0, y1, z0, b0, b1, k, S;
    };
    // False where area sampling is used instead (shape.h; sample and pdf alike: the test depends only
    // on r and x): to_world shears the rectangle into a parallelogram; it subtends less than about
    // kMinSolidAngle (area * cos / distance^2 at its centre), where cos / distance^2 hardly varies over
    // it, so area sampling is as good and this one's acos and sqrt calls cost more than they save
    // (measured: docs/lights.md); or S is outside [3e-4, 6.22] sr (S = g0 + g1 - k cancels in float
    // below, pbrt-v4's bounds).
    HG_HD HG_INLINE static bool spherical_rect(const ShapeRecord& r, Vec3f x, SphericalRect* q) {
        const Vec3f c = xform_point(r.to_world, {-1.f, -1.f, 0.f});
        const Vec3f e0 = xform_vector(r.to_world, {2.f, 0.f, 0.f}), e1 = xform_vector(r.to_world, {0.f, 2.f, 0.f});
        const float l0 = length(e0), l1 = length(e1);
        if (!(l0 > 0.f && l1 > 0.f) || fabsf(dot(e0, e1)) > 1e-5f * l0 * l1) return false;
        q->o = x;
        q->ex = e0 * (1.f / l0);
        q->ey = e1 * (1.f / l1);
        q->ez = cross(q->ex, q->ey);
        const Vec3f d = c - x;
        q->z0 = dot(d, q->ez);
        if (q->z0 > 0.f) { q->ez = -q->ez; q->z0 = -q->z0; }
        if (!(q->z0 < 0.f)) return false;  // x in the rectangle's plane (or NaN)
        {
            const Vec3f m = d + (e0 + e1) * 0.5f;  // to the centre
            const float m2 = dot(m, m);
            if (l0 * l1 * -q->z0 < kMinSolidAngle * m2 * sqrtf(m2)) return false;
        }
        q->x0 = dot(d, q->ex); q->x1 = q->x0 + l0;
        q->y0 = dot(d, q->ey); q->y1 = q->y0 + l1;
        // normals of the four planes through x and an edge, inward
        const Vec3f v00{q->x0, q->y0, q->z0}, v01{q->x0, q->y1, q->z0}, v10{q->x1, q->y0, q->z0}, v11{q->x1, q->y1, q->z0};
        const Vec3f n0 = normalize(cross(v00, v10)), n1 = normalize(cross(v10, v11));
        const Vec3f n2 = normalize(cross(v11, v01)), n3 = normalize(cross(v01, v00));
        auto ang = [](Vec3f a, Vec3f b) { return acosf(clamp(-dot(a, b), -1.f, 1.f)); };  // interior angles
        const float g0 = ang(n0, n1), g1 = ang(n1, n2), g2 = ang(n2, n3), g3 = ang(n3, n0);
        q->b0 = n0.z;
        q->b1 = n2.z;
        q->k = 2.f * kPi - g2 - g3;
        q->S = g0 + g1 - q->k;
        return q->S >= 3e-4f && q->S <= 6.22f;
    }

    // The point of the spherical rectangle at u, uniform in solid angle (the paper's inverse, eqs. 8-9).
    HG_HD HG_INLINE static Vec3f spherical_rect_point(const SphericalRect& q, Vec2f u) {
        const float au = u.x * q.S + q.k;  // the area swept so far -> the angle at the first vertex
        const float fu = (cosf(au) * q.b0 - q.b1) / sinf(au);
        float cu = (fu > 0.f ? 1.f : -1.f) / sqrtf(fu * fu + q.b0 * q.b0);
        cu = clamp(cu, -1.f, 1.f);
        const float xu = clamp(-(cu * q.z0) / maxf(sqrtf(1.f - cu * cu), 1e-30f), q.x0, q.x1);
        const float dd = sqrtf(xu * xu + q.z0 * q.z0);
        const float h0 = q.y0 / sqrtf(dd * dd + q.y0 * q.y0), h1 = q.y1 / sqrtf(dd * dd + q.y1 * q.y1);
        const float hv = h0 + u.y * (h1 - h0), hv2 = hv * hv;
        const float yv = hv2 < 1.f - 1e-6f ? clamp(hv * dd / sqrtf(1.f - hv2), q.y0, q.y1) : q.y1;
        return q.o + q.ex * xu + q.ey * yv + q.ez * q.z0;
    }

    HG_HD HG_INLINE static bool sample_solid_angle(const ShapeRecord& r, Vec3f x, Vec2f u, Vec3f* p, Vec3f* n, float* pdf) {
        SphericalRect q;
        if (!spherical_rect(r, x, &q)) return false;
        *p = spherical_rect_point(q, u);
        *n = normalize(xform_normal(r.to_object, {0.f, 0.f, 1.f}));
        *pdf = 1.f / q.S;
        return true;
    }

    HG_HD HG_INLINE static bool pdf_solid_angle(const ShapeRecord& r, Vec3f x, float* pdf) {
        SphericalRect q;
        if (!spherical_rect(r, x, &q)) return false;
        *pdf = 1.f / q.S;
        return true;
    }
};

HG_REGISTER(shape, kShapeRectangle, 2, "rectangle", RectangleShape);

}  // namespace hg
