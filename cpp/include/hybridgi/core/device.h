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

#include <cstdint>

namespace hg {
using u32 = uint32_t;
using i32 = int32_t;
using u64 = uint64_t;
using i64 = int64_t;
}  // namespace hg
