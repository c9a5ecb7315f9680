// Ideal mirror reflection (a Dirac delta lobe): wi = reflect(wo) with weight 1
// (the component weight sets the reflectance); eval and pdf are 0 off the delta.
#pragma once
#include "component.h"

namespace hg {

struct MirrorComponent {
    static constexpr bool kReflectionOnly = true;  // eval is 0 unless wi.z > 0 (bsdf.h: material_reflection_only)
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord&, Vec3f, Vec3f) { return vec3(0.f); }
    HG_HD HG_INLINE static float pdf(const ComponentRecord&, Vec3f, Vec3f) { return 0.f; }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord&, Vec3f wo, Vec2f, float) {
        ComponentSample s{};
        if (wo.z <= 0.f) return s;
        s.wi = reflect_z(wo);
        s.weight = vec3(1.f);
        s.pdf = 1.f;
        s.eta = 1.f;
        s.delta = true;
        s.valid = true;
        return s;
    }
};
HG_REGISTER(component, kMirror, 6, "mirror", MirrorComponent);

}  // namespace hg
