// Rayleigh scattering by particles much smaller than the wavelength (unpolarised):
//   p = 3 / (16 pi) (1 + mu^2),  mu = cos theta
// (Chandrasekhar 1960, "Radiative Transfer", §17). Sampled exactly: the CDF in mu,
// (mu^3 + 3 mu + 4) / 8, is inverted by Cardano's formula for its one real root,
// mu = A - 1/A with A = cbrt(z + sqrt(z^2 + 1)), z = 4 u - 2 (Frisvad 2011, "Importance sampling
// the Rayleigh phase function", JOSA A 28(12)). p is symmetric in mu, so the sign convention of
// wo does not matter.
#pragma once
#include "phase.h"

namespace hg {

struct RayleighPhase {
    HG_HD HG_INLINE static float eval(const PhaseRecord&, Vec3f wo, Vec3f wi) {
        float mu = dot(wo, wi);
        return (3.f / 16.f) * kInvPi * (1.f + mu * mu);
    }
    HG_HD HG_INLINE static float pdf(const PhaseRecord& r, Vec3f wo, Vec3f wi) { return eval(r, wo, wi); }
    HG_HD HG_INLINE static PhaseSample sample(const PhaseRecord&, Vec3f wo, Vec2f u) {
        float z = 4.f * u.x - 2.f;
        float a = cbrtf(z + sqrtf(z * z + 1.f));
        float mu = clamp(a - 1.f / a, -1.f, 1.f);
        return exact_phase_sample(direction_about(wo, mu, u.y), (3.f / 16.f) * kInvPi * (1.f + mu * mu));
    }
};
HG_REGISTER(phase, kPhaseRayleigh, 2, "rayleigh", RayleighPhase);

}  // namespace hg
