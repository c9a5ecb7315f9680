// Lambertian reflection, f = 1/pi (times the component weight), sampled by the
// cosine-weighted hemisphere (paper eq. 8: density proportional to the BSDF).
#pragma once
#include "component.h"

namespace hg {

struct LambertComponent {
    static constexpr bool kReflectionOnly = true;  // eval is 0 unless wi.z > 0 (bsdf.h: material_reflection_only)
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord&, Vec3f wo, Vec3f wi) {
        return (wo.z > 0.f && wi.z > 0.f) ? vec3(kInvPi * wi.z) : vec3(0.f);
    }
    HG_HD HG_INLINE static float pdf(const ComponentRecord&, Vec3f wo, Vec3f wi) {
        return (wo.z > 0.f && wi.z > 0.f) ? square_to_cosine_hemisphere_pdf(wi) : 0.f;
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord&, Vec3f wo, Vec2f u, float) {
        ComponentSample s{};
        if (wo.z <= 0.f) return s;
        s.wi = square_to_cosine_hemisphere(u);
        s.pdf = square_to_cosine_hemisphere_pdf(s.wi);
        s.valid = s.pdf > 0.f;
        s.weight = vec3(s.valid ? 1.f : 0.f);  // f cos / pdf = 1 exactly
        s.eta = 1.f;
        return s;
    }
};
HG_REGISTER(component, kLambert, 0, "lambert", LambertComponent);

}  // namespace hg
