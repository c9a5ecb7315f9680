// BxDF components (paper §3.1.5): the terms of a material's weighted sum.
// Each component type lives in its own file and provides, in the local
// shading frame (z = normal; wo towards the viewer, wi towards the light):
//   eval(c, wo, wi)         f * |cos theta_i|
//   pdf(c, wo, wi)          solid-angle density of sample() (0 for delta lobes)
//   sample(c, wo, u, uc)    direction, weight = f |cos theta_i| / pdf, pdf
// Directions below the surface are handled per component (reflection lobes
// are one-sided; the dielectrics transmit).
#pragma once
#include <concepts>
#include "../core/math.h"
#include "../core/record_fields.h"
#include "../core/sampling.h"
// ComponentType: generated from the HG_REGISTER line of each component file.
#include "hybridgi/generated/component_types.h"

namespace hg {

// ComponentRecord::flags bits.
enum ComponentFlags : u32 {
    kComponentBeckmann = 1u,  // microfacet components: Beckmann instead of GGX
    kComponentNonlinear = 2u, // plastics: Mitsuba's `nonlinear` (internal scattering tints the diffuse colour)
    kComponentSideData = 4u,  // not a component: side data of the record `data` records before it
    kComponentTexturedParams = 8u,  // some p[] slots come from textures: `bindings` (bsdfs/textured_params.h)
    kComponentResolved = 16u,  // a ResolvedComponent made by material_at (bsdf.h); never in the component array
    kComponentWeightFactor = 32u,  // the weight is also scaled by a texture lookup: weight bindings (textured_params.h)
};

// One component of a material. Parameters by type:
//   Lambert:         -
//   OrenNayar:       p[0] = sigma (radians)
//   Ward:            p[0] = alpha_x, p[1] = alpha_y
//   Blinn:           p[0] = exponent
//   RoughConductor:  p[0..2] = eta (RGB), p[3..5] = k (RGB), p[6] = alpha_x, p[7] = alpha_y;
//                    flags: kComponentBeckmann
//   RoughDielectric: p[0] = eta (interior / exterior), p[6] = alpha_x, p[7] = alpha_y;
//                    flags: kComponentBeckmann
//   Mirror:          -
//   Dielectric:      p[0] = eta (interior / exterior)
//   Conductor:       p[0..2] = eta (RGB), p[3..5] = k (RGB)
//   Plastic:         p[0..2] = diffuse reflectance, p[3..5] = specular reflectance (RGB),
//                    p[6] = eta (interior / exterior), p[7] = specular sampling weight; flags: kComponentNonlinear
//   RoughPlastic:    p[0..2], p[3..5], p[6] as Plastic, p[7] = alpha; flags: kComponentBeckmann,
//                    kComponentNonlinear; side data (rough_plastic.h): its transmittance table
//   ThinDielectric:  p[0] = eta (interior / exterior)
// Side data: a component that needs more than p[8] (a table) keeps it in records
// of its own type flagged kComponentSideData, `data` records after itself in the
// same array, floats in their p[8]; such records are in no material's range.
// Components reach it through side_data(c), which also serves resolved copies.
#define HG_COMPONENT_RECORD_FIELDS(F, H)                                          \
    F(u32, type, 1)                                                               \
    F(u32, flags, 1)                                                              \
    F(float, weight, 3)        /* the paper's alpha^i (eq. 11), per RGB channel */ \
    F(float, p, 8)                                                                \
    F(i32, weight_texture, 1)  /* -1: none (eq. 13 modulation, issue #4 textures) */ \
    F(u32, data, 1)            /* side data: offset in records from this one (0: none) */ \
    F(u32, bindings, 1)        /* textured p[] slots and weight factors: offset | count << 16 (textured_params.h) */
struct ComponentRecord { HG_COMPONENT_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(ComponentRecord) == 64, "ComponentRecord layout");

// A component with textured parameters resolved at a point (material_at, bsdf.h):
// a copy outside the component array, so `&rec + rec.data` would miss the
// side data; it keeps its original's side-data address instead. `rec` is the
// first member, so a ComponentRecord& to it is one to the ResolvedComponent.
struct ResolvedComponent {
    ComponentRecord rec;            // flags: kComponentResolved
    const ComponentRecord* side;    // the original's side data (its `&c + c.data`)
};

// The side data of c (a record in the component array, or a resolved copy).
// (One flag test, for the components that have side data; stored records never
// carry kComponentResolved: the scene upload refuses it.)
HG_HD HG_INLINE const ComponentRecord* side_data(const ComponentRecord& c) {
    return (c.flags & kComponentResolved) ? reinterpret_cast<const ResolvedComponent&>(c).side : &c + c.data;
}

struct ComponentSample {
    Vec3f wi;
    Vec3f weight;  // f |cos theta_i| / pdf (for delta lobes: the lobe's throughput factor)
    float pdf;     // solid angle; for delta lobes the discrete probability of the chosen lobe
    float eta;     // relative IOR crossed (1 for reflection), for Russian roulette like Mitsuba
    bool delta;
    bool valid;
};

// A component's interface (static members; local frame, z the normal), checked
// for every type in bsdfs/components.h: f |cos theta_i|, the solid-angle pdf,
// and sampling from (u, u_choice).
template <class C>
concept BxdfComponent = requires(const ComponentRecord& c, Vec3f wo, Vec3f wi, Vec2f u, float uc) {
    { C::eval(c, wo, wi) } -> std::same_as<Vec3f>;
    { C::pdf(c, wo, wi) } -> std::same_as<float>;
    { C::sample(c, wo, u, uc) } -> std::same_as<ComponentSample>;
};

// A sample in direction wi for a component whose weight is not known in closed
// form: pdf and f cos / pdf from its own pdf() and eval().
template <class C>
HG_HD HG_INLINE ComponentSample sample_from_eval(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
    ComponentSample s{};
    s.wi = wi;
    s.eta = 1.f;
    if (wi.z <= 0.f) return s;
    s.pdf = C::pdf(c, wo, wi);
    s.valid = s.pdf > 0.f;
    if (s.valid) s.weight = C::eval(c, wo, wi) / s.pdf;
    return s;
}

HG_HD HG_INLINE float cos_theta(Vec3f w) { return w.z; }
HG_HD HG_INLINE float abs_cos_theta(Vec3f w) { return fabsf(w.z); }
HG_HD HG_INLINE Vec3f reflect_z(Vec3f w) { return {-w.x, -w.y, w.z}; }
HG_HD HG_INLINE Vec3f reflect(Vec3f w, Vec3f m) { return m * (2.f * dot(w, m)) - w; }
HG_HD HG_INLINE bool same_hemisphere(Vec3f a, Vec3f b) { return a.z * b.z > 0.f; }

}  // namespace hg
