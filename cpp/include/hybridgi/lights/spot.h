// Spot light (Mitsuba 3's `spot`): a point light of intensity I (W/sr) along
// its axis, full intensity inside the beam angle, falling off linearly in
// angle to zero at the cutoff angle.
#pragma once
#include "light_common.h"
#if !HG_DEVICE_CODE
#include "light_setup.h"  // host-only setup() below
#endif
#include <cmath>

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

    // Emission (BDPT): uniformly over the cone of the cutoff angle.
    static constexpr u32 kind = kLightKindDeltaPosition;
    HG_HD HG_INLINE static float cone_pdf(const LightRecord& l) { return 1.f / (2.f * kPi * (1.f - l.cos_cutoff)); }
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView&, const LightRecord& l, Vec2f, Vec2f u) {
        LightEmission e{};
        e.p = vec3(l.position[0], l.position[1], l.position[2]);
        e.n = vec3(0.f);
        float ct = 1.f - u.x * (1.f - l.cos_cutoff), st = sqrtf(maxf(0.f, 1.f - ct * ct)), phi = 2.f * kPi * u.y;
        Vec3f axis = vec3(l.direction[0], l.direction[1], l.direction[2]);
        e.d = Frame::from_normal(axis).to_world({st * cosf(phi), st * sinf(phi), ct});
        e.Le = vec3(l.value[0], l.value[1], l.value[2]) * falloff(l, dot(e.d, axis));
        e.pdf_pos = 1.f;
        e.pdf_dir = cone_pdf(l);
        e.valid = true;
        return e;
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord& l, Vec3f, Vec3f d) {
        return dot(d, vec3(l.direction[0], l.direction[1], l.direction[2])) > l.cos_cutoff ? cone_pdf(l) : 0.f;
    }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView&, const LightRecord& l, Vec3f, Vec3f d) {
        return vec3(l.value[0], l.value[1], l.value[2]) * falloff(l, dot(d, vec3(l.direction[0], l.direction[1], l.direction[2])));
    }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView&, const LightRecord&, Vec3f, Vec3f) { return 1.f; }
#if !HG_DEVICE_CODE
    // Host setup: I times the falloff's solid angle, 2 pi (1 - (sin c - sin b) / (c - b)) for the
    // linear falloff from b to c.
    static double setup(LightRecord& l, u32 k, const LightSetupInputs&, LightSetup*) {
        light_require(l.cutoff > 0.f && l.beam >= 0.f && l.beam <= l.cutoff, light_name(k) + ": spot angles out of range");
        double c = l.cutoff, b = l.beam;
        double sa = c - b > 1e-6 ? 2 * kPi * (1 - (std::sin(c) - std::sin(b)) / (c - b)) : 2 * kPi * (1 - std::cos(c));
        return sa * value_sum(l);
    }
#endif
};

HG_REGISTER(light, kLightSpot, 2, "spot", SpotLight);

}  // namespace hg
