// The one host/device macro (single-source rule, DEVELOPERS.md): everything a
// kernel can reach is HG_HD and uses no virtuals, exceptions, std containers or
// heap allocation. The same headers compile as plain C++ and as CUDA.
#pragma once

#if defined(__CUDACC__)
#define HG_HD __host__ __device__
#define HG_INLINE __forceinline__
#define HG_DEVICE_CODE 1
#else
#define HG_HD
#define HG_INLINE inline __attribute__((always_inline))
#define HG_DEVICE_CODE 0
#endif

// HG_OUTLINE: a function kept out of line in device code, where every force-inlined call site is one
// more copy of its body in the kernel. The ray queries (integrators/common.h: the traversal with every
// shape's intersection) are; at ~10 call sites per integrator they doubled the kernels' code and
// nvcc's time (raycast's pass: cicc 264 s + ptxas 252 s inlined, 83 + 151 s out of line). The CPU
// inlines them: out of line there, path tracing took 3-5% longer (Cornell box, Sibenik; 800x600, three
// alternating runs), for g++ passes of 30-45 s.
#if defined(__CUDA_ARCH__)
#define HG_OUTLINE inline __noinline__
#else
#define HG_OUTLINE HG_INLINE
#endif

#include <cstdint>

namespace hg {
using u32 = uint32_t;
using i32 = int32_t;
using u64 = uint64_t;
using i64 = int64_t;
}  // namespace hg
