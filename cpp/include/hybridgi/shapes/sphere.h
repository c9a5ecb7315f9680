// Sphere: the unit sphere at the object origin (ellipsoids through to_world).
// uv as Mitsuba 3: u = phi / 2 pi, v = theta / pi with theta from +z.
// Light sampling: the cone of directions it subtends when to_world is a
// similarity and the reference point is outside (pbrt-v4 §6.2.4, uniform in
// the cone, pdf 1 / (2 pi (1 - cos theta_max))); otherwise uniform by area.
#pragma once
#include "shape_common.h"

namespace hg {

struct SphereShape {
    // max of dot(m, p) over the object-space unit sphere (shape.h: shape_below_plane)
    HG_HD HG_INLINE static float support(Vec3f m) { return length(m); }
    HG_HD HG_INLINE static u32 num_prims(const ShapeRecord&, const float*) { return 1; }

    // Exact box of an affine image of the unit sphere: half-extent along world
    // axis i is the length of row i of the 3x3 part.
    HG_HD HG_INLINE static BBox bounds(const ShapeRecord& r, const float*, u32) {
        const float* m = r.to_world;
        Vec3f c = {m[3], m[7], m[11]};
        Vec3f e = {length({m[0], m[1], m[2]}), length({m[4], m[5], m[6]}), length({m[8], m[9], m[10]})};
        e = e * (1.f + 1e-6f);
        return {c - e, c + e};
    }

    HG_HD HG_INLINE static bool intersect(const ShapeRecord&, const float*, u32, const Ray& ray, float tmax, ShapeHit* h) {
        const Vec3f o = ray.o, d = ray.d;
        float a = dot(d, d);
        if (!(a > 0.f)) return false;
        // Closest approach first (pbrt-v4 §6.8.4): the chord from the distance
        // of the line to the centre, not from b^2 - 4ac, keeps grazing rays exact.
        float tc = -dot(o, d) / a;
        Vec3f v = o + d * tc;
        float l = length(v);
        if (l > 1.f) return false;
        float h2 = (1.f - l) * (1.f + l) / a;
        float half = sqrtf(h2);
        float c = dot(o, o) - 1.f;
        float t0, t1;
        if (tc > 0.f) { t1 = tc + half; t0 = (c / a) / t1; }  // product of roots = c / a
        else { t0 = tc - half; t1 = (c / a) / t0; }
        if (t0 > t1) { float x = t0; t0 = t1; t1 = x; }
        float t = t0 > 0.f ? t0 : t1;
        if (!(t > 0.f) || !(t < tmax)) return false;
        Vec3f p = normalize(o + d * t);
        float phi = atan2f(p.y, p.x);
        if (phi < 0.f) phi += 2.f * kPi;
        h->t = t;
        h->u = phi * (0.5f * kInvPi);
        h->v = acosf(clamp(p.z, -1.f, 1.f)) * kInvPi;
        return true;
    }

    HG_HD HG_INLINE static LocalSurface surface(const ShapeRecord&, const float*, u32, const Ray& ray, const ShapeHit& h) {
        LocalSurface s{};
        s.p = normalize(ray.o + ray.d * h.t);  // re-projected onto the sphere: no drift
        s.n = s.p;
        float phi = h.u * 2.f * kPi, theta = h.v * kPi;
        float sin_t = sinf(theta);
        s.dpdu = {-2.f * kPi * s.p.y, 2.f * kPi * s.p.x, 0.f};
        s.dpdv = Vec3f{s.p.z * cosf(phi), s.p.z * sinf(phi), -sin_t} * kPi;
        s.uv = {h.u, h.v};
        return s;
    }

    HG_HD HG_INLINE static float area(const ShapeRecord&, const float*) { return 4.f * kPi; }

    // The uv intersect() gives at object point p (textured emitters' sampled points).
    HG_HD HG_INLINE static Vec2f uv_at(const ShapeRecord&, const float*, Vec3f p) {
        p = normalize(p);
        float phi = atan2f(p.y, p.x);
        if (phi < 0.f) phi += 2.f * kPi;
        return {phi * (0.5f * kInvPi), acosf(clamp(p.z, -1.f, 1.f)) * kInvPi};
    }

