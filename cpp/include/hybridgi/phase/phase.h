// Phase functions of participating media (issue #17): a closed set, one file per type, each
// registered by its HG_REGISTER(phase, ...) line; dispatch in phase/phases.h.
// Convention (pbrt-v4 §11.3, Mitsuba 3): wo and wi both point away from the scattering point
// (wo towards the previous vertex), so forward scattering is wi = -wo and the scattering
// angle theta has cos theta = -dot(wo, wi). Each type provides
//   eval(r, wo, wi)   p(wo, wi) in 1/sr, normalised over the sphere of wi
//   pdf(r, wo, wi)    the solid-angle density of sample() (equal to eval for every type here)
//   sample(r, wo, u)  wi, weight = p / pdf, pdf
#pragma once
#include <concepts>
#include "../core/math.h"
#include "../core/record_fields.h"
// PhaseType: generated from the HG_REGISTER line of each phase file.
#include "hybridgi/generated/phase_types.h"

namespace hg {

// Parameters by type: isotropic: -; henyey_greenstein: p[0] = g; rayleigh: -;
// two_lobe_hg: p[0] = g1, p[1] = g2, p[2] = weight of the g1 lobe.
#define HG_PHASE_RECORD_FIELDS(F, H) \
    F(u32, type, 1)                  \
    F(float, p, 3)
struct PhaseRecord { HG_PHASE_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(PhaseRecord) == 16, "PhaseRecord layout");

struct PhaseSample {
    Vec3f wi;
    float weight;  // p / pdf (1 when sampled exactly)
    float pdf;     // solid angle
    bool valid;
};

// A phase function's interface, checked for every registered type in phase/phases.h.
template <class P>
concept PhaseFunction = requires(const PhaseRecord& r, Vec3f wo, Vec3f wi, Vec2f u) {
    { P::eval(r, wo, wi) } -> std::same_as<float>;
    { P::pdf(r, wo, wi) } -> std::same_as<float>;
    { P::sample(r, wo, u) } -> std::same_as<PhaseSample>;
};

constexpr float kInv4Pi = 0.07957747154594766788f;

// The unit vector at angle theta (cosine cos_t) from `axis`, at azimuth phi = 2 pi u about it.
HG_HD HG_INLINE Vec3f direction_about(Vec3f axis, float cos_t, float u) {
    cos_t = clamp(cos_t, -1.f, 1.f);
    float sin_t = sqrtf(maxf(0.f, 1.f - cos_t * cos_t)), phi = 2.f * kPi * u;
    return Frame::from_normal(axis).to_world({sin_t * cosf(phi), sin_t * sinf(phi), cos_t});
}

// A sample of a phase function that is sampled exactly (pdf = p, weight 1).
HG_HD HG_INLINE PhaseSample exact_phase_sample(Vec3f wi, float pdf) {
    PhaseSample s;
    s.wi = wi;
    s.pdf = pdf;
    s.valid = pdf > 0.f;
    s.weight = s.valid ? 1.f : 0.f;
    return s;
}

}  // namespace hg
