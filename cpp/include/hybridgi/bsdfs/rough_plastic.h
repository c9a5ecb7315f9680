// Rough plastic, as Mitsuba 3's `roughplastic`: a diffuse base under a rough
// dielectric coating (GGX or Beckmann, isotropic alpha). The coating reflects
// like a rough dielectric, f_s cos_i = s F(wo.h) D(h) G(wo, wi, h) / (4 cos_o);
// the base is seen through it:
//   f_d cos_i = d / (1 - R_int) * T(cos_o) T(cos_i) cos_i / (pi eta^2),
// T(mu) the coating's rough transmittance from outside at cos theta = mu (its
// rough-dielectric transmission albedo, including Smith masking) and R_int the
// cosine-weighted internal reflectance (rough reflection albedo with IOR
// 1 / eta, as 2 * mean over mu of mu R(mu)); `nonlinear`: d / (1 - d R_int).
// T is tabulated at 64 cosines, linearly interpolated, and R_int computed on
// the host exactly as Mitsuba 3 does (scene/plastic_tables.py), and kept in the
// component's side data: floats [0, 64) = T, [64] = R_int, [65] = Mitsuba's
// specular sampling weight w = mean(s) / (mean(d) + mean(s)); a texture's mean
// is its mean luminance, as Mitsuba's bitmap mean()). Only d and s may be
// textured (alpha and eta make the table): a resolved copy reaches the
// original's side data through side_data (component.h).
// Sampling: the coating (visible normals, microfacet.h) with probability
// (1 - T(cos_o)) w / ((1 - T) w + T (1 - w)), else the cosine-weighted base;
// the pdf is the mixture of both.
#pragma once
#include "component.h"
#include "fresnel.h"
#include "microfacet.h"

namespace hg {

constexpr u32 kRoughPlasticTableSize = 64;
constexpr u32 kRoughPlasticDataFloats = kRoughPlasticTableSize + 2;
constexpr u32 kRoughPlasticDataRecords = (kRoughPlasticDataFloats + 7) / 8;

struct RoughPlasticComponent {
    static constexpr bool kReflectionOnly = true;  // eval is 0 unless wi.z > 0 (bsdf.h: material_reflection_only)
    // d: side_data(c), looked up once per call (a resolved copy's too: textured reflectances)
    HG_HD HG_INLINE static float data(const ComponentRecord* d, u32 k) { return d[k / 8].p[k % 8]; }
    // Linear interpolation in the table over mu = k / 63 (Mitsuba's lerp_gather).
    HG_HD HG_INLINE static float transmittance(const ComponentRecord* d, float mu) {
        float x = clamp(mu, 0.f, 1.f) * (float)(kRoughPlasticTableSize - 1);
        u32 i = (u32)x;
        if (i > kRoughPlasticTableSize - 2) i = kRoughPlasticTableSize - 2;
        float t = x - (float)i;
        return data(d, i) * (1.f - t) + data(d, i + 1) * t;
    }
    HG_HD HG_INLINE static Microfacet dist(const ComponentRecord& c) {
        return make_microfacet(c.p[7], c.p[7], c.flags & kComponentBeckmann);
    }
    HG_HD HG_INLINE static float prob_specular(const ComponentRecord* d, float t_o) {
        float w = data(d, kRoughPlasticTableSize + 1);
        float ps = (1.f - t_o) * w, pd = t_o * (1.f - w);
        return ps + pd > 0.f ? ps / (ps + pd) : 0.f;
    }
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return vec3(0.f);
        const ComponentRecord* sd = side_data(c);
        float eta = c.p[6];
        Microfacet d = dist(c);
        Vec3f h = normalize(wo + wi);
        float F = fresnel_dielectric(dot(wo, h), eta, nullptr);
        Vec3f spec = vec3(c.p[3], c.p[4], c.p[5]) * (F * d.D(h) * d.G(wo, wi, h) / (4.f * wo.z));
        Vec3f base = {c.p[0], c.p[1], c.p[2]};
        float r_int = data(sd, kRoughPlasticTableSize);
        Vec3f denom = (c.flags & kComponentNonlinear) ? vec3(1.f) - base * r_int : vec3(1.f - r_int);
        Vec3f diff = {base.x / denom.x, base.y / denom.y, base.z / denom.z};
        float t = transmittance(sd, wo.z) * transmittance(sd, wi.z);
        return spec + diff * (t * wi.z * kInvPi / (eta * eta));
    }
    HG_HD HG_INLINE static float pdf(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return 0.f;
        const ComponentRecord* sd = side_data(c);
        float ps = prob_specular(sd, transmittance(sd, wo.z));
        Microfacet d = dist(c);
        Vec3f h = normalize(wo + wi);
        float p_spec = d.pdf_visible(wo, h) / (4.f * dot(wo, h));
        return ps * p_spec + (1.f - ps) * square_to_cosine_hemisphere_pdf(wi);
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f u, float uc) {
        ComponentSample s{};
        if (wo.z <= 0.f) return s;
        const ComponentRecord* sd = side_data(c);
        float ps = prob_specular(sd, transmittance(sd, wo.z));
        s.wi = uc < ps ? reflect(wo, dist(c).sample_visible(wo, u)) : square_to_cosine_hemisphere(u);
        return sample_from_eval<RoughPlasticComponent>(c, wo, s.wi);
    }
};
HG_REGISTER(component, kRoughPlastic, 10, "rough_plastic", RoughPlasticComponent);

}  // namespace hg
