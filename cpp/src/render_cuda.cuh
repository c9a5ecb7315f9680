// The CUDA backend's common part: the shared render kernels with HG_BACKEND = cuda (what every
// CUDA unit that includes them must agree on, the wave size included, is defined here once), the
// checked CUDA calls, and the device copies of a scene (CudaContext). Included by render_cuda.cu
// (context, uploads, the render entry point and the dispatch), render_cuda_bvh.cu (the BVH on the
// GPU, the parallel primitives) and render_cuda_pass.cu (one integrator's pass per unit).
#pragma once
#include <cstring>
#include <string>
#include <vector>
#include "hybridgi/parallel/parallel_cuda.cuh"
#define HG_BACKEND cuda
#define HG_PIPELINE_WAVE (1u << 20)  // paths in flight per wave: fills an H100 (132 SMs x 2048 threads)
#include "render_kernels.inl"
#include "render_api.h"
#include "hybridgi/bvh/ploc_builder.h"
#include "hybridgi/bvh/cwbvh.h"

namespace hg {

inline std::string mib(u64 bytes) {
    char b[32];
    snprintf(b, sizeof b, "%.1f MiB", bytes / 1048576.0);
    return b;
}

// Every CUDA call is checked; a failure names the call and the array.
inline bool check_call(cudaError_t e, const std::string& what, char* err, int len) {
    if (e == cudaSuccess) return true;
    std::string msg = what + ": " + cudaGetErrorString(e);
    if (e == cudaErrorMemoryAllocation) {
        size_t free_b = 0, total_b = 0;
        cudaGetLastError();  // clear the sticky allocation error before asking
        if (cudaMemGetInfo(&free_b, &total_b) == cudaSuccess)
            msg += " (the GPU has " + mib(free_b) + " free of " + mib(total_b) + ")";
    }
    snprintf(err, len, "%s", msg.c_str());
    return false;
}

// One plain device allocation (cudaMalloc; no managed memory), grown when needed.
struct DeviceBuffer {
    void* ptr = nullptr;
    size_t bytes = 0;
    ~DeviceBuffer() { if (ptr) cudaFree(ptr); }
    bool ensure(const char* name, size_t n, char* err, int len) {
        if (ptr && n <= bytes) return true;
        if (ptr) cudaFree(ptr);
        ptr = nullptr; bytes = 0;
        if (!check_call(cudaMalloc(&ptr, n ? n : 1), std::string("cudaMalloc(") + name + ", " + mib(n) + ")", err, len))
            return false;
        bytes = n;
        return true;
    }
    // The whole array, or only the changed byte ranges (the array kept its size).
    bool sync(const char* name, const void* src, u64 n, bool full, const std::vector<ByteRange>& copies, u64* uploaded,
              char* err, int len) {
        if (full) {
            if (!ensure(name, n, err, len)) return false;
            if (n && !check_call(cudaMemcpy(ptr, src, n, cudaMemcpyHostToDevice),
                                 std::string("cudaMemcpy(") + name + ", " + mib(n) + " to the device)", err, len))
                return false;
            *uploaded += n;
            return true;
        }
        for (const ByteRange& c : copies) {
            if (!check_call(cudaMemcpy(static_cast<char*>(ptr) + c.offset, static_cast<const char*>(src) + c.offset, c.bytes,
                                       cudaMemcpyHostToDevice),
                            std::string("cudaMemcpy(") + name + " bytes " + std::to_string(c.offset) + "+" +
                                std::to_string(c.bytes) + " to the device)",
                            err, len))
                return false;
            *uploaded += c.bytes;
        }
        return true;
    }
};

// The device copies of a scene, the device BVH and the render buffers of one Renderer.
struct CudaContext {
    DeviceBuffer arr[kSceneArrayCount];
    DeviceBuffer film_sum, film_sumsq, film_rays, film_invalid, film_aov, film_prim;
    DeviceBuffer arena;  // BDPT pipeline buffers (grown on demand, reused across passes)
    SceneView view{};
    PlocWorkspace<cuda::Backend> ploc;  // the GPU builder's scratch, reused by every rebuild (cuda_build_bvh)
    DeviceBvh<cuda::Backend> bvh;       // the BVH built and refit on the GPU (cuda_bvh_*), read by the kernels
    bool bvh_on_device = false;         // the kernels read bvh's wide tree, not the uploaded arrays
    CwbvhBuffers<cuda::Backend> cw;     // compressed wide BVH (bvh/cwbvh.h), built on the device
    bool cw_valid = false;              // cw matches the device's wide tree
    std::string cw_note;                // why a requested compressed tree is not used
};

// Converts the device's wide tree to the compressed one when needed (render_cuda.cu).
bool cuda_attach_cwbvh(CudaContext* c, bool wanted, bool wide_changed, u64 num_blocks, char* err, int len);

}  // namespace hg
