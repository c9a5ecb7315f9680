// Host-side launchers (CUDA translation units only). CUDA backend of the
// parallel primitives: the same fn(i) bodies as the CPU backend, launched as a
// grid-stride kernel. Lambdas are HG_HD (--extended-lambda) so the one body
// compiles for both. Scan and radix sort use CUB (shipped with the CUDA
// toolkit); every CUDA call is checked by the caller through status_t.
#pragma once
#include <cstdint>
#include <cstdio>
#include <vector>
#include <cuda_runtime.h>
#include <cub/device/device_radix_sort.cuh>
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
constexpr status_t kStatusBadArgument = cudaErrorInvalidValue;  // a driver refused its arguments before launching

template <class F>
__global__ void parallel_for_kernel(uint64_t n, F fn) {
    for (uint64_t i = blockIdx.x * (uint64_t)blockDim.x + threadIdx.x; i < n; i += (uint64_t)gridDim.x * blockDim.x)
        fn(i);
}

// Backend::parallel_reduce's kernel: thread c maps chunk c of `chunks` equal
// ranges, then the block combines its kReduceBlock results pairwise in shared
// memory (a fixed order, so the result is the same every run).
constexpr unsigned kReduceBlock = 256;
template <class T, class Map, class Combine>
__global__ void reduce_kernel(uint64_t n, uint64_t chunks, Map map_chunk, Combine combine, T* parts) {
    __shared__ alignas(16) unsigned char raw[kReduceBlock * sizeof(T)];
    T* sm = reinterpret_cast<T*>(raw);
    const unsigned k = threadIdx.x;
    const uint64_t c = blockIdx.x * (uint64_t)kReduceBlock + k;
    sm[k] = map_chunk(n * c / chunks, n * (c + 1) / chunks);
    __syncthreads();
    for (unsigned s = kReduceBlock / 2; s > 0; s >>= 1) {
        if (k < s) sm[k] = combine(sm[k], sm[k + s]);
        __syncthreads();
    }
    if (k == 0) parts[blockIdx.x] = sm[0];
}

// Launch only: errors of the launch itself are returned at once, errors while
// the kernel runs surface at the next synchronising call.
template <class F>
cudaError_t launch_for(uint64_t n, F fn) {
    const int block = 128;
    if (n == 0) return cudaSuccess;
    uint64_t blocks = (n + block - 1) / block;
    if (blocks > 65535u * 16u) blocks = 65535u * 16u;
    parallel_for_kernel<<<(unsigned)blocks, block>>>(n, fn);
    return cudaGetLastError();
}

// `grain` is the CPU backend's scheduling hint; the GPU uses fixed blocks.
template <class F>
cudaError_t parallel_for(uint64_t n, F fn, int64_t grain = 1) {
    (void)grain;
    cudaError_t e = launch_for(n, fn);
    if (e != cudaSuccess) return e;
    return cudaDeviceSynchronize();
}

// One growable device scratch buffer for CUB's temporary storage and reduce
// partials (host-side state; kernels only see the pointer). One per host
// thread: Sessions in two Python threads (the bindings release the GIL) must
// not free or share each other's buffer.
inline cudaError_t scratch(size_t bytes, void** out) {
    static thread_local void* ptr = nullptr;
    static thread_local size_t size = 0;
    if (bytes > size) {
        if (ptr) cudaFree(ptr);
        ptr = nullptr; size = 0;
        cudaError_t e = cudaMalloc(&ptr, bytes);
        if (e != cudaSuccess) return e;
        size = bytes;
    }
    *out = ptr;
    return cudaSuccess;
}

#define HG_CUDA_TRY(x) do { cudaError_t e_ = (x); if (e_ != cudaSuccess) return e_; } while (0)

