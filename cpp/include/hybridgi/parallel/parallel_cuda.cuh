// CUDA backend of the parallel primitives: the same fn(i) bodies as the CPU
// backend, launched as a grid-stride kernel. Lambdas are HG_LAMBDA
// (--extended-lambda) so the one body compiles for both.
#pragma once
#include <cstdint>
#include <cstdio>
#include <cuda_runtime.h>
#include <cub/device/device_scan.cuh>

namespace hg::cuda {

// Every CUDA call is checked; failures are reported with the call site.
inline bool check(cudaError_t e, const char* what, char* err, int err_len) {
    if (e == cudaSuccess) return true;
    if (err) snprintf(err, err_len, "%s: %s", what, cudaGetErrorString(e));
    return false;
}

using status_t = cudaError_t;
constexpr status_t kStatusOk = cudaSuccess;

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

// Exclusive prefix sum for queue compaction (Laine, Karras & Aila 2013):
// out[i] = sum of in[j < i]; *total (host) = sum of all. CUB's device scan (it
// ships with the CUDA toolkit) with scratch memory the host allocated before the
// pass: exclusive_scan_scratch_bytes(n) bytes.
struct ScanScratch { void* ptr = nullptr; size_t bytes = 0; };
inline size_t exclusive_scan_scratch_bytes(uint64_t n) {
    size_t bytes = 0;
    cub::DeviceScan::ExclusiveSum(nullptr, bytes, (const uint32_t*)nullptr, (uint32_t*)nullptr, (int64_t)n);
    return bytes;
}
inline cudaError_t exclusive_scan(const uint32_t* in, uint32_t* out, uint64_t n, uint32_t* total, const ScanScratch& sc) {
    *total = 0;
    if (n == 0) return cudaSuccess;
    size_t bytes = sc.bytes;
    cudaError_t e = cub::DeviceScan::ExclusiveSum(sc.ptr, bytes, in, out, (int64_t)n);
    if (e != cudaSuccess) return e;
    uint32_t last[2];
    if ((e = cudaMemcpy(&last[0], in + n - 1, 4, cudaMemcpyDeviceToHost)) != cudaSuccess) return e;
    if ((e = cudaMemcpy(&last[1], out + n - 1, 4, cudaMemcpyDeviceToHost)) != cudaSuccess) return e;
    *total = last[0] + last[1];
    return cudaSuccess;
}

// Executing a wavefront (the BDPT pipeline's stages and queues): one chunk,
// the whole wave; each stage is a kernel launch over its queue, scans are CUB's.
struct WaveExec {
    ScanScratch scratch;
    template <class F> cudaError_t for_each(uint64_t n, F fn) const { return parallel_for(n, fn, 64); }
    cudaError_t scan(const uint32_t* in, uint32_t* out, uint64_t n, uint32_t* total) const {
        return exclusive_scan(in, out, n, total, scratch);
    }
};
template <class F>
cudaError_t for_each_chunk(uint64_t n, uint64_t, const ScanScratch& sc, F&& fn) {
    return fn(WaveExec{sc}, 0, n, 0);
}
// Paths in flight at once: the whole wave.
inline uint64_t paths_in_flight(uint64_t wave, uint64_t) { return wave; }

}  // namespace hg::cuda
