// Progressive film: per-pixel running sums of the samples (exact fixed point, exact_sum.h, so that any
// split into passes, tiles or cluster batches adds up to the same bits) and of their squares (double),
// from which the mean
// image and the per-pixel variance of the mean follow. A "sample" of a pixel
// is everything one iteration of the pipeline adds to it: its own camera path
// and, with BDPT, the light paths splatted onto it (so the variance stays the
// variance of i.i.d. per-iteration values).
#pragma once
#include "../core/math.h"
#include "exact_sum.h"

namespace hg {

// Arbitrary output variables (raycast integrator), summed per pixel like the image.
enum AovChannel : u32 { kAovDepth = 0, kAovNormal = 1, kAovAlbedo = 4, kAovChannels = 7 };

struct FilmView {
    ExactSum* sum;  // 3 per pixel
    double* sumsq;  // 3 per pixel
    u32* rays;      // rays traced for each pixel in the last pass
    u32 width, height;
    double* aov;    // kAovChannels per pixel, or nullptr: depth, shading normal, albedo sums
    i32* prim_id;   // per pixel, or nullptr: triangle seen by the pixel-centre ray (-1: none)
    u32* invalid;   // per pixel: samples of the last pass dropped as invalid (valid_sample), or nullptr
};

// A sample the film accepts: finite, with no negative channel. Anything else is a numerical failure
// (radiance is never negative), counted per pixel and dropped whole: it adds nothing to the sums, the
// squared sums, the AOVs or (BDPT) the splats, so one bad sample cannot poison a pixel's running sum.
HG_HD HG_INLINE bool valid_sample(Vec3f v) { return is_finite(v) && v.x >= 0.f && v.y >= 0.f && v.z >= 0.f; }
HG_HD HG_INLINE bool finite_value(float v) { return (v - v) == 0.f; }

// Test hook (_core.testing.inject_invalid): every `period`-th sample, by (pixel + sample index), becomes
// invalid, cycling through a NaN, an infinity and a negative channel; period 0 leaves v alone.
HG_HD HG_INLINE Vec3f inject_invalid_sample(Vec3f v, u64 pixel, u32 sample, u32 period) {
    if (period == 0) return v;
    const u64 k = pixel + sample;
    if (k % period != 0) return v;
    switch ((k / period) % 3) {
        case 0: v.x = kInf * 0.f; break;  // NaN
        case 1: v.y = kInf; break;
        default: v.z = -1.f; break;
    }
    return v;
}

// The pixels a pass renders (a tile of a larger image; pixels outside it are left untouched). RNG
// streams stay keyed by the pixel's index in the whole image, so tiles reproduce the full render.
struct CropWindow {
    u32 x0, y0, width, height;
};

}  // namespace hg
