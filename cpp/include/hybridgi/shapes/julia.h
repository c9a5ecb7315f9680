// Quaternion Julia set (issue #6 item 6): the 3-D slice w = slice_w of
// { q in H : the orbit of q under z -> z^2 + c stays bounded }, c in H,
// quaternion components (1, i, j, k) = (x, y, z, w), rendered by sphere
// tracing the distance estimator of Hart, Sandin & Kauffman 1989 ("Ray
// tracing deterministic 3-D fractals"):
//   de(q) = |z_n| log|z_n| / (2 |z'_n|),  z'_{k+1} = 2 z_k z'_k, |z'_0| = 1,
// where n is the first iteration with |z_n| > escape radius; an orbit that
// does not escape within `iterations` is inside (de = 0). Only |z'| is
// needed, and |2 z z'| = 2 |z| |z'| (the quaternion norm is multiplicative).
// The rendered surface is the level set de = threshold (implicit.h).
//   p[0..3] c, p[4] slice_w, p[5] iterations, p[6] escape radius, p[7] threshold
// Bounds (host): the filled set lies in |q| <= r* = (1 + sqrt(1 + 4|c|)) / 2,
// since |z^2 + c| >= |z|^2 - |c| > |z| beyond it; the slice in
// |p| <= sqrt(r*^2 - w^2), padded for the threshold shell.
#pragma once
#include "implicit.h"

namespace hg {

struct JuliaDE {
    HG_HD HG_INLINE static float threshold(const float* P) { return P[7]; }
    HG_HD HG_INLINE static int iterations(const float* P) { return (int)P[5]; }
    // n iterations (stopping at escape if `stop`): |z|, |z'|, the count done.
    HG_HD HG_INLINE static OrbitState orbit(const float* P, Vec3f p, int n, bool stop) {
        float x = p.x, y = p.y, z = p.z, w = P[4];
        const float R2 = P[6] * P[6];
        float md = 1.f;  // |z'|
        float r2 = x * x + y * y + z * z + w * w;
        int i = 0;
        for (; i < n && !(stop && r2 > R2); ++i) {
            md *= 2.f * sqrtf(r2);
            // (a, v)^2 = (a^2 - v.v, 2 a v)
            float nx = x * x - y * y - z * z - w * w + P[0];
            float ny = 2.f * x * y + P[1], nz = 2.f * x * z + P[2], nw = 2.f * x * w + P[3];
            x = nx; y = ny; z = nz; w = nw;
            r2 = x * x + y * y + z * z + w * w;
        }
        return {sqrtf(r2), md, i, r2 > R2};
    }
    HG_HD HG_INLINE static float de(const float* P, Vec3f p) {
        OrbitState o = orbit(P, p, iterations(P), true);
        if (!o.escaped || !(o.dr < kInf)) return 0.f;
        return 0.5f * o.r * logf(o.r) / o.dr;
    }
};

struct JuliaShape : DistanceEstimated<JuliaDE> {};

HG_REGISTER(shape, kShapeJulia, 8, "julia", JuliaShape);

}  // namespace hg
