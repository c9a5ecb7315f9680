// Dispatch over the closed set of media (one file each, media/medium.h) and the estimators the
// volumetric integrators call, written once over any medium type's majorant iterator:
//   sample_t_maj         pbrt-v4's SampleT_maj (§14.1.2): collisions of the Poisson process with
//                        rate sigma_maj of a hero channel, segment by segment
//   sample_free_flight   delta tracking (Woodcock et al. 1965; Novák et al. 2014 §3) in the
//                        null-scattering formulation (Miller et al. 2019) with spectral MIS over RGB
//                        (pbrt-v4 §14.2.2-14.2.3 VolPathIntegrator, Mitsuba 3 volpathmis): stops at
//                        the first real (absorption or scattering) collision or escapes
//   transmittance        ratio tracking (Novák et al. 2014 §4; pbrt-v4 §14.2.3 TraceTransmittance),
//                        the closed form exp(-sigma_t t) for homogeneous media
// Spectral MIS: a path samples its distances with one hero channel h (chosen uniformly per path by
// the caller, as Mitsuba's volpathmis does), `beta` is f / p_h and r_u (r_l) the ratios p_c / p_h of
// the unidirectional (light-sampling) path densities of every channel c; the path's estimate is
// beta / average(r_u) (one-sample balance heuristic over the channels), and beta / average(r_u + r_l)
// where NEE is combined with phase sampling. With one channel (grey media) r_u = 1 and it is
// plain delta tracking.
#pragma once
#include <utility>
#include "../core/dispatch.h"
#include "../phase/phases.h"
#include "hybridgi/generated/medium_list.h"  // every file with an HG_REGISTER(medium, ...) line

