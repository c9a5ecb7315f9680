// Spot light (Mitsuba 3's `spot`): a point light of intensity I (W/sr) along
// its axis, full intensity inside the beam angle, falling off linearly in
// angle to zero at the cutoff angle.
#pragma once
#include "light_common.h"

namespace hg {

struct SpotLight {
    HG_HD HG_INLINE static float falloff(const LightRecord& l, float cos_t) {
        if (cos_t <= l.cos_cutoff) return 0.f;
        float ang = acosf(minf(cos_t, 1.f));
        return ang <= l.beam ? 1.f : (l.cutoff - ang) / (l.cutoff - l.beam);
    }
    HG_HD HG_INLINE static LightSample sample(const SceneView&, const LightRecord& l, Vec3f x, Vec2f) {
        LightSample ls{};
        ls.p = vec3(l.position[0], l.position[1], l.position[2]);
        Vec3f d = ls.p - x;
        float d2 = dot(d, d);
        ls.dist = sqrtf(d2);
        if (!(ls.dist > 0.f)) return ls;
        ls.wi = d / ls.dist;
        float f = falloff(l, -dot(ls.wi, vec3(l.direction[0], l.direction[1], l.direction[2])));
        ls.value = vec3(l.value[0], l.value[1], l.value[2]) * (f / d2);
        ls.pdf = 1.f;
        ls.delta = true;
        return ls;
    }
    HG_HD HG_INLINE static float pdf(const SceneView&, const LightRecord&, Vec3f, Vec3f, Vec3f, Vec3f) { return 0.f; }
};

template <> struct LightOf<kLightSpot> { using type = SpotLight; };

}  // namespace hg
