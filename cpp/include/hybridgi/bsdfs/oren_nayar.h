// Oren-Nayar rough diffuse reflection, the qualitative model (Oren & Nayar
// 1994, "Generalization of Lambert's Reflectance Model", eq. 30) with surface
// roughness sigma (radians); sigma = 0 is Lambert. Cosine-weighted sampling.
#pragma once
#include "component.h"

namespace hg {

struct OrenNayarComponent {
    static constexpr bool kReflectionOnly = true;  // eval is 0 unless wi.z > 0 (bsdf.h: material_reflection_only)
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return vec3(0.f);
        float s2 = c.p[0] * c.p[0];
        float A = 1.f - s2 / (2.f * (s2 + 0.33f));
        float B = 0.45f * s2 / (s2 + 0.09f);
        float sin_i = sqrtf(maxf(0.f, 1.f - wi.z * wi.z)), sin_o = sqrtf(maxf(0.f, 1.f - wo.z * wo.z));
        // cos(phi_i - phi_o) from the projected directions.
        float cos_dphi = 0.f;
        if (sin_i > 1e-6f && sin_o > 1e-6f)
            cos_dphi = maxf(0.f, (wi.x * wo.x + wi.y * wo.y) / (sin_i * sin_o));
        // sin(alpha) tan(beta), alpha = max(theta_i, theta_o), beta = min(...)
        float sin_a, tan_b;
        if (wi.z < wo.z) { sin_a = sin_i; tan_b = sin_o / wo.z; }
        else { sin_a = sin_o; tan_b = sin_i / wi.z; }
        return vec3(kInvPi * (A + B * cos_dphi * sin_a * tan_b) * wi.z);
    }
    HG_HD HG_INLINE static float pdf(const ComponentRecord&, Vec3f wo, Vec3f wi) {
        return (wo.z > 0.f && wi.z > 0.f) ? square_to_cosine_hemisphere_pdf(wi) : 0.f;
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f u, float) {
        if (wo.z <= 0.f) return ComponentSample{};
        return sample_from_eval<OrenNayarComponent>(c, wo, square_to_cosine_hemisphere(u));
    }
};
HG_REGISTER(component, kOrenNayar, 1, "oren_nayar", OrenNayarComponent);

}  // namespace hg
