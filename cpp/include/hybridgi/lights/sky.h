// Physically based sky with a sun (Mitsuba 3's `sunsky`): the Hosek-Wilkie
// 2012 RGB sky-dome model ("An Analytic Model for Full Spectral Sky-Dome
// Radiance", eq. 9) plus the sun disk by their 2013 solar radiance function
// ("Adding a Solar-Radiance Function to the Hosek-Wilkie Skylight Model"), with
// limb darkening or, as Mitsuba's default, as a uniform disk of the same mean
// radiance. Local +z is the zenith (Mitsuba's convention); nothing comes from
// below the horizon, and the whole light is black when the sun is below it.
//
// The host (cpp/include/hybridgi/lights/sky_tables.h) interpolates the datasets for the light's
// turbidity, albedo and sun elevation once and writes the coefficients, scaled
// to Mitsuba's RGB units, into the light's block of the light data pool
// (layout: SkyData). Only the formulas are evaluated here.
//
// Sampling: with probability p_sun a direction uniformly in the sun's cone,
// otherwise one from a piecewise-constant 2-D table over the upper hemisphere
// (rows in theta, columns in phi; weights: sky radiance times sin theta, like
// the environment map's), p(w) = p(u, v) / (pi^2 sin theta). The density of
// either choice is the mixture p(w) = (1 - p_sun) p_table(w) + p_sun p_cone(w),
// so sample() and pdf() (used by MIS for escaping rays) agree everywhere.
#pragma once
#include "envmap.h"  // EnvmapLight's frame helpers (to_local / to_world)
#include "light_common.h"
#if !HG_DEVICE_CODE
#include "light_setup.h"  // host-only setup()
#endif

namespace hg {

#define HG_SKY_LIGHT_FIELDS(F, H)                                                              \
    F(float, turbidity, 1)         /* in [1, 10] */                                             \
    F(float, sky_scale, 1)         /* factors on the sky and the sun (0 turns one off) */       \
    F(float, sun_scale, 1)                                                                      \
    F(float, ground_albedo, 3)     /* RGB in [0, 1] */                                          \
    F(float, sun_direction, 3)     /* towards the sun in the sky's frame (+z the zenith); unit (the core normalises) */ \
    F(float, sun_half_aperture, 1) /* radians, in (0, pi/4) */                                  \
    F(float, to_world, 9)          /* the sky's frame: rotation, row-major */                   \
    H(u32, data_offset, 1)         /* its float block in light_tri_cdf (SkyData; the core) */   \
    H(u32, table_width, 1)         /* the sampling table's size (the core) */                   \
    H(u32, table_height, 1)
HG_LIGHT_PAYLOAD(SkyPayload, HG_SKY_LIGHT_FIELDS);

// Offsets into a sky light's float block (s.light_tri_cdf + its data_offset).
enum SkyData : u32 {
    kSkyCoef = 0,                 // [3][9] A..I per channel (HW 2012 eq. 9)
    kSkyMean = 27,                // [3] mean radiance L_M, times sky_scale
    kSunMean = 30,                // [3] uniform-disk sun radiance (disk average), times sun_scale
    kSunUniform = 33,             // 1: uniform disk, 0: limb-darkened polynomials
    kSunSelect = 34,              // p_sun, probability of sampling the sun cone
    kSunConePdf = 35,             // 1 / (2 pi (1 - cos alpha)), alpha = half aperture
    kSunChord2 = 36,              // 4 sin^2(alpha / 2) = |d - s|^2 on the rim of the disk
    kSunInvSin2 = 37,             // 1 / sin^2 alpha
    kSunOneMinusCos = 38,         // 1 - cos alpha (from the host in double precision)
    kSunPoly = 40,                // [45][3][4][6] solar radiance polynomials, times sun_scale
    kSkyTable = 40 + 45 * 3 * 4 * 6,  // marginal CDF (height + 1), then height rows of (width + 1)
};
constexpr u32 kSunSegments = 45;

struct SkyLight {
    using Payload = SkyPayload;
    // Sky radiance (eq. 9) for cos(theta) >= 0 from the zenith, gamma from the
    // sun, q = sin^2(gamma / 2).
    HG_HD HG_INLINE static Vec3f sky(const float* D, float cos_t, float gamma, float q) {
        float cos_g = 1.f - 2.f * q, cos_g2 = cos_g * cos_g, zen = sqrtf(cos_t);
        Vec3f L;
        for (int c = 0; c < 3; ++c) {
            const float* p = D + kSkyCoef + 9 * c;  // A B C D E F G I H, the datasets' order
            float H = p[8];
            float m = (1.f - H) * (1.f - H) + 4.f * H * q;  // 1 + H^2 - 2 H cos(gamma), without cancellation
            float chi = (1.f + cos_g2) / (m * sqrtf(m));
            float f = (1.f + p[0] * expf(p[1] / (cos_t + 0.01f))) *
                      (p[2] + p[3] * expf(p[4] * gamma) + p[5] * cos_g2 + p[6] * chi + p[7] * zen);
            L[c] = f * D[kSkyMean + c];
        }
        return L;
    }
    // Sun radiance inside the disk: the polynomial of the segment that holds the
    // view elevation, in x (elevation above the segment start) and cos(psi) =
    // sqrt(1 - sin^2 gamma / sin^2 alpha) (position on the disk), Horner form.
    HG_HD HG_INLINE static Vec3f sun(const float* D, float cos_t, float q) {
        if (D[kSunUniform] != 0.f) return {D[kSunMean], D[kSunMean + 1], D[kSunMean + 2]};
        float elev = asinf(clamp(cos_t, 0.f, 1.f));
        u32 seg = (u32)minf(cbrtf(2.f * elev * kInvPi) * kSunSegments, (float)(kSunSegments - 1));
        float t = (float)seg / kSunSegments;
        float x = elev - 0.5f * kPi * t * t * t;
        float cos_psi = sqrtf(maxf(0.f, 1.f - 4.f * q * (1.f - q) * D[kSunInvSin2]));
        const float* P = D + kSunPoly + 72 * seg;
        Vec3f L;
        for (int c = 0; c < 3; ++c) {
            float acc = 0.f;
            for (int k = 3; k >= 0; --k) {
                const float* r = P + 24 * c + 6 * k;
                float in = r[5];
                for (int j = 4; j >= 0; --j) in = in * cos_psi + r[j];
                acc = acc * x + in;
            }
            L[c] = acc;
        }
        return L;
    }
    HG_HD HG_INLINE static Vec3f sun_dir(const Payload& sp) { return {sp.sun_direction[0], sp.sun_direction[1], sp.sun_direction[2]}; }

