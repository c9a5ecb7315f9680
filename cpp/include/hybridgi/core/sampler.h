// The sample generator an integrator draws its numbers from, one per camera
// sample (pixel, sample index):
//  - independent: PCG32 (core/rng.h), Mitsuba's `independent`;
//  - sobol: padded, Owen-scrambled Sobol points (Burley 2020, "Practical
//    Hash-based Owen Scrambling", JCGT 9(4)). Every draw is a dimension slot:
//    next_2d() takes a 2-D point of the (0,2)-sequence (Sobol dimensions 0 and
//    1), next_float() a 1-D point (dimension 0), each slot with its own hash
//    seeds for an index shuffle and for the Owen scrambling of each coordinate.
//    The shuffle is a nested uniform scramble of the sample index, so every
//    aligned block of 2^m samples of a pixel is a scrambled (0,m,2)-net in every
//    2-D slot (stratified in every elementary interval), which is what keeps
//    progressive passes of any size well stratified; different slots and pixels
//    are decorrelated by their seeds. Slots past kLdSlots (deep bounces, where
//    stratification no longer pays for itself) fall back to the PCG32 stream.
// Both are deterministic in (seed, pixel, sample index), whatever the schedule.
#pragma once
#include "rng.h"
#if !HG_DEVICE_CODE && defined(__GFNI__) && defined(__SSE2__)
#include <immintrin.h>
#endif

namespace hg {

enum SamplerType : u32 { kSamplerIndependent = 0, kSamplerSobol = 1 };
constexpr u32 kLdSlots = 24;  // about four path-tracing bounces

HG_HD HG_INLINE u32 reverse_bits32(u32 x) {
#if HG_DEVICE_CODE && defined(__CUDA_ARCH__)
    return __brev(x);
#elif !HG_DEVICE_CODE && defined(__GFNI__) && defined(__SSE2__)
    // GF(2) affine map with the anti-diagonal matrix: each byte's bits reversed in one instruction,
    // then the bytes swapped (x86 has no 32-bit bit reversal; the shift-mask ladder below is 15 ops).
    const __m128i r = _mm_gf2p8affine_epi64_epi8(_mm_cvtsi32_si128((int)x), _mm_set1_epi64x(0x8040201008040201LL), 0);
    return __builtin_bswap32((u32)_mm_cvtsi128_si32(r));
#else
    x = (x << 16) | (x >> 16);
    x = ((x & 0x00ff00ffu) << 8) | ((x & 0xff00ff00u) >> 8);
    x = ((x & 0x0f0f0f0fu) << 4) | ((x & 0xf0f0f0f0u) >> 4);
    x = ((x & 0x33333333u) << 2) | ((x & 0xccccccccu) >> 2);
    x = ((x & 0x55555555u) << 1) | ((x & 0xaaaaaaaau) >> 1);
    return x;
#endif
}

// Burley's hash-based Laine-Karras permutation: bit k of the result depends
// only on bits 0..k of x (multiplications carry upwards), so applied to
// bit-reversed values it is a nested uniform (Owen) scramble.
HG_HD HG_INLINE u32 laine_karras_permutation(u32 x, u32 seed) {
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}
// Owen scrambling (nested uniform scrambling) of a 32-bit fixed-point value x,
// given bit-reversed: each bit flipped by a hash of the more significant bits,
// so aligned blocks of 2^m values map to aligned blocks. Taking x reversed saves
// a reversal where it is at hand (the sample index, Sobol dimension 0 = reverse(j)).
HG_HD HG_INLINE u32 owen_scramble_reversed(u32 x_rev, u32 seed) {
    return reverse_bits32(laine_karras_permutation(x_rev, seed));
}

// The second Sobol dimension of index i, bit-reversed (so the reversal the
// scrambler needs is free). Its generator matrix is Pascal's triangle mod 2:
// fraction bit r of the point is the XOR of the index bits c with r a submask
// of c (Lucas's theorem on C(c, r) mod 2), a superset-sum transform over the
// five bits of the position, done in five shift-mask steps instead of a loop
// over the 32 index bits.
HG_HD HG_INLINE u32 sobol1_reversed(u32 i) {
    i ^= (i >> 1) & 0x55555555u;
    i ^= (i >> 2) & 0x33333333u;
    i ^= (i >> 4) & 0x0f0f0f0fu;
    i ^= (i >> 8) & 0x00ff00ffu;
    i ^= (i >> 16) & 0x0000ffffu;
    return i;
}

HG_HD HG_INLINE u32 hash32(u32 x) {  // a 32-bit integer finaliser (multiply-xorshift)
    x ^= x >> 16; x *= 0x7feb352du;
    x ^= x >> 15; x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}
HG_HD HG_INLINE float u32_to_unit(u32 x) { return (float)(x >> 8) * 0x1p-24f; }  // [0, 1), as Pcg32

struct Sampler {
    Pcg32 rng;     // independent numbers; for sobol, the slots past kLdSlots
    u32 index_rev; // the sample index within the pixel, bit-reversed
    u32 key;       // hash of (seed, pixel): the scrambling seeds of this pixel
    u32 slot;      // next dimension slot
    u32 type;      // SamplerType

    HG_HD HG_INLINE bool low_discrepancy() const { return type != kSamplerIndependent && slot < kLdSlots; }
    // The next slot's seed; *j = the sample index shuffled for it (Owen-scrambled).
    HG_HD HG_INLINE u32 next_slot(u32* j) {
        const u32 s = hash32(key ^ (slot++ * 0x9e3779b9u));
        *j = owen_scramble_reversed(index_rev, s);
        return s;
    }
    HG_HD HG_INLINE float next_float() {
        if (!low_discrepancy()) return rng.next_float();
        u32 j;
        const u32 s = next_slot(&j);
        return u32_to_unit(owen_scramble_reversed(j, hash32(s ^ 0x68bc21ebu)));  // Sobol dim 0 = reverse(j)
    }
    HG_HD HG_INLINE Vec2f next_2d() {
        if (!low_discrepancy()) {
            float a = rng.next_float();  // this order: the stream of two next_float() calls
            float b = rng.next_float();
            return {a, b};
        }
        u32 j;
        const u32 s = next_slot(&j);
        return {u32_to_unit(owen_scramble_reversed(j, hash32(s ^ 0x68bc21ebu))),
                u32_to_unit(owen_scramble_reversed(sobol1_reversed(j), hash32(s ^ 0x02e5be93u)))};
    }
};

// The generator of camera sample `sample` of pixel `pixel`. The PCG32 stream
// is make_sample_rng's, so `independent` draws exactly the numbers it always did.
HG_HD HG_INLINE Sampler make_sampler(u32 type, u64 seed, u64 pixel, u64 sample) {
    Sampler s;
    s.rng = make_sample_rng(seed, pixel, sample);
    s.index_rev = reverse_bits32((u32)sample);
    s.key = (u32)mix64(pixel * 0x9E3779B97F4A7C15ULL + (seed ^ 0x5bd1e995ULL));
    s.slot = 0;
    s.type = type;
    return s;
}

}  // namespace hg
