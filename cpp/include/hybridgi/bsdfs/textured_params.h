// Textured parameters (issue #16): any float slot p[s] of a component may be
// bound to a texture channel, p[s] = offset + scale * texel.channel at the
// hit's uv (squared where the binding says so: glTF's alpha = roughness^2).
// The bindings are side-data records after the component (flag
// kComponentSideData, in no material's range); the component carries
// kComponentTexturedParams and `bindings` = offset in records from itself
// (low 16 bits) | count (high 16 bits). Each binding record holds two
// bindings of four floats in p[8]:
//   [4j]     code = slot + 8 channel + 64 square + 128 weight  (small integers, exact in float)
//   [4j + 1] texture index
//   [4j + 2] scale, [4j + 3] offset
// channel 0..3 = r, g, b, a; 4 = luminance (Rec. 709 weights as Mitsuba 3 uses them).
// material_at (bsdf.h) resolves them into a local copy of the component, so
// eval/pdf/sample see a plain record and untextured components are untouched.
// A weight binding (code bit 128, slot 0; the component flag kComponentWeightFactor)
// scales the component's weight instead: alpha_i(x) = alpha_i T_i(x) F_i(x) with
// F_i = offset + scale * texel.channel (squared with `square`), eq. 13 with a second
// factor, for weights that are products of two textures (glTF: base colour x
// (1 - metallic)). It needs no local copy, so it does not count against
// kMaxTexturedComponents.
// The host (scene/storage.py) writes them from the types' declarations; the
// scene upload checks slots, channels, texture indices and record ranges.
#pragma once
#include "../textures/texture.h"
#include "component.h"

namespace hg {

constexpr u32 kMaxTexturedComponents = 2;  // per material: the local copies in MaterialView
constexpr u32 kBindingsPerRecord = 2;
constexpr u32 kBindingChannelLuminance = 4;
constexpr u32 kBindingSquare = 64;
constexpr u32 kBindingWeight = 128;

HG_HD HG_INLINE u32 binding_offset(const ComponentRecord& c) { return c.bindings & 0xffffu; }
HG_HD HG_INLINE u32 binding_count(const ComponentRecord& c) { return c.bindings >> 16; }

HG_HD HG_INLINE float texel_channel(Rgba t, u32 channel) {
    switch (channel) {
        case 0: return t.r;
        case 1: return t.g;
        case 2: return t.b;
        case 3: return t.a;
        default: return 0.212671f * t.r + 0.715160f * t.g + 0.072169f * t.b;
    }
}

// `out` is a copy of `c` (the record in the component array: its bindings are
// addressed from there); writes the bound slots at uv.
HG_HD HG_INLINE void resolve_textured_params(ComponentRecord& out, const ComponentRecord& c, const TextureView& tex,
                                             Vec2f uv) {
    const ComponentRecord* b = &c + binding_offset(c);
    const u32 n = binding_count(c);
    i32 last = -1;
    Rgba t{0.f, 0.f, 0.f, 0.f};
    for (u32 j = 0; j < n; ++j) {
        const float* e = b[j / kBindingsPerRecord].p + 4 * (j % kBindingsPerRecord);
        const u32 code = (u32)e[0];
        const i32 id = (i32)e[1];
        if (code & kBindingWeight) continue;  // (weight_factor's)
        if (id != last) { t = texture_lookup(tex, (u32)id, uv); last = id; }  // an RGB parameter: one lookup
        float v = e[3] + e[2] * texel_channel(t, (code >> 3) & 7u);
        if (code & kBindingSquare) v *= v;
        out.p[code & 7u] = v;
    }
}

// The product of c's weight bindings at uv (1 without any): F_i(x) above.
HG_HD HG_INLINE float weight_factor(const ComponentRecord& c, const TextureView& tex, Vec2f uv) {
    const ComponentRecord* b = &c + binding_offset(c);
    const u32 n = binding_count(c);
    float f = 1.f;
    for (u32 j = 0; j < n; ++j) {
        const float* e = b[j / kBindingsPerRecord].p + 4 * (j % kBindingsPerRecord);
        const u32 code = (u32)e[0];
        if (!(code & kBindingWeight)) continue;
        float v = e[3] + e[2] * texel_channel(texture_lookup(tex, (u32)e[1], uv), (code >> 3) & 7u);
        if (code & kBindingSquare) v *= v;
        f *= v;
    }
    return f;
}

}  // namespace hg
