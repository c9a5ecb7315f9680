// The isotropic phase function, p = 1 / (4 pi), sampled uniformly on the sphere (pbrt-v4 §A.5.4).
#pragma once
#include "phase.h"

namespace hg {

struct IsotropicPhase {
    HG_HD HG_INLINE static float eval(const PhaseRecord&, Vec3f, Vec3f) { return kInv4Pi; }
    HG_HD HG_INLINE static float pdf(const PhaseRecord&, Vec3f, Vec3f) { return kInv4Pi; }
    HG_HD HG_INLINE static PhaseSample sample(const PhaseRecord&, Vec3f, Vec2f u) {
        float z = 1.f - 2.f * u.x, r = sqrtf(maxf(0.f, 1.f - z * z)), phi = 2.f * kPi * u.y;
        return exact_phase_sample({r * cosf(phi), r * sinf(phi), z}, kInv4Pi);
    }
};
HG_REGISTER(phase, kPhaseIsotropic, 0, "isotropic", IsotropicPhase);

}  // namespace hg
