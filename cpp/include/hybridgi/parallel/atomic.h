// Atomic adds for the few places where work items write to shared memory (the
// splat film of BDPT's light paths reaching the camera). The order of the adds
// depends on the schedule, so sums written this way are reproducible only up
// to the rounding of double additions (bit-exact with one CPU thread).
#pragma once
#include "../core/device.h"
#if !defined(__CUDA_ARCH__)
#include <atomic>
#endif

namespace hg {

HG_HD HG_INLINE void atomic_add(double* p, double v) {
#if defined(__CUDA_ARCH__)
    atomicAdd(p, v);  // native on sm_60+
#else
    std::atomic_ref<double>(*p).fetch_add(v, std::memory_order_relaxed);
#endif
}

}  // namespace hg
