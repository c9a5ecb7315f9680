// Smooth conductor: ideal specular reflection scaled by the exact conductor
// Fresnel term for complex IOR eta + i k per RGB channel (a delta lobe, as
// Mitsuba 3's `conductor`).
#pragma once
#include "component.h"
#include "fresnel.h"

namespace hg {

struct ConductorComponent {
    static constexpr bool kReflectionOnly = true;  // eval is 0 unless wi.z > 0 (bsdf.h: material_reflection_only)
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord&, Vec3f, Vec3f) { return vec3(0.f); }
    HG_HD HG_INLINE static float pdf(const ComponentRecord&, Vec3f, Vec3f) { return 0.f; }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f, float) {
        ComponentSample s{};
        if (wo.z <= 0.f) return s;
        s.wi = reflect_z(wo);
        s.weight = {fresnel_conductor(wo.z, c.p[0], c.p[3]), fresnel_conductor(wo.z, c.p[1], c.p[4]),
                    fresnel_conductor(wo.z, c.p[2], c.p[5])};
        s.pdf = 1.f;
        s.eta = 1.f;
        s.delta = true;
        s.valid = true;
        return s;
    }
};
HG_REGISTER(component, kConductor, 8, "conductor", ConductorComponent);

}  // namespace hg
