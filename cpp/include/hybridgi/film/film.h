// Progressive film: per-pixel running sums of the samples and their squares
// (double, so thousands of passes add up exactly enough), from which the mean
// image and the per-pixel variance of the mean follow.
#pragma once
#include "../core/math.h"

namespace hg {

struct FilmView {
    double* sum;    // 3 per pixel
    double* sumsq;  // 3 per pixel
    u32* rays;      // rays traced for each pixel in the last pass
    u32 width, height;
};

}  // namespace hg
