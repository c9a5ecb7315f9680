// A material's BSDF: the weighted sum of its BxDF components (paper eq. 11),
// f_s = sum_i alpha_i f_i. Sampling picks one of N + 1 events, component i
// with probability q_i from the weights and the current path throughput w
// (eq. 16), or absorption, then samples that component: estimator eq. 15.
// Next-event estimation evaluates every component and weights each term
// against the strategy that samples it (power heuristic per term, so the
// light and BSDF strategies stay unbiased for every term separately).
#pragma once
#include "../core/records.h"
#include "../textures/texture.h"
#include "components.h"
#include "textured_params.h"

namespace hg {

// A material at one surface point: its components and their weights there,
// alpha~_i(x) = alpha_i T_i(x) (eq. 13), times a weight factor F_i(x) where the
// component has one (textured_params.h). Components with textured parameters
// (kComponentTexturedParams) are resolved at the point into `local` (at most
// kMaxTexturedComponents per material; bit i of `textured` says component i
// is); the others are read in place, so untextured materials copy nothing.
// A copy keeps its original's side-data address (ResolvedComponent,
// component.h), so any type's side data stays reachable from it.
struct MaterialView {
    const ComponentRecord* c;
    u32 n;
    u32 flags;
    Vec3f alpha[kMaxComponents];
    u32 textured;
    unsigned char local_index[kMaxComponents];
    ResolvedComponent local[kMaxTexturedComponents];
    HG_HD HG_INLINE const ComponentRecord& comp(u32 i) const {
        return ((textured >> i) & 1u) ? local[local_index[i]].rec : c[i];
    }
};

HG_HD HG_INLINE MaterialView material_at(const MaterialRecord& mr, const ComponentRecord* comps,
                                         const TextureView& tex, Vec2f uv) {
    MaterialView m;
    m.c = comps + mr.first_component;
    m.n = mr.num_components;
    m.flags = mr.flags;
    m.textured = 0;
    u32 n_local = 0;
    for (u32 i = 0; i < m.n; ++i) {
        const ComponentRecord& c = m.c[i];
        m.alpha[i] = {c.weight[0], c.weight[1], c.weight[2]};
        if (c.weight_texture >= 0) {
            Rgba t = texture_lookup(tex, (u32)c.weight_texture, uv);
            m.alpha[i] *= Vec3f{t.r, t.g, t.b};
        }
        if (c.flags & kComponentWeightFactor) m.alpha[i] *= weight_factor(c, tex, uv);
        if ((c.flags & kComponentTexturedParams) && n_local < kMaxTexturedComponents) {
            ResolvedComponent& r = m.local[n_local];
            r.rec = c;
            r.rec.flags |= kComponentResolved;
            r.side = &c + c.data;  // (unused by types without side data)
            resolve_textured_params(r.rec, c, tex, uv);
            m.local_index[i] = (unsigned char)n_local++;
            m.textured |= 1u << i;
        }
    }
    return m;
}

// True when every component only reflects (eval 0 for wi.z <= 0 in the
// shading frame): a light wholly below the tangent plane then adds nothing.
HG_HD HG_INLINE bool material_reflection_only(const MaterialView& m) {
    for (u32 i = 0; i < m.n; ++i)
        if (!((kReflectionOnlyComponents >> m.c[i].type) & 1u)) return false;
    return true;
}

// q_1..q_N of eq. 16 (absorption gets the rest); returns their sum. Without
// `absorb` the q_i are renormalised to sum to 1: no absorption event, so path
// termination is left to Russian roulette alone (Mitsuba's rule).
HG_HD HG_INLINE float component_probabilities(const MaterialView& m, Vec3f beta, float* q, bool absorb = true) {
    float total = 0.f;
    const bool by_weight = (m.flags & kMaterialSelectByWeight) != 0;
    float bsum = by_weight ? 3.f : beta.x + beta.y + beta.z;
    for (u32 i = 0; i < m.n; ++i) {
        Vec3f a = m.alpha[i];
        float qi = by_weight ? (a.x + a.y + a.z) / 3.f
                             : (bsum > 0.f ? (a.x * beta.x + a.y * beta.y + a.z * beta.z) / bsum : 0.f);
        q[i] = qi;
        total += qi;
    }
    if (total > 1.f || (!absorb && total > 0.f)) {  // (> 1: round-off on weights summing to exactly 1)
        for (u32 i = 0; i < m.n; ++i) q[i] /= total;
        total = 1.f;
    }
    return total;
}

struct MaterialSample {
    Vec3f wi;
    Vec3f weight;  // alpha_i f_i cos / (q_i p_i): the throughput factor of eq. 15
    float pdf;     // q_i p_i (for MIS against light sampling); for delta lobes q_i times the lobe choice
    float eta;
    bool delta;
    bool absorbed;
};

HG_HD HG_INLINE MaterialSample material_sample(const MaterialView& m, Vec3f wo, Vec3f beta, float u_sel, Vec2f u,
                                               float uc, bool absorb = true) {
    MaterialSample s{};
    float q[kMaxComponents];
    component_probabilities(m, beta, q, absorb);
    u32 i = 0;
    float acc = 0.f;
    for (; i < m.n; ++i) {
        if (u_sel < acc + q[i]) break;
        acc += q[i];
    }
    if (i == m.n || q[i] <= 0.f) { s.absorbed = true; return s; }  // event N + 1
    ComponentSample cs = Component::sample(m.comp(i), wo, u, uc);
    if (!cs.valid) { s.absorbed = true; return s; }
    s.wi = cs.wi;
    s.weight = m.alpha[i] * cs.weight / q[i];
    s.pdf = q[i] * cs.pdf;
    s.eta = cs.eta;
    s.delta = cs.delta;
    return s;
}

// sum_i alpha_i f_i(wo, wi) cos * MIS weight of term i against a light
// strategy of solid-angle density light_pdf (0 for delta lights: weight 1).
HG_HD HG_INLINE Vec3f material_eval_mis(const MaterialView& m, Vec3f wo, Vec3f wi, Vec3f beta, float light_pdf,
                                         bool absorb = true) {
    float q[kMaxComponents];
    component_probabilities(m, beta, q, absorb);
    Vec3f sum = vec3(0.f);
    for (u32 i = 0; i < m.n; ++i) {
        Vec3f f = Component::eval(m.comp(i), wo, wi);
        if (is_black(f)) continue;
        float w = 1.f;
        if (light_pdf > 0.f) w = power_heuristic(light_pdf, q[i] * Component::pdf(m.comp(i), wo, wi));
        sum += m.alpha[i] * f * w;
    }
    return sum;
}

// The plain BSDF value sum_i alpha_i f_i cos (no MIS), e.g. for tests.
HG_HD HG_INLINE Vec3f material_eval(const MaterialView& m, Vec3f wo, Vec3f wi) {
    Vec3f sum = vec3(0.f);
    for (u32 i = 0; i < m.n; ++i) sum += m.alpha[i] * Component::eval(m.comp(i), wo, wi);
    return sum;
}

}  // namespace hg
