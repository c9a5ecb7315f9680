// Environment map (Mitsuba 3's `envmap`): radiance from a latitude-longitude
// image at infinity, local y up (theta = pi v from +y, phi = 2 pi u, as Mitsuba),
// looked up like Mitsuba (see radiance()).
// Importance sampled by a piecewise-constant 2-D distribution over texels whose
// weights carry the sin(theta) of the map's area element: a row by the marginal
// CDF, a texel by the row's conditional CDF, uniformly inside it; the density
// converts to solid angle as p(w) = p(u, v) / (2 pi^2 sin theta) (pbrt-v4 and
// Mitsuba 3 do the same).
#pragma once
#include "light_common.h"
#if !HG_DEVICE_CODE
#include <algorithm>
#include <cmath>
#include "light_setup.h"  // host-only setup() below
#endif
#include "../textures/texture.h"

namespace hg {

#define HG_ENVMAP_LIGHT_FIELDS(F, H)                                                          \
    F(float, scale, 3)     /* RGB factor on the texels */                                      \
    F(float, to_world, 9)  /* rotation, row-major (local y is the map's pole) */               \
    F(u32, texture, 1)     /* texture index of the lat-long radiance */                        \
    H(u32, width, 1)       /* the texture's size (the core) */                                 \
    H(u32, height, 1)                                                                          \
    H(u32, cdf_offset, 1)  /* marginal then conditional CDFs in light_tri_cdf (the core) */
HG_LIGHT_PAYLOAD(EnvmapPayload, HG_ENVMAP_LIGHT_FIELDS);

struct EnvmapLight {
    using Payload = EnvmapPayload;
    HG_HD HG_INLINE static Vec3f local_dir(float u, float v) {
        float theta = kPi * v, phi = 2.f * kPi * u;
        float st = sinf(theta);
        return {sinf(phi) * st, cosf(theta), -cosf(phi) * st};
    }
    // A frame's rotation m (row-major 3x3) applied to d, and its inverse (the frame is orthonormal).
    HG_HD HG_INLINE static Vec3f to_world(const float* m, Vec3f d) {
        return {m[0] * d.x + m[1] * d.y + m[2] * d.z, m[3] * d.x + m[4] * d.y + m[5] * d.z,
                m[6] * d.x + m[7] * d.y + m[8] * d.z};
    }
    HG_HD HG_INLINE static Vec3f to_local(const float* m, Vec3f d) {
        return {m[0] * d.x + m[3] * d.y + m[6] * d.z, m[1] * d.x + m[4] * d.y + m[7] * d.z,
                m[2] * d.x + m[5] * d.y + m[8] * d.z};
    }
    HG_HD HG_INLINE static Vec2f uv_of(Vec3f d) {
        float u = atan2f(d.x, -d.z) * (0.5f * kInvPi);
        if (u < 0.f) u += 1.f;
        return {u, acosf(clamp(d.y, -1.f, 1.f)) * kInvPi};
    }
    // Radiance arriving along -w (w points from the scene towards the map). As
    // Mitsuba 3's envmap: columns are texel centres (u W - 1/2, wrapping), but rows
    // span the poles, row j at v = j / (H - 1), so v maps to the texture's
    // centre-based coordinate (v (H - 1) + 1/2) / H.
    HG_HD HG_INLINE static Vec3f radiance_of(const SceneView& s, const Payload& q, Vec3f w) {
        Vec2f uv = uv_of(to_local(q.to_world, w));
        uv.y = (minf(uv.y * (q.height - 1), (float)(q.height - 1)) + 0.5f) / q.height;
        Rgba c = texture_lookup(s.textures, q.texture, uv);
        return Vec3f{c.r, c.g, c.b} * Vec3f{q.scale[0], q.scale[1], q.scale[2]};
    }
    HG_HD HG_INLINE static Vec3f radiance(const SceneView& s, const LightRecord& l, Vec3f w) {
        return radiance_of(s, light_payload<Payload>(l), w);
    }
    HG_HD HG_INLINE static float pdf_dir(const SceneView& s, const LightRecord& l, Vec3f w) {
        const Payload q = light_payload<Payload>(l);
        Vec3f d = to_local(q.to_world, w);
        Vec2f uv = uv_of(d);
        float st = sqrtf(d.x * d.x + d.z * d.z);  // sin(theta), exact near the poles
        if (st <= 0.f) return 0.f;
        u32 x = (u32)minf(uv.x * q.width, (float)(q.width - 1)), y = (u32)minf(uv.y * q.height, (float)(q.height - 1));
        const float* marg = s.light_tri_cdf + q.cdf_offset;
        const float* row = marg + (q.height + 1) + (u64)y * (q.width + 1);
        float p = (marg[y + 1] - marg[y]) * (row[x + 1] - row[x]) * q.width * q.height;
        return p / (2.f * kPi * kPi * st);
    }
    HG_HD HG_INLINE static LightSample sample(const SceneView& s, const LightRecord& l, Vec3f, Vec2f u) {
        const Payload q = light_payload<Payload>(l);
        LightSample ls{};
        const float* marg = s.light_tri_cdf + q.cdf_offset;
        float pm, ur;
        u32 y = DiscreteView{marg, q.height}.sample(u.x, &pm, &ur);
        float pc, uc;
        u32 x = DiscreteView{marg + (q.height + 1) + (u64)y * (q.width + 1), q.width}.sample(u.y, &pc, &uc);
        Vec3f d = local_dir((x + uc) / q.width, (y + ur) / q.height);
        float st = sqrtf(d.x * d.x + d.z * d.z);  // sin(theta), exact near the poles
        if (!(st > 0.f) || !(pm * pc > 0.f)) return ls;
        ls.wi = to_world(q.to_world, d);
        ls.dist = kInf;
        ls.pdf = pm * pc * q.width * q.height / (2.f * kPi * kPi * st);
        ls.value = radiance_of(s, q, ls.wi);
        ls.delta = false;
        return ls;
    }
    HG_HD HG_INLINE static float pdf(const SceneView& s, const LightRecord& l, Vec3f, Vec3f, Vec3f, Vec3f w) { return pdf_dir(s, l, w); }

