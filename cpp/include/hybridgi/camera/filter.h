// Pixel reconstruction filters by importance sampling (the paper's eq. 10 with
// a general h(p); pbrt-v4 §8.8 "filter importance sampling"): each sample's
// film position is drawn from h itself, so a pixel stays the plain average of
// its own samples (no splatting, deterministic for any schedule). Separable,
// as Mitsuba 3's filters:
//   box       radius 0.5: uniform in the pixel, weight 1
//   tent      radius r: triangle on [-r, r], sampled exactly, weight 1
//   gaussian  Mitsuba 3's: max(0, g(x) - g(r)), g = exp(-x^2 / (2 s^2)), r = 4 s;
//             sampled from the Gaussian truncated to [-r, r], with weight
//             (1 - g(r) / g(x)) * Z_g / Z_f, so E[weight * L] is the filtered image exactly.
#pragma once
#include "../core/math.h"
#include "../core/records.h"

namespace hg {

// One axis: offset from the pixel centre, and the sample weight.
HG_HD HG_INLINE float filter_sample_1d(const CameraRecord& c, float u, float* weight) {
    *weight = 1.f;
    if (c.filter == kFilterTent) {
        float r = c.filter_radius;
        return u < 0.5f ? r * (sqrtf(2.f * u) - 1.f) : r * (1.f - sqrtf(2.f - 2.f * u));
    }
    if (c.filter == kFilterGaussian) {
        float s = c.filter_stddev, r = c.filter_radius;
        float e = erff(r / (s * 1.41421356f));  // Gaussian mass in [-r, r] is e
        float x = s * 1.41421356f * erfinv_approx(clamp((2.f * u - 1.f) * e, -0.99999994f, 0.99999994f));
        x = clamp(x, -r, r);
        float gr = expf(-r * r / (2.f * s * s)), gx = expf(-x * x / (2.f * s * s));
        *weight = maxf(0.f, 1.f - gr / gx) * c.filter_norm;
        return x;
    }
    return u - 0.5f;  // box
}

// Film position in [0, width) x [0, height) of a sample for pixel (x, y).
HG_HD HG_INLINE Vec2f filter_sample(const CameraRecord& c, u32 x, u32 y, float u1, float u2, float* weight) {
    float wx, wy;
    float ox = filter_sample_1d(c, u1, &wx), oy = filter_sample_1d(c, u2, &wy);
    *weight = wx * wy;
    return {x + 0.5f + ox, y + 0.5f + oy};
}

}  // namespace hg
