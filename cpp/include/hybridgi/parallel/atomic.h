// Atomics for device-portable kernels (the same call on the CPU and in CUDA):
// the bottom-up refit's counters and coherent loads, and the splat film of
// BDPT's light paths reaching the camera. The order of the splat adds depends
// on the schedule, so sums written that way are reproducible only up to the
// rounding of double additions (bit-exact with one CPU thread).
#pragma once
#include "../core/device.h"
#if !defined(__CUDA_ARCH__)
#include <atomic>
#endif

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

// Relaxed double add (film splats).
HG_HD HG_INLINE void atomic_add(double* p, double v) {
#if defined(__CUDA_ARCH__)
    atomicAdd(p, v);  // native on sm_60+
#else
    std::atomic_ref<double>(*p).fetch_add(v, std::memory_order_relaxed);
#endif
}

}  // namespace hg
