// CUDA backend of the parallel primitives: the same fn(i) bodies as the CPU
// backend, launched as a grid-stride kernel. Lambdas are HG_LAMBDA
// (--extended-lambda) so the one body compiles for both.
#pragma once
#include <cstdint>
#include <cstdio>
#include <cuda_runtime.h>

namespace hg::cuda {

// Every CUDA call is checked; failures are reported with the call site.
inline bool check(cudaError_t e, const char* what, char* err, int err_len) {
    if (e == cudaSuccess) return true;
    if (err) snprintf(err, err_len, "%s: %s", what, cudaGetErrorString(e));
    return false;
}

using status_t = cudaError_t;

template <class F>
__global__ void parallel_for_kernel(uint64_t n, F fn) {
    for (uint64_t i = blockIdx.x * (uint64_t)blockDim.x + threadIdx.x; i < n; i += (uint64_t)gridDim.x * blockDim.x)
        fn(i);
}

// `grain` is the CPU backend's scheduling hint; the GPU uses fixed blocks.
template <class F>
cudaError_t parallel_for(uint64_t n, F fn, int64_t grain = 1) {
    (void)grain;
    const int block = 128;
    if (n == 0) return cudaSuccess;
    uint64_t blocks = (n + block - 1) / block;
    if (blocks > 65535u * 16u) blocks = 65535u * 16u;
    parallel_for_kernel<<<(unsigned)blocks, block>>>(n, fn);
    cudaError_t e = cudaGetLastError();
    if (e != cudaSuccess) return e;
    return cudaDeviceSynchronize();
}

}  // namespace hg::cuda
