// Dispatch over the closed set of phase functions (one file each, phase/phase.h).
#pragma once
#include <utility>
#include "../core/dispatch.h"
#include "hybridgi/generated/phase_list.h"  // every file with an HG_REGISTER(phase, ...) line

namespace hg {

template <u32... T> constexpr bool all_phases(std::integer_sequence<u32, T...>) {
    return (PhaseFunction<typename PhaseOf<T>::type> && ...);
}
static_assert(all_phases(std::make_integer_sequence<u32, kPhaseTypeCount>{}),
              "a phase function lacks eval, pdf or sample (PhaseFunction, phase/phase.h)");

struct Phase {
    HG_HD HG_INLINE static float eval(const PhaseRecord& r, Vec3f wo, Vec3f wi) {
        return dispatch<kPhaseTypeCount>(r.type, [&](auto t) { return PhaseOf<decltype(t)::value>::type::eval(r, wo, wi); });
    }
    HG_HD HG_INLINE static float pdf(const PhaseRecord& r, Vec3f wo, Vec3f wi) {
        return dispatch<kPhaseTypeCount>(r.type, [&](auto t) { return PhaseOf<decltype(t)::value>::type::pdf(r, wo, wi); });
    }
    HG_HD HG_INLINE static PhaseSample sample(const PhaseRecord& r, Vec3f wo, Vec2f u) {
        return dispatch<kPhaseTypeCount>(r.type, [&](auto t) { return PhaseOf<decltype(t)::value>::type::sample(r, wo, u); });
    }
};

}  // namespace hg