    // Radiance arriving along -d, d local.
    HG_HD HG_INLINE static Vec3f radiance_local(const float* D, const Payload& sp, Vec3f d) {
        if (!(d.z >= 0.f)) return vec3(0.f);
        Vec3f e = d - sun_dir(sp);
        float c2 = dot(e, e), q = minf(0.25f * c2, 1.f);
        float gamma = 2.f * asinf(sqrtf(q));  // Mitsuba's unit_angle: exact near the sun
        Vec3f L = sky(D, d.z, gamma, q);
        if (c2 <= D[kSunChord2]) L += sun(D, d.z, q);
        return L;
    }
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, const LightRecord& l, Vec3f w) {
        const Payload sp = light_payload<Payload>(l);
        return radiance_local(s.light_tri_cdf + sp.data_offset, sp, EnvmapLight::to_local(sp.to_world, w));
    }

    HG_HD HG_INLINE static Vec3f table_dir(float u, float v) {  // (phi / 2 pi, theta / (pi / 2)) -> local
        float theta = 0.5f * kPi * v, phi = 2.f * kPi * u, st = sinf(theta);
        return {st * cosf(phi), st * sinf(phi), cosf(theta)};
    }
    HG_HD HG_INLINE static float table_pdf(const float* D, const Payload& sp, Vec3f d) {
        float st = sqrtf(d.x * d.x + d.y * d.y);  // not sqrt(1 - z^2): exact near the zenith, where the table is sampled too
        if (!(d.z >= 0.f) || !(st > 0.f)) return 0.f;
        float u = atan2f(d.y, d.x) * (0.5f * kInvPi);
        if (u < 0.f) u += 1.f;
        float v = atan2f(st, d.z) * (2.f * kInvPi);
        const u32 W = sp.table_width, H = sp.table_height;
        u32 x = (u32)minf(u * W, (float)(W - 1)), y = (u32)minf(v * H, (float)(H - 1));
        const float* marg = D + kSkyTable;
        const float* row = marg + (H + 1) + (u64)y * (W + 1);
        return (marg[y + 1] - marg[y]) * (row[x + 1] - row[x]) * W * H / (kPi * kPi * st);
    }
    HG_HD HG_INLINE static float pdf_local(const float* D, const Payload& sp, Vec3f d) {
        float ps = D[kSunSelect], p = 0.f;
        if (ps < 1.f) p = (1.f - ps) * table_pdf(D, sp, d);
        Vec3f e = d - sun_dir(sp);
        if (ps > 0.f && dot(e, e) <= D[kSunChord2]) p += ps * D[kSunConePdf];
        return p;
    }
    HG_HD HG_INLINE static float pdf_dir(const SceneView& s, const LightRecord& l, Vec3f w) {
        const Payload sp = light_payload<Payload>(l);
        return pdf_local(s.light_tri_cdf + sp.data_offset, sp, EnvmapLight::to_local(sp.to_world, w));
    }

