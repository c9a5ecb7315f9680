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

// The normalised filter h(x) (integral 1 over its support) at offset x from a
// pixel centre, one axis: what a pixel weighs a film point with. Light tracing
// (BDPT t = 1) splats by it, the sampling above draws eye rays from it.
HG_HD HG_INLINE float filter_eval_1d(const CameraRecord& c, float x) {
    const float r = c.filter_radius, ax = fabsf(x);
    if (c.filter == kFilterTent) return ax < r ? (r - ax) / (r * r) : 0.f;
    if (c.filter == kFilterGaussian) {
        if (!(ax < r)) return 0.f;
        float s = c.filter_stddev;
        float zg = s * 2.50662827f * erff(r / (s * 1.41421356f));  // sqrt(2 pi)
        float g = expf(-x * x / (2.f * s * s)) - expf(-r * r / (2.f * s * s));
        return maxf(0.f, g) * c.filter_norm / zg;  // filter_norm = Z_g / Z_f
    }
    return ax < 0.5f ? 1.f : 0.f;  // box
}

// fn(pixel index, weight) for every pixel whose filter covers film position
// (fx, fy) (in pixels; pixel (i, j) has its centre at (i + 0.5, j + 0.5)).
template <class F>
HG_HD HG_INLINE void filter_splat(const CameraRecord& c, float fx, float fy, F&& fn) {
    if (c.filter == kFilterBox) {  // the one pixel containing the point
        if (!(fx >= 0.f && fy >= 0.f && fx < (float)c.width && fy < (float)c.height)) return;
        fn(hg_min((u32)fy, c.height - 1) * c.width + hg_min((u32)fx, c.width - 1), 1.f);
        return;
    }
    const float r = c.filter_radius;
    const int x0 = hg_max((int)ceilf(fx - 0.5f - r), 0), x1 = hg_min((int)floorf(fx - 0.5f + r), (int)c.width - 1);
    const int y0 = hg_max((int)ceilf(fy - 0.5f - r), 0), y1 = hg_min((int)floorf(fy - 0.5f + r), (int)c.height - 1);
    for (int y = y0; y <= y1; ++y) {
        const float wy = filter_eval_1d(c, fy - (y + 0.5f));
        if (!(wy > 0.f)) continue;
        for (int x = x0; x <= x1; ++x) {
            const float w = wy * filter_eval_1d(c, fx - (x + 0.5f));
            if (w > 0.f) fn((u32)y * c.width + (u32)x, w);
        }
    }
}

}  // namespace hg
