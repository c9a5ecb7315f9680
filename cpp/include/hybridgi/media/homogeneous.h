// A homogeneous medium: constant RGB sigma_t, albedo, emitted radiance and phase function. Its
// majorant is sigma_t itself over the whole ray, so delta tracking (media/media.h) reduces to
// exponential distance sampling with no null collisions, and transmittance has the closed form
// exp(-sigma_t t) (Beer-Lambert; media.h uses it instead of ratio tracking).
#pragma once
#include "medium.h"

namespace hg {

struct HomogeneousMedium {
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
    HG_HD HG_INLINE static MediumProperties properties(const MediumRecord& m, const float*, Vec3f) {
        Vec3f st = {m.sigma_t[0], m.sigma_t[1], m.sigma_t[2]}, a = {m.albedo[0], m.albedo[1], m.albedo[2]};
        Vec3f ss = st * a;
        MediumProperties mp{st - ss, ss, vec3(0.f)};
        if (m.flags & kMediumEmissive) mp.Le = {m.emission[0], m.emission[1], m.emission[2]};
        return mp;
    }
    HG_HD HG_INLINE static Majorants majorants(const MediumRecord& m, const float*, Ray ray) {
        return Majorants{{0.f, ray.tmax, {m.sigma_t[0], m.sigma_t[1], m.sigma_t[2]}}, !(ray.tmax > 0.f)};
    }
};
HG_REGISTER(medium, kMediumHomogeneous, 0, "homogeneous", HomogeneousMedium);

}  // namespace hg
