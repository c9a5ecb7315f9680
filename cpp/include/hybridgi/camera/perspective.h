// Pinhole perspective camera (Mitsuba's convention: camera space x left, y up,
// z forward; film (0,0) is the top-left corner). Primary rays are jittered
// uniformly inside the pixel: the box filter h(p) of the paper's eq. 10.
#pragma once
#include "../core/math.h"
#include "../core/records.h"

namespace hg {

HG_HD HG_INLINE Ray camera_ray(const CameraRecord& c, float fx, float fy) {
    // fx, fy in [0,1): position on the film.
    Vec3f dc = {(1.f - 2.f * fx) * c.tan_half_x, (1.f - 2.f * fy) * c.tan_half_y, 1.f};
    const float* m = c.to_world;
    Vec3f d = {m[0] * dc.x + m[1] * dc.y + m[2] * dc.z,
               m[4] * dc.x + m[5] * dc.y + m[6] * dc.z,
               m[8] * dc.x + m[9] * dc.y + m[10] * dc.z};
    Ray r;
    r.o = {m[3], m[7], m[11]};
    r.d = normalize(d);
    r.tmax = kInf;
    return r;
}

}  // namespace hg
