// Fresnel reflectance for dielectrics and conductors.
#pragma once
#include "../core/math.h"

namespace hg {

// Unpolarised Fresnel reflectance of a dielectric interface. cos_i is the
// cosine on the incident side (sign gives the side), eta = interior/exterior.
// Returns F and, through cos_t, the signed cosine of the refracted direction
// (0 on total internal reflection, where F = 1).
HG_HD HG_INLINE float fresnel_dielectric(float cos_i, float eta, float* cos_t_out) {
    float e = cos_i >= 0.f ? eta : 1.f / eta;  // eta_t / eta_i
    float ci = fabsf(cos_i);
    float sin2_t = (1.f - ci * ci) / (e * e);
    if (sin2_t >= 1.f) { if (cos_t_out) *cos_t_out = 0.f; return 1.f; }
    float ct = sqrtf(maxf(0.f, 1.f - sin2_t));
    float rs = (ci - e * ct) / (ci + e * ct);
    float rp = (e * ci - ct) / (e * ci + ct);
    if (cos_t_out) *cos_t_out = cos_i >= 0.f ? -ct : ct;
    return 0.5f * (rs * rs + rp * rp);
}

// Fresnel reflectance of a conductor with complex IOR eta + i k (exact
// unpolarised formula for an interface from vacuum; e.g. pbrt-v4 FrComplex).
HG_HD HG_INLINE float fresnel_conductor(float cos_i, float eta, float k) {
    float c2 = clamp(cos_i * cos_i, 0.f, 1.f);
    float s2 = 1.f - c2;
    float e2 = eta * eta, k2 = k * k;
    float t0 = e2 - k2 - s2;
    float a2b2 = sqrtf(maxf(0.f, t0 * t0 + 4.f * e2 * k2));
    float a = sqrtf(maxf(0.f, 0.5f * (a2b2 + t0)));
    float ci = sqrtf(c2);
    float t1 = a2b2 + c2, t2 = 2.f * ci * a;
    float rs = (t1 - t2) / (t1 + t2);
    float t3 = c2 * a2b2 + s2 * s2, t4 = t2 * s2;
    float rp = rs * (t3 - t4) / (t3 + t4);
    return 0.5f * (rs + rp);
}

// Diffuse Fresnel reflectance: the cosine-weighted hemispherical average of
// fresnel_dielectric for a relative IOR e, by the fits Mitsuba 3 uses (so that
// `plastic` matches it): Egan & Hilgeman 1973 for e < 1, d'Eon & Irving 2011
// ("A quantized-diffusion model for rendering translucent materials") else.
HG_HD HG_INLINE float fresnel_diffuse_reflectance(float e) {
    float x = 1.f / e;
    if (e < 1.f) return 0.0636f * x + e * (e * -1.4399f + 0.7099f) + 0.6681f;
    return 0.919317f + x * (-3.4793f + x * (6.75335f + x * (-7.80989f + x * (4.98554f + x * -1.36881f))));
}

}  // namespace hg
