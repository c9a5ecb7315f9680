// Henyey-Greenstein (1941) phase function with asymmetry g in (-1, 1), g > 0 forward:
//   p = (1 - g^2) / (4 pi (1 + g^2 + 2 g dot(wo, wi))^(3/2))      (pbrt-v4 eq. 11.12, wo outgoing)
// sampled exactly by inverting its CDF in cos theta (pbrt-v4 §11.3.1, SampleHenyeyGreenstein).
#pragma once
#include "phase.h"

namespace hg {

// p of the cosine mu = dot(wo, wi) (so mu = -1 is forward scattering).
HG_HD HG_INLINE float henyey_greenstein(float mu, float g) {
    float denom = 1.f + g * g + 2.f * g * mu;
    return kInv4Pi * (1.f - g * g) / (denom * sqrtf(maxf(denom, 1e-30f)));
}

// wi with density henyey_greenstein(dot(wo, wi), g); returns that density in *pdf.
HG_HD HG_INLINE Vec3f sample_henyey_greenstein(Vec3f wo, float g, Vec2f u, float* pdf) {
    float mu;
    if (fabsf(g) < 1e-3f) {
        mu = 1.f - 2.f * u.x;  // the inversion below cancels catastrophically near g = 0
    } else {
        float s = (1.f - g * g) / (1.f + g - 2.f * g * u.x);
        mu = -(1.f + g * g - s * s) / (2.f * g);
    }
    mu = clamp(mu, -1.f, 1.f);
    *pdf = henyey_greenstein(mu, g);
    return direction_about(wo, mu, u.y);
}

struct HenyeyGreensteinPhase {
    HG_HD HG_INLINE static float eval(const PhaseRecord& r, Vec3f wo, Vec3f wi) { return henyey_greenstein(dot(wo, wi), r.p[0]); }
    HG_HD HG_INLINE static float pdf(const PhaseRecord& r, Vec3f wo, Vec3f wi) { return eval(r, wo, wi); }
    HG_HD HG_INLINE static PhaseSample sample(const PhaseRecord& r, Vec3f wo, Vec2f u) {
        float pdf;
        Vec3f wi = sample_henyey_greenstein(wo, r.p[0], u, &pdf);
        return exact_phase_sample(wi, pdf);
    }
};
HG_REGISTER(phase, kPhaseHenyeyGreenstein, 1, "henyey_greenstein", HenyeyGreensteinPhase);

}  // namespace hg