    // Emission (BDPT): a direction as sample() picks it, from the disk facing it.
    static constexpr u32 kind = kLightKindInfinite;
    HG_HD HG_INLINE static LightEmission sample_emission(const SceneView& s, const LightRecord& l, Vec2f up, Vec2f ud) {
        return infinite_emission<EnvmapLight>(s, l, up, ud);
    }
    // d is the direction of travel; the map is seen along -d.
    HG_HD HG_INLINE static float pdf_emission_dir(const SceneView& s, const LightRecord& l, Vec3f, Vec3f d) { return pdf_dir(s, l, -d); }
    HG_HD HG_INLINE static Vec3f emitted(const SceneView& s, const LightRecord& l, Vec3f, Vec2f, Vec3f d) { return radiance(s, l, -d); }
    HG_HD HG_INLINE static float pdf_emission_pos(const SceneView& s, const LightRecord&, Vec3f, Vec3f) { return infinite_emission_pdf_pos(s); }
#if !HG_DEVICE_CODE
    // Host setup: the environment; marginal CDF over rows, then one conditional CDF per row, with
    // weights luminance * sin(theta); power from the radiance integral over the sphere.
    static double setup(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
        claim_environment(k, out);
        Payload q = light_payload<Payload>(l);
        light_require(q.texture < in.textures.count, light_name(k) + ": envmap texture index out of range");
        const TextureRecord& tr = in.textures.records[q.texture];
        q.width = tr.width; q.height = tr.height;
        std::vector<double> rows(tr.height), cond(tr.width);
        std::vector<std::vector<float>> conds(tr.height);
        for (u32 y = 0; y < tr.height; ++y) {
            double st = std::sin(kPi * (y + 0.5) / tr.height);
            double rs = 0;
            for (u32 x = 0; x < tr.width; ++x) {
                const float* px = in.textures.texels + tr.offset + 4 * ((u64)y * tr.width + x);
                cond[x] = (0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2]) * st + 1e-12;
                rs += cond[x];
            }
            conds[y] = normalized_cdf(cond);
            rows[y] = rs;
        }
        auto marg = normalized_cdf(rows);
        q.cdf_offset = (u32)out->cdf.size();
        set_light_payload(l, q);
        out->cdf.insert(out->cdf.end(), marg.begin(), marg.end());
        for (auto& c : conds) out->cdf.insert(out->cdf.end(), c.begin(), c.end());
        float r = in.scene_radius;
        return kPi * r * r * radiance_integral(q, in.textures);
    }
    // Integral of R + G + B of the radiance over the sphere, from the kernel's own lookup at S x S
    // points per texel cell (about 4M lookups, S in [2, 64]: fine enough for nearest-filtered
    // maps, whose texel edges do not fall on cell edges).
    static double radiance_integral(const Payload& q, const TextureView& tv) {
        SceneView s{};
        s.textures = tv;
        const u32 W = q.width, H = q.height;
        const u32 S = (u32)std::clamp(std::sqrt(4.0e6 / ((double)W * H)), 2.0, 64.0);
        double sum = 0;
        for (u32 y = 0; y < H; ++y)
            for (u32 a = 0; a < S; ++a) {
                float v = (y + (a + 0.5f) / S) / H;
                double row = 0;
                for (u32 x = 0; x < W; ++x)
                    for (u32 b = 0; b < S; ++b) {
                        Vec3f L = radiance_of(s, q, to_world(q.to_world, local_dir((x + (b + 0.5f) / S) / W, v)));
                        row += L.x + L.y + L.z;
                    }
                sum += row * std::sin(kPi * v);
            }
        return sum * (2 * kPi / (W * S)) * (kPi / (H * S));
    }
#endif
};

HG_REGISTER(light, kLightEnvmap, 5, "envmap", EnvmapLight);

}  // namespace hg
