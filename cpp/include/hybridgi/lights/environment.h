// What a ray escaping the scene sees: the one environment light (SceneView::env_light; the
// infinite kinds: constant, envmap, sky), and the solid-angle pdf with which light sampling picks
// that direction on it (selection excluded), for MIS. Each infinite light type provides
// radiance(s, l, w) and pdf_dir(s, l, w); they are found through the light registry.
#pragma once
#include "../core/dispatch.h"
#include "hybridgi/generated/light_list.h"  // every file with an HG_REGISTER(light, ...) line

namespace hg {

HG_HD HG_INLINE Vec3f env_radiance(const SceneView& s, const LightRecord& l, Vec3f w) {
    return dispatch<kLightTypeCount>(l.type, [&](auto t) -> Vec3f {
        using L = typename LightOf<decltype(t)::value>::type;
        if constexpr (L::kind == kLightKindInfinite) return L::radiance(s, l, w);
        else return vec3(0.f);
    });
}
HG_HD HG_INLINE float env_pdf(const SceneView& s, const LightRecord& l, Vec3f w) {
    return dispatch<kLightTypeCount>(l.type, [&](auto t) -> float {
        using L = typename LightOf<decltype(t)::value>::type;
        if constexpr (L::kind == kLightKindInfinite) return L::pdf_dir(s, l, w);
        else return 0.f;
    });
}

}  // namespace hg
