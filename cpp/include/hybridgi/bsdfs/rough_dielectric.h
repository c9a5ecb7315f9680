// Rough dielectric: GGX or Beckmann microfacet reflection and transmission (Walter et al.
// 2007, "Microfacet Models for Refraction through Rough Surfaces", eqs. 15-21)
// with separable Smith masking and visible-normal sampling (microfacet.h).
// eta = interior / exterior. Work is done in a frame flipped so that wo lies
// above the surface; e is then the IOR ratio (wi side / wo side) for
// transmission. Transmitted values carry the 1 / e^2 radiance scaling.
#pragma once
#include "component.h"
#include "fresnel.h"
#include "microfacet.h"

namespace hg {

struct RoughDielectricComponent {
    HG_HD HG_INLINE static Vec3f flip(Vec3f w, bool f) { return f ? vec3(w.x, w.y, -w.z) : w; }

    // f |cos_i| and pdf together (they share the half vector and Fresnel term).
    HG_HD HG_INLINE static void eval_pdf(const ComponentRecord& c, Vec3f wo, Vec3f wi, float* value, float* pdf) {
        *value = 0.f; *pdf = 0.f;
        if (wo.z == 0.f || wi.z == 0.f) return;
        bool flipped = wo.z < 0.f;
        wo = flip(wo, flipped); wi = flip(wi, flipped);
        float e = flipped ? 1.f / c.p[0] : c.p[0];
        Microfacet d = make_microfacet(c.p[6], c.p[7], c.flags & kComponentBeckmann);
        bool reflect_ = wi.z > 0.f;
        Vec3f h = reflect_ ? normalize(wo + wi) : normalize(-(wo + wi * e));
        if (h.z < 0.f) h = -h;
        float ch_o = dot(wo, h), ch_i = dot(wi, h);
        // The half vector must see wo from above and wi from the correct side.
        if (ch_o <= 0.f || (reflect_ ? ch_i <= 0.f : ch_i >= 0.f)) return;
        float F = fresnel_dielectric(ch_o, e, nullptr);
        float D = d.D(h), G = d.G(wo, wi, h), dvis = d.pdf_visible(wo, h);
        if (reflect_) {
            *value = F * D * G / (4.f * wo.z);
            *pdf = F * dvis / (4.f * ch_o);
        } else {
            float denom = sqr(ch_o + e * ch_i);
            *value = (1.f - F) * D * G * fabsf(ch_i) * ch_o / (wo.z * denom);
            *pdf = (1.f - F) * dvis * fabsf(ch_i) * e * e / denom;
        }
    }
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        float v, p;
        eval_pdf(c, wo, wi, &v, &p);
        return vec3(v);
    }
    HG_HD HG_INLINE static float pdf(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        float v, p;
        eval_pdf(c, wo, wi, &v, &p);
        return p;
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f u, float uc) {
        ComponentSample s{};
        if (wo.z == 0.f) return s;
        bool flipped = wo.z < 0.f;
        Vec3f o = flip(wo, flipped);
        float e = flipped ? 1.f / c.p[0] : c.p[0];
        Microfacet d = make_microfacet(c.p[6], c.p[7], c.flags & kComponentBeckmann);
        Vec3f h = d.sample_visible(o, u);
        float ch_o = dot(o, h);
        if (ch_o <= 0.f) return s;
        float F = fresnel_dielectric(ch_o, e, nullptr);
        Vec3f wi;
        if (uc < F) {
            wi = reflect(o, h);
            if (wi.z <= 0.f) return s;
            s.weight = vec3(d.G1(wi, h));  // f cos / pdf = G / G1(wo)
            s.eta = 1.f;
        } else {
            float sin2_t = (1.f - ch_o * ch_o) / (e * e);
            if (sin2_t >= 1.f) return s;  // cannot happen when F < 1
            float cos_t = sqrtf(1.f - sin2_t);
            wi = normalize(o * (-1.f / e) + h * (ch_o / e - cos_t));
            if (wi.z >= 0.f) return s;
            s.weight = vec3(d.G1(wi, h) / (e * e));
            s.eta = e;
        }
        s.wi = flip(wi, flipped);
        float v;
        eval_pdf(c, wo, s.wi, &v, &s.pdf);
        s.valid = s.pdf > 0.f;
        if (!s.valid) s.weight = vec3(0.f);
        return s;
    }
};
HG_REGISTER(component, kRoughDielectric, 5, "rough_dielectric", RoughDielectricComponent);

}  // namespace hg
