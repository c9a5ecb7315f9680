// Microfacet distributions: anisotropic GGX / Trowbridge-Reitz (Walter et al.
// 2007; Heitz 2014) with Smith masking and sampling of visible normals (Heitz
// 2018, "Sampling the GGX Distribution of Visible Normals", JCGT 7(4)).
#pragma once
#include "../core/math.h"

namespace hg {

struct Ggx {
    float ax, ay;

    HG_HD HG_INLINE float D(Vec3f m) const {
        if (m.z <= 0.f) return 0.f;
        float x = m.x / ax, y = m.y / ay, z = m.z;
        float t = x * x + y * y + z * z;
        return 1.f / (kPi * ax * ay * t * t);
    }
    // Smith Lambda and G1 for direction w (Heitz 2014, eq. 72).
    HG_HD HG_INLINE float lambda(Vec3f w) const {
        float z2 = w.z * w.z;
        if (z2 <= 0.f) return kInf;
        float a2 = (sqr(w.x * ax) + sqr(w.y * ay)) / z2;
        return 0.5f * (-1.f + sqrtf(1.f + a2));
    }
    HG_HD HG_INLINE float G1(Vec3f w, Vec3f m) const {
        if (dot(w, m) * w.z <= 0.f) return 0.f;
        return 1.f / (1.f + lambda(w));
    }
    // Separable Smith shadowing-masking, as Mitsuba 3's microfacet BSDFs use.
    HG_HD HG_INLINE float G(Vec3f wo, Vec3f wi, Vec3f m) const { return G1(wo, m) * G1(wi, m); }

    // Visible normal for wo in the upper hemisphere; its density is
    // G1(wo) max(0, wo.m) D(m) / wo.z.
    HG_HD HG_INLINE Vec3f sample_visible(Vec3f wo, Vec2f u) const {
        Vec3f vh = normalize(vec3(ax * wo.x, ay * wo.y, wo.z));
        float lensq = vh.x * vh.x + vh.y * vh.y;
        Vec3f t1 = lensq > 0.f ? vec3(-vh.y, vh.x, 0.f) / sqrtf(lensq) : vec3(1.f, 0.f, 0.f);
        Vec3f t2 = cross(vh, t1);
        float r = sqrtf(u.x), phi = 2.f * kPi * u.y;
        float p1 = r * cosf(phi), p2 = r * sinf(phi);
        float s = 0.5f * (1.f + vh.z);
        p2 = (1.f - s) * sqrtf(maxf(0.f, 1.f - p1 * p1)) + s * p2;
        Vec3f nh = t1 * p1 + t2 * p2 + vh * sqrtf(maxf(0.f, 1.f - p1 * p1 - p2 * p2));
        return normalize(vec3(ax * nh.x, ay * nh.y, maxf(1e-7f, nh.z)));
    }
    HG_HD HG_INLINE float pdf_visible(Vec3f wo, Vec3f m) const {
        if (wo.z <= 0.f) return 0.f;
        return G1(wo, m) * maxf(0.f, dot(wo, m)) * D(m) / wo.z;
    }
};

}  // namespace hg
