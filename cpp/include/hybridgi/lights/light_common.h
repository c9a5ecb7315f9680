// Light interface pieces shared by every light file.
#pragma once
#include <concepts>
#include "../core/sampling.h"
#include "../scene/scene_view.h"
#include "../textures/texture.h"

namespace hg {

// A sampled connection from a shading point x towards a light.
struct LightSample {
    Vec3f wi;      // unit direction x -> light
    float dist;    // distance to the sampled point
    Vec3f value;   // area: Le; point: I / d^2
    float pdf;     // solid-angle pdf (area) or the selection probability (delta)
    bool delta;    // point-like: no MIS with BSDF sampling
    Vec3f p, n;    // sampled point and its normal (n = 0 for point lights)
};

// A ray leaving a light (BDPT's light stage, Veach 1997 §10.2): the start of a
// light subpath. Each light file provides
//   sample_emission(s, l, u_pos, u_dir)   origin and direction with their densities
//   pdf_emission_dir(s, l, n, d)          solid-angle density of emitting along d
//   emitted(s, l, n, uv, d)               what leaves the light along d (radiance or intensity; uv: surface emitters' point)
//   pdf_emission_pos(s, l, p, n)          area density of the origin p (normal n; delta positions: 1)
// and a kind: finite lights emit from their own points; infinite ones (the
// environment, directional light) from a disk of the scene's bounding sphere
// that faces them, so for them the direction's density belongs to the vertex
// at infinity and the disk's density to the first hit (pbrt-v3's convention).
struct LightEmission {
    Vec3f p;        // origin
    Vec3f n;        // area: surface normal at p; point/spot: 0; infinite: unit direction towards the light
    Vec3f d;        // unit direction of travel
    Vec3f Le;       // area, environment: radiance; point, spot: intensity; directional: irradiance
    Vec2f uv;       // surface emitters: the surface uv at p (textured emission); others: 0
    float pdf_pos;  // area density of p (delta positions: 1; infinite: 1 / (pi r^2) on the disk)
    float pdf_dir;  // solid-angle density of d (delta directions: 1)
    bool valid;
};

// Diffuse surface emitters (area.h on triangle meshes, shape_area.h on shapes) begin their
// payloads with these fields, so a hit's emission is read without dispatching on the type.
// With a radiance texture the radiance is radiance x texel(uv) at the emitting point (Mitsuba 3's
// `area` with a textured `radiance`); sampling stays uniform by area, as Mitsuba's.
#define HG_SURFACE_EMITTER_FIELDS(F, H)                                                 \
    F(float, radiance, 3)         /* W/(m^2 sr); with a texture, the RGB factor on it */  \
    F(i32, radiance_texture, 1)   /* texture index, or -1 */
HG_LIGHT_PAYLOAD(SurfaceEmitter, HG_SURFACE_EMITTER_FIELDS);

// Whether a diffuse emitter of normal n sends light along w_out (both sides when two-sided).
HG_HD HG_INLINE bool emits_towards(const LightRecord& l, Vec3f n, Vec3f w_out) {
    return (l.flags & kLightTwoSided) ? true : dot(n, w_out) > 0.f;
}
HG_HD HG_INLINE bool emitter_textured(const LightRecord& l) {
    return light_payload<SurfaceEmitter>(l).radiance_texture >= 0;
}
// The radiance of a surface emitter (area or shape light) at surface uv, on its emitting side(s).
HG_HD HG_INLINE Vec3f surface_emitter_radiance(const SceneView& s, const LightRecord& l, Vec2f uv) {
    const SurfaceEmitter e = light_payload<SurfaceEmitter>(l);
    Vec3f L = vec3(e.radiance[0], e.radiance[1], e.radiance[2]);
    if (e.radiance_texture >= 0) {
        Rgba c = texture_lookup(s.textures, (u32)e.radiance_texture, uv);
        L = L * Vec3f{c.r, c.g, c.b};
    }
    return L;
}

enum LightKind : u32 {
    kLightKindDeltaPosition = 1u,   // point, spot: cannot be hit, not seen by the camera
    kLightKindDeltaDirection = 2u,  // directional: cannot be hit
    kLightKindInfinite = 4u,        // at infinity: environment, directional
};

// The disk of the scene's bounding sphere facing direction w (towards the
// light), centred on the sphere's tangent plane; rays start there along -w.
HG_HD HG_INLINE Vec3f infinite_emission_origin(const SceneView& s, Vec3f w, Vec2f u) {
    Frame f = Frame::from_normal(w);
    Vec2f q = square_to_uniform_disk_concentric(u);
    float r = s.scene_radius;
    return s.scene_center + w * r + (f.s * q.x + f.t * q.y) * r;
}
HG_HD HG_INLINE float infinite_emission_pdf_pos(const SceneView& s) {
    return 1.f / (kPi * s.scene_radius * s.scene_radius);
}

// Emission of an infinite light L (environment kinds): a direction as L::sample
// picks it (independent of the point), from the disk facing it.
template <class L>
HG_HD HG_INLINE LightEmission infinite_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f ud) {
    LightEmission e{};
    LightSample ls = L::sample(s, l, s.scene_center, ud);
    if (!(ls.pdf > 0.f)) return e;
    e.n = ls.wi;
    e.d = -ls.wi;
    e.p = infinite_emission_origin(s, e.n, up);
    e.Le = ls.value;
    e.pdf_pos = infinite_emission_pdf_pos(s);
    e.pdf_dir = ls.pdf;
    e.valid = true;
    return e;
}

// Diffuse emitters (mesh and shape area lights): a cosine-weighted direction
// about the normal n, either side with probability 1/2 when two-sided.
HG_HD HG_INLINE Vec3f sample_diffuse_emission_dir(u32 light_flags, Vec3f n, Vec2f ud, float* pdf) {
    float side_pdf = 1.f;
    if (light_flags & kLightTwoSided) {
        side_pdf = 0.5f;
        if (ud.x < 0.5f) { ud.x *= 2.f; } else { ud.x = 2.f * ud.x - 1.f; n = -n; }
        ud.x = minf(ud.x, 0x1.fffffep-1f);
    }
    Vec3f dl = square_to_cosine_hemisphere(ud);
    *pdf = square_to_cosine_hemisphere_pdf(dl) * side_pdf;
    return Frame::from_normal(n).to_world(dl);
}
HG_HD HG_INLINE float diffuse_emission_pdf_dir(u32 light_flags, Vec3f n, Vec3f d) {
    float c = dot(n, d);
    if (light_flags & kLightTwoSided) return 0.5f * fabsf(c) * kInvPi;
    return c > 0.f ? c * kInvPi : 0.f;
}

// A light's interface (static members), checked for every type in lights/light.h (LightInterface):
// sampling towards x and its solid-angle pdf, emission sampling for light paths
// and its densities, the radiance it emits, and its kind (kLightKind* bits).
template <class L>
concept LightInterface = requires(const SceneView& s, const LightRecord& l, Vec3f x, Vec3f p, Vec3f n, Vec3f w, Vec2f u) {
    { L::sample(s, l, x, u) } -> std::same_as<LightSample>;
    { L::pdf(s, l, x, p, n, w) } -> std::same_as<float>;
    { L::sample_emission(s, l, u, u) } -> std::same_as<LightEmission>;
    { L::pdf_emission_dir(s, l, n, w) } -> std::same_as<float>;
    { L::pdf_emission_pos(s, l, p, n) } -> std::same_as<float>;
    { L::emitted(s, l, n, u, w) } -> std::same_as<Vec3f>;
    { L::kind } -> std::convertible_to<u32>;
};

}  // namespace hg
