// Light dispatch and the paper's two-step light sampling (eq. 7): a light k
// from the discrete distribution p_L(k), then a point from p(y|k).
#pragma once
#include "../core/dispatch.h"
#include "area.h"
#include "constant.h"
#include "directional.h"
#include "envmap.h"
#include "environment.h"
#include "point.h"
#include "shape_area.h"
#include "spot.h"
#include "sky.h"

namespace hg {

HG_HD HG_INLINE LightSample sample_light(const SceneView& s, Vec3f x, float u_select, Vec2f u) {
    float p_sel, u_rest;
    u32 k = s.light_select.sample(u_select, &p_sel, &u_rest);
    const LightRecord& l = s.lights[k];
    LightSample ls = dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        return LightOf<decltype(tag)::value>::type::sample(s, l, x, u);
    });
    ls.pdf *= p_sel;
    (void)u_rest;
    return ls;
}

// Light k itself (the `all` direct-lighting mode: no selection probability).
HG_HD HG_INLINE LightSample sample_light_k(const SceneView& s, u32 k, Vec3f x, Vec2f u) {
    const LightRecord& l = s.lights[k];
    return dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        return LightOf<decltype(tag)::value>::type::sample(s, l, x, u);
    });
}

// pdf (solid angle, selection included) that sample_light picks point p on light k from x.
// With `all_lights` (every light sampled at every vertex) there is no selection.
HG_HD HG_INLINE float light_pdf(const SceneView& s, u32 k, Vec3f x, Vec3f p, Vec3f n, Vec3f w,
                                bool all_lights = false) {
    const LightRecord& l = s.lights[k];
    float pa = dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        return LightOf<decltype(tag)::value>::type::pdf(s, l, x, p, n, w);
    });
    return all_lights ? pa : pa * s.light_select.pmf(k);
}

}  // namespace hg
