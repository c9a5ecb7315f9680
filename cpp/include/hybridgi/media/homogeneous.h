// A homogeneous medium: constant RGB sigma_t, albedo, emitted radiance and phase function. Its
// majorant is sigma_t itself over the whole ray, so delta tracking (media/media.h) reduces to
// exponential distance sampling with no null collisions, and transmittance has the closed form
// exp(-sigma_t t) (Beer-Lambert; media.h uses it instead of ratio tracking).
#pragma once
#include "medium.h"

namespace hg {

#define HG_HOMOGENEOUS_MEDIUM_FIELDS(F, H)                                                  \
    F(float, sigma_t, 3)  /* RGB extinction per unit length, the user's scale folded in */  \
    F(float, albedo, 3)   /* sigma_s / sigma_t in [0, 1] */                                 \
    F(float, emission, 3) /* RGB radiance Le */
HG_MEDIUM_PAYLOAD(HomogeneousPayload, HG_HOMOGENEOUS_MEDIUM_FIELDS);

struct HomogeneousMedium {
    using Payload = HomogeneousPayload;
    static constexpr bool kClosedForm = true;
    struct Majorants {
        MajorantSegment seg;
        bool done;
        HG_HD HG_INLINE bool next(MajorantSegment* s) {
            if (done) return false;
            *s = seg;
            done = true;
            return true;
        }
    };
    HG_HD HG_INLINE static Vec3f closed_form_sigma_t(const MediumRecord& m) {
        const Payload q = medium_payload<Payload>(m);
        return {q.sigma_t[0], q.sigma_t[1], q.sigma_t[2]};
    }
    HG_HD HG_INLINE static MediumProperties properties(const MediumRecord& m, const float*, Vec3f) {
        const Payload q = medium_payload<Payload>(m);
        Vec3f st = {q.sigma_t[0], q.sigma_t[1], q.sigma_t[2]}, a = {q.albedo[0], q.albedo[1], q.albedo[2]};
        Vec3f ss = st * a;
        MediumProperties mp{st - ss, ss, vec3(0.f)};
        if (m.flags & kMediumEmissive) mp.Le = {q.emission[0], q.emission[1], q.emission[2]};
        return mp;
    }
    HG_HD HG_INLINE static Majorants majorants(const MediumRecord& m, const float*, Ray ray) {
        return Majorants{{0.f, ray.tmax, closed_form_sigma_t(m)}, !(ray.tmax > 0.f)};
    }
#if !HG_DEVICE_CODE
    static const char* check(const Payload&, size_t) { return nullptr; }
#endif
};
HG_REGISTER(medium, kMediumHomogeneous, 0, "homogeneous", HomogeneousMedium);

}  // namespace hg
