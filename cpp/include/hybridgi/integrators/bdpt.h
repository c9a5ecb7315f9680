// Bidirectional path tracing (Veach 1997, ch. 10; paper §2.4, eq. 9): a light
// subpath y_0..y_{s-1} started on a light and an eye subpath z_0..z_{t-1}
// started at the camera are joined by every connection strategy (s, t):
//   s = 0      the eye subpath hits an emitter (or escapes to the environment);
//   s = 1      a light point sampled afresh at z_{t-1} (next-event estimation);
//   t = 1      a light vertex connected to the camera and splatted to its pixel;
//   s, t >= 2  a shadow ray between y_{s-1} and z_{t-1}.
// Every strategy is weighted by multiple importance sampling (balance or power
// heuristic) over all strategies that can produce the same path, so the sum
// of eq. 9 is unbiased. This file holds the subpaths' walks and the
// connections; the vertices are in bdpt_vertex.h; the light and view stages
// that call them (paper Fig. 1) are in cpp/src/render_kernels.inl.
//
// Conventions (pbrt-v3 §16.3 uses the same): every vertex keeps pdf_fwd, the
// area density with which its own subpath produced it, and pdf_rev, the area
// density with which the other direction would; a connection recomputes the
// reverse densities of the (at most four) vertices it changes. Delta lobes
// store density 0 (their deltas cancel in the ratios) and the strategies that
// would connect through them are skipped. Infinite lights (environment,
// directional) start light paths on a disk facing the scene: the density of
// the direction belongs to the vertex at infinity, the disk's to the first hit.
// Throughputs: eye vertices carry the path tracer's beta; light vertices carry
// Le |cos_0| / (p_pos p_dir) times eval |cos ng_out| / (|cos ng_in| p) per
// bounce (Veach's adjoint with shading normals, §5.3, and without the 1/eta^2
// radiance scaling of refraction), so that the contribution of any strategy
// is f(x) / p(x) with f the radiance-convention measurement contribution.
#pragma once
#include "../camera/filter.h"
#include "../camera/perspective.h"
#include "../film/film.h"  // valid_sample
#include "common.h"
#include "volpath.h"  // medium_after, shadow_transmittance, kMaxNullCrossings
#include "bdpt_vertex.h"  // BdptVertex, vertex densities and sampling

