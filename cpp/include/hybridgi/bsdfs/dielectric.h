// Smooth dielectric interface (delta lobes): reflect with probability F and
// refract otherwise (Snell's law, either side, total internal reflection),
// F the unpolarised Fresnel reflectance; eta = interior / exterior IOR. The
// refracted weight carries the 1 / eta^2 radiance scaling (Veach 1997, 5.2).
#pragma once
#include "component.h"
#include "fresnel.h"

namespace hg {

struct DielectricComponent {
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord&, Vec3f, Vec3f) { return vec3(0.f); }
    HG_HD HG_INLINE static float pdf(const ComponentRecord&, Vec3f, Vec3f) { return 0.f; }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f, float uc) {
        ComponentSample s{};
        float eta = c.p[0];
        float cos_t;
        float F = fresnel_dielectric(wo.z, eta, &cos_t);
        s.delta = true;
        s.valid = true;
        if (uc < F) {
            s.wi = reflect_z(wo);
            s.pdf = F;
            s.weight = vec3(1.f);
            s.eta = 1.f;
        } else {
            float e = wo.z >= 0.f ? eta : 1.f / eta;  // eta_t / eta_i
            s.wi = normalize(vec3(-wo.x / e, -wo.y / e, cos_t));
            s.pdf = 1.f - F;
            s.weight = vec3(1.f / (e * e));
            s.eta = e;
        }
        return s;
    }
};
HG_REGISTER(component, kDielectric, 7, "dielectric", DielectricComponent);

}  // namespace hg
