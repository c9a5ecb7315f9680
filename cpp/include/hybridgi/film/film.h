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
};

// The pixels a pass renders (a tile of a larger image; pixels outside it are left untouched). RNG
// streams stay keyed by the pixel's index in the whole image, so tiles reproduce the full render.
struct CropWindow {
    u32 x0, y0, width, height;
};

}  // namespace hg