namespace hg {

// ---- the two subpaths' first vertices
struct BdptLimits {
    i32 smax;  // most light-subpath vertices (light-vertex array capacity); 0 = light stage off
    i32 tmax;  // most eye-subpath vertices, camera included
    i32 max_depth;  // most edges of a full path
    bool power, absorb;
    bool hide_emitters;  // paths of one edge (camera - emitter) contribute nothing
};

HG_HD HG_INLINE BdptLimits bdpt_limits(const IntegratorParams& p) {
    BdptLimits b;
    b.max_depth = p.max_depth;
    b.smax = p.light_length < 0 ? p.max_depth : hg_min(p.light_length, p.max_depth);
    b.tmax = p.eye_length < 0 ? p.max_depth + 1 : hg_min(p.eye_length, p.max_depth + 1);
    b.power = (p.flags & kBdptBalance) == 0;
    b.absorb = (p.flags & kPathNoAbsorption) == 0;
    b.hide_emitters = (p.flags & kHideEmitters) != 0;
    return b;
}

// The light vertex y_0 of light k at p (normal n; infinite lights: n = direction
// towards the light), produced with density pdf_fwd (selection included).
HG_HD HG_INLINE BdptVertex light_vertex(const SceneView& s, u32 k, Vec3f p, Vec3f n, float pdf_fwd, Vec2f uv = {0.f, 0.f}) {
    BdptVertex v{};
    const u32 kind = light_kind(s.lights[k]);
    v.info = (kind & kLightKindInfinite) ? kVertexInfinite : kVertexLight;
    if (kind & (kLightKindDeltaPosition | kLightKindDeltaDirection)) v.info |= kVertexDeltaLight;
    if (kind & kLightKindDeltaPosition) v.info |= kVertexPointLight;
    v.p = p;
    v.ng = n;
    v.ns = n;
    v.uv = uv;  // surface emitters: where their (textured) radiance is looked up
    v.wi = n;  // infinite: towards the light
    v.material = k;
    v.light = (i32)k;
    v.pdf_fwd = pdf_fwd;
    v.beta = vec3(pdf_fwd > 0.f ? 1.f / pdf_fwd : 0.f);
    v.r = vec3(1.f);
    v.medium = -1;  // bdpt_light_start sets the light's medium
    return v;
}

// Light stage, step 1: a light by p_L(k), a point and a direction on it.
// Returns false when there is no light ray; y0 is written whenever a light exists.
struct LightRayState {
    Sampler rng;
    u32 rays;          // rays traced for this path (statistics)
    Ray ray;
    Vec3f beta;
    float pdf_next;    // density of the next vertex: solid angle (finite lights, bounces) or the disk's (infinite light)
    float beta0;       // max component of the first throughput (Russian roulette reference)
    u32 from_infinite; // the ray left an infinite light
    Vec3f r;           // media: spectral density ratios p_c / p_hero of the subpath (PathWeights::r_u)
    i32 medium;        // the medium st.ray travels in (-1: vacuum)
    u32 hero;          // the path's hero channel (bdpt_hero)
    u32 nulls;         // null boundaries passed in a row
};

HG_HD HG_INLINE bool bdpt_light_start(const SceneView& s, Sampler& rng, BdptVertex* y0, LightRayState* st) {
    if (s.num_lights == 0) return false;
    float p_sel, ur;
    u32 k = s.light_select.sample(rng.next_float(), &p_sel, &ur);
    Vec2f up = rng.next_2d(), ud = rng.next_2d();
    LightEmission e = sample_light_emission(s, k, up, ud);
    const bool inf = (light_kind(s.lights[k]) & kLightKindInfinite) != 0;
    const float pdf0 = inf ? p_sel * e.pdf_dir : p_sel * e.pdf_pos;
    *y0 = light_vertex(s, k, e.p, e.n, pdf0, e.uv);
    if (!e.valid || !(p_sel > 0.f) || !(e.pdf_pos > 0.f) || !(e.pdf_dir > 0.f) || is_black(e.Le)) return false;
    const bool surface = !inf && (y0->info & kVertexPointLight) == 0;
    float c = surface ? fabsf(dot(e.n, e.d)) : 1.f;
    st->beta = e.Le * (c / (p_sel * e.pdf_pos * e.pdf_dir));
    st->beta0 = max_component(st->beta);
    st->pdf_next = inf ? e.pdf_pos : e.pdf_dir;
    st->from_infinite = inf ? 1u : 0u;
    st->r = vec3(1.f);
    st->nulls = 0;
    st->medium = s.media.count ? light_start_medium(s, k, e.n, e.d) : -1;
    y0->medium = st->medium;
    y0->r = vec3(1.f);
    st->ray.o = surface ? offset_origin(e.p, e.n, e.d) : e.p;
    st->ray.d = e.d;
    st->ray.tmax = kInf;
    return st->beta0 > 0.f && is_finite(st->beta);
}

// Density of a new vertex v reached by the ray of st from prev.
HG_HD HG_INLINE float arrival_pdf(const LightRayState& st, const BdptVertex& prev, const BdptVertex& v) {
    return st.from_infinite ? infinite_to_area(st.pdf_next, prev.wi, v) : to_area(st.pdf_next, prev.p, v);
}

// Free flight along a subpath's ray in its current medium (delta tracking, media/media.h), the
// throughput and spectral ratios updated: kMediumScatter at ff.p, kMediumAbsorb (the subpath
// ends) or kMediumEscape (to the hit, or to infinity when !found). `emission`: eye subpaths
// collect the medium's emission at every collision into ff.emitted (s = 0 for emissive media).
template <class Rng>
HG_HD HG_INLINE FreeFlight subpath_free_flight(const SceneView& s, Ray ray, bool found, const Hit& h, i32 medium, u32 hero,
                                               Rng& rng, Vec3f* beta, Vec3f* r, bool emission) {
    ray.tmax = found ? h.t : kInf;
    PathWeights w{*beta, *r, vec3(1.f)};
    const FreeFlight ff = sample_free_flight(s.media, (u32)medium, ray, hero, rng, w, emission);
    *beta = w.beta;
    *r = w.r_u;
    return ff;
}

// Light stage, step 3: the vertex y_len at the closest hit of st.ray (found) or at a
// scattering collision before it, then the next ray (or the end of the light subpath: false).
// A null boundary adds no vertex: the ray goes on through it (true, *len unchanged).
HG_HD HG_INLINE bool bdpt_light_hit(const SceneView& s, bool found, const Hit& h, BdptVertex* Y, u32* len, LightRayState* st,
                                    const IntegratorParams& p, const BdptLimits& lim) {
    BdptVertex& prev = Y[*len - 1];
    if (st->medium >= 0) {
        const FreeFlight ff = subpath_free_flight(s, st->ray, found, h, st->medium, st->hero, st->rng, &st->beta, &st->r, false);
        if (ff.event == kMediumAbsorb) return false;
        if (ff.event == kMediumScatter) {
            BdptVertex v = medium_vertex(ff.p, -st->ray.d, st->beta, st->medium, st->r);
            v.pdf_fwd = arrival_pdf(*st, prev, v);
            const u32 j = (*len)++;
            Y[j] = v;
            st->nulls = 0;
            if ((i32)*len >= lim.smax) return false;
            const PhaseRecord ph = phase_of(s.media.media[st->medium]);
            const PhaseSample ps = Phase::sample(ph, v.wi, st->rng.next_2d());
            if (!ps.valid || !(ps.pdf > 0.f)) return false;
            prev.pdf_rev = to_area(Phase::pdf(ph, ps.wi, v.wi), v.p, prev);
            st->beta *= ps.weight;
            st->pdf_next = ps.pdf;
            st->from_infinite = 0u;
            if ((i32)j >= p.rr_depth &&
                !russian_roulette(max_component(st->beta) / (st->beta0 * average(st->r)), st->rng.next_float(), &st->beta))
                return false;
            st->ray = Ray{ff.p, ps.wi, kInf};
            return true;
        }
    }
    if (!found) return false;
    const SurfaceHit sh = surface_at(s, st->ray, h);
    const MaterialRecord& mr = s.materials[sh.material];
    if (mr.flags & kMaterialNull) {  // index-matched boundary: no vertex, no depth (as volpath)
        if (++st->nulls > kMaxNullCrossings) return false;
        st->medium = medium_after(mr, sh.ng, st->ray.d, st->medium);
        st->ray = spawn_ray(sh, st->ray.d);
        return true;
    }
    st->nulls = 0;
    BdptVertex v = surface_vertex(sh, -st->ray.d, st->beta);
    v.pdf_fwd = arrival_pdf(*st, prev, v);
    v.r = st->r;
    v.medium = st->medium;
    const u32 j = (*len)++;
    Y[j] = v;
    if ((i32)*len >= lim.smax) return false;
    const ShadingPoint sp = shading_point(s, sh, v.wi);
    VertexSample vs = sample_vertex(sh, sp, v.wi, true, lim.absorb, st->rng);
    if (!vs.valid) return false;
    if (vs.delta) Y[j].info |= kVertexDelta;
    prev.pdf_rev = to_area(vs.pdf_rev, v.p, prev);
    st->beta *= vs.weight;
    st->pdf_next = vs.pdf;
    st->from_infinite = 0u;
    // Russian roulette on the throughput relative to the emitted one (with media: of the
    // spectral MIS estimate beta / average(r), as volpath)
    const float score = s.media.count ? max_component(st->beta) / (st->beta0 * average(st->r))
                                      : max_component(st->beta) / st->beta0;
    if ((i32)j >= p.rr_depth && !russian_roulette(score, st->rng.next_float(), &st->beta))
        return false;
    st->medium = medium_after(mr, sh.ng, vs.d, st->medium);
    st->ray = spawn_ray(sh, vs.d);
    return true;
}

// View stage state of one eye subpath.
struct EyeState {
    Sampler rng;
    Ray ray;
    Vec3f beta;
    float pdf_next;   // solid-angle density of ray.d
    Vec3f L;          // this sample's value for its own pixel
    float eta_scale;  // product of eta^2 over refractions (Russian roulette, as the path tracer)
    float u_light[3]; // random numbers of the s = 1 connection at the current vertex
    u32 rays;
    Vec3f r;          // media: spectral density ratios p_c / p_hero of the subpath (PathWeights::r_u)
    i32 medium;       // the medium st.ray travels in (-1: vacuum)
    u32 hero;         // the path's hero channel (bdpt_hero)
    u32 nulls;        // null boundaries passed in a row
    u32 fresh;        // the last bdpt_eye_hit stored a vertex (else it passed a null boundary)
    u32 invalid;      // contributions of this path dropped as invalid (film.h valid_sample): its sample is dropped
};

HG_HD HG_INLINE BdptVertex camera_vertex(const CameraRecord& cam) {
    BdptVertex v{};
    v.info = kVertexCamera;
    v.p = camera_origin(cam);
    v.beta = vec3(1.f);
    v.pdf_fwd = 1.f;
    v.r = vec3(1.f);
    v.medium = -1;
    return v;
}

// View stage, step 1: the camera vertex z_0 and the primary ray.
// The film position is drawn from the pixel's reconstruction filter with its
// weight in the throughput (camera/filter.h), as the megakernels do.
HG_HD HG_INLINE void bdpt_eye_start(const CameraRecord& cam, u32 x, u32 y, BdptVertex* Z, EyeState* st) {
    const Vec2f uf = st->rng.next_2d();
    float fw;
    const Vec2f f = filter_sample(cam, x, y, uf.x, uf.y, &fw);
    st->ray = camera_ray(cam, f.x / cam.width, f.y / cam.height);
    st->pdf_next = camera_pdf_dir(cam, st->ray.d);
    st->beta = vec3(fw);
    st->L = vec3(0.f);
    st->eta_scale = 1.f;
    st->r = vec3(1.f);
    st->nulls = 0;
    st->fresh = 1;
    Z[0] = camera_vertex(cam);
    Z[0].medium = st->medium;  // set by the caller (SceneView::camera_medium)
}

// View stage, steps 2-6 for one eye subpath: the vertex z_len at the hit (or
// at infinity, or at a scattering collision in the current medium), then the
// next ray (false: the subpath ends). The caller adds the s = 0 contribution
// when st->fresh; a null boundary stores no vertex (st->fresh = 0, true). The
// medium's emission along the segment (s = 0 for emissive media, as volpath)
// goes into st->L here. The random numbers of the s = 1 connection are drawn
// here so that the path's random stream does not depend on the schedule.
HG_HD HG_INLINE bool bdpt_eye_hit(const SceneView& s, bool found, const Hit& h, BdptVertex* Z, u32* len, EyeState* st,
                                  const IntegratorParams& p, const BdptLimits& lim) {
    BdptVertex& prev = Z[*len - 1];
    st->fresh = 1;
    if (st->medium >= 0) {
        // emission only where a path of this length is allowed (volpath: depth < max_depth)
        const bool emit = (i32)*len - 1 < lim.max_depth;
        const FreeFlight ff = subpath_free_flight(s, st->ray, found, h, st->medium, st->hero, st->rng, &st->beta, &st->r, emit);
        if (valid_sample(ff.emitted)) st->L += ff.emitted;
        else ++st->invalid;
        if (ff.event == kMediumAbsorb) { st->fresh = 0; return false; }
        if (ff.event == kMediumScatter) {
            BdptVertex v = medium_vertex(ff.p, -st->ray.d, st->beta, st->medium, st->r);
            v.pdf_fwd = to_area(st->pdf_next, prev.p, v);
            const u32 j = (*len)++;
            Z[j] = v;
            st->nulls = 0;
            st->u_light[0] = st->rng.next_float();
            const Vec2f ul = st->rng.next_2d();
            st->u_light[1] = ul.x;
            st->u_light[2] = ul.y;
            if ((i32)*len >= lim.tmax) return false;
            const PhaseRecord ph = phase_of(s.media.media[st->medium]);
            const PhaseSample ps = Phase::sample(ph, v.wi, st->rng.next_2d());
            if (!ps.valid || !(ps.pdf > 0.f)) return false;
            if (j >= 2) prev.pdf_rev = to_area(Phase::pdf(ph, ps.wi, v.wi), v.p, prev);
            st->beta *= ps.weight;
            st->pdf_next = ps.pdf;
            if ((i32)j >= p.rr_depth &&
                !russian_roulette(max_component(st->beta) * st->eta_scale / average(st->r), st->rng.next_float(), &st->beta))
                return false;
            st->ray = Ray{ff.p, ps.wi, kInf};
            return true;
        }
    }
    if (!found) {
        BdptVertex v{};
        v.info = kVertexInfinite;
        v.wi = st->ray.d;
        v.beta = st->beta;
        v.pdf_fwd = st->pdf_next;
        v.light = s.env_light;
        v.r = st->r;
        v.medium = -1;
        Z[(*len)++] = v;
        return false;
    }
    const SurfaceHit sh = surface_at(s, st->ray, h);
    const MaterialRecord& mr = s.materials[sh.material];
    if (mr.flags & kMaterialNull) {  // index-matched boundary: no vertex, no depth (as volpath)
        st->fresh = 0;
        if (++st->nulls > kMaxNullCrossings) return false;
        st->medium = medium_after(mr, sh.ng, st->ray.d, st->medium);
        st->ray = spawn_ray(sh, st->ray.d);
        return true;
    }
    st->nulls = 0;
    BdptVertex v = surface_vertex(sh, -st->ray.d, st->beta);
    v.pdf_fwd = to_area(st->pdf_next, prev.p, v);
    v.r = st->r;
    v.medium = st->medium;
    const u32 j = (*len)++;
    Z[j] = v;
    st->u_light[0] = st->rng.next_float();
    const Vec2f ul = st->rng.next_2d();
    st->u_light[1] = ul.x;
    st->u_light[2] = ul.y;
    if ((i32)*len >= lim.tmax) return false;
    const ShadingPoint sp = shading_point(s, sh, v.wi);
    VertexSample vs = sample_vertex(sh, sp, v.wi, false, lim.absorb, st->rng);
    if (!vs.valid) return false;
    if (vs.delta) Z[j].info |= kVertexDelta;
    if (j >= 2) prev.pdf_rev = to_area(vs.pdf_rev, v.p, prev);
    st->beta *= vs.weight;
    st->eta_scale *= vs.eta * vs.eta;
    st->pdf_next = vs.pdf;
    // same rule as the path tracer (depth j - 1 there); with media volpath's (of beta / average(r))
    const float score = s.media.count ? max_component(st->beta) * st->eta_scale / average(st->r)
                                      : max_component(st->beta) * st->eta_scale;
    if ((i32)j >= p.rr_depth && !russian_roulette(score, st->rng.next_float(), &st->beta))
        return false;
    st->medium = medium_after(mr, sh.ng, vs.d, st->medium);
    st->ray = spawn_ray(sh, vs.d);
    return true;
}

// ---- MIS (Veach 1997 §10.2: the ratios p_{i+1} / p_i of neighbouring strategies)
struct MisInput {
    const BdptVertex* Y;       // light subpath; y_{s-1} is y_last
    const BdptVertex* y_last;  // may lie outside Y (s = 1: the fresh light sample)
    const BdptVertex* Z;       // eye subpath, z_0 the camera
    i32 s, t;
    float pr_y1, pr_y2, pr_z1, pr_z2;  // connection's reverse densities of y_{s-1}, y_{s-2}, z_{t-1}, z_{t-2}
    u32 light_info;                    // info of the path's light endpoint
};

// Could strategy (s', t') have produced a path of this length under the limits?
HG_HD HG_INLINE bool strategy_allowed(i32 s, i32 t, const BdptLimits& lim, u32 light_info) {
    if (t < 1 || s < 0) return false;
    if (t == 1) {
        if (s < 1 || s > lim.smax) return false;
        // the camera cannot see a point light or a light at infinity through a connection
        if (s == 1 && ((light_info & kVertexPointLight) || vtype_of(light_info) == kVertexInfinite)) return false;
        return true;
    }
    if (t > lim.tmax) return false;
    if (s <= 1) return true;  // s = 0 (checked for hittable lights by the caller), s = 1 needs no light subpath
    return s <= lim.smax;
}

HG_HD HG_INLINE float mis_ratio(float num, float den, bool power) {
    float r = (num != 0.f ? num : 1.f) / (den != 0.f ? den : 1.f);
    return power ? r * r : r;
}

HG_HD HG_INLINE float mis_weight(const MisInput& in, const BdptLimits& lim) {
    const i32 s = in.s, t = in.t;
    auto yv = [&](i32 i) -> const BdptVertex& { return i == s - 1 ? *in.y_last : in.Y[i]; };
    auto y_rev = [&](i32 i) { return i == s - 1 ? in.pr_y1 : (i == s - 2 ? in.pr_y2 : in.Y[i].pdf_rev); };
    auto z_rev = [&](i32 i) { return i == t - 1 ? in.pr_z1 : (i == t - 2 ? in.pr_z2 : in.Z[i].pdf_rev); };
    auto y_delta = [&](i32 i) { return i == s - 1 ? false : vdelta(in.Y[i]); };
    auto z_delta = [&](i32 i) { return i == t - 1 ? false : vdelta(in.Z[i]); };
    float sum = 0.f, ri = 1.f;
    // Eye vertices moved to the light subpath: strategies (s + t - i, i).
    for (i32 i = t - 1; i > 0; --i) {
        ri *= mis_ratio(z_rev(i), in.Z[i].pdf_fwd, lim.power);
        if (!z_delta(i) && !z_delta(i - 1) && strategy_allowed(s + t - i, i, lim, in.light_info)) sum += ri;
    }
    // Light vertices moved to the eye subpath: strategies (i, s + t - i).
    ri = 1.f;
    for (i32 i = s - 1; i >= 0; --i) {
        ri *= mis_ratio(y_rev(i), yv(i).pdf_fwd, lim.power);
        bool ok = i > 0 ? (!y_delta(i) && !y_delta(i - 1)) : (in.light_info & kVertexDeltaLight) == 0;
        if (ok && strategy_allowed(i, s + t - i, lim, in.light_info)) sum += ri;
    }
    return 1.f / (1.f + sum);
}

// ---- connections. Each returns the MIS-weighted contribution; `valid` is
// false when it is zero. Those needing a visibility test fill `shadow`.
struct Connection {
    Vec3f value;
    Ray shadow;
    float film_x, film_y;  // t = 1: where the camera sees the light vertex (pixels), splatted by the filter
    Vec3f r;               // media: the two subpaths' spectral ratios r_y r_z (the shadow ray's r_l joins them)
    i32 medium;            // the medium the shadow ray starts in
    bool valid, needs_shadow;
};

// s = 0: eye vertex z = Z[t-1] (t >= 2) on an emitter or at infinity. The
// weight only involves eye vertices.
HG_HD HG_INLINE Vec3f bdpt_connect_s0(const SceneView& s, const BdptVertex* Z, i32 t, const BdptLimits& lim,
                                     float* weight_out) {
    const BdptVertex& z = Z[t - 1];
    *weight_out = 0.f;
    if (lim.hide_emitters && t == 2) return vec3(0.f);  // the camera sees this emitter directly
    i32 k;
    Vec3f Le;
    MisInput in{};
    in.s = 0; in.t = t; in.Z = Z;
    if (vtype(z) == kVertexInfinite) {
        if (s.env_light < 0) return vec3(0.f);
        k = s.env_light;
        Le = env_radiance(s, s.lights[k], z.wi);
        in.pr_z1 = light_pdf(s, (u32)k, z.p, z.p, z.ng, z.wi);  // selection x the light's direction density
        if (t - 2 >= 1) in.pr_z2 = infinite_to_area(light_emission_pdf_pos(s, (u32)k, z.p, z.ng), z.wi, Z[t - 2]);
        in.light_info = kVertexInfinite;
    } else {
        if (z.light < 0) return vec3(0.f);
        k = z.light;
        Le = light_emitted(s, (u32)k, z.ng, z.uv, z.wi);
        in.pr_z1 = s.light_select.pmf((u32)k) * light_emission_pdf_pos(s, (u32)k, z.p, z.ng);
        if (t - 2 >= 1) in.pr_z2 = to_area(light_emission_pdf_dir(s, (u32)k, z.ng, z.wi), z.p, Z[t - 2]);
        in.light_info = kVertexLight;
    }
    if (is_black(Le)) return vec3(0.f);
    // A light endpoint that light sampling cannot produce (a shape without area sampling,
    // an environment direction of density 0): no strategy with s >= 1 has this path, so
    // s = 0 takes its full weight (mis_ratio would read the 0 density as a delta's 1).
    *weight_out = in.pr_z1 > 0.f ? mis_weight(in, lim) : 1.f;
    // media: the one-sample spectral MIS estimate over RGB (volpath's beta / average(r_u))
    return s.media.count ? z.beta * Le / average(z.r) : z.beta * Le;
}

// s = 1 for a given light sample ls of light k (pdf with the selection p_sel
// included) at eye vertex z = Z[t-1] (t >= 2).
HG_HD HG_INLINE Connection bdpt_connect_s1_at(const SceneView& s, const BdptVertex* Z, i32 t, const BdptLimits& lim,
                                              u32 k, float p_sel, const LightSample& ls, float* weight_out) {
    Connection c{};
    *weight_out = 0.f;
    const BdptVertex& z = Z[t - 1];
    const VertexScatter sp = vertex_scatter(s, z);
    Vec3f f = sp.f(z.wi, ls.wi);
    if (is_black(f)) return c;
    const bool inf = (light_kind(s.lights[k]) & kLightKindInfinite) != 0;
    BdptVertex y0 = light_vertex(s, k, inf ? z.p : ls.p, inf ? ls.wi : ls.n,
                                 inf ? ls.pdf : p_sel * light_emission_pdf_pos(s, k, ls.p, ls.n));
    MisInput in{};
    in.s = 1; in.t = t; in.Y = &y0; in.y_last = &y0; in.Z = Z; in.light_info = y0.info;
    in.pr_y1 = to_area(sp.pdf(z.wi, ls.wi, lim.absorb), z.p, y0);
    in.pr_z1 = inf ? infinite_to_area(light_emission_pdf_pos(s, k, ls.p, ls.n), ls.wi, z)
                   : to_area(light_emission_pdf_dir(s, k, ls.n, -ls.wi), ls.p, z);
    if (t - 2 >= 1) in.pr_z2 = to_area(sp.pdf(ls.wi, z.wi, lim.absorb), z.p, Z[t - 2]);
    *weight_out = mis_weight(in, lim);
    c.value = z.beta * f * ls.value / ls.pdf;
    if (sp.medium) c.shadow = Ray{z.p, ls.wi, ls.dist == kInf ? kInf : ls.dist * (1.f - kShadowEpsilon)};  // as volpath
    else c.shadow = shadow_ray_to(z.p, z.ng, z.eps, ls);
    c.r = z.r;
    c.medium = vertex_medium_towards(s, z, ls.wi);
    c.valid = true;
    c.needs_shadow = true;
    return c;
}

// s = 1: a light point sampled afresh from eye vertex z = Z[t-1] (t >= 2), by
// p_L(k) and the light's own sampling (the path tracer's next-event estimation).
HG_HD HG_INLINE Connection bdpt_connect_s1(const SceneView& s, const BdptVertex* Z, i32 t, const BdptLimits& lim,
                                           float u_sel, Vec2f u, float* weight_out) {
    *weight_out = 0.f;
    const BdptVertex& z = Z[t - 1];
    if (s.num_lights == 0 || (vtype(z) != kVertexSurface && !vmedium(z))) return Connection{};
    float p_sel, ur;
    u32 k = s.light_select.sample(u_sel, &p_sel, &ur);
    LightSample ls = sample_light_k(s, k, z.p, u);
    if (!(ls.pdf > 0.f) || is_black(ls.value) || !(p_sel > 0.f)) return Connection{};
    ls.pdf *= p_sel;
    return bdpt_connect_s1_at(s, Z, t, lim, k, p_sel, ls, weight_out);
}

// A shadow ray between two surface points, each end lifted off its surface.
HG_HD HG_INLINE Ray segment_ray(Vec3f a, Vec3f na, float ea, bool a_surface, Vec3f b, Vec3f nb, float eb, bool b_surface) {
    Vec3f d = b - a;
    Ray r;
    r.o = a_surface ? offset_origin(a, na, d, ea) : a;
    Vec3f e = b_surface ? offset_origin(b, nb, -d, eb) : b;
    Vec3f de = e - r.o;
    float l = length(de);
    r.d = de / l;
    r.tmax = l * (1.f - kShadowEpsilon);
    return r;
}

// s >= 2, t >= 2: light vertex y = Y[s-1] and eye vertex z = Z[t-1] (surface or medium vertices).
HG_HD HG_INLINE Connection bdpt_connect_st(const SceneView& s, const BdptVertex* Y, i32 sv, const BdptVertex* Z, i32 t,
                                           const BdptLimits& lim, float* weight_out) {
    Connection c{};
    *weight_out = 0.f;
    const BdptVertex& y = Y[sv - 1];
    const BdptVertex& z = Z[t - 1];
    if ((vtype(z) != kVertexSurface && !vmedium(z)) || (vtype(y) != kVertexSurface && !vmedium(y))) return c;
    Vec3f d = y.p - z.p;
    float d2 = dot(d, d);
    if (!(d2 > 0.f)) return c;
    Vec3f w = d / sqrtf(d2);  // z -> y
    float cy_in = vertex_cos(y, y.wi), cy_out = vertex_cos(y, w);
    if (!(cy_in > 0.f) || !(cy_out > 0.f)) return c;
    const VertexScatter spz = vertex_scatter(s, z);
    Vec3f fz = spz.f(z.wi, w);
    if (is_black(fz)) return c;
    const VertexScatter spy = vertex_scatter(s, y);
    Vec3f fy = spy.f(-w, y.wi);
    if (is_black(fy)) return c;
    MisInput in{};
    in.s = sv; in.t = t; in.Y = Y; in.y_last = &y; in.Z = Z; in.light_info = Y[0].info;
    in.pr_z1 = to_area(spy.pdf(y.wi, -w, lim.absorb), y.p, z);
    in.pr_y1 = to_area(spz.pdf(z.wi, w, lim.absorb), z.p, y);
    in.pr_y2 = to_area(spy.pdf(-w, y.wi, lim.absorb), y.p, Y[sv - 2]);
    if (t - 2 >= 1) in.pr_z2 = to_area(spz.pdf(w, z.wi, lim.absorb), z.p, Z[t - 2]);
    *weight_out = mis_weight(in, lim);
    c.value = z.beta * fz * fy * y.beta * (cy_out / (d2 * cy_in));
    c.shadow = segment_ray(z.p, z.ng, z.eps, !spz.medium, y.p, y.ng, y.eps, !spy.medium);
    c.r = z.r * y.r;
    c.medium = vertex_medium_towards(s, z, w);
    c.valid = true;
    c.needs_shadow = true;
    return c;
}

// t = 1: light vertex y = Y[s-1] seen by the camera (z_0 = Z[0]); the
// contribution goes to the pixel the camera sees y in (light tracing).
HG_HD HG_INLINE Connection bdpt_connect_t1(const SceneView& s, const CameraRecord& cam, const BdptVertex* Y, i32 sv,
                                           const BdptVertex* Z, const BdptLimits& lim, float* weight_out) {
    Connection c{};
    *weight_out = 0.f;
    const BdptVertex& y = Y[sv - 1];
    const u32 yt = vtype(y);
    if (yt == kVertexInfinite || yt == kVertexCamera) return c;
    if (sv == 1 && (y.info & kVertexPointLight)) return c;
    if (sv == 1 && lim.hide_emitters) return c;  // an emitter seen directly
    CameraLook look = camera_look(cam, y.p);
    if (!look.valid) return c;
    Vec3f cam_o = camera_origin(cam);
    Vec3f d = cam_o - y.p;
    float d2 = dot(d, d);
    if (!(d2 > 0.f)) return c;
    Vec3f w = d / sqrtf(d2);  // y -> camera
    float cy_out = vertex_cos(y, w);
    if (!(cy_out > 0.f)) return c;
    MisInput in{};
    in.s = sv; in.t = 1; in.Y = Y; in.y_last = &y; in.Z = Z; in.light_info = Y[0].info;
    in.pr_y1 = to_area(look.importance, cam_o, y);
    Vec3f value;
    if (sv == 1) {
        Vec3f Le = light_emitted(s, y.material, y.ng, y.uv, w);
        if (is_black(Le)) return c;
        value = Le * y.beta * (cy_out / d2);
    } else {
        float cy_in = vertex_cos(y, y.wi);
        if (!(cy_in > 0.f)) return c;
        const VertexScatter spy = vertex_scatter(s, y);
        Vec3f fy = spy.f(w, y.wi);
        if (is_black(fy)) return c;
        value = y.beta * fy * (cy_out / (d2 * cy_in));
        in.pr_y2 = to_area(spy.pdf(w, y.wi, lim.absorb), y.p, Y[sv - 2]);
    }
    *weight_out = mis_weight(in, lim);
    c.value = value * look.importance;
    c.film_x = look.film_x;
    c.film_y = look.film_y;
    c.shadow = segment_ray(y.p, y.ng, y.eps, !vmedium(y), cam_o, vec3(0.f), 0.f, false);
    c.r = y.r;
    c.medium = vertex_medium_towards(s, y, w);
    c.valid = true;
    c.needs_shadow = true;
    return c;
}

// The stage-wise configuration (render_kernels.inl's bdpt_pass) has no per-sample radiance();
// it registers a marker so that its tag and name come from this file like the others'.
struct BdptIntegrator {
    static constexpr bool kStages = true;
};
HG_REGISTER(integrator, kIntegratorBdpt, 3, "bdpt", BdptIntegrator);

}  // namespace hg
