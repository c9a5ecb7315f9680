// Smooth plastic, as Mitsuba 3's `plastic`: a diffuse base of reflectance d
// under a smooth dielectric coating of relative IOR eta. The coating reflects
// specularly with Fresnel F(cos_o) (a delta lobe, times the specular
// reflectance s); light refracted in scatters diffusely, and internal
// reflection at the coating (diffuse Fresnel reflectance F_dr of the inside,
// fresnel_diffuse_reflectance(1 / eta)) is summed in closed form:
//   f cos_i = d / (1 - F_dr) * (1 - F(cos_o)) (1 - F(cos_i)) cos_i / (pi eta^2)
// (with `nonlinear` the geometric series uses d: d / (1 - d F_dr), which tints
// the colour as real coatings do). Weidlich & Wilkie 2007, "Arbitrarily layered
// micro-facet surfaces"; Mitsuba 3 docs, `plastic`.
// Sampling picks the coating with probability F w / (F w + (1 - F)(1 - w)),
// w = mean(s) / (mean(d) + mean(s)) (p[7], Mitsuba's specular sampling
// weight), else the cosine-weighted base.
#pragma once
#include "component.h"
#include "fresnel.h"

namespace hg {

struct PlasticComponent {
    static constexpr bool kReflectionOnly = true;  // eval is 0 unless wi.z > 0 (bsdf.h: material_reflection_only)
    HG_HD HG_INLINE static float prob_specular(const ComponentRecord& c, float f_o) {
        float w = c.p[7];
        float ps = f_o * w, pd = (1.f - f_o) * (1.f - w);
        return ps + pd > 0.f ? ps / (ps + pd) : 0.f;
    }
    HG_HD HG_INLINE static Vec3f diffuse(const ComponentRecord& c) {
        Vec3f d = {c.p[0], c.p[1], c.p[2]};
        float fdr = fresnel_diffuse_reflectance(1.f / c.p[6]);
        Vec3f denom = (c.flags & kComponentNonlinear) ? vec3(1.f) - d * fdr : vec3(1.f - fdr);
        return {d.x / denom.x, d.y / denom.y, d.z / denom.z};
    }
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return vec3(0.f);
        float eta = c.p[6];
        float f_o = fresnel_dielectric(wo.z, eta, nullptr), f_i = fresnel_dielectric(wi.z, eta, nullptr);
        return diffuse(c) * ((1.f - f_o) * (1.f - f_i) * wi.z * kInvPi / (eta * eta));
    }
    HG_HD HG_INLINE static float pdf(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return 0.f;
        float f_o = fresnel_dielectric(wo.z, c.p[6], nullptr);
        return (1.f - prob_specular(c, f_o)) * square_to_cosine_hemisphere_pdf(wi);
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f u, float uc) {
        ComponentSample s{};
        if (wo.z <= 0.f) return s;
        float f_o = fresnel_dielectric(wo.z, c.p[6], nullptr);
        float ps = prob_specular(c, f_o);
        s.eta = 1.f;
        if (uc < ps) {
            s.wi = reflect_z(wo);
            s.pdf = ps;
            s.weight = vec3(c.p[3], c.p[4], c.p[5]) * (f_o / ps);
            s.delta = true;
            s.valid = true;
            return s;
        }
        s.wi = square_to_cosine_hemisphere(u);
        s.pdf = (1.f - ps) * square_to_cosine_hemisphere_pdf(s.wi);
        s.valid = s.pdf > 0.f;
        if (s.valid) s.weight = eval(c, wo, s.wi) / s.pdf;
        return s;
    }
};
HG_REGISTER(component, kPlastic, 9, "plastic", PlasticComponent);

}  // namespace hg
