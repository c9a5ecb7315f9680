// Warping functions from [0,1)^2 to the domains the integrators sample.
// Each has a chi-square test against its pdf (tests/test_sampling.py).
#pragma once
#include "math.h"

namespace hg {

// sin and cos of a in [-pi/4, pi/4] by minimax-style Taylor polynomials
// (|error| < 4e-8 there): no libm call, which would spill the whole path state.
HG_HD HG_INLINE void sincos_quarter(float a, float* s, float* c) {
    float a2 = a * a;
    *s = a * (1.f + a2 * (-1.f / 6.f + a2 * (1.f / 120.f + a2 * (-1.f / 5040.f + a2 * (1.f / 362880.f)))));
    *c = 1.f + a2 * (-0.5f + a2 * (1.f / 24.f + a2 * (-1.f / 720.f + a2 * (1.f / 40320.f + a2 * (-1.f / 3628800.f)))));
}

// Concentric disk mapping (Shirley & Chiu 1997): low distortion, so stratified
// points stay stratified. Its angle is pi/4 * (y/x) or pi/2 - pi/4 * (x/y), so
// sin/cos are only ever needed on [-pi/4, pi/4].
HG_HD HG_INLINE Vec2f square_to_uniform_disk_concentric(Vec2f u) {
    float x = 2.f * u.x - 1.f, y = 2.f * u.y - 1.f;
    if (x == 0.f && y == 0.f) return {0.f, 0.f};
    float s, c;
    if (fabsf(x) > fabsf(y)) {
        sincos_quarter((kPi / 4.f) * (y / x), &s, &c);
        return {x * c, x * s};
    }
    sincos_quarter((kPi / 4.f) * (x / y), &s, &c);  // cos(pi/2 - a) = sin a, sin(pi/2 - a) = cos a
    return {y * s, y * c};
}

// Malley's method: project the uniform disk up to the hemisphere, pdf = cos(theta)/pi.
HG_HD HG_INLINE Vec3f square_to_cosine_hemisphere(Vec2f u) {
    Vec2f d = square_to_uniform_disk_concentric(u);
    float z = sqrtf(maxf(0.f, 1.f - d.x * d.x - d.y * d.y));
    return {d.x, d.y, z};
}
HG_HD HG_INLINE float square_to_cosine_hemisphere_pdf(Vec3f v) { return v.z > 0.f ? v.z * kInvPi : 0.f; }

// Uniform barycentrics on a triangle (Heitz 2019, "A Low-Distortion Map Between
// Triangle and Square"): returns (b1, b2) with b0 = 1 - b1 - b2.
HG_HD HG_INLINE Vec2f square_to_uniform_triangle(Vec2f u) {
    float b0, b1;
    if (u.y > u.x) {
        b0 = u.x * 0.5f; b1 = u.y - b0;
    } else {
        b1 = u.y * 0.5f; b0 = u.x - b1;
    }
    return {b0, b1};
}

// Veach's power heuristic with beta = 2 (Veach 1997, eq. 9.13).
HG_HD HG_INLINE float power_heuristic(float pa, float pb) {
    float a = pa * pa, b = pb * pb;
    return (a + b) > 0.f ? a / (a + b) : 0.f;
}

}  // namespace hg
