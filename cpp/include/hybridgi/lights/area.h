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

#define HG_AREA_LIGHT_FIELDS(F, H)                                                         \
    HG_SURFACE_EMITTER_FIELDS(F, H) /* first: light_common.h */                              \
    F(u32, tri_offset, 1) /* the light's first entry in light_tris */                        \
    F(u32, tri_count, 1)  /* its number of triangles */                                      \
    H(float, area, 1)     /* total surface area (the core) */                                \
    H(u32, cdf_offset, 1) /* first of tri_count + 1 CDF entries in light_tri_cdf (the core) */
HG_LIGHT_PAYLOAD(AreaPayload, HG_AREA_LIGHT_FIELDS);
static_assert(offsetof(AreaPayload, radiance) == offsetof(SurfaceEmitter, radiance), "area: the emitter fields first");

struct AreaLight {
    using Payload = AreaPayload;
    HG_HD HG_INLINE static bool emits_towards(const LightRecord& l, Vec3f n, Vec3f w_out) {
        return hg::emits_towards(l, n, w_out);
    }

    // A uniform point on the light (density 1 / area): a triangle by its area
    // (the light's CDF), then a uniform point in it; n its geometric normal; with
    // want_uv, its surface uv as mesh_surface gives it at a hit (vertex uvs
    // interpolated by the barycentrics, or the barycentrics themselves).
    HG_HD HG_INLINE static void sample_point(const SceneView& s, const Payload& q, Vec2f u, Vec3f* p, Vec3f* n,
                                             bool want_uv = false, Vec2f* uv = nullptr) {
        DiscreteView tris{s.light_tri_cdf + q.cdf_offset, q.tri_count};
        float pmf, ux;
        u32 k = tris.sample(u.x, &pmf, &ux);
        u32 prim = s.light_tris[q.tri_offset + k];
        const u32* idx = s.indices + 3 * (u64)prim;
        Vec3f v0 = s.positions[idx[0]], v1 = s.positions[idx[1]], v2 = s.positions[idx[2]];
        float b1, b2;
        *p = sample_triangle(v0, v1, v2, {ux, u.y}, &b1, &b2);
        *n = normalize(cross(v1 - v0, v2 - v0));
        if (want_uv) {
            *uv = {b1, b2};
            if (s.uvs) {
                float b0 = 1.f - b1 - b2;
                Vec2f a = s.uvs[idx[0]], b = s.uvs[idx[1]], c = s.uvs[idx[2]];
                *uv = {a.x * b0 + b.x * b1 + c.x * b2, a.y * b0 + b.y * b1 + c.y * b2};
            }
        }
    }

    HG_HD HG_INLINE static LightSample sample(const SceneView& s, const LightRecord& l, Vec3f x, Vec2f u) {
        const Payload q = light_payload<Payload>(l);
        LightSample ls{};
        Vec2f uv{0.f, 0.f};
        sample_point(s, q, u, &ls.p, &ls.n, q.radiance_texture >= 0, &uv);
        Vec3f d = ls.p - x;
        float d2 = dot(d, d);
        ls.dist = sqrtf(d2);
        if (!(ls.dist > 0.f)) return ls;
        ls.wi = d / ls.dist;
        float cos_l = -dot(ls.n, ls.wi);
        if (!emits_towards(l, ls.n, -ls.wi) || cos_l == 0.f) return ls;
        ls.pdf = d2 / (fabsf(cos_l) * q.area);
        ls.value = surface_emitter_radiance(s, l, uv);
        ls.delta = false;
        return ls;
    }

    // Emission (BDPT): a point by area as in sample(), a direction cosine-weighted
    // about the normal (either side with probability 1/2 when two-sided).
    static constexpr u32 kind = 0;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f ud) {
        const Payload q = light_payload<Payload>(l);
        LightEmission e{};
        sample_point(s, q, up, &e.p, &e.n, q.radiance_texture >= 0, &e.uv);
        e.d = sample_diffuse_emission_dir(l.flags, e.n, ud, &e.pdf_dir);
        e.pdf_pos = 1.f / q.area;
        e.Le = surface_emitter_radiance(s, l, e.uv);
        e.valid = e.pdf_dir > 0.f;
        return e;
    }
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView&, const LightRecord& l, Vec3f n, Vec3f d) {
        return diffuse_emission_pdf_dir(l.flags, n, d);
    }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView& s, const LightRecord& l, Vec3f n, Vec2f uv, Vec3f d) {
        return emits_towards(l, n, d) ? surface_emitter_radiance(s, l, uv) : vec3(0.f);
    }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView&, const LightRecord& l, Vec3f, Vec3f) {
        return 1.f / light_payload<Payload>(l).area;
    }

    // Solid-angle pdf of reaching point p (normal n) on this light from x along w.
    HG_HD HG_INLINE static float pdf(const SceneView&, const LightRecord& l, Vec3f x, Vec3f p, Vec3f n, Vec3f w) {
        Vec3f d = p - x;
        float cos_l = fabsf(dot(n, w));
        return cos_l > 0.f ? dot(d, d) / (cos_l * light_payload<Payload>(l).area) : 0.f;
    }
#if !HG_DEVICE_CODE
    // Host setup: total area and the CDF over the light's triangles (p(y|k)).
    static double setup(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
        Payload q = light_payload<Payload>(l);
        light_require((size_t)q.tri_offset + q.tri_count <= in.num_light_tris && q.tri_count > 0,
                      light_name(k) + ": triangle range out of bounds");
        const Vec3f* P = in.positions;
        const u32* I = in.indices;
        std::vector<double> areas(q.tri_count);
        double total = 0;
        for (u32 i = 0; i < q.tri_count; ++i) {
            u32 t = in.light_tris[q.tri_offset + i];
            light_require(t < in.num_tris && in.tri_material[t] != 0xffffffffu, light_name(k) + ": bad triangle index");
            areas[i] = triangle_area(P[I[3 * t]], P[I[3 * t + 1]], P[I[3 * t + 2]]);
            total += areas[i];
        }
        light_require(total > 0, light_name(k) + ": emitting mesh has zero area");
        q.area = (float)total;
        q.cdf_offset = (u32)out->cdf.size();
        set_light_payload(l, q);
        auto c = normalized_cdf(areas);
        out->cdf.insert(out->cdf.end(), c.begin(), c.end());
        return total * emitter_radiance_sum(q.radiance, q.radiance_texture, in.textures, k) * kPi *
               ((l.flags & kLightTwoSided) ? 2 : 1);
    }
#endif
};

HG_REGISTER(light, kLightArea, 0, "area", AreaLight);

}  // namespace hg
