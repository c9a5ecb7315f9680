// Ray casting (paper §3: the pipeline with secondary lighting switched off):
// primary rays, the emission they see and direct lighting at the first
// surface by the light strategy alone (eq. 7); no secondary rays. Also the
// arbitrary outputs (AOVs) of the primary hit: distance, shading normal,
// albedo (and, in the kernel driver, the triangle seen by the pixel centre).
#pragma once
#include "common.h"

namespace hg {

struct RaycastIntegrator {
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p, u32* rays,
                                          AovSample* aov) {
        if (aov) *aov = AovSample{0.f, vec3(0.f), vec3(0.f)};
        Hit h{};
        ++*rays;
        const bool hide = (p.flags & kHideEmitters) != 0;
        if (!trace_closest(s, ray, &h)) return hide ? vec3(0.f) : environment(s, ray.d);
        const SurfaceHit sh = surface_at(s, ray, h);
        const Vec3f wo_world = -ray.d;
        Vec3f L = hide ? vec3(0.f) : surface_emission(s, sh, wo_world);
        const ShadingPoint sp = shading_point(s, sh, wo_world);
        if (aov) {
            aov->depth = h.t;
            aov->normal = perturbed_normal(s, s.materials[sh.material], sh, sh.ns, wo_world);  // before the two-sided flip
            for (u32 i = 0; i < sp.m.n; ++i) aov->albedo += sp.m.alpha[i];
        }
        if (p.max_depth == 1) return L;  // emitters only (Mitsuba's max_depth meaning)
        L += direct_lighting(s, sh, sp, sp.fr.to_local(wo_world), rng, (p.flags & kPathAllLights) != 0, rays);
        return L;
    }
};
HG_REGISTER(integrator, kIntegratorRaycast, 0, "raycast", RaycastIntegrator);

}  // namespace hg
