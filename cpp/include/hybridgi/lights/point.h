// Isotropic point light with intensity I (W/sr): irradiance I cos / d^2.
#pragma once
#include "light_common.h"
#if !HG_DEVICE_CODE
#include "light_setup.h"  // host-only setup() below
#endif

namespace hg {

#define HG_POINT_LIGHT_FIELDS(F, H) \
    F(float, position, 3)  /* world */ \
    F(float, intensity, 3) /* W/sr */
HG_LIGHT_PAYLOAD(PointPayload, HG_POINT_LIGHT_FIELDS);

struct PointLight {
    using Payload = PointPayload;
    HG_HD HG_INLINE static LightSample sample(const SceneView&, const LightRecord& l, Vec3f x, Vec2f) {
        const Payload q = light_payload<Payload>(l);
        LightSample ls{};
        ls.p = vec3(q.position[0], q.position[1], q.position[2]);
        ls.n = vec3(0.f);
        Vec3f d = ls.p - x;
        float d2 = dot(d, d);
        ls.dist = sqrtf(d2);
        if (!(ls.dist > 0.f)) return ls;
        ls.wi = d / ls.dist;
        ls.value = vec3(q.intensity[0], q.intensity[1], q.intensity[2]) / d2;
        ls.pdf = 1.f;
        ls.delta = true;
        return ls;
    }
    HG_HD HG_INLINE static float pdf(const SceneView&, const LightRecord&, Vec3f, Vec3f, Vec3f, Vec3f) { return 0.f; }

    // Emission (BDPT): uniformly over the sphere of directions.
    static constexpr u32 kind = kLightKindDeltaPosition;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView&, const LightRecord& l, Vec2f, Vec2f u) {
        const Payload q = light_payload<Payload>(l);
        LightEmission e{};
        e.p = vec3(q.position[0], q.position[1], q.position[2]);
        e.n = vec3(0.f);
        float z = 1.f - 2.f * u.x, r = sqrtf(maxf(0.f, 1.f - z * z)), phi = 2.f * kPi * u.y;
        e.d = {r * cosf(phi), r * sinf(phi), z};
        e.Le = vec3(q.intensity[0], q.intensity[1], q.intensity[2]);
        e.pdf_pos = 1.f;
        e.pdf_dir = 0.25f * kInvPi;
        e.valid = true;
        return e;
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord&, Vec3f, Vec3f) { return 0.25f * kInvPi; }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView&, const LightRecord& l, Vec3f, Vec2f, Vec3f) {
        const Payload q = light_payload<Payload>(l);
        return vec3(q.intensity[0], q.intensity[1], q.intensity[2]);
    }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView&, const LightRecord&, Vec3f, Vec3f) { return 1.f; }
#if !HG_DEVICE_CODE
    // Host setup (lights/light_setup.h): I times the sphere's 4 pi.
    static double setup(LightRecord& l, u32, const LightSetupInputs&, LightSetup*) {
        return 4 * kPi * rgb_sum(light_payload<Payload>(l).intensity);
    }
#endif
};

HG_REGISTER(light, kLightPoint, 1, "point", PointLight);

}  // namespace hg
