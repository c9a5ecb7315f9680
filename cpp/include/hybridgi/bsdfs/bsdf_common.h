// Shared BSDF interface pieces. Directions are in the local shading frame
// (z = normal); wo points to the viewer, wi to the light. eval returns
// f * |cos theta_i|; sample returns weight = f * |cos theta_i| / pdf.
#pragma once
#include "../core/math.h"
#include "../core/records.h"
#include "../core/sampling.h"

namespace hg {

struct BsdfSample {
    Vec3f wi;
    Vec3f weight;
    float pdf;
    bool delta;
};

template <u32 Type> struct BsdfOf;  // specialised once per BSDF file

}  // namespace hg
