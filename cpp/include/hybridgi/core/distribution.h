// Discrete distribution over a view of a normalised CDF (built on the host by
// build_cdf). Used for the paper's light choice p_L(k) (eq. 7) and for picking a
// triangle by area on a mesh light, p(y|k).
#pragma once
#include "math.h"

namespace hg {

struct DiscreteView {
    const float* cdf;  // n+1 entries, cdf[0] = 0, cdf[n] = 1
    u32 n;

    HG_HD HG_INLINE float pmf(u32 i) const { return cdf[i + 1] - cdf[i]; }

    // Returns the index and rescales u to a fresh uniform in [0,1) for reuse.
    HG_HD HG_INLINE u32 sample(float u, float* pmf_out, float* u_remapped) const {
        u32 lo = 0, hi = n;  // find i with cdf[i] <= u < cdf[i+1]
        while (hi - lo > 1) {
            u32 mid = (lo + hi) >> 1;
            if (cdf[mid] <= u) lo = mid; else hi = mid;
        }
        // Skip zero-probability entries that equal-valued cdf steps may land on.
        while (lo + 1 < n && cdf[lo + 1] <= u) ++lo;
        float p = cdf[lo + 1] - cdf[lo];
        *pmf_out = p;
        if (u_remapped) *u_remapped = p > 0.f ? minf((u - cdf[lo]) / p, 0x1.fffffep-1f) : 0.f;
        return lo;
    }
};

}  // namespace hg
