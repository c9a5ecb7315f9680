// Volumetric path tracer (pbrt-v4 §14.2 VolPathIntegrator; Miller et al. 2019's null-scattering
// formulation; Mitsuba 3 volpath / volpathmis). Free flight by delta tracking in the current medium
// (media/media.h sample_free_flight) with a hero RGB channel drawn per path, spectral MIS through
// the rescaled path densities r_u (unidirectional) and r_l (light sampling), medium emission at
// every collision, next-event estimation from surface and medium vertices with shadow rays that
// pass null boundaries (bsdfs/null.h) and accumulate the transmittance of every medium they cross
// (ratio tracking, Beer-Lambert for homogeneous media), phase-function sampling at scattering
// vertices, Russian roulette as the path tracer (path.h) does.
//
// MIS. The path's estimate at an emitter is split over (technique, hero channel): a channel weight
// p_c / sum_c' p_c' (the one-sample balance heuristic over RGB: beta / average(r_u), pbrt-v4
// eq. 14.19) times a technique weight that sums to one over the techniques of the path's last real
// vertex:
//   - medium vertex: pbrt-v4's balance heuristic over (phase sampling, NEE) and the channels
//     together, beta / average(r_u + r_l) with r_l the light path's densities;
//   - surface vertex: the path tracer's own weights (power heuristic per BxDF component,
//     material_eval_mis / power_heuristic), so a medium-free scene is estimated as path.h does.
// Both are partitions of unity, so the estimator is unbiased (Veach 1997 §9.2).
//
// Media follow the surfaces: a material with kMaterialMediumInterface enters medium_interior
// when a ray crosses it against its geometric normal and medium_exterior along it (pbrt-v4
// MediumInterface, Mitsuba's target_medium); other surfaces keep the current medium. The camera
// starts in SceneView::camera_medium.
//
// max_depth as Mitsuba 3's volpath: real scattering events (surface bounces and medium
// scattering) count; null boundaries and null collisions do not. 1 = emitters (and medium
// emission) seen directly, 2 = single scattering, ...
#pragma once
#include "../media/media.h"
#include "common.h"

