// Diffuse area light on a non-triangle shape (sphere, disk, rectangle, ...):
// radiance Le on the side the shape's normal faces (both with two_sided).
// Points come from the shape's own sampler (shapes/shape.h): solid-angle
// sampling where the kind has one (the sphere's cone), else uniform by area.
#pragma once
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
};

template <> struct LightOf<kLightShape> { using type = ShapeAreaLight; };

}  // namespace hg
