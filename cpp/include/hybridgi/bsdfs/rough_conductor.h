// Rough conductor: GGX or Beckmann microfacet reflection (Walter et al. 2007) with the
// exact conductor Fresnel term for complex IOR eta + i k per RGB channel,
// separable Smith masking, sampled by visible normals (microfacet.h).
#pragma once
#include "component.h"
#include "fresnel.h"
#include "microfacet.h"

namespace hg {

struct RoughConductorComponent {
    static constexpr bool kReflectionOnly = true;  // eval is 0 unless wi.z > 0 (bsdf.h: material_reflection_only)
    HG_HD HG_INLINE static Vec3f fresnel(const ComponentRecord& c, float cos_i) {
        return {fresnel_conductor(cos_i, c.p[0], c.p[3]), fresnel_conductor(cos_i, c.p[1], c.p[4]),
                fresnel_conductor(cos_i, c.p[2], c.p[5])};
    }
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return vec3(0.f);
        Microfacet d = make_microfacet(c.p[6], c.p[7], c.flags & kComponentBeckmann);
        Vec3f m = normalize(wi + wo);
        float f = d.D(m) * d.G(wo, wi, m) / (4.f * wo.z);  // * cos_i / cos_i
        return fresnel(c, dot(wi, m)) * f;
    }
    HG_HD HG_INLINE static float pdf(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return 0.f;
        Microfacet d = make_microfacet(c.p[6], c.p[7], c.flags & kComponentBeckmann);
        Vec3f m = normalize(wi + wo);
        return d.pdf_visible(wo, m) / (4.f * dot(wo, m));
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f u, float) {
        ComponentSample s{};
        if (wo.z <= 0.f) return s;
        Microfacet d = make_microfacet(c.p[6], c.p[7], c.flags & kComponentBeckmann);
        Vec3f m = d.sample_visible(wo, u);
        s.wi = reflect(wo, m);
        if (s.wi.z <= 0.f) return s;
        s.pdf = d.pdf_visible(wo, m) / (4.f * dot(wo, m));
        s.valid = s.pdf > 0.f;
        // f cos / pdf = F * G / G1(wo) = F * G1(wi) for separable Smith.
        s.weight = s.valid ? fresnel(c, dot(s.wi, m)) * d.G1(s.wi, m) : vec3(0.f);
        s.eta = 1.f;
        return s;
    }
};
HG_REGISTER(component, kRoughConductor, 4, "rough_conductor", RoughConductorComponent);

}  // namespace hg
