// Textures as plain arrays (paper §3.1.5): texels of every texture live in one
// float array (linear RGBA, 8-bit sRGB decoded on load), so any number, size
// and source format works; filtering is done here in software: nearest or
// bilinear, with repeat or clamp addressing per texture.
#pragma once
#include "../core/math.h"

namespace hg {

enum TextureFilter : u32 { kFilterNearest = 0, kFilterBilinear = 1 };
enum TextureWrap : u32 { kWrapRepeat = 0, kWrapClamp = 1 };

struct TextureRecord {
    u64 offset;  // first float of texel (0, 0) in the texel array
    u32 width, height;
    u32 filter, wrap;
    float scale[4];  // multiplies the looked-up RGBA
    u32 reserved[2];
};
static_assert(sizeof(TextureRecord) == 48, "TextureRecord layout");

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

// uv as Mitsuba 3 and glTF use it: (0, 0) is the image's top-left corner, u
// grows to the right and v downwards (OBJ's bottom-up vt is flipped on load).
HG_HD HG_INLINE Rgba texture_lookup(const TextureView& tv, u32 index, Vec2f uv) {
    const TextureRecord& t = tv.records[index];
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

}  // namespace hg
