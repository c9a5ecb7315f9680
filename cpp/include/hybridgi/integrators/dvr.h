// Direct volume rendering, emission-absorption (issue #17; Max 1995, "Optical models for direct volume
// rendering", §4): along each primary ray, front to back through every medium it passes,
//   L = int T(0, t) q(t) dt + T(0, t_end) L_behind,   T(0, t) = exp(-int_0^t sigma_t),
// with source q = sigma_t Le for `dvr` media (colour * emission scale, the opacity-weighted colour
// of Max's model) and sigma_a Le for the other media (their physical emission); scattering only
// attenuates (no in-scattering: that is `volpath`, "lit DVR").
//
// Quadrature: ray marching in steps of `step` voxels along the ray (IntegratorParams::step; per
// medium, from its grid's voxel size in the ray's direction), over the non-empty majorant bricks only
// (empty and transparent space skipped). Each step takes sigma_t and q at one point, jittered
// uniformly in the step by a per-sample offset u (the same for all steps of a ray), and integrates
// that constant segment exactly: L += T q / sigma_t (1 - exp(-sigma_t h)), T *= exp(-sigma_t h).
// Progressive passes average the jitter, so the image converges to the stratified quadrature,
// within O(h^2) of the integral for smooth data. Homogeneous media are integrated in closed form.
//
// Early ray termination: once every channel of T is below kDvrMinTransmittance (1e-3) the ray
// stops. Bias: what it drops is T(0, t_stop) times the radiance from behind, so at most 1e-3 of the
// largest radiance the ray could still gather (sup q / sigma_t of the media, surfaces, environment).
//
// Boundaries: null surfaces are crossed, the medium changing as volpath's medium_after (camera in
// SceneView::camera_medium). The first other surface is shaded as raycast does: its emission and
// direct light from the light strategy (one or all lights), except that shadow rays pass null
// boundaries and are attenuated by the media they cross (ratio tracking, volpath's
// shadow_transmittance; unbiased, so it converges over passes). max_depth 1: emission only.
// Escaping rays see the environment, attenuated by T.
#pragma once
#include <type_traits>
#include "../media/dvr.h"
#include "volpath.h"