namespace hg {

// Passes through index-matched boundaries before a path gives up (rays that keep re-hitting one
// surface by round-off; real scenes cross a handful).
constexpr u32 kMaxNullCrossings = 256;

// The medium a ray leaving a surface along d is in: the material's interior or exterior medium
// if it is a medium boundary, else the medium it was in.
HG_HD HG_INLINE i32 medium_after(const MaterialRecord& mr, Vec3f ng, Vec3f d, i32 current) {
    if (!(mr.flags & kMaterialMediumInterface)) return current;
    return dot(d, ng) < 0.f ? mr.medium_interior : mr.medium_exterior;
}

// A shadow ray's transmittance through every medium it crosses (pbrt-v4 SampleLd's loop): t gets
// the factors T_ray, r_u, r_l of media/media.h `transmittance`; false if a surface that is not
// null blocks it (or the estimate became zero). A ray aimed at a point (finite r.tmax: the target
// r.o + r.d r.tmax) is re-aimed at that target from each offset origin past a null boundary
// (Mitsuba's spawn_ray_to): keeping the direction would move the segment's end by the origin offset
// along the boundary's normal, and on a grazing shadow ray the end then passes the light's surface,
// so the light blocks its own sample (12% of the direct light lost under a null slab below the
// Cornell box light; tests/test_bdpt_media.py, docs/media.md "BDPT").
template <class Rng>
HG_HD HG_INLINE bool shadow_transmittance(const SceneView& s, Ray r, i32 medium, u32 hero, Rng& rng, PathWeights& t,
                                          u32* rays) {
    if (!s.any_null && medium < 0) {
        ++*rays;
        return !trace_occluded(s, r);
    }
    const bool aimed = r.tmax != kInf;
    const Vec3f target = aimed ? r.o + r.d * r.tmax : vec3(0.f);
    for (u32 i = 0; i < kMaxNullCrossings; ++i) {
        Hit h;
        ++*rays;
        const bool hit = trace_closest(s, r, &h);
        if (medium >= 0) {
            Ray seg = r;
            seg.tmax = hit ? h.t : r.tmax;
            transmittance(s.media, (u32)medium, seg, hero, rng, t);
            if (is_black(t.beta)) return false;
        }
        if (!hit) return true;
        const SurfaceHit sh = surface_at(s, r, h);
        const MaterialRecord& mr = s.materials[sh.material];
        if (!(mr.flags & kMaterialNull)) return false;
        medium = medium_after(mr, sh.ng, r.d, medium);
        const Vec3f o = offset_origin(sh, r.d);
        if (aimed) {
            const Vec3f e = target - o;
            const float l = length(e);
            if (!(l > 0.f) || !(dot(e, r.d) > 0.f)) return true;  // the boundary lies at the target
            r.d = e / l;
            r.tmax = l;
        }
        r.o = o;
    }
    return false;
}

// Next-event estimation from a medium scattering vertex p (phase function ph, wo = -ray.d), MIS
// against phase sampling by pbrt-v4's r_u / r_l ratios (SampleLd). mis = false: light sampling alone
// (the fast integrators, which do not phase-sample): every light weighted as its delta case,
// f / (p_light average(r_u T_ray r_l)), SampleLd without the MIS denominator's r_u term.
template <class Rng>
HG_HD HG_INLINE Vec3f medium_direct_light(const SceneView& s, Vec3f p, Vec3f wo, const PhaseRecord& ph, i32 medium,
                                          u32 hero, const PathWeights& w, Rng& rng, bool all_lights, u32* rays,
                                          bool mis = true) {
    Vec3f L = vec3(0.f);
    const u32 n = direct_light_count(s, all_lights);
    for (u32 k = 0; k < n; ++k) {
        const LightSample ls = sample_direct_light(s, k, p, all_lights, rng);
        if (!(ls.pdf > 0.f) || is_black(ls.value)) continue;
        const float f = Phase::eval(ph, wo, ls.wi);
        if (!(f > 0.f)) continue;
        Ray sr{p, ls.wi, ls.dist == kInf ? kInf : ls.dist * (1.f - kShadowEpsilon)};
        PathWeights t = path_weights_start();
        if (!shadow_transmittance(s, sr, medium, hero, rng, t, rays)) continue;
        const Vec3f r_l = w.r_u * t.r_l * ls.pdf;
        const Vec3f r_u = w.r_u * t.r_u * Phase::pdf(ph, wo, ls.wi);
        const float d = (ls.delta || !mis) ? average(r_l) : average(r_l + r_u);
        if (d > 0.f) L += w.beta * t.beta * ls.value * (f / d);
    }
    return L;
}

// Weight of an emitter reached by the path (radiance Le times this and beta): pl is the light
// strategy's solid-angle density of the same direction from the last real vertex.
HG_HD HG_INLINE float volpath_emitter_weight(const PathWeights& w, bool prev_delta, bool prev_medium, float prev_pdf,
                                             float pl) {
    if (prev_delta) return 1.f / average(w.r_u);
    if (prev_medium) {
        const float d = average(w.r_u + w.r_l * pl);
        return d > 0.f ? 1.f / d : 0.f;
    }
    return power_heuristic(prev_pdf, pl) / average(w.r_u);
}

HG_HD HG_INLINE Vec3f volpath_trace(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& pp, u32* rays) {
    Vec3f L = vec3(0.f);
    PathWeights w = path_weights_start();
    // Hero channel, uniform per path (Mitsuba's volpathmis); a scene without media draws none.
    const u32 hero = s.media.count ? (u32)minf(rng.next_float() * 3.f, 2.f) : 0u;
    float prev_pdf = 1.f;     // direction density of the last real scattering (BSDF or phase)
    bool prev_delta = true;   // camera rays and delta lobes see emitters with full weight
    bool prev_medium = false; // the last real vertex was a medium scattering
    float eta_scale = 1.f;
    Vec3f prev_p = ray.o;
    i32 medium = s.camera_medium;
    const u32 max_depth = pp.max_depth < 0 ? 0xffffffffu : (u32)pp.max_depth;
    const bool absorb = (pp.flags & kPathNoAbsorption) == 0;
    const bool all_lights = (pp.flags & kPathAllLights) != 0;
    const bool hide = (pp.flags & kHideEmitters) != 0;
    u32 depth = 0, nulls = 0;  // real scattering events; null boundaries crossed in a row
    for (;;) {
        Hit h;
        ++*rays;
        const bool hit = trace_closest(s, ray, &h);
        if (medium >= 0) {
            Ray seg = ray;
            seg.tmax = hit ? h.t : kInf;
            const FreeFlight ff = sample_free_flight(s.media, (u32)medium, seg, hero, rng, w, depth < max_depth);
            L += ff.emitted;
            if (ff.event == kMediumAbsorb) break;
            if (ff.event == kMediumScatter) {
                if (++depth >= max_depth) break;
                nulls = 0;
                const PhaseRecord ph = phase_of(s.media.media[medium]);
                const Vec3f wo = -ray.d;
                L += medium_direct_light(s, ff.p, wo, ph, medium, hero, w, rng, all_lights, rays);
                const PhaseSample ps = Phase::sample(ph, wo, rng.next_2d());
                if (!(ps.pdf > 0.f)) break;
                w.beta *= ps.weight;
                w.r_l = w.r_u / ps.pdf;
                prev_pdf = ps.pdf;
                prev_delta = false;
                prev_medium = true;
                prev_p = ff.p;
                if ((i32)depth >= pp.rr_depth &&
                    !russian_roulette(max_component(w.beta) * eta_scale / average(w.r_u), rng.next_float(), &w.beta))
                    break;
                ray = Ray{ff.p, ps.wi, kInf};
                continue;
            }
            // escaped to the surface (or infinity): w holds T_maj / T_maj[hero]
        }
        if (!hit) {
            if (s.env_light >= 0 && !(hide && depth == 0)) {
                const LightRecord& l = s.lights[s.env_light];
                float pl = 0.f;
                if (!prev_delta) pl = env_pdf(s, l, ray.d) * (all_lights ? 1.f : s.light_select.pmf((u32)s.env_light));
                L += w.beta * env_radiance(s, l, ray.d) * volpath_emitter_weight(w, prev_delta, prev_medium, prev_pdf, pl);
            }
            break;
        }
        const SurfaceHit sh = surface_at(s, ray, h);
        const Vec3f wo_world = -ray.d;
        if (sh.light >= 0 && !(hide && depth == 0)) {
            const LightRecord& l = s.lights[sh.light];
            if (AreaLight::emits_towards(l, sh.ng, wo_world)) {
                float pl = 0.f;
                if (!prev_delta) pl = light_pdf(s, (u32)sh.light, prev_p, sh.p, sh.ng, ray.d, all_lights);
                L += w.beta * surface_emitter_radiance(s, l, sh.uv) *
                     volpath_emitter_weight(w, prev_delta, prev_medium, prev_pdf, pl);
            }
        }
        const MaterialRecord& mr = s.materials[sh.material];
        if (mr.flags & kMaterialNull) {  // index-matched boundary: not a scattering event
            if (++nulls > kMaxNullCrossings) break;
            medium = medium_after(mr, sh.ng, ray.d, medium);
            ray = spawn_ray(sh, ray.d);
            continue;
        }
        nulls = 0;
        if (depth + 1 >= max_depth) break;

        const ShadingPoint sp = shading_point(s, sh, wo_world);
        const Vec3f wo = sp.fr.to_local(wo_world);
        // NEE as the path tracer's, the shadow ray through the media it crosses.
        const u32 n_sampled = direct_light_count(s, all_lights);
        for (u32 k = 0; k < n_sampled; ++k) {
            const LightSample ls = sample_direct_light(s, k, sh.p, all_lights, rng);
            if (!(ls.pdf > 0.f) || is_black(ls.value)) continue;
            const Vec3f f = material_eval_mis(sp.m, wo, sp.fr.to_local(ls.wi), w.beta, ls.delta ? 0.f : ls.pdf, absorb) *
                            sp.normal_factor(ls.wi);
            if (is_black(f)) continue;
            PathWeights t = path_weights_start();
            if (shadow_transmittance(s, shadow_ray_to(sh.p, sh.ng, sh.eps, ls), medium_after(mr, sh.ng, ls.wi, medium), hero,
                                     rng, t, rays))
                L += w.beta * f * t.beta * ls.value / (ls.pdf * average(w.r_u * t.r_l));
        }

        const float usel = rng.next_float();
        const Vec2f ub = rng.next_2d();
        MaterialSample bs = material_sample(sp.m, wo, w.beta, usel, ub, rng.next_float(), absorb);
        const Vec3f wi_world = sp.fr.to_world(bs.wi);
        bs.weight *= sp.normal_factor(wi_world);
        if (bs.absorbed || is_black(bs.weight)) break;
        w.beta *= bs.weight;
        w.r_l = w.r_u / (bs.delta ? 1.f : bs.pdf);  // (unused at surfaces: their MIS is the path tracer's)
        eta_scale *= bs.eta * bs.eta;
        prev_pdf = bs.pdf;
        prev_delta = bs.delta;
        prev_medium = false;
        prev_p = sh.p;
        ++depth;
        if ((i32)depth >= pp.rr_depth &&
            !russian_roulette(max_component(w.beta) * eta_scale / average(w.r_u), rng.next_float(), &w.beta))
            break;
        medium = medium_after(mr, sh.ng, wi_world, medium);
        ray = spawn_ray(sh, wi_world);
    }
    return L;
}

// ---- Media for the fast integrators (raycast.h, whitted.h): volpath's estimators restricted to
// light paths with at most one real vertex per ray segment that is not on a delta chain.

// Light sampling alone at a surface (common.h direct_lighting) with shadow rays through null
// boundaries and media (shadow_transmittance), weighted like volpath's surface NEE without its
// BSDF-sampling MIS: beta f T_ray Le / (p_light average(r_u r_l)). `medium`: the ray's medium at sh.
HG_HD HG_INLINE Vec3f surface_light_sampling(const SceneView& s, const SurfaceHit& sh, const ShadingPoint& sp, Vec3f wo,
                                             i32 medium, u32 hero, const PathWeights& w, Sampler& rng, bool all_lights,
                                             u32* rays) {
    Vec3f L = vec3(0.f);
    const u32 n = direct_light_count(s, all_lights);
    for (u32 k = 0; k < n; ++k) {
        const LightSample ls = sample_direct_light(s, k, sh.p, all_lights, rng);
        if (!(ls.pdf > 0.f) || is_black(ls.value)) continue;
        const Vec3f f = material_eval(sp.m, wo, sp.fr.to_local(ls.wi)) * sp.normal_factor(ls.wi);
        if (is_black(f)) continue;
        PathWeights t = path_weights_start();
        if (shadow_transmittance(s, shadow_ray_to(sh.p, sh.ng, sh.eps, ls), medium_after(*sp.mr, sh.ng, ls.wi, medium),
                                 hero, rng, t, rays))
            L += w.beta * f * t.beta * ls.value / (ls.pdf * average(w.r_u * t.r_l));
    }
    return L;
}

// How a ray segment of a fast integrator ends (fast_media_segment).
enum FastSegmentEnd : u32 {
    kFastSurface = 0,  // at a surface that is not null: *h, *sh
    kFastEscape = 1,   // left the scene: the caller adds the environment
    kFastEnd = 2,      // a real collision in a medium (absorbed, or scattered): the path ends
};

// Follows `ray` from `medium` to the first surface that is not null, as volpath does: the free
// flight of every medium crossed by delta tracking (sample_free_flight, spectral MIS in w, the
// medium's emission at every collision added to L); null boundaries are crossed without a vertex
// (their own emission added if show_emitters; medium switched by medium_after). At a scattering
// collision with `nee` the single-scattering estimate (medium_direct_light without MIS) is added and the
// path ends there: no phase sampling. On return ray/medium are those of the last segment (ray.o
// its start: a caller may trace on from it). L gets every addition already divided by the
// spectral MIS sum (beta / average(r_u)), so the sum is an RGB estimate.
HG_HD HG_INLINE u32 fast_media_segment(const SceneView& s, Ray& ray, i32& medium, u32 hero, PathWeights& w, Sampler& rng,
                                       bool nee, bool show_emitters, bool all_lights, Vec3f& L, Hit* h, SurfaceHit* sh,
                                       u32* rays) {
    for (u32 nulls = 0; nulls <= kMaxNullCrossings; ++nulls) {
        ++*rays;
        const bool hit = trace_closest(s, ray, h);
        if (medium >= 0) {
            Ray seg = ray;
            seg.tmax = hit ? h->t : kInf;
            const FreeFlight ff = sample_free_flight(s.media, (u32)medium, seg, hero, rng, w, true);
            L += ff.emitted;
            if (ff.event == kMediumAbsorb) return kFastEnd;
            if (ff.event == kMediumScatter) {
                if (nee) L += medium_direct_light(s, ff.p, -ray.d, phase_of(s.media.media[medium]), medium, hero, w, rng,
                                                  all_lights, rays, /*mis=*/false);
                return kFastEnd;
            }
        }
        if (!hit) return kFastEscape;
        *sh = surface_at(s, ray, *h);
        const MaterialRecord& mr = s.materials[sh->material];
        if (!(mr.flags & kMaterialNull)) return kFastSurface;
        if (show_emitters) L += w.beta * surface_emission(s, *sh, -ray.d) / average(w.r_u);
        medium = medium_after(mr, sh->ng, ray.d, medium);
        ray = spawn_ray(*sh, ray.d);
    }
    return kFastEnd;  // stuck on round-off between index-matched boundaries
}

struct VolpathIntegrator {
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p, u32* rays) {
        return volpath_trace(s, ray, rng, p, rays);
    }
};
HG_REGISTER(integrator, kIntegratorVolpath, 4, "volpath", VolpathIntegrator);

}  // namespace hg
