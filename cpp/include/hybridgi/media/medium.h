// Participating media (issue #17): a closed set, one file per type, each registered by its
// HG_REGISTER(medium, ...) line; dispatch and the estimators (free-flight sampling, transmittance)
// in media/media.h. A medium is addressed by its index in MediaView::media; grids live in the
// float pool MediaView::data. Each type provides (static members):
//   properties(m, data, p)      sigma_a, sigma_s and the emitted radiance Le at world point p
//   majorants(m, data, ray)     an iterator over the ray's majorant segments [t0, t1) with a
//                               constant RGB sigma_maj >= sigma_t on each (pbrt-v4 §11.4.3), in
//                               order along the ray up to ray.tmax; `next(&seg)` returns false
//                               after the last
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
    kMediumEmissive = 1u,      // Le != 0 somewhere: the free-flight estimator adds sigma_a Le
    kMediumAlbedoGrid = 2u,    // heterogeneous: albedo from the RGB grid at albedo_offset
    kMediumEmissionGrid = 4u,  // heterogeneous: Le = emission * the RGB grid at emission_offset
};

// One medium. homogeneous: sigma_t, albedo, emission, phase. heterogeneous (media/heterogeneous.h):
// sigma_t(x) = sigma_t * grid(x) on the unit cube that to_local maps the grid's box to, zero
// outside it; grids are cell-centred, (z, y, x, channel) with channel fastest, trilinear with
// clamped edges (Mitsuba 3's gridvolume); the majorant grid holds one value per brick and density
// channel (the max over the voxels that can reach the brick).
#define HG_MEDIUM_RECORD_FIELDS(F, H)                                                              \
    F(u32, type, 1)                                                                                \
    F(u32, flags, 1)                                                                               \
    F(u32, phase_type, 1)    /* PhaseRecord of the medium: type and p[3] */                        \
    F(float, phase_p, 3)                                                                           \
    F(float, sigma_t, 3)     /* RGB extinction per unit length, the user's scale folded in */      \
    F(float, albedo, 3)      /* sigma_s / sigma_t in [0, 1] (unless kMediumAlbedoGrid) */          \
    F(float, emission, 3)    /* RGB radiance Le (times the emission grid if there is one) */       \
    F(float, to_local, 12)   /* heterogeneous: world -> grid unit cube, 3x4 row-major */           \
    F(u32, res, 3)           /* heterogeneous: grid resolution x, y, z */                          \
    F(u32, channels, 1)      /* heterogeneous: density channels, 1 (density) or 3 (RGB sigma_t) */ \
    F(u32, density_offset, 1) /* heterogeneous: grids in MediaView::data */                        \
    F(u32, albedo_offset, 1)                                                                       \
    F(u32, emission_offset, 1)                                                                     \
    F(u32, maj_res, 3)       /* heterogeneous: majorant grid (bricks) resolution x, y, z */        \
    F(u32, maj_offset, 1)                                                                          \
    H(u32, reserved, 2)
struct MediumRecord { HG_MEDIUM_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(MediumRecord) == 160, "MediumRecord layout");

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

#if !HG_DEVICE_CODE
// Host check of packed media before kernels read them (the test hooks now, set_scene later): null
// when every record's type, phase and grid ranges are valid for a pool of data_size floats, else
// what is wrong (for an error naming the medium).
inline const char* check_media_record(const MediumRecord& m, size_t data_size) {
    if (m.type >= kMediumTypeCount) return "unknown medium type";
    if (m.phase_type >= kPhaseTypeCount) return "unknown phase type";
    if (m.type == kMediumHomogeneous) return nullptr;
    size_t voxels = (size_t)m.res[0] * m.res[1] * m.res[2], bricks = (size_t)m.maj_res[0] * m.maj_res[1] * m.maj_res[2];
    if (voxels == 0 || bricks == 0) return "empty grid or majorant grid";
    if (m.channels != 1 && m.channels != 3) return "density channels must be 1 or 3";
    if ((size_t)m.density_offset + voxels * m.channels > data_size) return "density grid outside the data";
    if ((size_t)m.maj_offset + bricks * m.channels > data_size) return "majorant grid outside the data";
    if ((m.flags & kMediumAlbedoGrid) && (size_t)m.albedo_offset + voxels * 3 > data_size) return "albedo grid outside the data";
    if ((m.flags & kMediumEmissionGrid) && (size_t)m.emission_offset + voxels * 3 > data_size) return "emission grid outside the data";
    return nullptr;
}
#endif

}  // namespace hg