namespace hg {

template <u32... T> constexpr bool all_media(std::integer_sequence<u32, T...>) {
    return (MediumInterface<typename MediumOf<T>::type> && ...);
}
static_assert(all_media(std::make_integer_sequence<u32, kMediumTypeCount>{}),
              "a medium lacks properties or majorants (MediumInterface, media/medium.h)");

#if !HG_DEVICE_CODE
// Host check of packed media before kernels read them (set_scene, the test hooks): null when the
// record's type, phase and its type's grid ranges are valid for a pool of data_size floats, else
// what is wrong (for an error naming the medium).
template <u32... T>
const char* check_medium_payload(const MediumRecord& m, size_t data_size, std::integer_sequence<u32, T...>) {
    const char* why = nullptr;
    ((m.type == T ? (why = MediumOf<T>::type::check(medium_payload<typename MediumOf<T>::type::Payload>(m), data_size))
                  : nullptr), ...);
    return why;
}
inline const char* check_media_record(const MediumRecord& m, size_t data_size) {
    if (m.type >= kMediumTypeCount) return "unknown medium type";
    if (m.phase_type >= kPhaseTypeCount) return "unknown phase type";
    return check_medium_payload(m, data_size, std::make_integer_sequence<u32, kMediumTypeCount>{});
}
#endif

template <class F>
HG_HD HG_INLINE auto dispatch_medium(const MediumRecord& m, F&& fn) {
    return dispatch<kMediumTypeCount>(m.type, [&](auto t) { return fn(typename MediumOf<decltype(t)::value>::type{}); });
}

HG_HD HG_INLINE float average(Vec3f v) { return (v.x + v.y + v.z) * (1.f / 3.f); }

// Exponential distance with rate a > 0 (pbrt-v4 SampleExponential).
HG_HD HG_INLINE float sample_exponential(float u, float a) { return -logf(1.f - u) / a; }

// pbrt-v4's SampleT_maj: walks the majorant segments of `ray` (up to ray.tmax), draws collisions
// with rate sigma_maj[hero] and calls cb(t, p, properties, sigma_maj, T_maj), T_maj the majorant
// transmittance since the previous collision, until cb returns false (returns 1 then) or the ray
// ends (returns T_maj from the last collision to ray.tmax).
template <class M, class Rng, class F>
HG_HD HG_INLINE Vec3f sample_t_maj(const MediumRecord& m, const float* data, Ray ray, u32 hero, Rng& rng, F&& cb) {
    auto it = M::majorants(m, data, ray);
    Vec3f T_maj = vec3(1.f);
    MajorantSegment seg;
    while (it.next(&seg)) {
        float s = seg.sigma_maj[hero];
        if (!(s > 0.f)) {  // empty brick (for the hero channel): nothing to sample
            T_maj *= exp_neg(seg.sigma_maj, seg.t1 - seg.t0);
            continue;
        }
        float t0 = seg.t0;
        for (;;) {
            float t = t0 + sample_exponential(rng.next_float(), s);
            if (!(t < seg.t1)) {
                T_maj *= exp_neg(seg.sigma_maj, seg.t1 - t0);
                break;
            }
            T_maj *= exp_neg(seg.sigma_maj, t - t0);
            Vec3f p = ray.o + ray.d * t;
            if (!cb(t, p, M::properties(m, data, p), seg.sigma_maj, T_maj)) return vec3(1.f);
            T_maj = vec3(1.f);
            t0 = t;
        }
    }
    return T_maj;
}

// The path state the volumetric estimators update (pbrt-v4 VolPathIntegrator): throughput over
// the hero channel's density, and the rescaled unidirectional / light path densities.
struct PathWeights {
    Vec3f beta, r_u, r_l;
};
HG_HD HG_INLINE PathWeights path_weights_start() { return {vec3(1.f), vec3(1.f), vec3(1.f)}; }

enum MediumEvent : u32 {
    kMediumEscape = 0,   // reached ray.tmax (a surface or infinity); weights include T_maj / T_maj[h]
    kMediumScatter = 1,  // real scattering collision at p: the caller samples the phase function
    kMediumAbsorb = 2,   // absorbed (or the throughput became zero): the path ends
};

struct FreeFlight {
    u32 event;      // MediumEvent
    float t;        // the collision's ray parameter (scatter, absorb); ray.tmax on escape
    Vec3f p;        // its position (world)
    Vec3f emitted;  // radiance to add to the path's estimate: sum over collisions of
                    // beta sigma_a Le / average(r_e) (pbrt-v4 §14.2.2: emission at every collision)
    Vec3f sigma_s;  // RGB sigma_s at a scattering collision (already in beta)
    u32 nulls;      // null collisions passed (statistics)
};

// Delta tracking from ray.o to ray.tmax through medium `m`, updating w. `emission`: add the
// medium's emission (a path at its last allowed depth passes false, as pbrt-v4 does).
template <class M, class Rng>
HG_HD HG_INLINE FreeFlight sample_free_flight_with(const MediumRecord& m, const float* data, Ray ray, u32 hero, Rng& rng,
                                                   PathWeights& w, bool emission) {
    FreeFlight ff{kMediumEscape, ray.tmax, ray.o + ray.d * ray.tmax, vec3(0.f), vec3(0.f), 0u};
    const bool emissive = emission && (m.flags & kMediumEmissive);
    Vec3f T_maj = sample_t_maj<M>(m, data, ray, hero, rng, [&](float t, Vec3f p, const MediumProperties& mp, Vec3f smaj, Vec3f Tm) {
        if (emissive && !is_black(mp.Le)) {
            float pdf = Tm[hero] * smaj[hero];
            Vec3f r_e = w.r_u * smaj * Tm / pdf;
            if (average(r_e) > 0.f) ff.emitted += w.beta * Tm / pdf * mp.sigma_a * mp.Le / average(r_e);
        }
        // choose absorption, scattering or a null collision by the hero channel's coefficients
        float pa = mp.sigma_a[hero] / smaj[hero], ps = mp.sigma_s[hero] / smaj[hero];
        float pn = maxf(0.f, 1.f - pa - ps);
        float u = rng.next_float() * (pa + ps + pn);
        ff.t = t;
        ff.p = p;
        if (u < pa) {
            ff.event = kMediumAbsorb;
            return false;
        }
        if (u < pa + ps) {
            float pdf = Tm[hero] * mp.sigma_s[hero];
            w.beta *= Tm * mp.sigma_s / pdf;
            w.r_u *= Tm * mp.sigma_s / pdf;
            ff.event = is_black(w.beta) || is_black(w.r_u) ? kMediumAbsorb : kMediumScatter;
            ff.sigma_s = mp.sigma_s;
            return false;
        }
        Vec3f sn = vmax(smaj - mp.sigma_a - mp.sigma_s, vec3(0.f));
        float pdf = Tm[hero] * sn[hero];
        if (!(pdf > 0.f)) {
            w.beta = vec3(0.f);
        } else {
            w.beta *= Tm * sn / pdf;
            w.r_u *= Tm * sn / pdf;
            w.r_l *= Tm * smaj / pdf;
        }
        ++ff.nulls;
        if (is_black(w.beta) || is_black(w.r_u)) {
            ff.event = kMediumAbsorb;
            return false;
        }
        return true;
    });
    if (ff.event == kMediumEscape) {
        ff.t = ray.tmax;
        ff.p = ray.o + ray.d * ray.tmax;
        float th = T_maj[hero];
        if (th > 0.f) {
            w.beta *= T_maj / th;
            w.r_u *= T_maj / th;
            w.r_l *= T_maj / th;
        } else {
            w.beta = vec3(0.f);
        }
    }
    return ff;
}

template <class Rng>
HG_HD HG_INLINE FreeFlight sample_free_flight(const MediaView& v, u32 medium, Ray ray, u32 hero, Rng& rng, PathWeights& w,
                                              bool emission = true) {
    const MediumRecord& m = v.media[medium];
    return dispatch_medium(m, [&](auto type) {
        return sample_free_flight_with<decltype(type)>(m, v.data, ray, hero, rng, w, emission);
    });
}

// Transmittance from ray.o to ray.tmax, as factors of a shadow ray's weights: T_ray (f / p_h) and
// the rescaled densities r_u, r_l (pbrt-v4 TraceTransmittance), multiplied into w. A fresh
// estimate (w = path_weights_start()) of the RGB transmittance is w.beta / average(w.r_l): unbiased
// for a hero channel chosen uniformly; w.beta alone is unbiased for any fixed hero.
// Ratio tracking: each null collision weighs sigma_n / sigma_maj; Russian roulette once the
// estimate falls below 0.05 (pbrt-v4). Homogeneous media: T_ray *= exp(-sigma_t t) exactly, r_u and
// r_l unchanged (what delta tracking's escape leaves of their ratio to T_ray).
template <class M, class Rng>
HG_HD HG_INLINE void transmittance_with(const MediumRecord& m, const float* data, Ray ray, u32 hero, Rng& rng, PathWeights& w) {
    if constexpr (M::kClosedForm) {
        w.beta *= exp_neg(M::closed_form_sigma_t(m), ray.tmax);
        (void)data; (void)hero; (void)rng;
    } else {
        Vec3f T_maj = sample_t_maj<M>(m, data, ray, hero, rng, [&](float, Vec3f, const MediumProperties& mp, Vec3f smaj, Vec3f Tm) {
            Vec3f sn = vmax(smaj - mp.sigma_a - mp.sigma_s, vec3(0.f));
            float pdf = Tm[hero] * smaj[hero];
            w.beta *= Tm * sn / pdf;
            w.r_l *= Tm * smaj / pdf;
            w.r_u *= Tm * sn / pdf;
            Vec3f tr = w.beta / average(w.r_l + w.r_u);
            if (max_component(tr) < 0.05f) {
                const float q = 0.75f;
                if (rng.next_float() < q) w.beta = vec3(0.f);
                else w.beta = w.beta / (1.f - q);
            }
            return !is_black(w.beta);
        });
        float th = T_maj[hero];
        if (is_black(w.beta)) return;
        if (!(th > 0.f)) {
            w.beta = vec3(0.f);
            return;
        }
        w.beta *= T_maj / th;
        w.r_l *= T_maj / th;
        w.r_u *= T_maj / th;
    }
}

template <class Rng>
HG_HD HG_INLINE void transmittance(const MediaView& v, u32 medium, Ray ray, u32 hero, Rng& rng, PathWeights& w) {
    const MediumRecord& m = v.media[medium];
    dispatch_medium(m, [&](auto type) { transmittance_with<decltype(type)>(m, v.data, ray, hero, rng, w); });
}

}  // namespace hg
