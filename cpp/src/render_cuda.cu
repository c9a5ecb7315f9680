// CUDA instantiation of the shared render kernels, plus the device copies of
// the scene. Plain cudaMalloc buffers (no managed memory); every call checked.
#include <cstring>
#include <vector>
#include "hybridgi/parallel/parallel_cuda.cuh"
#define HG_BACKEND cuda
#define HG_PIPELINE_WAVE (1u << 20)  // paths in flight per wave: fills an H100 (132 SMs x 2048 threads)
#include "render_kernels.inl"
#include "render_api.h"

namespace hg {

namespace {
struct DeviceBuffer {
    void* ptr = nullptr;
    size_t bytes = 0;
    ~DeviceBuffer() { if (ptr) cudaFree(ptr); }
    bool upload(const void* src, size_t n, char* err, int len) {
        if (n > bytes) {
            if (ptr) cudaFree(ptr);
            ptr = nullptr; bytes = 0;
            if (!cuda::check(cudaMalloc(&ptr, n ? n : 1), "cudaMalloc (out of device memory?)", err, len)) return false;
            bytes = n;
        }
        return n == 0 || cuda::check(cudaMemcpy(ptr, src, n, cudaMemcpyHostToDevice), "cudaMemcpy to device", err, len);
    }
};
}  // namespace

struct CudaContext {
    DeviceBuffer pos, nrm, uv, idx, mat_id, light_id, mats, comps, texs, texels, lights, light_tris, light_cdf, nodes, tris, sel_cdf;
    DeviceBuffer film_sum, film_sumsq, film_rays, film_aov, film_prim;
    DeviceBuffer arena;  // BDPT pipeline buffers (grown on demand, reused across passes)
    SceneView view{};
};

bool cuda_available() { return true; }

int cuda_device_count(char* err, int len) {
    int n = 0;
    if (!cuda::check(cudaGetDeviceCount(&n), "cudaGetDeviceCount", err, len)) return 0;
    return n;
}

CudaContext* cuda_create() { return new CudaContext(); }
void cuda_destroy(CudaContext* c) { delete c; }

bool cuda_upload_scene(CudaContext* c, const SceneView& h, const SceneSizes& z, char* err, int len) {
    SceneView& d = c->view;
    d = h;
    bool ok = c->pos.upload(h.positions, z.vertices * sizeof(Vec3f), err, len)
        && (!z.has_normals || c->nrm.upload(h.normals, z.vertices * sizeof(Vec3f), err, len))
        && (!z.has_uvs || c->uv.upload(h.uvs, z.vertices * sizeof(Vec2f), err, len))
        && c->idx.upload(h.indices, z.tris * 3 * sizeof(u32), err, len)
        && c->mat_id.upload(h.tri_material, z.tris * sizeof(u32), err, len)
        && c->light_id.upload(h.tri_light, z.tris * sizeof(i32), err, len)
        && c->mats.upload(h.materials, z.materials * sizeof(MaterialRecord), err, len)
        && c->comps.upload(h.components, z.components * sizeof(ComponentRecord), err, len)
        && c->texs.upload(h.textures.records, z.textures * sizeof(TextureRecord), err, len)
        && c->texels.upload(h.textures.texels, z.texels * sizeof(float), err, len)
        && c->lights.upload(h.lights, z.lights * sizeof(LightRecord), err, len)
        && c->light_tris.upload(h.light_tris, z.light_tris * sizeof(u32), err, len)
        && c->light_cdf.upload(h.light_tri_cdf, z.light_cdf * sizeof(float), err, len)
        && c->sel_cdf.upload(h.light_select.cdf, (z.lights + 1) * sizeof(float), err, len)
        && c->nodes.upload(h.bvh.nodes, z.bvh_nodes * sizeof(BvhWideNode), err, len)
        && c->tris.upload(h.bvh.blocks, z.bvh_blocks * sizeof(TriBlock), err, len);
    if (!ok) return false;
    d.positions = (const Vec3f*)c->pos.ptr;
    d.normals = z.has_normals ? (const Vec3f*)c->nrm.ptr : nullptr;
    d.uvs = z.has_uvs ? (const Vec2f*)c->uv.ptr : nullptr;
    d.indices = (const u32*)c->idx.ptr;
    d.tri_material = (const u32*)c->mat_id.ptr;
    d.tri_light = (const i32*)c->light_id.ptr;
    d.materials = (const MaterialRecord*)c->mats.ptr;
    d.components = (const ComponentRecord*)c->comps.ptr;
    d.textures.records = (const TextureRecord*)c->texs.ptr;
    d.textures.texels = (const float*)c->texels.ptr;
    d.lights = (const LightRecord*)c->lights.ptr;
    d.light_tris = (const u32*)c->light_tris.ptr;
    d.light_tri_cdf = (const float*)c->light_cdf.ptr;
    d.light_select.cdf = (const float*)c->sel_cdf.ptr;
    d.bvh.nodes = (const BvhWideNode*)c->nodes.ptr;
    d.bvh.blocks = (const TriBlock*)c->tris.ptr;
    return true;
}

bool cuda_render_pass(CudaContext* c, const CameraRecord& cam, FilmView hf, u64 seed, u32 sample_offset, u32 spp,
                      const IntegratorParams& ip, char* err, int len) {
    const size_t np = (size_t)hf.width * hf.height;
    std::vector<double> zeros(kAovChannels * np, 0.0);
    std::vector<u32> zr(np, 0);
    if (!c->film_sum.upload(zeros.data(), 3 * np * sizeof(double), err, len) ||
        !c->film_sumsq.upload(zeros.data(), 3 * np * sizeof(double), err, len) ||
        !c->film_rays.upload(zr.data(), np * sizeof(u32), err, len) ||
        (hf.aov && !c->film_aov.upload(zeros.data(), kAovChannels * np * sizeof(double), err, len)) ||
        (hf.prim_id && !c->film_prim.upload(zr.data(), np * sizeof(i32), err, len)))
        return false;
    FilmView df{(double*)c->film_sum.ptr, (double*)c->film_sumsq.ptr, (u32*)c->film_rays.ptr, hf.width, hf.height,
                hf.aov ? (double*)c->film_aov.ptr : nullptr, hf.prim_id ? (i32*)c->film_prim.ptr : nullptr};
    cuda::PassParams pp{seed, sample_offset, spp, ip};
    cuda::PipelineBuffers b{};
    if (ip.type == kIntegratorBdpt) {
        const BdptLimits lim = bdpt_limits(ip);
        const u32 wave = cuda::pipeline_wave();
        const u32 paths = (u32)cuda::paths_in_flight(wave, cuda::kWaveChunk);
        const cuda::PipelineLayout l = cuda::pipeline_layout(wave, paths, lim.smax, lim.tmax, np);
        if (l.bytes > c->arena.bytes) {
            if (c->arena.ptr) cudaFree(c->arena.ptr);
            c->arena.ptr = nullptr; c->arena.bytes = 0;
            if (!cuda::check(cudaMalloc(&c->arena.ptr, l.bytes), "cudaMalloc of the pipeline buffers (out of device memory?)", err, len))
                return false;
            c->arena.bytes = l.bytes;
        }
        b = cuda::pipeline_buffers((unsigned char*)c->arena.ptr, l, wave, paths, lim.smax, lim.tmax, np);
    }
    if (!cuda::check(cuda::render_pass(c->view, cam, df, pp, &b), "render kernel", err, len)) return false;
    std::vector<double> s(3 * np), s2(3 * np);
    if (!cuda::check(cudaMemcpy(s.data(), df.sum, 3 * np * sizeof(double), cudaMemcpyDeviceToHost), "cudaMemcpy to host", err, len) ||
        !cuda::check(cudaMemcpy(s2.data(), df.sumsq, 3 * np * sizeof(double), cudaMemcpyDeviceToHost), "cudaMemcpy to host", err, len) ||
        !cuda::check(cudaMemcpy(hf.rays, df.rays, np * sizeof(u32), cudaMemcpyDeviceToHost), "cudaMemcpy to host", err, len))
        return false;
    for (size_t i = 0; i < 3 * np; ++i) { hf.sum[i] += s[i]; hf.sumsq[i] += s2[i]; }
    if (hf.aov) {
        std::vector<double> a(kAovChannels * np);
        if (!cuda::check(cudaMemcpy(a.data(), df.aov, a.size() * sizeof(double), cudaMemcpyDeviceToHost), "cudaMemcpy to host", err, len))
            return false;
        for (size_t i = 0; i < a.size(); ++i) hf.aov[i] += a[i];
    }
    if (hf.prim_id &&
        !cuda::check(cudaMemcpy(hf.prim_id, df.prim_id, np * sizeof(i32), cudaMemcpyDeviceToHost), "cudaMemcpy to host", err, len))
        return false;
    return true;
}

}  // namespace hg
