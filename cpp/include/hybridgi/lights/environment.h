// What a ray escaping the scene sees: the one environment light (constant,
// envmap or sky; SceneView::env_light), and the solid-angle pdf with which
// light sampling picks that direction on it (selection excluded), for MIS.
#pragma once
#include "constant.h"
#include "envmap.h"
#include "sky.h"

namespace hg {

HG_HD HG_INLINE Vec3f env_radiance(const SceneView& s, const LightRecord& l, Vec3f w) {
    if (l.type == kLightEnvmap) return EnvmapLight::radiance(s, l, w);
    if (l.type == kLightSky) return SkyLight::radiance(s, l, w);
    return {l.value[0], l.value[1], l.value[2]};
}
HG_HD HG_INLINE float env_pdf(const SceneView& s, const LightRecord& l, Vec3f w) {
    if (l.type == kLightEnvmap) return EnvmapLight::pdf_dir(s, l, w);
    if (l.type == kLightSky) return SkyLight::pdf_dir(s, l, w);
    return 0.25f * kInvPi;
}

}  // namespace hg