// The backend interface of parallel_cpu.h's cpu::Backend, on the device.
struct Backend {
    using status_t = cudaError_t;
    static constexpr const char* name = "cuda";
    static constexpr bool host_memory = false;  // device memory: inputs are uploaded
    static bool ok(status_t s) { return s == cudaSuccess; }
    static status_t success() { return cudaSuccess; }
    static const char* error_string(status_t s) { return cudaGetErrorString(s); }
    template <class F> static status_t parallel_for(uint64_t n, F fn) { return launch_for(n, fn); }
    // Per-thread chunks of about 16 items (up to 65536 threads), combined in
    // each 256-thread block by a fixed shared-memory tree, then the block
    // results in order on the host: deterministic, one synchronisation. (The
    // first version ran 4096 threads, about one warp per SM on an H100, each
    // walking 244 items of a 1M-element input.)
    template <class T, class Map, class Combine>
    static status_t parallel_reduce(uint64_t n, T identity, Map map_chunk, Combine combine, T* out) {
        *out = identity;
        if (n == 0) return cudaSuccess;
        constexpr uint64_t kBlock = kReduceBlock;
        uint64_t chunks = (n + 15) / 16;
        chunks = chunks > 65536 ? 65536 : chunks;
        const uint64_t blocks = (chunks + kBlock - 1) / kBlock;
        chunks = blocks * kBlock;  // empty ranges give the identity (every map starts from it)
        T* parts = nullptr;
        HG_CUDA_TRY(scratch(blocks * sizeof(T), reinterpret_cast<void**>(&parts)));
        reduce_kernel<T><<<(unsigned)blocks, (unsigned)kBlock>>>(n, chunks, map_chunk, combine, parts);
        HG_CUDA_TRY(cudaGetLastError());
        std::vector<T> host(blocks);
        HG_CUDA_TRY(cudaMemcpy(host.data(), parts, blocks * sizeof(T), cudaMemcpyDeviceToHost));
        T acc = identity;
        for (uint64_t c = 0; c < blocks; ++c) acc = combine(acc, host[c]);
        *out = acc;
        return cudaSuccess;
    }
    // In place, u32 or u64. One synchronisation: the last input is kept on
    // the device before CUB overwrites it, a one-thread kernel adds it to the
    // last output, and only that total comes to the host (PLOC reads one per
    // clustering iteration, the layout and the collapse one per level).
    template <class T>
    static status_t exclusive_scan(T* data, uint64_t n, T* total) {
        *total = 0;
        if (n == 0) return cudaSuccess;
        size_t bytes = 0;
        HG_CUDA_TRY(cub::DeviceScan::ExclusiveSum(nullptr, bytes, data, data, (int64_t)n));
        const size_t off = (bytes + 15) & ~size_t(15);
        void* tmp = nullptr;
        HG_CUDA_TRY(scratch(off + sizeof(T), &tmp));
        T* last = reinterpret_cast<T*>(static_cast<char*>(tmp) + off);
        HG_CUDA_TRY(cudaMemcpyAsync(last, data + n - 1, sizeof(T), cudaMemcpyDeviceToDevice));
        HG_CUDA_TRY(cub::DeviceScan::ExclusiveSum(tmp, bytes, data, data, (int64_t)n));  // in place (CUB allows it)
        HG_CUDA_TRY(launch_for(1, [=] __host__ __device__(uint64_t) { *last += data[n - 1]; }));
        return cudaMemcpy(total, last, sizeof(T), cudaMemcpyDeviceToHost);
    }
    // Stable LSD radix sort of the low `bits` key bits (CUB onesweep); result in keys/values.
    template <class K>
    static status_t radix_sort_pairs(K* keys, uint32_t* values, K* keys_tmp, uint32_t* values_tmp, uint64_t n, int bits) {
        if (n < 2) return cudaSuccess;
        cub::DoubleBuffer<K> k(keys, keys_tmp);
        cub::DoubleBuffer<uint32_t> v(values, values_tmp);
        size_t bytes = 0;
        HG_CUDA_TRY(cub::DeviceRadixSort::SortPairs(nullptr, bytes, k, v, (int64_t)n, 0, bits));
        void* tmp = nullptr;
        HG_CUDA_TRY(scratch(bytes, &tmp));
        HG_CUDA_TRY(cub::DeviceRadixSort::SortPairs(tmp, bytes, k, v, (int64_t)n, 0, bits));
        if (k.Current() != keys) {
            HG_CUDA_TRY(cudaMemcpy(keys, k.Current(), n * sizeof(K), cudaMemcpyDeviceToDevice));
            HG_CUDA_TRY(cudaMemcpy(values, v.Current(), n * sizeof(uint32_t), cudaMemcpyDeviceToDevice));
        }
        return cudaSuccess;
    }
    template <class T> static status_t alloc(T** p, uint64_t n) {
        *p = nullptr;
        return cudaMalloc(reinterpret_cast<void**>(p), n ? n * sizeof(T) : 1);
    }
    static void release(void* p) { if (p) cudaFree(p); }
    static status_t to_device(void* dst, const void* src, uint64_t bytes) {
        return bytes ? cudaMemcpy(dst, src, bytes, cudaMemcpyHostToDevice) : cudaSuccess;
    }
    static status_t to_host(void* dst, const void* src, uint64_t bytes) {
        return bytes ? cudaMemcpy(dst, src, bytes, cudaMemcpyDeviceToHost) : cudaSuccess;
    }
    static status_t synchronize() { return cudaDeviceSynchronize(); }
};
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
