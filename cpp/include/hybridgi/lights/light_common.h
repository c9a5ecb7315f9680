// Light interface pieces shared by every light file.
#pragma once
#include "../scene/scene_view.h"

namespace hg {

// A sampled connection from a shading point x towards a light.
struct LightSample {
    Vec3f wi;      // unit direction x -> light
    float dist;    // distance to the sampled point
    Vec3f value;   // area: Le; point: I / d^2
    float pdf;     // solid-angle pdf (area) or the selection probability (delta)
    bool delta;    // point-like: no MIS with BSDF sampling
    Vec3f p, n;    // sampled point and its normal (n = 0 for point lights)
};

template <u32 Type> struct LightOf;  // specialised once per light file

}  // namespace hg