    HG_HD HG_INLINE static LightSample sample(const SceneView& s, const LightRecord& l, Vec3f, Vec2f u) {
        const Payload sp = light_payload<Payload>(l);
        LightSample ls{};
        const float* D = s.light_tri_cdf + sp.data_offset;
        float ps = D[kSunSelect];
        Vec3f d;
        if (u.x < ps) {  // uniform in the sun's cone: 1 - cos(theta) = u (1 - cos alpha)
            float h = (u.x / ps) * D[kSunOneMinusCos];
            float st = sqrtf(maxf(0.f, h * (2.f - h))), phi = 2.f * kPi * u.y;
            d = Frame::from_normal(sun_dir(sp)).to_world({st * cosf(phi), st * sinf(phi), 1.f - h});
        } else {  // the table: a row by the marginal CDF, a column by the row's CDF, uniform inside
            float ut = minf((u.x - ps) / (1.f - ps), 0x1.fffffep-1f);
            const float* marg = D + kSkyTable;
            float pm, ur, pc, uc;
            const u32 W = sp.table_width, H = sp.table_height;
            u32 y = DiscreteView{marg, H}.sample(ut, &pm, &ur);
            u32 x = DiscreteView{marg + (H + 1) + (u64)y * (W + 1), W}.sample(u.y, &pc, &uc);
            d = table_dir((x + uc) / W, (y + ur) / H);
        }
        float pdf = pdf_local(D, sp, d);
        if (!(pdf > 0.f)) return ls;
        ls.wi = EnvmapLight::to_world(sp.to_world, d);
        ls.dist = kInf;
        ls.pdf = pdf;
        ls.value = radiance_local(D, sp, d);
        ls.delta = false;
        return ls;
    }
    HG_HD HG_INLINE static float pdf(const SceneView& s, const LightRecord& l, Vec3f, Vec3f, Vec3f, Vec3f w) {
        return pdf_dir(s, l, w);
    }

    // Emission (BDPT): a direction as sample() picks it, from the disk facing it.
    static constexpr u32 kind = kLightKindInfinite;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f ud) {
        return infinite_emission<SkyLight>(s, l, up, ud);
    }
    // d is the direction of travel; the sky is seen along -d.
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView& s, const LightRecord& l, Vec3f, Vec3f d) { return pdf_dir(s, l, -d); }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView& s, const LightRecord& l, Vec3f, Vec2f, Vec3f d) { return radiance(s, l, -d); }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView& s, const LightRecord&, Vec3f, Vec3f) {
        return infinite_emission_pdf_pos(s);
    }
#if !HG_DEVICE_CODE
    // Host setup (defined below, after the tables it interpolates): the environment; the sampling
    // table and the sun/sky split from the kernel's own evaluation.
    static double setup(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out);
#endif
};

HG_REGISTER(light, kLightSky, 6, "sky", SkyLight);

}  // namespace hg

#if !HG_DEVICE_CODE
#include "sky_tables.h"  // host only: the Hosek-Wilkie data and its interpolation

namespace hg {
inline double SkyLight::setup(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
    claim_environment(k, out);
    SkyBuild sb = build_sky_light(l, out->cdf, light_name(k) + " (sky)");  // fills its core fields
    return kPi * std::pow(in.scene_radius, 2) * (sb.sky_integral + sb.sun_integral);
}
}  // namespace hg
#endif
