// Diffuse area light on a non-triangle shape (sphere, disk, rectangle, ...):
// radiance Le on the side the shape's normal faces (both with two_sided).
// Points come from the shape's own sampler (shapes/shape.h): solid-angle
// sampling where the kind has one (the sphere's cone), else uniform by area.
// Light paths (BDPT) start uniformly by object area with the exact world
// density of the map (world_area_pdf), in a cosine-weighted direction.
#pragma once
#include "area.h"  // AreaLight::emits_towards
#include "light_common.h"
#include "../shapes/shape.h"

namespace hg {

struct ShapeAreaLight {
    HG_HD HG_INLINE static LightSample sample(const SceneView& s, const LightRecord& l, Vec3f x, Vec2f u) {
        LightSample ls{};
        const ShapeRecord& r = s.bvh.shapes[l.shape];
        ShapeLightSample ss;
        if (!shape_sample(r, shape_data_of(s.bvh, r), x, u, &ss)) return ls;
        ls.p = ss.p;
        ls.n = ss.n;
        Vec3f d = ls.p - x;
        ls.dist = length(d);
        if (!(ls.dist > 0.f)) return ls;
        ls.wi = d / ls.dist;
        bool front = dot(ls.n, ls.wi) < 0.f;
        if (!(front || (l.flags & kLightTwoSided))) return ls;
        ls.pdf = ss.pdf;
        ls.value = vec3(l.value[0], l.value[1], l.value[2]);
        ls.delta = false;
        return ls;
    }

    HG_HD HG_INLINE static float pdf(const SceneView& s, const LightRecord& l, Vec3f x, Vec3f p, Vec3f n, Vec3f w) {
        const ShapeRecord& r = s.bvh.shapes[l.shape];
        return shape_pdf(r, shape_data_of(s.bvh, r), x, p, n, w);
    }

    static constexpr u32 kind = 0;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f ud) {
        LightEmission e{};
        const ShapeRecord& r = s.bvh.shapes[l.shape];
        if (!shape_sample_area(r, shape_data_of(s.bvh, r), up, &e.p, &e.n, &e.pdf_pos)) return e;
        e.d = sample_diffuse_emission_dir(l.flags, e.n, ud, &e.pdf_dir);
        e.Le = vec3(l.value[0], l.value[1], l.value[2]);
        e.valid = e.pdf_dir > 0.f && e.pdf_pos > 0.f;
        return e;
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord& l, Vec3f n, Vec3f d) {
        return diffuse_emission_pdf_dir(l.flags, n, d);
    }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView&, const LightRecord& l, Vec3f n, Vec3f d) {
        return AreaLight::emits_towards(l, n, d) ? vec3(l.value[0], l.value[1], l.value[2]) : vec3(0.f);
    }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView& s, const LightRecord& l, Vec3f, Vec3f n) {
        const ShapeRecord& r = s.bvh.shapes[l.shape];
        return shape_pdf_area(r, shape_data_of(s.bvh, r), n);
    }
};

HG_REGISTER(light, kLightShape, 7, "shape", ShapeAreaLight);

}  // namespace hg
