// Thin dielectric sheet, as Mitsuba 3's `thindielectric`: a slab of relative
// IOR eta so thin that light leaves where it entered. Summing the
// inter-reflections between its two faces (each with Fresnel reflectance R at
// the incident angle) gives R' = R + T^2 R / (1 - R^2) = 2R / (1 + R), T = 1 - R;
// the rest, 1 - R', passes straight through (wi = -wo: no refraction, no
// radiance scaling). Both lobes are delta; either side behaves the same.
#pragma once
#include "component.h"
#include "fresnel.h"

namespace hg {

struct ThinDielectricComponent {
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord&, Vec3f, Vec3f) { return vec3(0.f); }
    HG_HD HG_INLINE static float pdf(const ComponentRecord&, Vec3f, Vec3f) { return 0.f; }
    HG_HD HG_INLINE static float reflectance(const ComponentRecord& c, float cos_o) {
        float r = fresnel_dielectric(fabsf(cos_o), c.p[0], nullptr);
        return 2.f * r / (1.f + r);
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f, float uc) {
        ComponentSample s{};
        if (wo.z == 0.f) return s;
        float r = reflectance(c, wo.z);
        bool refl = uc < r;
        s.wi = refl ? reflect_z(wo) : -wo;
        s.pdf = refl ? r : 1.f - r;
        s.weight = vec3(1.f);
        s.eta = 1.f;
        s.delta = true;
        s.valid = s.pdf > 0.f;
        return s;
    }
};
HG_REGISTER(component, kThinDielectric, 11, "thin_dielectric", ThinDielectricComponent);

}  // namespace hg
