// Exact per-pixel sums: a 128-bit two's-complement fixed-point number (64 integer bits, 64 fraction bits).
// Why not double: a double sum rounds at every add, so (a + b) + c differs from a + (b + c) in the last bits,
// and a render split into passes, tiles or cluster batches would not reproduce the single-pass image. Integer
// adds are associative, so any split of the samples merges to the same bits (issue #18, docs/cluster.md).
// A sample is a float times a filter weight; its bits below 2^-64 (5.4e-20) are cut (magnitude truncated),
// magnitudes are clamped to 2^62, and a sum saturates at +-2^63 instead of wrapping.
#pragma once
#include "../core/math.h"

namespace hg {

struct ExactSum {
    u64 lo;  // fraction, in units of 2^-64
    i64 hi;  // integer part (signed): the value is hi + lo * 2^-64
};

constexpr double kExactSumClamp = 4611686018427387904.0;  // 2^62

HG_HD inline ExactSum exact_from_double(double v) {
    const bool neg = v < 0.0;
    double a = neg ? -v : v;
    if (!(a < kExactSumClamp)) a = a == a ? kExactSumClamp : 0.0;  // clamp; NaN (callers drop it) -> 0
    const double f = floor(a);
    // a - floor(a) is exact for a >= 0; times 2^64 is an exact scaling below 2^64, the cast cuts below 2^-64.
    ExactSum s{(u64)((a - f) * 18446744073709551616.0), (i64)f};
    if (neg) {  // two's-complement negation of the 128-bit value
        s.lo = ~s.lo + 1u;
        s.hi = (i64)(~(u64)s.hi + (s.lo == 0u ? 1u : 0u));
    }
    return s;
}

// a += b, saturating at the ends of the range (overflow needs sums beyond 9.2e18).
HG_HD inline void exact_add(ExactSum& a, const ExactSum& b) {
    const u64 lo = a.lo + b.lo;
    const u64 carry = lo < a.lo ? 1u : 0u;
    const u64 hi = (u64)a.hi + (u64)b.hi + carry;
    const bool sa = a.hi < 0, sb = b.hi < 0, sr = (i64)hi < 0;
    if (sa == sb && sr != sa) {
        a = sa ? ExactSum{0u, (i64)(u64(1) << 63)} : ExactSum{~u64(0), (i64)~(u64(1) << 63)};
        return;
    }
    a.lo = lo; a.hi = (i64)hi;
}

// The value rounded to double: NumPy's int64/uint64 -> float64 conversions round the same way, so
// hybridgi.film.FilmSums.image() (cluster merges, checkpoints) reproduces the core's image() bit for bit.
HG_HD inline double exact_to_double(const ExactSum& s) {
    return (double)s.hi + (double)s.lo * 5.421010862427522e-20;  // 2^-64
}

}  // namespace hg
