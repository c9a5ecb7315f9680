// Diffuse area light on a triangle mesh. A point is chosen by the conditional
// density p(y|k) (paper eq. 7): a triangle with probability proportional to
// its area, then uniformly on it, i.e. pdf_A = 1 / A_k.
#pragma once
#include "light_common.h"
#if !HG_DEVICE_CODE
#include "light_setup.h"  // host-only setup() below
#endif
#include "../shapes/triangle.h"

namespace hg {

struct AreaLight {
    HG_HD HG_INLINE static bool emits_towards(const LightRecord& l, Vec3f n, Vec3f w_out) {
        return (l.flags & kLightTwoSided) ? true : dot(n, w_out) > 0.f;
    }

    // A uniform point on the light (density 1 / area): a triangle by its area
    // (the light's CDF), then a uniform point in it; n its geometric normal.
    HG_HD HG_INLINE static void sample_point(const SceneView& s, const LightRecord& l, Vec2f u, Vec3f* p, Vec3f* n) {
        DiscreteView tris{s.light_tri_cdf + l.cdf_offset, l.tri_count};
        float pmf, ux;
        u32 k = tris.sample(u.x, &pmf, &ux);
        u32 prim = s.light_tris[l.tri_offset + k];
        const u32* idx = s.indices + 3 * (u64)prim;
        Vec3f v0 = s.positions[idx[0]], v1 = s.positions[idx[1]], v2 = s.positions[idx[2]];
        float b1, b2;
        *p = sample_triangle(v0, v1, v2, {ux, u.y}, &b1, &b2);
        *n = normalize(cross(v1 - v0, v2 - v0));
    }

    HG_HD HG_INLINE static LightSample sample(const SceneView& s, const LightRecord& l, Vec3f x, Vec2f u) {
        LightSample ls{};
        sample_point(s, l, u, &ls.p, &ls.n);
        Vec3f d = ls.p - x;
        float d2 = dot(d, d);
        ls.dist = sqrtf(d2);
        if (!(ls.dist > 0.f)) return ls;
        ls.wi = d / ls.dist;
        float cos_l = -dot(ls.n, ls.wi);
        if (!emits_towards(l, ls.n, -ls.wi) || cos_l == 0.f) return ls;
        ls.pdf = d2 / (fabsf(cos_l) * l.area);
        ls.value = vec3(l.value[0], l.value[1], l.value[2]);
        ls.delta = false;
        return ls;
    }

    // Emission (BDPT): a point by area as in sample(), a direction cosine-weighted
    // about the normal (either side with probability 1/2 when two-sided).
    static constexpr u32 kind = 0;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f ud) {
        LightEmission e{};
        sample_point(s, l, up, &e.p, &e.n);
        e.d = sample_diffuse_emission_dir(l.flags, e.n, ud, &e.pdf_dir);
        e.pdf_pos = 1.f / l.area;
        e.Le = vec3(l.value[0], l.value[1], l.value[2]);
        e.valid = e.pdf_dir > 0.f;
        return e;
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord& l, Vec3f n, Vec3f d) {
        return diffuse_emission_pdf_dir(l.flags, n, d);
    }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView&, const LightRecord& l, Vec3f n, Vec3f d) {
        return emits_towards(l, n, d) ? vec3(l.value[0], l.value[1], l.value[2]) : vec3(0.f);
    }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView&, const LightRecord& l, Vec3f, Vec3f) { return 1.f / l.area; }

    // Solid-angle pdf of reaching point p (normal n) on this light from x along w.
    HG_HD HG_INLINE static float pdf(const SceneView&, const LightRecord& l, Vec3f x, Vec3f p, Vec3f n, Vec3f w) {
        Vec3f d = p - x;
        float cos_l = fabsf(dot(n, w));
        return cos_l > 0.f ? dot(d, d) / (cos_l * l.area) : 0.f;
    }
#if !HG_DEVICE_CODE
    // Host setup: total area and the CDF over the light's triangles (p(y|k)).
    static double setup(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
        light_require((size_t)l.tri_offset + l.tri_count <= in.num_light_tris && l.tri_count > 0,
                      light_name(k) + ": triangle range out of bounds");
        const Vec3f* P = in.positions;
        const u32* I = in.indices;
        std::vector<double> areas(l.tri_count);
        double total = 0;
        for (u32 i = 0; i < l.tri_count; ++i) {
            u32 t = in.light_tris[l.tri_offset + i];
            light_require(t < in.num_tris && in.tri_material[t] != 0xffffffffu, light_name(k) + ": bad triangle index");
            areas[i] = triangle_area(P[I[3 * t]], P[I[3 * t + 1]], P[I[3 * t + 2]]);
            total += areas[i];
        }
        light_require(total > 0, light_name(k) + ": emitting mesh has zero area");
        l.area = (float)total;
        l.cdf_offset = (u32)out->cdf.size();
        auto c = normalized_cdf(areas);
        out->cdf.insert(out->cdf.end(), c.begin(), c.end());
        return total * value_sum(l) * kPi * ((l.flags & kLightTwoSided) ? 2 : 1);
    }
#endif
};

HG_REGISTER(light, kLightArea, 0, "area", AreaLight);

}  // namespace hg
