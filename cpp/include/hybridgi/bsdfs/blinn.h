// Blinn microfacet reflection: the normalised Blinn-Phong distribution
// D(m) = (e + 2) / (2 pi) cos^e theta_m (Blinn 1977; Walter et al. 2007, eq. 30)
// with Smith masking from Walter's rational approximation through the
// equivalent Beckmann roughness a = sqrt(2 / (e + 2)), no Fresnel (the
// component weight scales it). Sampled by D(m) cos theta_m.
#pragma once
#include "component.h"

namespace hg {

struct BlinnComponent {
    static constexpr bool kReflectionOnly = true;  // eval is 0 unless wi.z > 0 (bsdf.h: material_reflection_only)
    HG_HD HG_INLINE static float D(float e, Vec3f m) {
        return m.z > 0.f ? (e + 2.f) * (0.5f * kInvPi) * powf(m.z, e) : 0.f;
    }
    // Walter et al. 2007, eq. 27 (Beckmann G1 approximation).
    HG_HD HG_INLINE static float G1(float e, Vec3f w, Vec3f m) {
        if (dot(w, m) * w.z <= 0.f) return 0.f;
        float tan_t = sqrtf(maxf(0.f, 1.f - w.z * w.z)) / fabsf(w.z);
        if (tan_t == 0.f) return 1.f;
        float a = 1.f / (sqrtf(2.f / (e + 2.f)) * tan_t);
        if (a >= 1.6f) return 1.f;
        return (3.535f * a + 2.181f * a * a) / (1.f + 2.276f * a + 2.577f * a * a);
    }
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return vec3(0.f);
        float e = c.p[0];
        Vec3f m = normalize(wi + wo);
        float f = D(e, m) * G1(e, wo, m) * G1(e, wi, m) / (4.f * wo.z);  // * cos_i / cos_i
        return vec3(f);
    }
    HG_HD HG_INLINE static float pdf(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return 0.f;
        Vec3f m = normalize(wi + wo);
        return D(c.p[0], m) * m.z / (4.f * dot(wo, m));
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f u, float) {
        ComponentSample s{};
        if (wo.z <= 0.f) return s;
        float e = c.p[0];
        float cos_t = powf(maxf(u.x, 1e-30f), 1.f / (e + 2.f)), sin_t = sqrtf(maxf(0.f, 1.f - cos_t * cos_t));
        float phi = 2.f * kPi * u.y;
        Vec3f m = {sin_t * cosf(phi), sin_t * sinf(phi), cos_t};
        return sample_from_eval<BlinnComponent>(c, wo, reflect(wo, m));
    }
};
HG_REGISTER(component, kBlinn, 3, "blinn", BlinnComponent);

}  // namespace hg
