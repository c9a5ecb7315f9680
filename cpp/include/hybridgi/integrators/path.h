// Unidirectional path tracer (paper §2.3): next-event estimation with the
// two-step light choice (eq. 7), BSDF importance sampling for the indirect
// part (eq. 8) through the material's component choice (eqs. 15-16), both
// combined by multiple importance sampling with the power heuristic (Veach
// 1997), and Russian roulette. max_depth has Mitsuba's meaning: 1 = emitters
// seen directly, 2 = direct lighting, ...; -1 = no limit.
#pragma once
#include "../bsdfs/bsdf.h"
#include "../core/rng.h"
#include "../lights/light.h"
#include "../shapes/surface.h"

namespace hg {

enum PathFlags : u32 {
    kPathNoAbsorption = 1u,  // component choice without eq. 16's absorption event
    kPathAllLights = 2u,     // direct lighting `all`: one shadow ray per light (paper §3.1.4), else `one`
};

struct PathParams {
    i32 max_depth;
    i32 rr_depth;
    u32 flags;
};

HG_HD HG_INLINE Vec3f path_trace(const SceneView& s, Ray ray, Pcg32& rng, const PathParams& pp, u32* rays) {
    Vec3f L = vec3(0.f), beta = vec3(1.f);
    float prev_bsdf_pdf = 1.f;
    bool prev_delta = true;  // camera rays see emitters with full weight
    float eta_scale = 1.f;   // product of eta^2 over refractions
    Vec3f prev_p = ray.o;
    const u32 max_depth = pp.max_depth < 0 ? 0xffffffffu : (u32)pp.max_depth;
    const bool absorb = (pp.flags & kPathNoAbsorption) == 0;
    const bool all_lights = (pp.flags & kPathAllLights) != 0;
    for (u32 depth = 0;; ++depth) {
        Hit h;
        ++*rays;
        if (!intersect_closest(s.bvh, ray, &h, AlphaFilter{&s, hash_ray(ray)})) {
            if (s.env_light >= 0) {  // the environment, MIS-weighted against its light sampling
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
        if (sh.light >= 0) {
            const LightRecord& l = s.lights[sh.light];
            if (AreaLight::emits_towards(l, sh.ng, wo_world)) {
                Vec3f Le = vec3(l.value[0], l.value[1], l.value[2]);
                float w = 1.f;
                if (!prev_delta)
                    w = power_heuristic(prev_bsdf_pdf, light_pdf(s, (u32)sh.light, prev_p, sh.p, sh.ng, ray.d, all_lights));
                L += beta * Le * w;
            }
        }
        if (depth + 1 >= max_depth) break;

        const MaterialRecord& mr = s.materials[sh.material];
        const MaterialView m = material_at(mr, s.components, s.textures, sh.uv);
        Vec3f ns0 = sh.ns;  // two-sided: the side is the unperturbed normal's (Mitsuba's twosided outside a bump map)
        if ((mr.flags & kMaterialTwoSided) && dot(ns0, wo_world) < 0.f) ns0 = -ns0;
        Vec3f ns = perturbed_normal(s, mr, sh, ns0, wo_world);
        Frame fr = Frame::from_normal(ns);
        if (mr.flags & kMaterialAnisotropic) {
            // Anisotropic lobes are oriented by the surface parametrisation
            // (dp/du), as in Mitsuba 3; the frame from the normal alone is arbitrary.
            Vec3f dpdu, dpdv;
            if (surface_tangents(s, sh, &dpdu, &dpdv)) {
                Vec3f t = dpdu - ns * dot(ns, dpdu);
                float tl = length(t);
                if (tl > 0.f) { fr.s = t / tl; fr.t = cross(ns, fr.s); fr.n = ns; }
            }
        }
        Vec3f wo = fr.to_local(wo_world);

        // Next-event estimation: `one` (all lights as one logical light, eq. 7:
        // a light by p_L(k), one shadow ray) or `all` (one shadow ray per light,
        // contributions summed), paper §3.1.4.
        const u32 n_sampled = all_lights ? s.num_lights : (s.num_lights > 0 ? 1u : 0u);
        for (u32 k = 0; k < n_sampled; ++k) {
            LightSample ls;
            if (all_lights) {
                Vec2f ul = {rng.next_float(), rng.next_float()};
                ls = sample_light_k(s, k, sh.p, ul);
            } else {
                float usel = rng.next_float();
                Vec2f ul = {rng.next_float(), rng.next_float()};
                ls = sample_light(s, sh.p, usel, ul);
            }
            if (ls.pdf > 0.f && !is_black(ls.value)) {
                Vec3f wi = fr.to_local(ls.wi);
                // Every component's term, each MIS-weighted against its own sampling.
                Vec3f f = material_eval_mis(m, wo, wi, beta, ls.delta ? 0.f : ls.pdf, absorb) *
                          perturbed_normal_factor(mr, ns0, ns, ls.wi);
                if (!is_black(f)) {
                    Ray sr;
                    sr.o = offset_origin(sh, ls.wi);
                    sr.d = ls.wi;
                    sr.tmax = ls.dist == kInf ? kInf : length(ls.p - sr.o) * (1.f - kShadowEpsilon);
                    ++*rays;
                    if (!intersect_any(s.bvh, sr, AlphaFilter{&s, hash_ray(sr)})) L += beta * f * ls.value / ls.pdf;
                }
            }
        }

        // BSDF sampling for the indirect part: one of N components or absorption (eq. 16).
        float usel = rng.next_float();
        Vec2f ub = {rng.next_float(), rng.next_float()};
        MaterialSample bs = material_sample(m, wo, beta, usel, ub, rng.next_float(), absorb);
        Vec3f wi_world = fr.to_world(bs.wi);
        bs.weight *= perturbed_normal_factor(mr, ns0, ns, wi_world);
        if (bs.absorbed || is_black(bs.weight)) break;
        beta *= bs.weight;
        eta_scale *= bs.eta * bs.eta;
        prev_bsdf_pdf = bs.pdf;
        prev_delta = bs.delta;
        prev_p = sh.p;

        // Russian roulette from rr_depth bounces on (same rule as Mitsuba 3,
        // with the IOR scaling so radiance through refraction is not culled).
        if ((i32)(depth + 1) >= pp.rr_depth) {
            float q = minf(max_component(beta) * eta_scale, 0.95f);
            if (!(rng.next_float() < q)) break;
            beta = beta / q;
        }
        ray.o = offset_origin(sh, wi_world);
        ray.d = wi_world;
        ray.tmax = kInf;
    }
    return L;
}

}  // namespace hg
