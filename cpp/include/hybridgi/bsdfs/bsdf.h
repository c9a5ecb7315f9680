// BSDF dispatch over the closed set of material types.
#pragma once
#include "bsdf_common.h"
#include "../core/dispatch.h"
#include "diffuse.h"

namespace hg {

struct Bsdf {
    HG_HD HG_INLINE static Vec3f eval(const MaterialRecord& m, Vec3f wo, Vec3f wi) {
        return dispatch<kBsdfTypeCount>(m.type, [&](auto tag) { return BsdfOf<decltype(tag)::value>::type::eval(m, wo, wi); });
    }
    HG_HD HG_INLINE static float pdf(const MaterialRecord& m, Vec3f wo, Vec3f wi) {
        return dispatch<kBsdfTypeCount>(m.type, [&](auto tag) { return BsdfOf<decltype(tag)::value>::type::pdf(m, wo, wi); });
    }
    HG_HD HG_INLINE static BsdfSample sample(const MaterialRecord& m, Vec3f wo, Vec2f u) {
        return dispatch<kBsdfTypeCount>(m.type, [&](auto tag) { return BsdfOf<decltype(tag)::value>::type::sample(m, wo, u); });
    }
};

}  // namespace hg
