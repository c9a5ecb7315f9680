// Textures as plain arrays (paper §3.1.5): texels of every texture live in one
// float array (linear RGBA, 8-bit sRGB decoded on load), so any number, size
// and source format works; filtering is done here in software: nearest or
// bilinear, with repeat or clamp addressing and an affine uv transform per
// texture.
#pragma once
#include "../core/math.h"
#include "../core/record_fields.h"

namespace hg {

enum TextureFilter : u32 { kFilterNearest = 0, kFilterBilinear = 1 };
enum TextureWrap : u32 { kWrapRepeat = 0, kWrapClamp = 1 };

// uv_m: the uv transform (Mitsuba's `to_uv`) minus the identity, so that zeros mean none:
// uv' = uv + (uv_m[0] u + uv_m[1] v + uv_m[2], uv_m[3] u + uv_m[4] v + uv_m[5]).
#define HG_TEXTURE_RECORD_FIELDS(F, H)                                        \
    F(u64, offset, 1)   /* first float of texel (0, 0) in the texel array */ \
    F(u32, width, 1)                                                          \
    F(u32, height, 1)                                                         \
    F(u32, filter, 1)                                                         \
    F(u32, wrap, 1)                                                           \
    F(float, scale, 4)  /* multiplies the looked-up RGBA */                   \
    F(float, uv_m, 6)
struct TextureRecord { HG_TEXTURE_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(TextureRecord) == 64, "TextureRecord layout");

struct TextureView {
    const TextureRecord* records;
    const float* texels;  // RGBA
    u32 count;
};

struct Rgba { float r, g, b, a; };

HG_HD HG_INLINE int wrap_index(int i, int n, u32 wrap) {
    if (wrap == kWrapClamp) return i < 0 ? 0 : (i >= n ? n - 1 : i);
    int m = i % n;
    return m < 0 ? m + n : m;
}

HG_HD HG_INLINE Rgba texel(const TextureView& tv, const TextureRecord& t, int x, int y) {
    x = wrap_index(x, (int)t.width, t.wrap);
    y = wrap_index(y, (int)t.height, t.wrap);
    const float* p = tv.texels + t.offset + 4 * ((u64)y * t.width + (u64)x);
    return {p[0], p[1], p[2], p[3]};
}

HG_HD HG_INLINE Vec2f texture_uv(const TextureRecord& t, Vec2f uv) {
    const float* m = t.uv_m;
    return {uv.x + m[0] * uv.x + m[1] * uv.y + m[2], uv.y + m[3] * uv.x + m[4] * uv.y + m[5]};
}

// uv as Mitsuba 3 and glTF use it: (0, 0) is the image's top-left corner, u
// grows to the right and v downwards (OBJ's bottom-up vt is flipped on load).
HG_HD HG_INLINE Rgba texture_lookup(const TextureView& tv, u32 index, Vec2f uv_in) {
    const TextureRecord& t = tv.records[index];
    Vec2f uv = texture_uv(t, uv_in);
    float x = uv.x * t.width, y = uv.y * t.height;
    Rgba r;
    if (t.filter == kFilterNearest) {
        r = texel(tv, t, (int)floorf(x), (int)floorf(y));
    } else {
        // Bilinear between the four texel centres around (x, y).
        float fx = x - 0.5f, fy = y - 0.5f;
        int x0 = (int)floorf(fx), y0 = (int)floorf(fy);
        float tx = fx - x0, ty = fy - y0;
        Rgba a = texel(tv, t, x0, y0), b = texel(tv, t, x0 + 1, y0);
        Rgba c = texel(tv, t, x0, y0 + 1), d = texel(tv, t, x0 + 1, y0 + 1);
        auto lerp2 = [&](float p, float q, float s, float u) {
            return (p * (1.f - tx) + q * tx) * (1.f - ty) + (s * (1.f - tx) + u * tx) * ty;
        };
        r = {lerp2(a.r, b.r, c.r, d.r), lerp2(a.g, b.g, c.g, d.g), lerp2(a.b, b.b, c.b, d.b), lerp2(a.a, b.a, c.a, d.a)};
    }
    return {r.r * t.scale[0], r.g * t.scale[1], r.b * t.scale[2], r.a * t.scale[3]};
}

// Gradient d/d(u, v) of the first channel of the filtered texture (a height
// field for bump maps): the exact derivative of the bilinear interpolant
// (0 for nearest filtering, piecewise constant), through the uv transform by
// the chain rule (as Mitsuba 3's bitmap eval_1_grad, which agrees for
// axis-aligned to_uv scales).
HG_HD HG_INLINE Vec2f texture_gradient_r(const TextureView& tv, u32 index, Vec2f uv_in) {
    const TextureRecord& t = tv.records[index];
    if (t.filter == kFilterNearest) return {0.f, 0.f};
    Vec2f uv = texture_uv(t, uv_in);
    float fx = uv.x * t.width - 0.5f, fy = uv.y * t.height - 0.5f;
    int x0 = (int)floorf(fx), y0 = (int)floorf(fy);
    float tx = fx - x0, ty = fy - y0;
    float a = texel(tv, t, x0, y0).r, b = texel(tv, t, x0 + 1, y0).r;
    float c = texel(tv, t, x0, y0 + 1).r, d = texel(tv, t, x0 + 1, y0 + 1).r;
    float gx = ((b - a) * (1.f - ty) + (d - c) * ty) * t.width * t.scale[0];   // d/du'
    float gy = ((c - a) * (1.f - tx) + (d - b) * tx) * t.height * t.scale[0];  // d/dv'
    const float* m = t.uv_m;  // d(u', v')/d(u, v) = I + M: transpose times the gradient
    return {gx * (1.f + m[0]) + gy * m[3], gx * m[1] + gy * (1.f + m[4])};
}

}  // namespace hg
