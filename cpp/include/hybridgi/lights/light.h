// Light dispatch and the paper's two-step light sampling (eq. 7): a light k
// from the discrete distribution p_L(k), then a point from p(y|k).
#pragma once
#include "../core/dispatch.h"
#include "environment.h"
#include "hybridgi/generated/light_list.h"  // every file with an HG_REGISTER(light, ...) line
#include <utility>

namespace hg {

template <u32... T> constexpr bool all_light_kinds(std::integer_sequence<u32, T...>) {
    return (LightInterface<typename LightOf<T>::type> && ...);
}
static_assert(all_light_kinds(std::make_integer_sequence<u32, kLightTypeCount>{}),
              "a light type lacks part of the interface in lights/light_common.h (LightInterface)");

// Whether light l lies wholly below the plane through x with normal n (every
// point p of it has dot(p - x, n) < 0), so that a reflection-only BSDF at x
// gets nothing from it. Types that cannot tell cheaply say false.
HG_HD HG_INLINE bool light_below_plane(const SceneView& s, const LightRecord& l, Vec3f x, Vec3f n) {
    return dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        using T = typename LightOf<decltype(tag)::value>::type;
        if constexpr (requires { T::below_plane(s, l, x, n); }) return T::below_plane(s, l, x, n);
        else return false;
    });
}

// A light by p_L(k), then a point on it. With `above` (a reflection-only BSDF's
// normal at x), a light wholly below that plane returns no sample (pdf 0)
// without being sampled: its contribution there is exactly zero anyway.
HG_HD HG_INLINE LightSample sample_light(const SceneView& s, Vec3f x, float u_select, Vec2f u,
                                         const Vec3f* above = nullptr) {
    float p_sel, u_rest;
    u32 k = s.light_select.sample(u_select, &p_sel, &u_rest);
    const LightRecord& l = s.lights[k];
    if (above && light_below_plane(s, l, x, *above)) return LightSample{};
    LightSample ls = dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        return LightOf<decltype(tag)::value>::type::sample(s, l, x, u);
    });
    ls.pdf *= p_sel;
    (void)u_rest;
    return ls;
}

// Light k itself (the `all` direct-lighting mode: no selection probability).
HG_HD HG_INLINE LightSample sample_light_k(const SceneView& s, u32 k, Vec3f x, Vec2f u, const Vec3f* above = nullptr) {
    const LightRecord& l = s.lights[k];
    if (above && light_below_plane(s, l, x, *above)) return LightSample{};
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

// ---- emission (BDPT light stage); the light is chosen by the caller with p_L(k).
HG_HD HG_INLINE u32 light_kind(const LightRecord& l) {
    return dispatch<kLightTypeCount>(l.type, [&](auto tag) { return LightOf<decltype(tag)::value>::type::kind; });
}
HG_HD HG_INLINE LightEmission sample_light_emission(const SceneView& s, u32 k, Vec2f u_pos, Vec2f u_dir) {
    const LightRecord& l = s.lights[k];
    return dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        return LightOf<decltype(tag)::value>::type::sample_emission(s, l, u_pos, u_dir);
    });
}
// Solid-angle density of light k emitting along d from a point of normal n.
HG_HD HG_INLINE float light_emission_pdf_dir(const SceneView& s, u32 k, Vec3f n, Vec3f d) {
    const LightRecord& l = s.lights[k];
    return dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        return LightOf<decltype(tag)::value>::type::pdf_emission_dir(s, l, n, d);
    });
}
// Area density of the emission origin p (normal n) on light k, selection excluded
// (shapes under a non-uniform map have a density that varies over the surface).
HG_HD HG_INLINE float light_emission_pdf_pos(const SceneView& s, u32 k, Vec3f p, Vec3f n) {
    const LightRecord& l = s.lights[k];
    return dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        return LightOf<decltype(tag)::value>::type::pdf_emission_pos(s, l, p, n);
    });
}
// Radiance (area, environment) or intensity (point, spot) leaving light k along d (surface
// emitters: from the point of normal n and surface uv).
HG_HD HG_INLINE Vec3f light_emitted(const SceneView& s, u32 k, Vec3f n, Vec2f uv, Vec3f d) {
    const LightRecord& l = s.lights[k];
    return dispatch<kLightTypeCount>(l.type, [&](auto tag) {
        return LightOf<decltype(tag)::value>::type::emitted(s, l, n, uv, d);
    });
}

}  // namespace hg
