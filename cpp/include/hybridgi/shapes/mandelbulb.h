// Mandelbulb (issue #6 item 6, the second fractal): the set of c in R^3
// whose orbit under White and Nylander's triplex power z -> z^n + c (in
// spherical coordinates: r -> r^n, theta -> n theta, phi -> n phi), z_0 = c,
// stays bounded, rendered by sphere tracing its standard distance estimator
//   de(c) = 0.5 log(r) r / dr,  dr_{k+1} = n r_k^(n-1) dr_k + 1, dr_0 = 1,
// with r = |z| at the first iteration beyond the bailout; an orbit that
// stays inside for `iterations` steps is inside (de = 0). The rendered
// surface is the level set de = threshold (implicit.h).
//   p[0] power n, p[1] iterations, p[2] bailout, p[3] threshold
// Bounds (host): |z^n + c| >= |z|^n - |c|, so for |c| > 2^(1/(n-1)) the orbit
// grows and escapes: the set lies in that ball, padded for the shell.
#pragma once
#include "implicit.h"

namespace hg {

struct MandelbulbDE {
    HG_HD HG_INLINE static float threshold(const float* P) { return P[3]; }
    HG_HD HG_INLINE static int iterations(const float* P) { return (int)P[1]; }
    HG_HD HG_INLINE static OrbitState orbit(const float* P, Vec3f c, int iters, bool stop) {
        const float n = P[0], bail = P[2];
        Vec3f z = c;
        float dr = 1.f, r = length(z);
        int i = 0;
        for (; i < iters && !(stop && r > bail); ++i) {
            if (r == 0.f) { z = c; dr = 1.f; r = length(z); continue; }  // 0^n = 0
            float theta = acosf(clamp(z.z / r, -1.f, 1.f)) * n;
            float phi = atan2f(z.y, z.x) * n;
            float rn1 = powf(r, n - 1.f);
            dr = n * rn1 * dr + 1.f;
            float zr = rn1 * r, st = sinf(theta);
            z = Vec3f{st * cosf(phi), st * sinf(phi), cosf(theta)} * zr + c;
            r = length(z);
        }
        return {r, dr, i, r > bail};
    }
    HG_HD HG_INLINE static float de(const float* P, Vec3f c) {
        OrbitState o = orbit(P, c, iterations(P), true);
        if (!o.escaped || !(o.dr < kInf)) return 0.f;
        return 0.5f * logf(o.r) * o.r / o.dr;
    }
};

struct MandelbulbShape : DistanceEstimated<MandelbulbDE> {};

HG_REGISTER(shape, kShapeMandelbulb, 9, "mandelbulb", MandelbulbShape);

}  // namespace hg
