// Microfacet distributions, anisotropic (alpha_x along the frame's s axis,
// alpha_y along t), with the separable Smith shadowing-masking that Mitsuba 3's
// microfacet BSDFs use, and exact sampling of the distribution of visible normals
// D_wo(m) = G1(wo, m) max(0, wo.m) D(m) / wo.z (Heitz & d'Eon 2014, "Importance
// Sampling Microfacet-Based BSDFs using the Distribution of Visible Normals"):
//   GGX / Trowbridge-Reitz (Walter et al. 2007; Heitz 2014, eq. 72 for Lambda),
//     sampled by Heitz 2018, "Sampling the GGX Distribution of Visible Normals";
//   Beckmann (Walter et al. 2007, eqs. 25-27, with the exact Smith Lambda, not
//     the rational fit of eq. 27), sampled by inverting the visible-slope CDF
//     (Heitz & d'Eon 2014, §4: the slope along wo by safeguarded Newton steps,
//     the other slope is an independent Gaussian).
// pdf_visible is the exact density of sample_visible for both.
#pragma once
#include "../core/math.h"

namespace hg {

enum MicrofacetType : u32 { kMicrofacetGgx = 0, kMicrofacetBeckmann = 1 };

struct Microfacet {
    float ax, ay;
    u32 type;

    HG_HD HG_INLINE float D(Vec3f m) const {
        if (m.z <= 0.f) return 0.f;
        float x = m.x / ax, y = m.y / ay, z2 = m.z * m.z;
        if (type == kMicrofacetBeckmann)
            return expf(-(x * x + y * y) / z2) / (kPi * ax * ay * z2 * z2);
        float t = x * x + y * y + z2;
        return 1.f / (kPi * ax * ay * t * t);
    }
    // Smith Lambda for direction w.
    HG_HD HG_INLINE float lambda(Vec3f w) const {
        float z2 = w.z * w.z;
        if (z2 <= 0.f) return kInf;
        float a2 = (sqr(w.x * ax) + sqr(w.y * ay)) / z2;  // (alpha tan theta)^2
        if (type == kMicrofacetBeckmann) {
            if (a2 <= 0.f) return 0.f;
            float a = 1.f / sqrtf(a2);  // Walter et al. 2007, eq. 25: a = 1 / (alpha tan theta)
            return 0.5f * (expf(-a * a) * kInvSqrtPi / a - erfcf(a));
        }
        return 0.5f * (-1.f + sqrtf(1.f + a2));
    }
    HG_HD HG_INLINE float G1(Vec3f w, Vec3f m) const {
        if (dot(w, m) * w.z <= 0.f) return 0.f;
        return 1.f / (1.f + lambda(w));
    }
    HG_HD HG_INLINE float G(Vec3f wo, Vec3f wi, Vec3f m) const { return G1(wo, m) * G1(wi, m); }

    // Visible slopes (x along wo's azimuth, y across it) of the unit-roughness
    // distribution for an incident direction with cos theta = ct.
    HG_HD HG_INLINE Vec2f visible_slopes_ggx(float ct, Vec2f u) const {
        // Heitz 2018: a point on the projected hemisphere, warped; returned as slopes.
        float r = sqrtf(u.x), phi = 2.f * kPi * u.y;
        float p1 = r * cosf(phi), p2 = r * sinf(phi);
        float s = 0.5f * (1.f + ct);
        p2 = (1.f - s) * sqrtf(maxf(0.f, 1.f - p1 * p1)) + s * p2;
        float pz = sqrtf(maxf(0.f, 1.f - p1 * p1 - p2 * p2));
        float st = sqrtf(maxf(0.f, 1.f - ct * ct));
        // The normal p1 t1 + p2 t2 + pz vh in the frame t1 = (0, 1, 0) (across wo),
        // t2 = vh x t1 = (-ct, 0, st), vh = (st, 0, ct), as slopes.
        float nx = st * pz - ct * p2, nz = maxf(1e-7f, st * p2 + ct * pz);
        return {-nx / nz, -p1 / nz};
    }
    HG_HD HG_INLINE Vec2f visible_slopes_beckmann(float ct, Vec2f u) const {
        float st = sqrtf(maxf(0.f, 1.f - ct * ct));
        float tan_t = st / maxf(ct, 1e-7f);
        float cot_t = ct / maxf(st, 1e-7f);
        // CDF of the slope x: C(x) = (1 + erf x) / 2 + tan_t exp(-x^2) / (2 sqrt(pi)),
        // x < cot_t; C(cot_t) = 1 + Lambda. Solve C(x) = u.x C(cot_t).
        auto C = [&](float x) { return 0.5f * erfcf(-x) + 0.5f * kInvSqrtPi * tan_t * expf(-x * x); };
        float hi = minf(cot_t, 6.f), lo = -6.f;
        float target = u.x * C(hi);
        float x = 0.5f * (lo + hi);
        for (int it = 0; it < 40; ++it) {
            float f = C(x) - target;
            if (f > 0.f) hi = x; else lo = x;
            float d = kInvSqrtPi * (1.f - x * tan_t) * expf(-x * x);
            float xn = d > 0.f ? x - f / d : 0.5f * (lo + hi);
            if (!(xn > lo && xn < hi)) xn = 0.5f * (lo + hi);  // Newton left the bracket: bisect
            if (fabsf(xn - x) <= 1e-6f * maxf(1.f, fabsf(x))) { x = xn; break; }
            x = xn;
        }
        float uy = clamp(2.f * u.y - 1.f, -0.99999994f, 0.99999994f);
        return {x, erfinv_approx(uy)};
    }
    // Visible normal for wo in the upper hemisphere (density pdf_visible).
    HG_HD HG_INLINE Vec3f sample_visible(Vec3f wo, Vec2f u) const {
        Vec3f vh = normalize(vec3(ax * wo.x, ay * wo.y, wo.z));  // stretch to unit roughness
        Vec2f sl = type == kMicrofacetBeckmann ? visible_slopes_beckmann(vh.z, u) : visible_slopes_ggx(vh.z, u);
        float r = sqrtf(vh.x * vh.x + vh.y * vh.y);
        float cp = r > 0.f ? vh.x / r : 1.f, sp = r > 0.f ? vh.y / r : 0.f;
        float sx = (cp * sl.x - sp * sl.y) * ax, sy = (sp * sl.x + cp * sl.y) * ay;  // rotate, unstretch
        return normalize(vec3(-sx, -sy, 1.f));
    }
    HG_HD HG_INLINE float pdf_visible(Vec3f wo, Vec3f m) const {
        if (wo.z <= 0.f) return 0.f;
        return G1(wo, m) * maxf(0.f, dot(wo, m)) * D(m) / wo.z;
    }
};

HG_HD HG_INLINE Microfacet make_microfacet(float ax, float ay, bool beckmann) {
    return {ax, ay, beckmann ? kMicrofacetBeckmann : kMicrofacetGgx};
}

}  // namespace hg