namespace hg {

constexpr float kDvrMinTransmittance = 1e-3f;

struct DvrState {
    Vec3f L, T;
    bool done;
};

// The length of one voxel of a grid medium's payload q (to_local, res) along the unit world direction d.
template <class P>
HG_HD HG_INLINE float dvr_voxel_length(const P& m, Vec3f d) {
    const Vec3f dl = xform_vector(m.to_local, d);
    const Vec3f dv{dl.x * (float)m.res[0], dl.y * (float)m.res[1], dl.z * (float)m.res[2]};
    const float n = length(dv);  // voxels per unit world length along d
    return n > 0.f ? 1.f / n : kInf;
}

// Adds the emission-absorption integral of medium m over [0, ray.tmax) to st (front to back).
template <class M>
HG_HD HG_INLINE void dvr_march(const MediumRecord& m, const float* data, Ray ray, float step, float jitter, DvrState& st) {
    if constexpr (M::kClosedForm) {
        const MediumProperties mp = M::properties(m, data, ray.o);
        const Vec3f sig = mp.sigma_a + mp.sigma_s;
        const float len = ray.tmax;
        if (len == kInf) {
            for (int c = 0; c < 3; ++c) {
                st.L[c] += sig[c] > 0.f ? st.T[c] * mp.sigma_a[c] * mp.Le[c] / sig[c] : 0.f;
                if (sig[c] > 0.f) st.T[c] = 0.f;
            }
        } else {
            const Vec3f a = exp_neg(sig, len);
            for (int c = 0; c < 3; ++c)
                st.L[c] += st.T[c] * mp.sigma_a[c] * mp.Le[c] * (sig[c] > 0.f ? (1.f - a[c]) / sig[c] : len);
            st.T *= a;
        }
        if (max_component(st.T) < kDvrMinTransmittance) st.done = true;
    } else {
        const typename M::Payload q = medium_payload<typename M::Payload>(m);
        const float h = step * dvr_voxel_length(q, ray.d);
        Vec3f es = vec3(0.f);  // dvr media: the emission scale (zero unless emissive)
        if constexpr (std::is_same_v<M, DvrMedium>)
            if (m.flags & kMediumEmissive) es = Vec3f{q.emission_scale[0], q.emission_scale[1], q.emission_scale[2]};
        if (!(h > 0.f) || h == kInf) return;
        auto it = M::majorants(m, data, ray);
        MajorantSegment seg;
        while (!st.done && it.next(&seg)) {
            if (!(max_component(seg.sigma_maj) > 0.f)) continue;  // transparent brick: skipped
            for (float t = seg.t0; t < seg.t1;) {
                const float w = minf(h, seg.t1 - t);
                const Vec3f p = ray.o + ray.d * (t + jitter * w);
                if constexpr (std::is_same_v<M, DvrMedium>) {
                    // grey sigma_t: one exp per step, q / sigma_t = colour * emission scale
                    const DvrSample ds = DvrMedium::classify(q, data, p);
                    const float a = expf(-ds.opacity * w);
                    st.L += st.T * ds.colour * es * (1.f - a);
                    st.T *= a;
                    if (max_component(st.T) < kDvrMinTransmittance) {
                        st.done = true;
                        break;
                    }
                    t += w;
                    continue;
                }
                const MediumProperties mp = M::properties(m, data, p);
                const Vec3f sig = mp.sigma_a + mp.sigma_s;
                const Vec3f src = mp.sigma_a * mp.Le;  // other media: their physical emission
                const Vec3f a = exp_neg(sig, w);
                for (int c = 0; c < 3; ++c) st.L[c] += st.T[c] * src[c] * (sig[c] > 0.f ? (1.f - a[c]) / sig[c] : w);
                st.T *= a;
                if (max_component(st.T) < kDvrMinTransmittance) {
                    st.done = true;
                    break;
                }
                t += w;
            }
        }
    }
}

HG_HD HG_INLINE void dvr_medium(const MediaView& v, u32 medium, Ray ray, float step, float jitter, DvrState& st) {
    const MediumRecord& m = v.media[medium];
    dispatch_medium(m, [&](auto type) { dvr_march<decltype(type)>(m, v.data, ray, step, jitter, st); });
}

struct DvrIntegrator {
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, Ray ray, Sampler& rng, const IntegratorParams& p, u32* rays) {
        DvrState st{vec3(0.f), vec3(1.f), false};
        const float jitter = rng.next_float();
        const float step = p.step > 0.f ? p.step : 0.5f;
        const bool all_lights = (p.flags & kPathAllLights) != 0;
        const bool hide = (p.flags & kHideEmitters) != 0;
        i32 medium = s.camera_medium;
        for (u32 crossings = 0; crossings <= kMaxNullCrossings; ++crossings) {
            Hit h;
            ++*rays;
            const bool hit = trace_closest(s, ray, &h);
            if (medium >= 0) {
                Ray seg = ray;
                seg.tmax = hit ? h.t : kInf;
                dvr_medium(s.media, (u32)medium, seg, step, jitter, st);
                if (st.done) return st.L;
            }
            if (!hit) {
                if (!hide) st.L += st.T * environment(s, ray.d);
                return st.L;
            }
            const SurfaceHit sh = surface_at(s, ray, h);
            const MaterialRecord& mr = s.materials[sh.material];
            if (mr.flags & kMaterialNull) {
                medium = medium_after(mr, sh.ng, ray.d, medium);
                ray = spawn_ray(sh, ray.d);
                continue;
            }
            const Vec3f wo_world = -ray.d;
            Vec3f Ls = hide ? vec3(0.f) : surface_emission(s, sh, wo_world);
            if (p.max_depth != 1) {
                const ShadingPoint sp = shading_point(s, sh, wo_world);
                const Vec3f wo = sp.fr.to_local(wo_world);
                const u32 n = direct_light_count(s, all_lights);
                for (u32 k = 0; k < n; ++k) {
                    const LightSample ls = sample_direct_light(s, k, sh.p, all_lights, rng);
                    if (!(ls.pdf > 0.f) || is_black(ls.value)) continue;
                    const Vec3f f = material_eval(sp.m, wo, sp.fr.to_local(ls.wi)) * sp.normal_factor(ls.wi);
                    if (is_black(f)) continue;
                    // hero channel uniform per shadow ray: beta / average(r_l) is unbiased (media.h)
                    const u32 hero = (u32)minf(rng.next_float() * 3.f, 2.f);
                    PathWeights t = path_weights_start();
                    if (shadow_transmittance(s, shadow_ray_to(sh.p, sh.ng, sh.eps, ls), medium_after(mr, sh.ng, ls.wi, medium),
                                             hero, rng, t, rays)) {
                        const float d = average(t.r_l);
                        if (d > 0.f) Ls += f * ls.value * t.beta / (ls.pdf * d);
                    }
                }
            }
            st.L += st.T * Ls;
            return st.L;
        }
        return st.L;
    }
};
HG_REGISTER(integrator, kIntegratorDvr, 5, "dvr", DvrIntegrator);

}  // namespace hg