    HG_HD HG_INLINE static AreaSample sample_area(const ShapeRecord&, const float*, Vec2f u) {
        Vec3f w = sample_uniform_sphere_dir(u);
        return {w, w};
    }

    HG_HD HG_INLINE static Vec3f sample_uniform_sphere_dir(Vec2f u) {
        float z = 1.f - 2.f * u.x;
        float r = sqrtf(maxf(0.f, (1.f - z) * (1.f + z)));
        float phi = 2.f * kPi * u.y;
        return {r * cosf(phi), r * sinf(phi), z};
    }

    // World centre and radius when to_world is a similarity; false otherwise
    // or when x is not safely outside (then area sampling is used).
    HG_HD HG_INLINE static bool cone(const ShapeRecord& r, Vec3f x, Vec3f* c, float* R, float* sin2_max, float* dc) {
        if (!(r.flags & kShapeSimilarity)) return false;
        const float* m = r.to_world;
        *c = {m[3], m[7], m[11]};
        *R = length({m[0], m[4], m[8]});
        Vec3f d = x - *c;
        float d2 = dot(d, d);
        if (!(d2 > sqr(*R) * 1.0001f)) return false;
        *dc = sqrtf(d2);
        *sin2_max = sqr(*R) / d2;
        return true;
    }

    HG_HD HG_INLINE static float cone_pdf(float sin2_max) {
        float cos_max = sqrtf(maxf(0.f, 1.f - sin2_max));
        float one_minus = sin2_max / (1.f + cos_max);  // 1 - cos theta_max without cancellation
        return 1.f / (2.f * kPi * one_minus);
    }

    // Solid-angle sample from x (world): point p, outward normal n, pdf.
    // The direction comes straight from (theta, phi) and the point from the ray
    // distance t = (d^2 - R^2) / (d cos + sqrt(R^2 - d^2 sin^2)) (the near root,
    // without cancellation), not from the angle at the centre: for x close to
    // the sphere that angle is tiny and its cosine rounds away (pbrt-v4's
    // law-of-cosines form loses the sample's position there).
    HG_HD HG_INLINE static bool sample_solid_angle(const ShapeRecord& r, Vec3f x, Vec2f u, Vec3f* p, Vec3f* n, float* pdf) {
        Vec3f c; float R, sin2_max, dc;
        if (!cone(r, x, &c, &R, &sin2_max, &dc)) return false;
        float cos_max = sqrtf(maxf(0.f, 1.f - sin2_max));
        float one_minus_max = sin2_max / (1.f + cos_max);
        float one_minus = u.x * one_minus_max;  // 1 - cos theta, uniform in the cone
        float cos_t = 1.f - one_minus;
        float sin2_t = one_minus * (2.f - one_minus);
        float sin_t = sqrtf(sin2_t);
        float phi = 2.f * kPi * u.y;
        Frame f = Frame::from_normal((c - x) / dc);
        Vec3f w = f.to_world({sin_t * cosf(phi), sin_t * sinf(phi), cos_t});
        float gap = (dc - R) * (dc + R);                           // d^2 - R^2 > 0 outside
        float disc = maxf(0.f, (R - dc * sin_t) * (R + dc * sin_t)); // R^2 - d^2 sin^2
        float t = gap / (dc * cos_t + sqrtf(disc));
        *p = x + w * t;
        *n = normalize(*p - c);
        *pdf = 1.f / (2.f * kPi * one_minus_max);
        return true;
    }

    HG_HD HG_INLINE static bool pdf_solid_angle(const ShapeRecord& r, Vec3f x, float* pdf) {
        Vec3f c; float R, sin2_max, dc;
        if (!cone(r, x, &c, &R, &sin2_max, &dc)) return false;
        *pdf = cone_pdf(sin2_max);
        return true;
    }
};

HG_REGISTER(shape, kShapeSphere, 0, "sphere", SphereShape);

}  // namespace hg
