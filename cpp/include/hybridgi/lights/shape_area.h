// Diffuse area light on a non-triangle shape (sphere, disk, rectangle, ...):
// radiance Le on the side the shape's normal faces (both with two_sided).
// Points come from the shape's own sampler (shapes/shape.h): solid-angle
// sampling where the kind has one (the sphere's cone), else uniform by area.
// Light paths (BDPT) start uniformly by object area with the exact world
// density of the map (world_area_pdf), in a cosine-weighted direction.
#pragma once
#include "area.h"  // AreaLight::emits_towards
#include "light_common.h"
#if !HG_DEVICE_CODE
#include "light_setup.h"  // host-only setup() below
#endif
#include <cmath>
#include "../shapes/shape.h"

namespace hg {

#define HG_SHAPE_LIGHT_FIELDS(F, H)                                                     \
    HG_SURFACE_EMITTER_FIELDS(F, H) /* first: light_common.h */                           \
    F(u32, shape, 1)  /* the emitting shape: index into SceneView::bvh.shapes */            \
    H(float, area, 1) /* world surface area, for the power (the core) */
HG_LIGHT_PAYLOAD(ShapePayload, HG_SHAPE_LIGHT_FIELDS);
static_assert(offsetof(ShapePayload, radiance) == offsetof(SurfaceEmitter, radiance), "shape: the emitter fields first");

struct ShapeAreaLight {
    using Payload = ShapePayload;
    HG_HD HG_INLINE static u32 shape_of(const LightRecord& l) { return light_payload<Payload>(l).shape; }
    HG_HD HG_INLINE static LightSample sample(const SceneView& s, const LightRecord& l, Vec3f x, Vec2f u) {
        LightSample ls{};
        const ShapeRecord& r = s.bvh.shapes[shape_of(l)];
        ShapeLightSample ss{};
        if (!(l.flags & kLightTwoSided) && shape_behind_plane(r, x)) return ls;  // it faces away from x
        if (!shape_sample(r, shape_data_of(s.bvh, r), x, u, &ss, emitter_textured(l))) return ls;
        ls.p = ss.p;
        ls.n = ss.n;
        Vec3f d = ls.p - x;
        ls.dist = length(d);
        if (!(ls.dist > 0.f)) return ls;
        ls.wi = d / ls.dist;
        bool front = dot(ls.n, ls.wi) < 0.f;
        if (!(front || (l.flags & kLightTwoSided))) return ls;
        ls.pdf = ss.pdf;
        ls.value = surface_emitter_radiance(s, l, ss.uv);
        ls.delta = false;
        return ls;
    }

    // Wholly below the plane through x with normal n (light.h: light_below_plane).
    HG_HD HG_INLINE static bool below_plane(const SceneView& s, const LightRecord& l, Vec3f x, Vec3f n) {
        return shape_below_plane(s.bvh.shapes[shape_of(l)], x, n);
    }

    HG_HD HG_INLINE static float pdf(const SceneView& s, const LightRecord& l, Vec3f x, Vec3f p, Vec3f n, Vec3f w) {
        const ShapeRecord& r = s.bvh.shapes[shape_of(l)];
        return shape_pdf(r, shape_data_of(s.bvh, r), x, p, n, w);
    }

    static constexpr u32 kind = 0;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f ud) {
        LightEmission e{};
        const ShapeRecord& r = s.bvh.shapes[shape_of(l)];
        if (!shape_sample_area(r, shape_data_of(s.bvh, r), up, &e.p, &e.n, &e.pdf_pos, emitter_textured(l) ? &e.uv : nullptr))
            return e;
        e.d = sample_diffuse_emission_dir(l.flags, e.n, ud, &e.pdf_dir);
        e.Le = surface_emitter_radiance(s, l, e.uv);
        e.valid = e.pdf_dir > 0.f && e.pdf_pos > 0.f;
        return e;
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord& l, Vec3f n, Vec3f d) {
        return diffuse_emission_pdf_dir(l.flags, n, d);
    }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView& s, const LightRecord& l, Vec3f n, Vec2f uv, Vec3f d) {
        return emits_towards(l, n, d) ? surface_emitter_radiance(s, l, uv) : vec3(0.f);
    }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView& s, const LightRecord& l, Vec3f, Vec3f n) {
        const ShapeRecord& r = s.bvh.shapes[shape_of(l)];
        return shape_pdf_area(r, shape_data_of(s.bvh, r), n);
    }
#if !HG_DEVICE_CODE
    // Host setup: world area (exact for similarities, |det|^(2/3)-scaled otherwise; used only for
    // the power-proportional choice). Kinds without area sampling (quadrics, Bezier patches,
    // isosurfaces, SDFs, fractals) emit only where rays hit them: not selectable for light
    // sampling (weight 0, so their light-sampling density is 0 and MIS gives the BSDF-sampled hit
    // full weight), and power 0 for the same reason.
    static double setup(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
        Payload q = light_payload<Payload>(l);
        light_require(q.shape < in.num_shapes && in.shapes[q.shape].light == (i32)k,
                      light_name(k) + ": shape index does not point back to this light");
        const ShapeRecord& r = in.shapes[q.shape];
        q.area = shape_object_area(r, in.shape_data + r.data_offset) * std::pow(std::fabs(det3(r.to_world)), 2.f / 3.f);
        set_light_payload(l, q);
        out->samplable[k] = q.area > 0.f;
        light_require(q.radiance_texture < 0 || !(q.area > 0.f) || shape_has_uv_at(r.type),
                      light_name(k) + ": this shape kind cannot give the uv of a sampled point (no textured emission)");
        const float L = (float)emitter_radiance_sum(q.radiance, q.radiance_texture, in.textures, k);
        return q.area * L * kPi * ((l.flags & kLightTwoSided) ? 2 : 1);
    }
#endif
};

HG_REGISTER(light, kLightShape, 7, "shape", ShapeAreaLight);

}  // namespace hg
