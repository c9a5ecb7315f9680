// Unidirectional path tracer (paper §2.3): next-event estimation with the
// two-step light choice (eq. 7), BSDF importance sampling for the indirect
// part (eq. 8) through the material's component choice (eqs. 15-16), both
// combined by multiple importance sampling with the power heuristic (Veach
// 1997), and Russian roulette. max_depth has Mitsuba's meaning: 1 = emitters
// seen directly, 2 = direct lighting, ...; -1 = no limit.
// In the pipeline's terms (paper §3) this is the view stage with the light
// stage switched off, run as one kernel per sample (a "megakernel"; see
// docs/integrators.md for why it is not split into wavefront stages on the CPU).
#pragma once
#include "common.h"

namespace hg {

// first: the camera ray's closest hit when the driver traced it (in a packet; prim kInvalidPrim: a miss).
HG_HD HG_INLINE Vec3f path_trace(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& pp, u32* rays,
                                 const Hit* first = nullptr) {
    Vec3f L = vec3(0.f), beta = vec3(1.f);
    float prev_bsdf_pdf = 1.f;
    bool prev_delta = true;  // camera rays see emitters with full weight
    float eta_scale = 1.f;   // product of eta^2 over refractions
    Vec3f prev_p = ray.o;
    const u32 max_depth = pp.max_depth < 0 ? 0xffffffffu : (u32)pp.max_depth;
    const bool absorb = (pp.flags & kPathNoAbsorption) == 0;
    const bool all_lights = (pp.flags & kPathAllLights) != 0;
    const bool hide = (pp.flags & kHideEmitters) != 0;
    for (u32 depth = 0;; ++depth) {
        Hit h;
        ++*rays;
        const bool found = depth == 0 && first ? (h = *first).prim != kInvalidPrim : trace_closest(s, ray, &h);
        if (!found) {
            if (s.env_light >= 0 && !(hide && depth == 0)) {  // the environment, MIS-weighted against its light sampling
                const LightRecord& l = s.lights[s.env_light];
                float w = 1.f;
                if (!prev_delta) {
                    float pl = env_pdf(s, l, ray.d) * (all_lights ? 1.f : s.light_select.pmf((u32)s.env_light));
                    w = power_heuristic(prev_bsdf_pdf, pl);
                }
                L += beta * env_radiance(s, l, ray.d) * w;
            }
            break;
        }
        SurfaceHit sh = surface_at(s, ray, h);
        Vec3f wo_world = -ray.d;

        // Emission reached by the previous BSDF sample (or the camera).
        if (sh.light >= 0 && !(hide && depth == 0)) {
            const LightRecord& l = s.lights[sh.light];
            if (AreaLight::emits_towards(l, sh.ng, wo_world)) {
                Vec3f Le = surface_emitter_radiance(s, l, sh.uv);
                float w = 1.f;
                if (!prev_delta)
                    w = power_heuristic(prev_bsdf_pdf, light_pdf(s, (u32)sh.light, prev_p, sh.p, sh.ng, ray.d, all_lights));
                L += beta * Le * w;
            }
        }
        if (depth + 1 >= max_depth) break;

        const ShadingPoint sp = shading_point(s, sh, wo_world);
        const MaterialView& m = sp.m;
        const Frame& fr = sp.fr;
        Vec3f wo = fr.to_local(wo_world);

        // Next-event estimation: `one` (all lights as one logical light, eq. 7:
        // a light by p_L(k), one shadow ray) or `all` (one shadow ray per light,
        // contributions summed), paper §3.1.4.
        const u32 n_sampled = direct_light_count(s, all_lights);
        const Vec3f* cull = sp.cull_normal();
        for (u32 k = 0; k < n_sampled; ++k) {
            LightSample ls = sample_direct_light(s, k, sh.p, all_lights, rng, cull);
            if (ls.pdf > 0.f && !is_black(ls.value)) {
                Vec3f wi = fr.to_local(ls.wi);
                // Every component's term, each MIS-weighted against its own sampling.
                Vec3f f = material_eval_mis(m, wo, wi, beta, ls.delta ? 0.f : ls.pdf, absorb) *
                          sp.normal_factor(ls.wi);
                if (!is_black(f)) {
                    ++*rays;
                    if (!trace_occluded(s, shadow_ray_to(sh.p, sh.ng, sh.eps, ls))) L += beta * f * ls.value / ls.pdf;
                }
            }
        }

        // BSDF sampling for the indirect part: one of N components or absorption (eq. 16).
        float usel = rng.next_float();
        Vec2f ub = rng.next_2d();
        MaterialSample bs = material_sample(m, wo, beta, usel, ub, rng.next_float(), absorb);
        Vec3f wi_world = fr.to_world(bs.wi);
        bs.weight *= sp.normal_factor(wi_world);
        if (bs.absorbed || is_black(bs.weight)) break;
        beta *= bs.weight;
        eta_scale *= bs.eta * bs.eta;
        prev_bsdf_pdf = bs.pdf;
        prev_delta = bs.delta;
        prev_p = sh.p;

        // Russian roulette from rr_depth bounces on (same rule as Mitsuba 3,
        // with the IOR scaling so radiance through refraction is not culled).
        if ((i32)(depth + 1) >= pp.rr_depth && !russian_roulette(max_component(beta) * eta_scale, rng.next_float(), &beta))
            break;
        ray = spawn_ray(sh, wi_world);
    }
    return L;
}

struct PathIntegrator {
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p, u32* rays) {
        return path_trace(s, ray, rng, p, rays);
    }
    // The same with the camera ray's closest hit traced by the driver (a packet of a pixel tile).
    HG_HD HG_INLINE static Vec3f radiance_from(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p,
                                               u32* rays, const Hit& first) {
        return path_trace(s, ray, rng, p, rays, &first);
    }
};
HG_REGISTER(integrator, kIntegratorPath, 2, "path", PathIntegrator);

}  // namespace hg
