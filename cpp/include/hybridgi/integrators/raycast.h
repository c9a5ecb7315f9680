// Ray casting (paper §3: the pipeline with secondary lighting switched off):
// primary rays, the emission they see and direct lighting at the first
// surface by the light strategy alone (eq. 7); no secondary rays. Its AOVs are every integrator's
// (aov.h, added by the kernel driver, always on for raycast).
//
// With media or null boundaries (issue #17; docs/integrators.md, "Ray casting"): volpath's
// estimator (volpath.h) restricted to paths with at most one real vertex, found on the primary ray
// by delta tracking (fast_media_segment): the medium's emission along the ray; at a scattering
// collision single scattering of the lights by light sampling alone (medium_direct_light, mis = false), and
// the path ends; at the first non-null surface (reached with probability ~ its transmittance)
// its emission and direct lighting with shadow rays attenuated by every medium and null boundary
// they cross (surface_light_sampling). Null boundaries are not vertices: they are crossed.
#pragma once
#include "common.h"
#include "volpath.h"

namespace hg {

struct RaycastIntegrator {
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p, u32* rays) {
        return radiance(s, ray, rng, p, rays, nullptr);
    }
    // The same, handing the camera ray's closest hit to the driver's AOV walk (aux_walk's `primary`; its
    // prim is kInvalidPrim where the ray escaped, and it stays untouched in scenes with media or null
    // boundaries, which trace the ray otherwise): raycast always records AOVs, and this saves the walk's
    // first trace, most of its cost. L does not depend on `primary`.
    static constexpr bool kHandsPrimaryHit = true;
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p, u32* rays,
                                          Hit* primary) {
        if (s.any_null || s.media.count) return radiance_media(s, ray, rng, p, rays);
        Hit h{};
        const bool found = trace_closest(s, ray, &h);
        if (primary) *primary = h;
        return surface_estimate(s, ray, rng, p, rays, h, found);
    }
    // The same with the camera ray's closest hit traced by the driver (a packet of a pixel tile).
    HG_HD HG_INLINE static Vec3f radiance_from(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p,
                                               u32* rays, const Hit& first) {
        if (s.any_null || s.media.count) return radiance_media(s, ray, rng, p, rays);
        return surface_estimate(s, ray, rng, p, rays, first, first.prim != kInvalidPrim);
    }
    // Emission and direct lighting at the camera ray's closest hit h (found: it hit something).
    HG_HD HG_INLINE static Vec3f surface_estimate(const SceneView& s, const Ray& ray, Sampler& rng, const IntegratorParams& p,
                                                  u32* rays, const Hit& h, bool found) {
        ++*rays;
        const bool hide = (p.flags & kHideEmitters) != 0;
        if (!found) return hide ? vec3(0.f) : environment(s, ray.d);
        const SurfaceHit sh = surface_at(s, ray, h);
        const Vec3f wo_world = -ray.d;
        Vec3f L = hide ? vec3(0.f) : surface_emission(s, sh, wo_world);
        if (p.max_depth == 1) return L;  // emitters only (Mitsuba's max_depth meaning)
        const ShadingPoint sp = shading_point(s, sh, wo_world);
        L += direct_lighting(s, sh, sp, sp.fr.to_local(wo_world), rng, (p.flags & kPathAllLights) != 0, rays);
        return L;
    }

    // Scenes with media or null boundaries. The estimate (of the quantity in docs/integrators.md):
    //   L = sum of the medium's emission along the ray (free-flight collisions, pbrt-v4 §14.2.2)
    //     + [scattered at y] L_ss(y) by light sampling     (probability ~ T(y) sigma_s(y))
    //     + [reached x]      Le(x) + L_direct(x) through media (probability ~ T(x)),
    // all with volpath's spectral MIS weights, so it is volpath's max_depth-2 estimate without the
    // paths whose second vertex is found by BSDF or phase sampling (and with max_depth 1 its
    // max_depth-1 estimate).
    HG_HD HG_INLINE static Vec3f radiance_media(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p,
                                                u32* rays) {
        const bool hide = (p.flags & kHideEmitters) != 0;
        const bool all_lights = (p.flags & kPathAllLights) != 0;
        const bool nee = p.max_depth != 1;  // max_depth 1: emitters (and medium emission) only
        const u32 hero = s.media.count ? (u32)minf(rng.next_float() * 3.f, 2.f) : 0u;  // as volpath
        PathWeights w = path_weights_start();
        i32 medium = s.camera_medium;
        Vec3f L = vec3(0.f);
        Hit h{};
        SurfaceHit sh{};
        const u32 end = fast_media_segment(s, ray, medium, hero, w, rng, nee, !hide, all_lights, L, &h, &sh, rays);
        if (end == kFastEscape) {
            if (!hide) L += w.beta * environment(s, ray.d) / average(w.r_u);
        } else if (end == kFastSurface) {
            const Vec3f wo_world = -ray.d;
            if (!hide) L += w.beta * surface_emission(s, sh, wo_world) / average(w.r_u);
            const ShadingPoint sp = shading_point(s, sh, wo_world);
            if (nee) L += surface_light_sampling(s, sh, sp, sp.fr.to_local(wo_world), medium, hero, w, rng, all_lights, rays);
        }
        return L;
    }
};
HG_REGISTER(integrator, kIntegratorRaycast, 0, "raycast", RaycastIntegrator);

}  // namespace hg
