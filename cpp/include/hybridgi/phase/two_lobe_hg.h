// A mixture of two Henyey-Greenstein lobes, p = w HG(g1) + (1 - w) HG(g2), the usual fit of
// forward-and-back scattering (clouds, Kattawar 1975, JQSRT 15(9)); sampled by choosing a lobe
// with probability w, 1 - w, so the pdf is the mixture itself (pbrt-v4 §14.1.1's one-sample model).
#pragma once
#include "henyey_greenstein.h"

namespace hg {

struct TwoLobeHgPhase {
    HG_HD HG_INLINE static float eval(const PhaseRecord& r, Vec3f wo, Vec3f wi) {
        float mu = dot(wo, wi), w = r.p[2];
        return w * henyey_greenstein(mu, r.p[0]) + (1.f - w) * henyey_greenstein(mu, r.p[1]);
    }
    HG_HD HG_INLINE static float pdf(const PhaseRecord& r, Vec3f wo, Vec3f wi) { return eval(r, wo, wi); }
    HG_HD HG_INLINE static PhaseSample sample(const PhaseRecord& r, Vec3f wo, Vec2f u) {
        float w = r.p[2], pdf;
        bool first = u.x < w;
        // reuse u.x: rescaled to [0, 1) within the chosen lobe's share
        float ux = first ? u.x / w : (u.x - w) / (1.f - w);
        Vec3f wi = sample_henyey_greenstein(wo, first ? r.p[0] : r.p[1], {minf(ux, 0x1.fffffep-1f), u.y}, &pdf);
        return exact_phase_sample(wi, eval(r, wo, wi));
    }
};
HG_REGISTER(phase, kPhaseTwoLobeHg, 3, "two_lobe_hg", TwoLobeHgPhase);

}  // namespace hg
