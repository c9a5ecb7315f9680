// Index-matched boundary (Mitsuba 3's `null` BSDF): light passes straight through, wi = -wo, with
// weight 1 and no reflection. It marks the surface of a medium without changing the ray: volpath,
// raycast, Whitted, BDPT and DVR skip such surfaces (kMaterialNull, not a scattering event, max_depth
// not counted) and their shadow rays pass them; `path` (no media) sees a delta transmission (a path
// vertex that continues straight on).
#pragma once
#include "component.h"

namespace hg {

struct NullComponent {
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord&, Vec3f, Vec3f) { return vec3(0.f); }
    HG_HD HG_INLINE static float pdf(const ComponentRecord&, Vec3f, Vec3f) { return 0.f; }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord&, Vec3f wo, Vec2f, float) {
        ComponentSample s{};
        s.wi = -wo;
        s.weight = vec3(1.f);
        s.pdf = 1.f;
        s.eta = 1.f;
        s.delta = true;
        s.valid = wo.z != 0.f;
        return s;
    }
};
HG_REGISTER(component, kNull, 12, "null", NullComponent);

}  // namespace hg
