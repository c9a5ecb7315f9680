// Whitted ray tracing (paper §3: the light stage off and secondary rays only
// for ideal reflection and refraction). At every surface: its emission, and
// direct lighting by the light strategy alone (eq. 7) through the non-delta
// components; then the path goes on only through a delta component (mirror,
// conductor, smooth dielectric). Non-delta surfaces therefore get direct light
// only: no diffuse or glossy interreflection, no caustics. The delta component
// is chosen as in path tracing (eq. 16, one component or absorption), and a
// dielectric's reflection or refraction by its Fresnel term, so the recursion
// tree is estimated by one branch per sample instead of both (unbiased for
// Whitted's model); choosing a non-delta component ends the path. max_depth
// counts edges as for the path tracer; Russian roulette from rr_depth.
//
// With media or null boundaries (issue #17; docs/integrators.md, "Whitted ray tracing"): every
// segment of the delta chain is followed as raycast's primary ray (fast_media_segment: delta
// tracking with the medium's emission; at a scattering collision single scattering by light
// sampling alone, and the path ends), media entered and left by the interior/exterior of the
// boundaries the chain crosses, null boundaries crossed without a vertex, and direct lighting at
// surfaces through media (surface_light_sampling). A medium scattering counts as a real vertex for
// max_depth, as in volpath.
#pragma once
#include "common.h"
#include "volpath.h"

namespace hg {

struct WhittedIntegrator {
    // The same with the camera ray's closest hit traced by the driver (a packet of a pixel tile).
    HG_HD HG_INLINE static Vec3f radiance_from(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p,
                                               u32* rays, const Hit& first) {
        return radiance(s, ray, rng, p, rays, &first);
    }
    // first: the camera ray's closest hit if the driver traced it (scenes with media trace their own).
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p, u32* rays,
                                          const Hit* first = nullptr) {
        if (s.any_null || s.media.count) return radiance_media(s, ray, rng, p, rays);
        Vec3f L = vec3(0.f), beta = vec3(1.f);
        float eta_scale = 1.f;
        const u32 max_depth = p.max_depth < 0 ? 0xffffffffu : (u32)p.max_depth;
        const bool absorb = (p.flags & kPathNoAbsorption) == 0;
        const bool all_lights = (p.flags & kPathAllLights) != 0;
        const bool hide = (p.flags & kHideEmitters) != 0;
        for (u32 depth = 0;; ++depth) {
            Hit h{};
            ++*rays;
            const bool found = depth == 0 && first ? (h = *first).prim != kInvalidPrim : trace_closest(s, ray, &h);
            if (!found) {
                if (!(hide && depth == 0)) L += beta * environment(s, ray.d);
                break;
            }
            const SurfaceHit sh = surface_at(s, ray, h);
            const Vec3f wo_world = -ray.d;
            if (!(hide && depth == 0)) L += beta * surface_emission(s, sh, wo_world);
            if (depth + 1 >= max_depth) break;
            const ShadingPoint sp = shading_point(s, sh, wo_world);
            const Vec3f wo = sp.fr.to_local(wo_world);
            L += beta * direct_lighting(s, sh, sp, wo, rng, all_lights, rays);

            // Continue through a delta component only.
            float usel = rng.next_float();
            Vec2f ub = rng.next_2d();
            MaterialSample bs = material_sample(sp.m, wo, beta, usel, ub, rng.next_float(), absorb);
            if (bs.absorbed || !bs.delta) break;
            Vec3f wi_world = sp.fr.to_world(bs.wi);
            bs.weight *= sp.normal_factor(wi_world);
            if (is_black(bs.weight)) break;
            beta *= bs.weight;
            eta_scale *= bs.eta * bs.eta;
            if ((i32)(depth + 1) >= p.rr_depth &&
                !russian_roulette(max_component(beta) * eta_scale, rng.next_float(), &beta))
                break;
            ray = spawn_ray(sh, wi_world);
        }
        return L;
    }

    // Scenes with media or null boundaries: the loop above with each segment through media and
    // volpath's path weights (w.beta / average(w.r_u) is the RGB throughput).
    HG_HD HG_INLINE static Vec3f radiance_media(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p,
                                                u32* rays) {
        Vec3f L = vec3(0.f);
        PathWeights w = path_weights_start();
        float eta_scale = 1.f;
        const u32 max_depth = p.max_depth < 0 ? 0xffffffffu : (u32)p.max_depth;
        const bool absorb = (p.flags & kPathNoAbsorption) == 0;
        const bool all_lights = (p.flags & kPathAllLights) != 0;
        const bool hide = (p.flags & kHideEmitters) != 0;
        const u32 hero = s.media.count ? (u32)minf(rng.next_float() * 3.f, 2.f) : 0u;  // as volpath
        i32 medium = s.camera_medium;
        for (u32 depth = 0;; ++depth) {  // depth: real vertices before this segment
            const bool show = !(hide && depth == 0);
            Hit h{};
            SurfaceHit sh{};
            // a vertex on this segment is the (depth + 1)-th: direct light from it needs one more edge
            const u32 end = fast_media_segment(s, ray, medium, hero, w, rng, depth + 1 < max_depth, show, all_lights, L, &h,
                                               &sh, rays);
            if (end == kFastEscape) {
                if (show) L += w.beta * environment(s, ray.d) / average(w.r_u);
                break;
            }
            if (end != kFastSurface) break;
            const Vec3f wo_world = -ray.d;
            if (show) L += w.beta * surface_emission(s, sh, wo_world) / average(w.r_u);
            if (depth + 1 >= max_depth) break;
            const ShadingPoint sp = shading_point(s, sh, wo_world);
            const Vec3f wo = sp.fr.to_local(wo_world);
            L += surface_light_sampling(s, sh, sp, wo, medium, hero, w, rng, all_lights, rays);

            float usel = rng.next_float();
            Vec2f ub = rng.next_2d();
            MaterialSample bs = material_sample(sp.m, wo, w.beta, usel, ub, rng.next_float(), absorb);
            if (bs.absorbed || !bs.delta) break;
            Vec3f wi_world = sp.fr.to_world(bs.wi);
            bs.weight *= sp.normal_factor(wi_world);
            if (is_black(bs.weight)) break;
            w.beta *= bs.weight;  // a delta lobe: the same density for every channel, r_u unchanged
            eta_scale *= bs.eta * bs.eta;
            if ((i32)(depth + 1) >= p.rr_depth &&
                !russian_roulette(max_component(w.beta) * eta_scale / average(w.r_u), rng.next_float(), &w.beta))
                break;
            medium = medium_after(*sp.mr, sh.ng, wi_world, medium);
            ray = spawn_ray(sh, wi_world);
        }
        return L;
    }
};
HG_REGISTER(integrator, kIntegratorWhitted, 1, "whitted", WhittedIntegrator);

}  // namespace hg
