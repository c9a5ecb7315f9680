// Lambertian reflection, f = R / pi, sampled by the cosine-weighted hemisphere
// (the paper's BSDF-proportional importance sampling, eq. 8). One-sided like
// Mitsuba 3's `diffuse`: no reflection when either direction is below the
// surface (two_sided flips the frame to the viewer's side first).
#pragma once
#include "bsdf_common.h"

namespace hg {

struct DiffuseBsdf {
    HG_HD HG_INLINE static Vec3f eval(const MaterialRecord& m, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return vec3(0.f);
        return vec3(m.reflectance[0], m.reflectance[1], m.reflectance[2]) * (kInvPi * wi.z);
    }
    HG_HD HG_INLINE static float pdf(const MaterialRecord&, Vec3f wo, Vec3f wi) {
        if (wo.z <= 0.f || wi.z <= 0.f) return 0.f;
        return square_to_cosine_hemisphere_pdf(wi);
    }
    HG_HD HG_INLINE static BsdfSample sample(const MaterialRecord& m, Vec3f wo, Vec2f u) {
        BsdfSample s{};
        if (wo.z <= 0.f) return s;
        s.wi = square_to_cosine_hemisphere(u);
        s.pdf = square_to_cosine_hemisphere_pdf(s.wi);
        if (s.pdf <= 0.f) return s;
        // f cos / pdf = R exactly for the cosine density.
        s.weight = vec3(m.reflectance[0], m.reflectance[1], m.reflectance[2]);
        s.delta = false;
        return s;
    }
};

template <> struct BsdfOf<kBsdfDiffuse> { using type = DiffuseBsdf; };

}  // namespace hg
