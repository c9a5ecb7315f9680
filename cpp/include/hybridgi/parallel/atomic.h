// Atomics for device-portable kernels (the same call on the CPU and in CUDA).
#pragma once
#include "../core/device.h"

namespace hg {

// fetch-add with acquire-release ordering: writes made before it by one
// thread are visible to the thread whose later fetch-add observes its
// increment (the bottom-up refit's "second child continues" rule).
HG_HD HG_INLINE u32 atomic_add_acq_rel(u32* p, u32 v) {
#if defined(__CUDA_ARCH__)
    __threadfence();
    u32 r = atomicAdd(p, v);
    __threadfence();
    return r;
#else
    return __atomic_fetch_add(p, v, __ATOMIC_ACQ_REL);
#endif
}

// A load that bypasses the (non-coherent) L1 cache on the GPU, for data
// another thread wrote during the same kernel.
HG_HD HG_INLINE float load_coherent(const float* p) {
#if defined(__CUDA_ARCH__)
    return __ldcg(p);
#else
    return *p;
#endif
}

HG_HD HG_INLINE u32 load_coherent(const u32* p) {
#if defined(__CUDA_ARCH__)
    return __ldcg(p);
#else
    return *p;
#endif
}

}  // namespace hg
