// BDPT's path vertices (integrators/bdpt.h): the vertex record, its area densities, the BSDF or
// phase function at a vertex and sampling from it, the medium a vertex leaves into, and the per-path
// keys (hero channel, shadow-ray streams). Surface vertices keep the shading frame, medium vertices
// (kVertexMedium) the medium and their subpath's spectral ratios; densities of medium vertices have
// no cosine (pbrt-v3 §16.3).
#pragma once
#include "common.h"
#include "volpath.h"  // medium_after, FreeFlight, PathWeights

namespace hg {

constexpr i32 kBdptMaxDepth = 64;  // longest path BDPT accepts (vertex arrays are sized by it)

enum BdptVertexType : u32 {
    kVertexCamera = 0, kVertexSurface = 1, kVertexLight = 2, kVertexInfinite = 3,
    kVertexMedium = 4,  // a real scattering collision in a medium (phase function, no surface)
};
enum BdptVertexFlags : u32 {
    kVertexDelta = 1u << 8,       // the subpath left this vertex through a delta lobe
    kVertexDeltaLight = 1u << 9,  // light endpoint that cannot be hit (point, spot, directional)
    kVertexPointLight = 1u << 10, // light endpoint without a surface (point, spot)
};

struct BdptVertex {
    Vec3f p;    u32 info;      // BdptVertexType | BdptVertexFlags
    Vec3f ng;   u32 material;  // light vertices: the light index
    Vec3f ns;   u32 prim;      // shading normal as mesh_surface gives it
    Vec3f wi;   float pdf_fwd; // unit direction to the previous vertex of its subpath; infinite: towards the light
    Vec3f beta; float pdf_rev;
    Vec2f uv;   i32 light;     // the emitter on this surface (tri_light, a shape's light), or -1
    float eps;                 // the surface's extra ray offset (implicit shapes; SurfaceHit::eps)
    Vec3f dpdu; u32 has_tangents;  // tangents as surface_at gave them (shapes; meshes: on demand)
    Vec3f dpdv; u32 pad;
    Vec3f r;    i32 medium;    // media: the subpath's spectral density ratios p_c / p_hero up to this vertex
                               // (PathWeights::r_u); the medium it lies in (kVertexMedium) or that its
                               // arriving ray crossed (surfaces; lights: where they emit into), -1 vacuum
};

HG_HD HG_INLINE u32 vtype_of(u32 info) { return info & 0xffu; }
HG_HD HG_INLINE u32 vtype(const BdptVertex& v) { return vtype_of(v.info); }
HG_HD HG_INLINE bool vdelta(const BdptVertex& v) { return (v.info & kVertexDelta) != 0; }

HG_HD HG_INLINE SurfaceHit vertex_surface(const BdptVertex& v) {
    SurfaceHit sh;
    sh.p = v.p; sh.ng = v.ng; sh.ns = v.ns; sh.uv = v.uv; sh.prim = v.prim; sh.material = v.material; sh.light = v.light;
    sh.dpdu = v.dpdu; sh.dpdv = v.dpdv; sh.has_tangents = v.has_tangents != 0; sh.eps = v.eps;
    return sh;
}

HG_HD HG_INLINE BdptVertex surface_vertex(const SurfaceHit& sh, Vec3f wi, Vec3f beta) {
    BdptVertex v{};
    v.p = sh.p; v.ng = sh.ng; v.ns = sh.ns; v.uv = sh.uv; v.prim = sh.prim; v.material = sh.material; v.light = sh.light;
    v.dpdu = sh.dpdu; v.dpdv = sh.dpdv; v.has_tangents = sh.has_tangents ? 1u : 0u; v.eps = sh.eps;
    v.info = kVertexSurface;
    v.wi = wi;
    v.beta = beta;
    v.r = vec3(1.f);
    v.medium = -1;
    return v;
}

// A scattering vertex in medium `medium` at p (wi towards the previous vertex).
HG_HD HG_INLINE BdptVertex medium_vertex(Vec3f p, Vec3f wi, Vec3f beta, i32 medium, Vec3f r) {
    BdptVertex v{};
    v.info = kVertexMedium;
    v.p = p;
    v.wi = wi;
    v.beta = beta;
    v.light = -1;
    v.r = r;
    v.medium = medium;
    return v;
}
HG_HD HG_INLINE bool vmedium(const BdptVertex& v) { return vtype(v) == kVertexMedium; }

// Area density at vertex `to` of a direction density pdf_w from point `from`
// (no cosine for points without a surface; vertices at infinity keep solid angle).
HG_HD HG_INLINE float to_area(float pdf_w, Vec3f from, const BdptVertex& to) {
    if (vtype(to) == kVertexInfinite) return pdf_w;
    Vec3f d = to.p - from;
    float d2 = dot(d, d);
    if (!(d2 > 0.f)) return 0.f;
    float c = (to.info & kVertexPointLight) || vtype(to) == kVertexCamera || vmedium(to) ? 1.f : fabsf(dot(to.ng, d)) / sqrtf(d2);
    return pdf_w * c / d2;
}
// Area density at `to` of a ray from an infinite light along -w whose origin has disk density pdf_pos.
HG_HD HG_INLINE float infinite_to_area(float pdf_pos, Vec3f w, const BdptVertex& to) {
    return vmedium(to) ? pdf_pos : pdf_pos * fabsf(dot(to.ng, w));
}
// |cos| between a vertex's geometric normal and w; 1 at medium vertices (pbrt-v3 §16.3.1: no
// cosine in the area-measure conversions or the throughput at points without a surface).
HG_HD HG_INLINE float vertex_cos(const BdptVertex& v, Vec3f w) { return vmedium(v) ? 1.f : fabsf(dot(v.ng, w)); }

// ---- the BSDF at a vertex, by component weight (eq. 16 with the throughput
// left out: then a vertex's sampling density depends on the vertex alone, as
// MIS between strategies needs)
HG_HD HG_INLINE float bdpt_component_probabilities(const MaterialView& m, float* q, bool absorb) {
    float total = 0.f;
    for (u32 i = 0; i < m.n; ++i) { q[i] = (m.alpha[i].x + m.alpha[i].y + m.alpha[i].z) / 3.f; total += q[i]; }
    if (total > 1.f || (!absorb && total > 0.f)) {
        for (u32 i = 0; i < m.n; ++i) q[i] /= total;
        total = 1.f;
    }
    return total;
}

// Solid-angle density of sampling `sampled` from `given` (world, unit) at a
// shading point: the mixture sum_i q_i p_i (delta lobes add nothing).
HG_HD HG_INLINE float vertex_pdf(const ShadingPoint& sp, Vec3f given, Vec3f sampled, bool absorb) {
    float q[kMaxComponents];
    bdpt_component_probabilities(sp.m, q, absorb);
    Vec3f a = sp.fr.to_local(given), b = sp.fr.to_local(sampled);
    float p = 0.f;
    for (u32 i = 0; i < sp.m.n; ++i)
        if (q[i] > 0.f) p += q[i] * Component::pdf(sp.m.comp(i), a, b);
    return p;
}
// f(wo, wi) |cos(ns, wi)| with wi towards the light side (radiance convention),
// times the perturbed-normal factor of wi (the path tracer's, so every strategy
// estimates the same f).
HG_HD HG_INLINE Vec3f vertex_f(const ShadingPoint& sp, Vec3f wo, Vec3f wi) {
    return material_eval(sp.m, sp.fr.to_local(wo), sp.fr.to_local(wi)) * sp.normal_factor(wi);
}

struct VertexSample {
    Vec3f d;        // sampled direction (world)
    Vec3f weight;   // throughput factor
    float pdf;      // solid-angle density of d (0 for a delta lobe)
    float pdf_rev;  // density of sampling `given` from d
    float eta;      // IOR ratio crossed (Russian roulette)
    bool delta, valid;
};

// Continue a subpath from vertex (sh, sp) seen along `given` (towards the
// previous vertex). Eye mode: weight = f cos / p. Light mode (importance):
// weight = f(d, given) |cos ns given| |cos ng d| / (|cos ng given| p).
template <class Rng>
HG_HD HG_INLINE VertexSample sample_vertex_with(const SurfaceHit& sh, const ShadingPoint& sp, Vec3f given, bool light_mode,
                                                bool absorb, Rng& rng) {
    VertexSample vs{};
    float q[kMaxComponents];
    bdpt_component_probabilities(sp.m, q, absorb);
    float usel = rng.next_float();
    Vec2f u = rng.next_2d();
    float uc = rng.next_float();
    u32 j = 0;
    float acc = 0.f;
    for (; j < sp.m.n; ++j) {
        if (usel < acc + q[j]) break;
        acc += q[j];
    }
    if (j == sp.m.n || q[j] <= 0.f) return vs;  // absorbed (event N + 1 of eq. 16)
    const Vec3f g = sp.fr.to_local(given);
    ComponentSample cs = Component::sample(sp.m.comp(j), g, u, uc);
    if (!cs.valid) return vs;
    vs.d = sp.fr.to_world(cs.wi);
    vs.eta = cs.eta;
    const float cg_g = fabsf(dot(sh.ng, given)), cg_d = fabsf(dot(sh.ng, vs.d));
    if (!(cg_g > 0.f) || !(cg_d > 0.f)) return vs;
    if (cs.delta) {
        vs.delta = true;
        vs.weight = sp.m.alpha[j] * cs.weight / q[j];
        if (light_mode) {  // undo the radiance scaling; Veach's shading-normal factor
            float cs_g = fabsf(g.z), cs_d = fabsf(cs.wi.z);
            if (!(cs_d > 0.f)) return vs;
            vs.weight *= cs.eta * cs.eta * (cs_g * cg_d) / (cs_d * cg_g);
        }
    } else {
        float p = 0.f, pr = 0.f;
        for (u32 i = 0; i < sp.m.n; ++i) {
            if (q[i] <= 0.f) continue;
            p += q[i] * Component::pdf(sp.m.comp(i), g, cs.wi);
            pr += q[i] * Component::pdf(sp.m.comp(i), cs.wi, g);
        }
        if (!(p > 0.f)) return vs;
        vs.pdf = p;
        vs.pdf_rev = pr;
        if (light_mode) vs.weight = material_eval(sp.m, cs.wi, g) * (cg_d / (cg_g * p));
        else vs.weight = material_eval(sp.m, g, cs.wi) / p;
    }
    vs.weight *= sp.normal_factor(light_mode ? given : vs.d);  // on the light-side direction, as vertex_f
    vs.valid = !is_black(vs.weight) && is_finite(vs.weight);
    return vs;
}
HG_HD HG_INLINE VertexSample sample_vertex(const SurfaceHit& sh, const ShadingPoint& sp, Vec3f given, bool light_mode,
                                           bool absorb, Sampler& rng) {
    return sample_vertex_with(sh, sp, given, light_mode, absorb, rng);
}

// What a connection evaluates at a vertex of either kind: the BSDF (vertex_f, vertex_pdf) at a
// surface, the phase function at a medium vertex (pbrt-v3 §16.3.1 Vertex::f and Vertex::Pdf:
// p(wo, wi) in place of f |cos|; wo and wi both point away from the vertex, phase/phase.h).
struct VertexScatter {
    ShadingPoint sp;
    PhaseRecord ph;
    bool medium;
    HG_HD HG_INLINE Vec3f f(Vec3f wo, Vec3f wi) const { return medium ? vec3(Phase::eval(ph, wo, wi)) : vertex_f(sp, wo, wi); }
    HG_HD HG_INLINE float pdf(Vec3f given, Vec3f sampled, bool absorb) const {
        return medium ? Phase::pdf(ph, given, sampled) : vertex_pdf(sp, given, sampled, absorb);
    }
};
HG_HD HG_INLINE VertexScatter vertex_scatter(const SceneView& s, const BdptVertex& v) {
    VertexScatter vs;
    vs.medium = vmedium(v);
    if (vs.medium) vs.ph = phase_of(s.media.media[v.medium]);
    else vs.sp = shading_point(s, vertex_surface(v), v.wi);
    return vs;
}

// The medium a connection leaving vertex v along w starts in (surfaces: their interior or exterior
// if they are a medium boundary, volpath.h medium_after).
HG_HD HG_INLINE i32 vertex_medium_towards(const SceneView& s, const BdptVertex& v, Vec3f w) {
    if (vtype(v) != kVertexSurface) return v.medium;
    return medium_after(s.materials[v.material], v.ng, w, v.medium);
}

// The hero RGB channel of a path (media/media.h, spectral MIS), shared by its light and eye
// subpaths: a hash of (seed, pixel, sample), so that both stages find it without a random number
// from either subpath's stream (which then stays what it is without media).
HG_HD HG_INLINE u32 bdpt_hero(u64 seed, u64 pixel, u64 sample) {
    return (u32)(mix64(mix64(seed ^ 0x6865726full) + pixel * 0x9E3779B97F4A7C15ull + sample) % 3u);
}

// The random stream of one connection's transmittance (ratio tracking on its shadow ray), keyed
// by the path (seed, pixel, sample) and the strategy (s, t): independent of the schedule.
HG_HD HG_INLINE u64 bdpt_shadow_key(u64 seed, u64 pixel, u64 sample, i32 t, i32 sv) {
    return mix64(mix64(seed ^ 0x736861646f77ull) + pixel * 0x9E3779B97F4A7C15ull + sample) ^ (((u64)t << 32) | (u64)sv);
}

// The medium light k's subpaths start in (docs/media.md, "BDPT"): a surface emitter whose material
// is a medium boundary emits into the medium on the side of d; every other finite light (area
// lights without an interface, point and spot lights) sits in the camera's medium; infinite lights
// are outside every medium (vacuum).
HG_HD HG_INLINE i32 light_start_medium(const SceneView& s, u32 k, Vec3f n, Vec3f d) {
    const LightRecord& l = s.lights[k];
    if (light_kind(l) & kLightKindInfinite) return -1;
    i32 mat = -1;
    if (l.type == kLightArea) mat = (i32)s.tri_material[s.light_tris[light_payload<AreaPayload>(l).tri_offset]];
    else if (l.type == kLightShape) mat = (i32)s.bvh.shapes[light_payload<ShapePayload>(l).shape].material;
    if (mat < 0) return s.camera_medium;
    return medium_after(s.materials[mat], n, d, s.camera_medium);
}

}  // namespace hg
