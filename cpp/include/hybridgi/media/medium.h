// Participating media (issue #17): a closed set, one file per type, each registered by its
// HG_REGISTER(medium, ...) line; dispatch and the estimators (free-flight sampling, transmittance)
// in media/media.h. A medium is addressed by its index in MediaView::media; grids live in the
// float pool MediaView::data. Each type declares its payload (HG_MEDIUM_PAYLOAD, `using Payload`)
// and provides (static members):
//   properties(m, data, p)      sigma_a, sigma_s and the emitted radiance Le at world point p
//   majorants(m, data, ray)     an iterator over the ray's majorant segments [t0, t1) with a
//                               constant RGB sigma_maj >= sigma_t on each (pbrt-v4 §11.4.3), in
//                               order along the ray up to ray.tmax; `next(&seg)` returns false
//                               after the last
//   kClosedForm                 true when transmittance is exp(-sigma_t t) with a constant
//                               sigma_t = closed_form_sigma_t(m) (then ratio tracking is skipped)
//   check(payload, data_size)   host only: null if the grid ranges fit a pool of data_size
//                               floats, else what is wrong (for an error naming the medium)
// Rays are in world space with unit direction (sigma is per unit length); t is the ray parameter.
#pragma once
#include <concepts>
#include <cstddef>
#include "../core/math.h"
#include "../core/record_fields.h"
#include "../phase/phase.h"
// MediumType: generated from the HG_REGISTER line of each medium file.
#include "hybridgi/generated/medium_types.h"

namespace hg {

enum MediumFlags : u32 {
    kMediumEmissive = 1u,  // Le != 0 somewhere: the free-flight estimator adds sigma_a Le
};

// A medium record is a common header (type, flags, phase function) and the type's payload: the
// fields its own file declares once (HG_MEDIUM_PAYLOAD in media/<name>.h), with names that say
// what they are; no field is shared between types (as LightRecord, core/records.h). Python writes
// the payload by those names (record_layouts()["medium_payloads"][name]).
constexpr u32 kMediumPayloadWords = 42;
#define HG_MEDIUM_RECORD_FIELDS(F, H)                                                              \
    F(u32, type, 1)                                                                                \
    F(u32, flags, 1)                                                                               \
    F(u32, phase_type, 1)    /* PhaseRecord of the medium: type and p[3] */                        \
    F(float, phase_p, 3)                                                                           \
    F(u32, payload, kMediumPayloadWords) /* the type's payload struct (media/<name>.h) */
struct MediumRecord { HG_MEDIUM_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(MediumRecord) == 192, "MediumRecord layout");

// A medium type's payload struct from its field list, checked to fit the record.
#define HG_MEDIUM_PAYLOAD(Name, FIELDS)                                                            \
    HG_RECORD_STRUCT(Name, FIELDS);                                                                \
    static_assert(sizeof(Name) <= sizeof(MediumRecord::payload) && alignof(Name) <= alignof(u32), \
                  #Name ": the payload does not fit MediumRecord::payload (grow kMediumPayloadWords)")

// The payload of type P out of a record: a copy, not a cast (no aliasing rule is broken); the
// compiler folds it into loads of the fields used.
template <class P> HG_HD HG_INLINE P medium_payload(const MediumRecord& m) {
    P p;
    __builtin_memcpy(&p, m.payload, sizeof(P));
    return p;
}

// What the kernels see of the scene's media.
struct MediaView {
    const MediumRecord* media;
    u32 count;
    const float* data;  // grids of every medium
};

HG_HD HG_INLINE PhaseRecord phase_of(const MediumRecord& m) {
    return PhaseRecord{m.phase_type, {m.phase_p[0], m.phase_p[1], m.phase_p[2]}};
}

struct MediumProperties {
    Vec3f sigma_a, sigma_s, Le;
};

struct MajorantSegment {
    float t0, t1;
    Vec3f sigma_maj;
};

// A medium type's interface, checked for every registered type in media/media.h.
template <class M>
concept MediumInterface = requires(const MediumRecord& m, const float* data, Vec3f p, Ray ray, MajorantSegment* seg) {
    typename M::Payload;
    { M::kClosedForm } -> std::convertible_to<bool>;
    { M::properties(m, data, p) } -> std::same_as<MediumProperties>;
    { M::majorants(m, data, ray).next(seg) } -> std::same_as<bool>;
};

// exp(-sigma t) per channel, 1 where sigma = 0 (so an unbounded ray through a channel with no
// extinction gives 1, not exp(-0 * inf) = NaN).
HG_HD HG_INLINE Vec3f exp_neg(Vec3f sigma, float t) {
    Vec3f r;
    for (int c = 0; c < 3; ++c) r[c] = sigma[c] > 0.f ? expf(-sigma[c] * t) : 1.f;
    return r;
}

}  // namespace hg
