// PCG32 (O'Neill 2014) random numbers. Every camera sample owns a stream keyed
// by (seed, pixel, sample index), so images are bit-identical whatever the
// thread count or backend.
#pragma once
#include "device.h"

namespace hg {

HG_HD HG_INLINE u64 mix64(u64 x) {  // splitmix64 finaliser
    x ^= x >> 30; x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27; x *= 0x94d049bb133111ebULL;
    x ^= x >> 31;
    return x;
}

struct Pcg32 {
    u64 state, inc;
    HG_HD HG_INLINE void seed(u64 initstate, u64 initseq) {
        state = 0u;
        inc = (initseq << 1u) | 1u;
        next_u32();
        state += initstate;
        next_u32();
    }
    HG_HD HG_INLINE u32 next_u32() {
        u64 old = state;
        state = old * 6364136223846793005ULL + inc;
        u32 xorshifted = (u32)(((old >> 18u) ^ old) >> 27u);
        u32 rot = (u32)(old >> 59u);
        return (xorshifted >> rot) | (xorshifted << ((~rot + 1u) & 31));
    }
    // Uniform in [0, 1): 24 mantissa bits so 1.0 is never returned.
    HG_HD HG_INLINE float next_float() { return (float)(next_u32() >> 8) * 0x1p-24f; }
};

HG_HD HG_INLINE Pcg32 make_sample_rng(u64 seed, u64 pixel, u64 sample) {
    Pcg32 r;
    r.seed(mix64(seed * 0x9E3779B97F4A7C15ULL + sample), mix64(pixel ^ (seed << 32)));
    return r;
}

}  // namespace hg
