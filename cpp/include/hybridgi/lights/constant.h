// Constant environment (Mitsuba 3's `constant`): radiance L from every
// direction at infinity. Sampled uniformly over the sphere, pdf 1 / (4 pi);
// also reached by rays that escape the scene, combined with BSDF sampling by MIS.
#pragma once
#include "light_common.h"
#if !HG_DEVICE_CODE
#include "light_setup.h"  // host-only setup() below
#endif

namespace hg {

#define HG_CONSTANT_LIGHT_FIELDS(F, H) \
    F(float, radiance, 3) /* W/(m^2 sr), from every direction */
HG_LIGHT_PAYLOAD(ConstantPayload, HG_CONSTANT_LIGHT_FIELDS);

struct ConstantLight {
    using Payload = ConstantPayload;
    HG_HD HG_INLINE static Vec3f radiance_of(const LightRecord& l) {
        const Payload q = light_payload<Payload>(l);
        return vec3(q.radiance[0], q.radiance[1], q.radiance[2]);
    }
    HG_HD HG_INLINE static LightSample sample(const SceneView&, const LightRecord& l, Vec3f, Vec2f u) {
        LightSample ls{};
        float z = 1.f - 2.f * u.x, r = sqrtf(maxf(0.f, 1.f - z * z)), phi = 2.f * kPi * u.y;
        ls.wi = {r * cosf(phi), r * sinf(phi), z};
        ls.dist = kInf;
        ls.value = radiance_of(l);
        ls.pdf = 0.25f * kInvPi;
        ls.delta = false;
        return ls;
    }
    HG_HD HG_INLINE static float pdf(const SceneView&, const LightRecord&, Vec3f, Vec3f, Vec3f, Vec3f) { return 0.25f * kInvPi; }
    // What an escaping ray in direction w sees (environment.h), and light sampling's density there.
    HG_HD HG_INLINE static Vec3f radiance(const SceneView&, const LightRecord& l, Vec3f) { return radiance_of(l); }
    HG_HD HG_INLINE static float pdf_dir(const SceneView&, const LightRecord&, Vec3f) { return 0.25f * kInvPi; }

    // Emission (BDPT): a direction as sample() picks it, from the disk facing it.
    static constexpr u32 kind = kLightKindInfinite;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f ud) {
        return infinite_emission<ConstantLight>(s, l, up, ud);
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord&, Vec3f, Vec3f) { return 0.25f * kInvPi; }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView&, const LightRecord& l, Vec3f, Vec2f, Vec3f) { return radiance_of(l); }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView& s, const LightRecord&, Vec3f, Vec3f) { return infinite_emission_pdf_pos(s); }
#if !HG_DEVICE_CODE
    // Host setup: the environment; L over the sphere of directions into the bounding sphere.
    static double setup(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
        claim_environment(k, out);
        float r = in.scene_radius;
        return 4 * kPi * kPi * r * r * rgb_sum(light_payload<Payload>(l).radiance);
    }
#endif
};

HG_REGISTER(light, kLightConstant, 4, "constant", ConstantLight);

}  // namespace hg
