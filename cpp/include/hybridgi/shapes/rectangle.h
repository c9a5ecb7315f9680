// Rectangle: [-1, 1]^2 in the object's z = 0 plane, normal +z (Mitsuba 3's
// `rectangle`); uv = ((x + 1) / 2, (y + 1) / 2). Area sampling is uniform; as a
// light it is sampled uniformly in the solid angle it subtends (below).
#pragma once
#include "shape_common.h"

namespace hg {

struct RectangleShape {
    static constexpr bool kPlanar = true;  // in the object's z = 0 plane, facing +z (shape.h: shape_behind_plane)
    // max of dot(m, p) over the object-space square [-1, 1]^2 x {0} (shape.h: shape_below_plane)
    HG_HD HG_INLINE static float support(Vec3f m) { return fabsf(m.x) + fabsf(m.y); }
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
    // height z0 < 0, the constants of the inverse (b0, b1, and k as its cosine and sine) and the
    // solid angle S.
    static constexpr float kMinSolidAngle = 0.1f;
    struct SphericalRect {
        Vec3f o, ex, ey, ez;
        float x0, x1, y0, y1, z0, b0, b1, cos_k, sin_k, S;
    };
    // False where area sampling is used instead (shape.h; sample and pdf alike: the test depends only
    // on r and x): to_world shears the rectangle into a parallelogram; it subtends less than about
    // kMinSolidAngle (area * cos / distance^2 at its centre), where cos / distance^2 hardly varies over
    // it, so area sampling is as good and this one's trigonometry and square roots cost more than they
    // save (measured: docs/lights.md); or S is outside [3e-4, 6.22] sr (pbrt-v4's bounds).
    //
    // The paper's interior angles g0..g3 (at the corners v10, v11, v01, v00) come from the normals of
    // the planes through x and the edges, n0 = (0, z0, -y0), n1 = (-z0, 0, x1), n2 = (0, -z0, y1),
    // n3 = (z0, 0, -x0) (unnormalised): cos g = -n_i.n_j and sin g = |n_i x n_j| share the positive
    // factor |n_i| |n_j|, so cos g0 + i sin g0 is proportional to x1 y0 + i h |v10| (h = -z0), and so on.
    // Multiplying the four as complex numbers adds the angles, so S = g0 + g1 + g2 + g3 - 2 pi is the
    // argument of the product, one atan2 instead of four acos, and small S keeps its relative precision
    // where the sum of the four angles near 2 pi would lose it to cancellation. k = 2 pi - g2 - g3 enters the
    // inverse only through its cosine and sine, the normalised product of the last two factors.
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
        // The complex factors in coordinates scaled by the largest extent, so that their product (of
        // degree 8) neither overflows nor underflows.
        const float sc = 1.f / maxf(maxf(maxf(fabsf(q->x0), fabsf(q->x1)), maxf(fabsf(q->y0), fabsf(q->y1))), -q->z0);
        const float X0 = q->x0 * sc, X1 = q->x1 * sc, Y0 = q->y0 * sc, Y1 = q->y1 * sc, H = -q->z0 * sc, H2 = H * H;
        const float X02 = X0 * X0, X12 = X1 * X1, Y02 = Y0 * Y0, Y12 = Y1 * Y1;
        const float c0 = X1 * Y0, s0 = H * sqrtf(X12 + Y02 + H2);   // g0, at v10
        const float c1 = -X1 * Y1, s1 = H * sqrtf(X12 + Y12 + H2);  // g1, at v11
        const float c2 = X0 * Y1, s2 = H * sqrtf(X02 + Y12 + H2);   // g2, at v01
        const float c3 = -X0 * Y0, s3 = H * sqrtf(X02 + Y02 + H2);  // g3, at v00
        const float ca = c0 * c1 - s0 * s1, sa = c0 * s1 + s0 * c1;  // g0 + g1
        const float cb = c2 * c3 - s2 * s3, sb = c2 * s3 + s2 * c3;  // g2 + g3
        float S = atan2f(ca * sb + sa * cb, ca * cb - sa * sb);      // g0 + g1 + g2 + g3 - 2 pi, mod 2 pi
        if (S < 0.f) S += 2.f * kPi;
        q->S = S;
        const float ib = 1.f / sqrtf(cb * cb + sb * sb);
        q->cos_k = cb * ib;   // cos(2 pi - (g2 + g3))
        q->sin_k = -sb * ib;  // sin(2 pi - (g2 + g3))
        q->b0 = -Y0 / sqrtf(Y02 + H2);  // n0.z, normalised
        q->b1 = Y1 / sqrtf(Y12 + H2);   // n2.z
        return q->S >= 3e-4f && q->S <= 6.22f;
    }

    // The point of the spherical rectangle at u, uniform in solid angle (the paper's inverse, eqs. 8-9).
    HG_HD HG_INLINE static Vec3f spherical_rect_point(const SphericalRect& q, Vec2f u) {
        // au = u.x * S + k, the angle at the first vertex of the part swept so far
        const float a = u.x * q.S, su = sinf(a), cu_s = cosf(a);
        const float cos_au = cu_s * q.cos_k - su * q.sin_k, sin_au = su * q.cos_k + cu_s * q.sin_k;
        const float fu = (cos_au * q.b0 - q.b1) / sin_au;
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
