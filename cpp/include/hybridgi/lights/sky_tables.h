// Host only (std::vector, double): prepares a sky light (lights/sky.h) in
// Renderer::set_scene. Interpolates the Hosek-Wilkie RGB datasets
// (hosek_wilkie_rgb.inc, BSD-3, see docs/lights.md) for the light's turbidity,
// albedo and sun elevation, scales them to Mitsuba 3's RGB units, and builds the
// sampling table and the sun/sky choice from the kernel's own evaluation.
#pragma once
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "hosek_wilkie_rgb.inc"
#include "hybridgi/lights/sky.h"

namespace hg {

constexpr double kCieYNormalization = 1.0 / 106.7502593994140625;  // Mitsuba's MI_CIE_Y_NORMALIZATION
constexpr double kSunRgbScale = 467.069280386;                    // Mitsuba's SPEC_TO_RGB_SUN_CONV
constexpr double kDatasetSunHalfAperture = 3.14159265358979323846 * (0.5 * 0.5358) / 180.0;  // the data's sun
constexpr u32 kSkyTableHeight = 64, kSkyTableWidth = 128;  // theta in [0, pi/2] x phi in [0, 2 pi)

struct SkyBuild {
    double sky_integral = 0, sun_integral = 0;  // integral of (R + G + B) radiance over solid angle
};

namespace sky_detail {

// Quintic Bezier over the 6 elevation control points at x = (elevation / (pi/2))^(1/3)
// (Hosek & Wilkie 2012, sec. 5: "the cube root ... gives more weight to low elevations").
inline double bezier6(const double* c, size_t stride, double x) {
    static const double binom[6] = {1, 5, 10, 10, 5, 1};
    double r = 0;
    for (int i = 0; i < 6; ++i) r += binom[i] * std::pow(x, i) * std::pow(1 - x, 5 - i) * c[i * stride];
    return r;
}

// Linear in turbidity (levels 1..10), then linear in albedo (0 and 1), of the
// Bezier-interpolated value; `base(t, a)` points at control point 0 of level t, albedo a.
template <class F>
double interp_ta(double turbidity, double albedo, size_t stride, double x, F&& base) {
    int t0 = std::min((int)std::floor(turbidity - 1.0), 8);
    double ft = turbidity - 1.0 - t0;
    auto at = [&](int t) { return (1 - albedo) * bezier6(base(t, 0), stride, x) + albedo * bezier6(base(t, 1), stride, x); };
    return (1 - ft) * at(t0) + ft * at(t0 + 1);
}

}  // namespace sky_detail

// Fills the light's data block (appended to `pool`) and its table size; returns
// the integrals the core uses for power-proportional selection.
inline SkyBuild build_sky_light(LightRecord& l, std::vector<float>& pool, const std::string& what) {
    SkyPayload q = light_payload<SkyPayload>(l);
    const double turbidity = q.turbidity, sky_scale = q.sky_scale, sun_scale = q.sun_scale;
    const double alpha = q.sun_half_aperture;
    auto fail = [&](const std::string& m) { throw std::invalid_argument(what + ": " + m); };
    // Guards only (Python's SunskyKernel reports these to users, naming the field): turbidity indexes
    // the datasets (memory); negative or infinite scales would make negative table weights and NaN pdfs;
    // a zero aperture divides by zero in the cone pdf; the direction is normalised. The albedo only
    // interpolates between the datasets' two albedos, so it is Python's alone.
    if (!(turbidity >= 1.0 && turbidity <= 10.0)) fail("turbidity must be in [1, 10]");
    if (!(sky_scale >= 0.0) || !(sun_scale >= 0.0) || !std::isfinite(sky_scale) || !std::isfinite(sun_scale))
        fail("sky_scale and sun_scale must be finite and non-negative");
    if (!(alpha > 0.0 && alpha < 0.25 * 3.14159265358979323846)) fail("sun half aperture must be in (0, 45) degrees");
    double sx = q.sun_direction[0], sy = q.sun_direction[1], sz = q.sun_direction[2], sn = std::sqrt(sx * sx + sy * sy + sz * sz);
    if (!(sn > 0.0) || !std::isfinite(sn)) fail("sun direction must be a non-zero vector");
    q.sun_direction[0] = (float)(sx / sn); q.sun_direction[1] = (float)(sy / sn); q.sun_direction[2] = (float)(sz / sn);
    const double cos_sun = sz / sn;
    const bool up = cos_sun >= 0.0;  // a sun below the horizon: the whole light is black (as Mitsuba)

    q.table_width = kSkyTableWidth; q.table_height = kSkyTableHeight;
    q.data_offset = (u32)pool.size();
    set_light_payload(l, q);
    const size_t table_size = (kSkyTableHeight + 1) + (size_t)kSkyTableHeight * (kSkyTableWidth + 1);
    pool.resize(pool.size() + kSkyTable + table_size, 0.f);
    float* D = pool.data() + q.data_offset;

    // ---- sky coefficients (HW 2012) at the sun's elevation, per channel's albedo
    const double elev = up ? std::asin(std::min(1.0, cos_sun)) : 0.0;
    const double x = std::cbrt(elev / (0.5 * 3.14159265358979323846));
    for (int c = 0; c < 3; ++c) {
        const double a = q.ground_albedo[c];
        for (int p = 0; p < 9; ++p)
            D[kSkyCoef + 9 * c + p] = (float)sky_detail::interp_ta(turbidity, a, 27, x, [&](int t, int al) {
                return kHwSkyParams + (((size_t)t * 2 + al) * 6) * 27 + 9 * c + p;
            });
        double mean = sky_detail::interp_ta(turbidity, a, 3, x, [&](int t, int al) {
            return kHwSkyRadiance + (((size_t)t * 2 + al) * 6) * 3 + c;
        });
        D[kSkyMean + c] = up ? (float)(mean * sky_scale * kCieYNormalization) : 0.f;
    }

    // ---- sun (HW 2013, RGB with limb darkening), linear in turbidity, scaled so the
    // irradiance stays that of the dataset's sun for any aperture (Mitsuba's area ratio)
    const double one_minus_cos = 2.0 * std::sin(0.5 * alpha) * std::sin(0.5 * alpha);
    const double area_ratio = 2.0 * std::sin(0.5 * kDatasetSunHalfAperture) * std::sin(0.5 * kDatasetSunHalfAperture) / one_minus_cos;
    const double sun_k = up ? sun_scale * area_ratio * kSunRgbScale * kCieYNormalization : 0.0;
    {
        int t0 = std::min((int)std::floor(turbidity - 1.0), 8);
        double ft = turbidity - 1.0 - t0;
        const size_t per_t = (size_t)kSunSegments * 72;
        for (size_t i = 0; i < per_t; ++i)
            D[kSunPoly + i] = (float)(sun_k * ((1 - ft) * kHwSunRadiance[t0 * per_t + i] + ft * kHwSunRadiance[(t0 + 1) * per_t + i]));
    }
    D[kSunConePdf] = (float)(1.0 / (2.0 * 3.14159265358979323846 * one_minus_cos));
    D[kSunChord2] = (float)(2.0 * one_minus_cos);  // |d - s|^2 = 2 (1 - cos gamma)
    D[kSunInvSin2] = (float)(1.0 / (std::sin(alpha) * std::sin(alpha)));
    D[kSunOneMinusCos] = (float)one_minus_cos;
    D[kSunUniform] = 0.f;

    // The sun's mean radiance over its disk (above the horizon), from the same
    // kernel code: equal-solid-angle rings (uniform in 1 - cos gamma) x azimuths.
    SkyBuild out;
    const Vec3f s = {q.sun_direction[0], q.sun_direction[1], q.sun_direction[2]};
    const Frame sf = Frame::from_normal(s);
    double sun_sum[3] = {0, 0, 0};
    const int NR = 48, NA = 32;
    for (int i = 0; i < NR; ++i)
        for (int j = 0; j < NA; ++j) {
            double h = (i + 0.5) / NR * one_minus_cos, st = std::sqrt(h * (2 - h)), ph = 2 * 3.14159265358979323846 * (j + 0.5) / NA;
            Vec3f d = sf.to_world({(float)(st * std::cos(ph)), (float)(st * std::sin(ph)), (float)(1 - h)});
            if (!(d.z >= 0.f)) continue;
            Vec3f e = d - s;
            Vec3f L = SkyLight::sun(D, d.z, std::min(0.25f * dot(e, e), 1.f));
            for (int c = 0; c < 3; ++c) sun_sum[c] += L[c];
        }
    const double omega = 2.0 * 3.14159265358979323846 * one_minus_cos;
    for (int c = 0; c < 3; ++c) {
        double mean = sun_sum[c] / (NR * NA);
        out.sun_integral += std::max(0.0, mean) * omega;
        D[kSunMean + c] = (float)mean;
    }
    if (l.flags & kLightSunUniform) D[kSunUniform] = 1.f;

    // ---- sampling table over the upper hemisphere: 4x4 sub-samples of the sky
    // radiance (R + G + B) times sin(theta) per texel; its sum is the sky's integral.
    const u32 H = kSkyTableHeight, W = kSkyTableWidth;
    std::vector<double> w((size_t)H * W);
    double total = 0;
    for (u32 y = 0; y < H; ++y)
        for (u32 xx = 0; xx < W; ++xx) {
            double acc = 0;
            for (int a = 0; a < 4; ++a)
                for (int b = 0; b < 4; ++b) {
                    float v = (y + (a + 0.5f) / 4.f) / H, u = (xx + (b + 0.5f) / 4.f) / W;
                    Vec3f d = SkyLight::table_dir(u, v);
                    Vec3f e = d - s;
                    float q = std::min(0.25f * dot(e, e), 1.f);
                    Vec3f L = SkyLight::sky(D, d.z, 2.f * std::asin(std::sqrt(q)), q);
                    acc += std::max(0.f, L.x + L.y + L.z) * std::sin(0.5 * 3.14159265358979323846 * v);
                }
            w[(size_t)y * W + xx] = acc / 16.0;
            total += acc / 16.0;
        }
    out.sky_integral = total * (3.14159265358979323846 * 3.14159265358979323846) / ((double)H * W);
    // A floor keeps every direction above the horizon samplable (the sky is
    // positive there), so the estimator stays unbiased if the table misses a peak.
    const double floor_w = total > 0 ? 1e-3 * total / ((double)H * W) : 1.0;
    std::vector<double> rows(H), cond(W);
    float* marg = D + kSkyTable;
    for (u32 y = 0; y < H; ++y) {
        double rs = 0;
        for (u32 xx = 0; xx < W; ++xx) { cond[xx] = w[(size_t)y * W + xx] + floor_w; rs += cond[xx]; }
        rows[y] = rs;
        float* row = marg + (H + 1) + (size_t)y * (W + 1);
        double acc = 0;
        row[0] = 0.f;
        for (u32 xx = 0; xx < W; ++xx) { acc += cond[xx]; row[xx + 1] = (float)(acc / rs); }
        row[W] = 1.f;
    }
    double rt = 0;
    for (double r : rows) rt += r;
    double acc = 0;
    marg[0] = 0.f;
    for (u32 y = 0; y < H; ++y) { acc += rows[y]; marg[y + 1] = (float)(acc / rt); }
    marg[H] = 1.f;

    // ---- sun or sky: by their share of the integral, each kept >= 10% while it
    // emits at all (surfaces shadowed from the sun still need sky samples).
    double ps = 0.0;
    if (out.sun_integral > 0 && out.sky_integral > 0)
        ps = std::clamp(out.sun_integral / (out.sun_integral + out.sky_integral), 0.1, 0.9);
    else if (out.sun_integral > 0)
        ps = 1.0;
    D[kSunSelect] = (float)ps;
    return out;
}

}  // namespace hg
