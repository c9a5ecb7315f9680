// Directional light (Mitsuba 3's `directional`): parallel light of irradiance
// E (W/m^2, on a surface facing it) travelling along `direction`, from
// infinitely far away; a delta light reached only by next-event estimation.
#pragma once
#include "light_common.h"
#if !HG_DEVICE_CODE
#include "light_setup.h"  // host-only setup() below
#endif

namespace hg {

#define HG_DIRECTIONAL_LIGHT_FIELDS(F, H) \
    F(float, direction, 3)  /* of travel (unit, world) */ \
    F(float, irradiance, 3) /* W/m^2 on a surface facing the light */
HG_LIGHT_PAYLOAD(DirectionalPayload, HG_DIRECTIONAL_LIGHT_FIELDS);

struct DirectionalLight {
    using Payload = DirectionalPayload;
    HG_HD HG_INLINE static LightSample sample(const SceneView&, const LightRecord& l, Vec3f, Vec2f) {
        const Payload q = light_payload<Payload>(l);
        LightSample ls{};
        ls.wi = -vec3(q.direction[0], q.direction[1], q.direction[2]);
        ls.dist = kInf;  // shadow rays go to infinity
        ls.value = vec3(q.irradiance[0], q.irradiance[1], q.irradiance[2]);
        ls.pdf = 1.f;
        ls.delta = true;
        return ls;
    }
    HG_HD HG_INLINE static float pdf(const SceneView&, const LightRecord&, Vec3f, Vec3f, Vec3f, Vec3f) { return 0.f; }

    // Emission (BDPT): parallel rays from the disk facing the light.
    static constexpr u32 kind = kLightKindDeltaDirection | kLightKindInfinite;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f) {
        const Payload q = light_payload<Payload>(l);
        LightEmission e{};
        e.d = vec3(q.direction[0], q.direction[1], q.direction[2]);
        e.n = -e.d;
        e.p = infinite_emission_origin(s, e.n, up);
        e.Le = vec3(q.irradiance[0], q.irradiance[1], q.irradiance[2]);
        e.pdf_pos = infinite_emission_pdf_pos(s);
        e.pdf_dir = 1.f;
        e.valid = true;
        return e;
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord&, Vec3f, Vec3f) { return 0.f; }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView&, const LightRecord& l, Vec3f, Vec2f, Vec3f) {
        const Payload q = light_payload<Payload>(l);
        return vec3(q.irradiance[0], q.irradiance[1], q.irradiance[2]);
    }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView& s, const LightRecord&, Vec3f, Vec3f) { return infinite_emission_pdf_pos(s); }
#if !HG_DEVICE_CODE
    // Host setup: the power crossing the scene's bounding disk.
    static double setup(LightRecord& l, u32, const LightSetupInputs& in, LightSetup*) {
        float r = in.scene_radius;
        return kPi * r * r * rgb_sum(light_payload<Payload>(l).irradiance);
    }
#endif
};

HG_REGISTER(light, kLightDirectional, 3, "directional", DirectionalLight);

}  // namespace hg
