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

// x as rounded, never fused into an FMA with the operation that uses it. The CPU passes' library
// lets the compiler contract a * b + c into FMAs (-ffp-contract=fast, CMakeLists.txt: renders
// 3-11% faster); where one rounding per operation is part of an algorithm (the watertight test's edge
// functions, bvh/watertight.h; the collapse's areas that host and device compute alike) a product
// passes through an empty asm, which the compiler cannot fuse across. CUDA code uses the _rn
// intrinsics there instead. T: float or a vector of floats; one that fits no register of the
// target (a 32-byte vector without AVX) goes through memory.
template <class T>
HG_HD HG_INLINE T rounded(T x) {
#if !defined(__CUDA_ARCH__) && defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#if defined(__AVX512F__)
    constexpr bool in_register = sizeof(T) <= 64;
#elif defined(__AVX__)
    constexpr bool in_register = sizeof(T) <= 32;
#else
    constexpr bool in_register = sizeof(T) <= 16;
#endif
    if constexpr (in_register) {
#if defined(__AVX512F__)
        __asm__("" : "+v"(x));
#else
        __asm__("" : "+x"(x));
#endif
    } else {
        __asm__("" : "+m"(x));
    }
#elif !defined(__CUDA_ARCH__) && defined(__GNUC__) && defined(__aarch64__)
    if constexpr (sizeof(T) <= 16) __asm__("" : "+w"(x));
    else __asm__("" : "+m"(x));
#endif
    return x;
}
}  // namespace hg
