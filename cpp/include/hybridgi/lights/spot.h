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

#define HG_SPOT_LIGHT_FIELDS(F, H)                                           \
    F(float, position, 3)   /* world */                                      \
    F(float, axis, 3)       /* the beam's axis (unit, world) */              \
    F(float, intensity, 3)  /* W/sr on the axis */                           \
    F(float, cos_cutoff, 1) /* cosine of the cutoff angle */                 \
    F(float, cutoff, 1)     /* cutoff angle (radians): zero beyond */        \
    F(float, beam, 1)       /* beam angle (radians): full intensity inside */
HG_LIGHT_PAYLOAD(SpotPayload, HG_SPOT_LIGHT_FIELDS);

struct SpotLight {
    using Payload = SpotPayload;
    HG_HD HG_INLINE static float falloff(const Payload& q, float cos_t) {
        if (cos_t <= q.cos_cutoff) return 0.f;
        float ang = acosf(minf(cos_t, 1.f));
        return ang <= q.beam ? 1.f : (q.cutoff - ang) / (q.cutoff - q.beam);
    }
    HG_HD HG_INLINE static Vec3f axis(const Payload& q) { return vec3(q.axis[0], q.axis[1], q.axis[2]); }
    HG_HD HG_INLINE static Vec3f intensity(const Payload& q) { return vec3(q.intensity[0], q.intensity[1], q.intensity[2]); }
    HG_HD HG_INLINE static LightSample sample(const SceneView&, const LightRecord& l, Vec3f x, Vec2f) {
        const Payload q = light_payload<Payload>(l);
        LightSample ls{};
        ls.p = vec3(q.position[0], q.position[1], q.position[2]);
        Vec3f d = ls.p - x;
        float d2 = dot(d, d);
        ls.dist = sqrtf(d2);
        if (!(ls.dist > 0.f)) return ls;
        ls.wi = d / ls.dist;
        float f = falloff(q, -dot(ls.wi, axis(q)));
        ls.value = intensity(q) * (f / d2);
        ls.pdf = 1.f;
        ls.delta = true;
        return ls;
    }
    HG_HD HG_INLINE static float pdf(const SceneView&, const LightRecord&, Vec3f, Vec3f, Vec3f, Vec3f) { return 0.f; }

    // Emission (BDPT): uniformly over the cone of the cutoff angle.
    static constexpr u32 kind = kLightKindDeltaPosition;
    HG_HD HG_INLINE static float cone_pdf(const Payload& q) { return 1.f / (2.f * kPi * (1.f - q.cos_cutoff)); }
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView&, const LightRecord& l, Vec2f, Vec2f u) {
        const Payload q = light_payload<Payload>(l);
        LightEmission e{};
        e.p = vec3(q.position[0], q.position[1], q.position[2]);
        e.n = vec3(0.f);
        float ct = 1.f - u.x * (1.f - q.cos_cutoff), st = sqrtf(maxf(0.f, 1.f - ct * ct)), phi = 2.f * kPi * u.y;
        Vec3f a = axis(q);
        e.d = Frame::from_normal(a).to_world({st * cosf(phi), st * sinf(phi), ct});
        e.Le = intensity(q) * falloff(q, dot(e.d, a));
        e.pdf_pos = 1.f;
        e.pdf_dir = cone_pdf(q);
        e.valid = true;
        return e;
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord& l, Vec3f, Vec3f d) {
        const Payload q = light_payload<Payload>(l);
        return dot(d, axis(q)) > q.cos_cutoff ? cone_pdf(q) : 0.f;
    }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView&, const LightRecord& l, Vec3f, Vec2f, Vec3f d) {
        const Payload q = light_payload<Payload>(l);
        return intensity(q) * falloff(q, dot(d, axis(q)));
    }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView&, const LightRecord&, Vec3f, Vec3f) { return 1.f; }
#if !HG_DEVICE_CODE
    // Host setup: I times the falloff's solid angle, 2 pi (1 - (sin c - sin b) / (c - b)) for the
    // linear falloff from b to c.
    static double setup(LightRecord& l, u32 k, const LightSetupInputs&, LightSetup*) {
        const Payload q = light_payload<Payload>(l);
        // A numerical guard (Python's SpotLightKernel reports bad angles, naming them): beam > cutoff
        // would give a negative falloff and power, cutoff 0 a zero-width cone.
        light_require(q.cutoff > 0.f && q.beam >= 0.f && q.beam <= q.cutoff, light_name(k) + ": spot angles out of range");
        double c = q.cutoff, b = q.beam;
        double sa = c - b > 1e-6 ? 2 * kPi * (1 - (std::sin(c) - std::sin(b)) / (c - b)) : 2 * kPi * (1 - std::cos(c));
        return sa * rgb_sum(q.intensity);
    }
#endif
};

HG_REGISTER(light, kLightSpot, 2, "spot", SpotLight);

}  // namespace hg
