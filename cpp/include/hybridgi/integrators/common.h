// What every integrator shares: its parameters, the one function that turns a
// BVH hit into a surface record, the shading frame and material at a surface
// point, and ray queries with the alpha cut-out filter.
#pragma once
#include "../bsdfs/bsdf.h"
#include "../core/records.h"
#include "../core/sampler.h"
#include "../lights/light.h"
#include "../shapes/surface.h"

namespace hg {

enum IntegratorFlags : u32 {
    kPathNoAbsorption = 1u,  // component choice without eq. 16's absorption event
    kPathAllLights = 2u,     // direct lighting `all`: one shadow ray per light (paper §3.1.4), else `one`
    kBdptBalance = 4u,       // BDPT MIS: balance heuristic (default: power, beta = 2)
    kBdptNoMis = 8u,         // test hook: only strategy (strategy_s, strategy_t), unweighted
    kHideEmitters = 16u,     // emitters seen directly by the camera are black (Mitsuba's hide_emitters)
};

struct IntegratorParams {
    u32 type;          // IntegratorType
    i32 max_depth;     // longest path in edges, Mitsuba's meaning (1 = emitters seen directly); -1 = no limit
    i32 rr_depth;      // first depth with Russian roulette
    u32 flags;         // IntegratorFlags
    i32 light_length;  // BDPT: most light-subpath vertices s (0 = light stage off)
    i32 eye_length;    // BDPT: most eye-subpath vertices t, the camera included
    i32 strategy_s, strategy_t;  // with kBdptNoMis
    u32 sampler;       // SamplerType (core/sampler.h)
    float step;        // dvr: ray-marching step in voxels of each medium's grid (integrators/dvr.h)
};

// Megakernel integrators (one work item per camera sample) provide
//   static Vec3f radiance(scene, ray, rng, params, rays)
// in IntegratorOf<type>; BDPT runs as stages instead (bdpt.h). The AOVs are not theirs: the drivers
// add them by one walk for every integrator (aov.h).

// The surface at a hit, whatever its kind, is surface_at() (shapes/surface.h).

// The closest-hit filter also starts loading what mesh_surface reads of each
// nearer triangle it sees (its indices, material and light), so those misses
// overlap the rest of the traversal instead of following it (CPU only).
struct ClosestHitFilter {
    AlphaFilter alpha;
    HG_HD HG_INLINE bool operator()(u32 prim, float b1, float b2) const {
#if !HG_DEVICE_CODE && defined(__GNUC__)
        if (!is_shape_prim(prim)) {
            __builtin_prefetch(alpha.s->indices + 3 * (u64)prim);
            __builtin_prefetch(alpha.s->tri_material + prim);
            __builtin_prefetch(alpha.s->tri_light + prim);
        }
#endif
        return alpha(prim, b1, b2);
    }
};
// The ray hash only matters to alpha cut-outs; six splitmix rounds per ray
// were about 9% of a Cornell box render (perf) that has none.
HG_HD HG_OUTLINE bool trace_closest(const SceneView& s, const Ray& r, Hit* h) {
    return intersect_closest(s.bvh, r, h, ClosestHitFilter{AlphaFilter{&s, s.any_alpha ? hash_ray(r) : 0u}});
}
HG_HD HG_OUTLINE bool trace_occluded(const SceneView& s, const Ray& r) {
    return intersect_any(s.bvh, r, AlphaFilter{&s, s.any_alpha ? hash_ray(r) : 0u});
}
// Closest hits of a packet of coherent rays (camera rays of a pixel tile), each with the filter
// trace_closest gives it; hits[k].prim is kInvalidPrim where ray k hits nothing.
HG_HD HG_INLINE void trace_closest_packet(const SceneView& s, const RayPacket& p, Hit* hits) {
    intersect_closest_packet(s.bvh, p, hits, [&](int k) { return AlphaFilter{&s, s.any_alpha ? hash_ray(p.ray(k)) : 0u}; });
}
// Occlusion of a packet of coherent rays (as trace_occluded per ray); bit k set: ray k is blocked.
HG_HD HG_INLINE u32 trace_occluded_packet(const SceneView& s, const RayPacket& p) {
    return intersect_any_packet(s.bvh, p, [&](int k) { return AlphaFilter{&s, s.any_alpha ? hash_ray(p.ray(k)) : 0u}; });
}

// The material and the local shading frame at a surface point. w_side picks
// the side of a two-sided material (the direction the point is seen from);
// the side is the unperturbed normal's (Mitsuba's twosided outside a bump map).
struct ShadingPoint {
    MaterialView m;
    Frame fr;
    Vec3f ns0;  // shading normal before the normal/bump map, on w_side's side
    const MaterialRecord* mr;
    // Factor on the BSDF towards wi (world, the light side in the radiance
    // convention) for perturbed normals (shapes/mesh.h): 1 without a map.
    HG_HD HG_INLINE float normal_factor(Vec3f wi) const { return perturbed_normal_factor(*mr, ns0, fr.n, wi); }
    // The plane below which no light can add anything here: the shading
    // normal when the material only reflects (its eval needs wi.z > 0), else
    // none (nullptr). Passed to sample_direct_light.
    HG_HD HG_INLINE const Vec3f* cull_normal() const { return material_reflection_only(m) ? &fr.n : nullptr; }
};

HG_HD HG_INLINE ShadingPoint shading_point(const SceneView& s, const SurfaceHit& sh, Vec3f w_side) {
    ShadingPoint sp;
    const MaterialRecord& mr = s.materials[sh.material];
    sp.mr = &mr;
    sp.m = material_at(mr, s.components, s.textures, sh.uv);
    sp.ns0 = sh.ns;
    if ((mr.flags & kMaterialTwoSided) && dot(sp.ns0, w_side) < 0.f) sp.ns0 = -sp.ns0;
    const Vec3f ns = perturbed_normal(s, mr, sh, sp.ns0, w_side);
    sp.fr = Frame::from_normal(ns);
    if (mr.flags & kMaterialAnisotropic) {
        // Anisotropic lobes are oriented by the surface parametrisation
        // (dp/du), as in Mitsuba 3; the frame from the normal alone is arbitrary.
        Vec3f dpdu, dpdv;
        if (surface_tangents(s, sh, &dpdu, &dpdv)) {
            Vec3f t = dpdu - ns * dot(ns, dpdu);
            float tl = length(t);
            if (tl > 0.f) { sp.fr.s = t / tl; sp.fr.t = cross(ns, sp.fr.s); sp.fr.n = ns; }
        }
    }
    return sp;
}

// A shadow ray from surface point p (normal ng, extra offset eps) to a light sample.
HG_HD HG_INLINE Ray shadow_ray_to(Vec3f p, Vec3f ng, float eps, const LightSample& ls) {
    Ray sr;
    sr.o = offset_origin(p, ng, ls.wi, eps);
    sr.d = ls.wi;
    sr.tmax = kInf;
    if (ls.dist != kInf) {  // aim at the sample from the offset origin (Mitsuba's spawn_ray_to)
        Vec3f d = ls.p - sr.o;
        float dist = length(d);
        sr.d = d / dist;
        sr.tmax = dist * (1.f - kShadowEpsilon);
    }
    return sr;
}

// Russian roulette (Mitsuba 3's rule): survive with q = min(score, 0.95) and
// divide the throughput by q; false when the path ends. score: the path
// tracer's max(beta) times the eta^2 product (so refraction is not culled),
// or for BDPT's light subpaths max(beta) relative to the emitted throughput.
HG_HD HG_INLINE bool russian_roulette(float score, float u, Vec3f* beta) {
    const float q = minf(score, 0.95f);
    if (!(u < q)) return false;
    *beta = *beta / q;
    return true;
}

// Shadow rays per vertex for direct lighting (paper §3.1.4): one per light
// (`all`), or one to a light picked by p_L(k) (`one`: all lights as one
// logical light, eq. 7), and the k-th of those samples at p.
HG_HD HG_INLINE u32 direct_light_count(const SceneView& s, bool all_lights) {
    return all_lights ? s.num_lights : (s.num_lights > 0 ? 1u : 0u);
}
// With `above` (ShadingPoint::cull_normal), lights wholly below that plane are
// not sampled; the random numbers are drawn all the same, so every other
// sample, and the image, stay as they were.
HG_HD HG_INLINE LightSample sample_direct_light(const SceneView& s, u32 k, Vec3f p, bool all_lights, Sampler& rng,
                                                const Vec3f* above = nullptr) {
    if (all_lights) {
        Vec2f ul = rng.next_2d();
        return sample_light_k(s, k, p, ul, above);
    }
    float usel = rng.next_float();
    Vec2f ul = rng.next_2d();
    return sample_light(s, p, usel, ul, above);
}

// Direct lighting by the light strategy alone (no BSDF sampling to combine
// with): what ray casting and Whitted ray tracing use at every non-delta
// surface. `one` or `all` lights as in the path tracer (paper §3.1.4).
HG_HD HG_INLINE Vec3f direct_lighting(const SceneView& s, const SurfaceHit& sh, const ShadingPoint& sp, Vec3f wo,
                                      Sampler& rng, bool all_lights, u32* rays) {
    Vec3f L = vec3(0.f);
    const u32 n = direct_light_count(s, all_lights);
    const Vec3f* cull = sp.cull_normal();
    for (u32 k = 0; k < n; ++k) {
        const LightSample ls = sample_direct_light(s, k, sh.p, all_lights, rng, cull);
        if (!(ls.pdf > 0.f) || is_black(ls.value)) continue;
        Vec3f f = material_eval(sp.m, wo, sp.fr.to_local(ls.wi)) * sp.normal_factor(ls.wi);
        if (is_black(f)) continue;
        ++*rays;
        if (!trace_occluded(s, shadow_ray_to(sh.p, sh.ng, sh.eps, ls))) L += f * ls.value / ls.pdf;
    }
    return L;
}

// What an escaping ray sees: the environment light (no MIS weight).
HG_HD HG_INLINE Vec3f environment(const SceneView& s, Vec3f d) {
    return s.env_light >= 0 ? env_radiance(s, s.lights[s.env_light], d) : vec3(0.f);
}

// Emission of the surface towards the viewer (w_out points away from it).
HG_HD HG_INLINE Vec3f surface_emission(const SceneView& s, const SurfaceHit& sh, Vec3f w_out) {
    if (sh.light < 0) return vec3(0.f);
    const LightRecord& l = s.lights[sh.light];
    return emits_towards(l, sh.ng, w_out) ? surface_emitter_radiance(s, l, sh.uv) : vec3(0.f);
}

}  // namespace hg
