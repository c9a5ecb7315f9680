// CUDA entry points of the shared render kernels: the device copies of the scene
// (plain cudaMalloc buffers, no managed memory; every call checked), the compressed
// BVH's conversion, and the render pass with its dispatch over the integrator
// registry. Each integrator's pass is compiled in its own unit (render_cuda_pass.cu)
// and the BVH on the GPU in render_cuda_bvh.cu, so the backend compiles in parallel.
#define HG_PASSES_ELSEWHERE
#include "render_cuda.cuh"

namespace hg {

// ---- compressed wide BVH (bvh/cwbvh.h): converted on the device from the wide
// tree in device memory whenever that tree changed, and attached to the device
// view. Kept apart from the upload: a device-side collapse calls it the same way
// once its wide tree is in c->view.bvh.nodes / .blocks (num_blocks of them).
bool cuda_attach_cwbvh(CudaContext* c, bool wanted, bool wide_changed, u64 num_blocks, char* err, int len) {
    BvhView& b = c->view.bvh;
    b.cw_nodes = nullptr; b.cw_blocks = nullptr;  // never a host pointer from the host view
    if (wide_changed) c->cw_valid = false;
    if (!wanted) { c->cw_note.clear(); return true; }
    if (!c->cw_valid) {
        u32 bad = 0;
        if (!check_call(build_cwbvh<cuda::Backend>(c->cw, b.nodes, b.num_nodes, b.blocks, (u32)num_blocks, &bad),
                        "compressed wide BVH conversion (kernels)", err, len))
            return false;
        c->cw_note = bad == 0 ? "" : bad & kCwErrLeafTooLarge ? "a leaf has more than 60 triangles or shapes"
                                   : bad & kCwErrGrid       ? "a node's box is not finite or too large for the 8-bit grid"
                                                             : "the wide tree is malformed";
        c->cw_valid = true;
    }
    if (c->cw_note.empty() && c->cw.num_nodes > 0) { b.cw_nodes = c->cw.nodes.get(); b.cw_blocks = c->cw.blocks.get(); }
    return true;
}

const char* cuda_traversal(const CudaContext* c, const char** note) {
    *note = c ? c->cw_note.c_str() : "";
    return c && c->view.bvh.cw_nodes ? "cwbvh" : "wide";
}

bool cuda_available() { return true; }

int cuda_device_count(char* err, int len) {
    int n = 0;
    if (!cuda::check(cudaGetDeviceCount(&n), "cudaGetDeviceCount", err, len)) return 0;
    return n;
}

CudaContext* cuda_create() { return new CudaContext(); }
void cuda_destroy(CudaContext* c) { delete c; }

bool cuda_upload_scene(CudaContext* c, const SceneView& h, const SceneSizes& z, const UploadPlan& plan, u64* uploaded,
                       char* err, int len) {
    *uploaded = 0;
    const void* src[kSceneArrayCount] = {h.positions, h.normals, h.uvs, h.indices, h.tri_material, h.tri_light,
                                         h.materials, h.components, h.textures.records, h.textures.texels, h.lights,
                                         h.light_tris, h.light_tri_cdf, h.light_select.cdf, h.bvh.nodes, h.bvh.blocks,
                                         h.bvh.shapes, h.bvh.shape_prims, h.bvh.shape_data, h.media.media, h.media.data};
    for (int a = 0; a < kSceneArrayCount; ++a)
        if (!c->arr[a].sync(kSceneArrayNames[a], src[a], plan.bytes[a], plan.full[a], plan.copies[a], uploaded, err, len))
            return false;
    SceneView& d = c->view;
    d = h;
    auto* A = c->arr;
    d.positions = (const Vec3f*)A[kArrPositions].ptr;
    d.normals = z.has_normals ? (const Vec3f*)A[kArrNormals].ptr : nullptr;
    d.uvs = z.has_uvs ? (const Vec2f*)A[kArrUvs].ptr : nullptr;
    d.indices = (const u32*)A[kArrIndices].ptr;
    d.tri_material = (const u32*)A[kArrTriMaterial].ptr;
    d.tri_light = (const i32*)A[kArrTriLight].ptr;
    d.materials = (const MaterialRecord*)A[kArrMaterials].ptr;
    d.components = (const ComponentRecord*)A[kArrComponents].ptr;
    d.textures.records = (const TextureRecord*)A[kArrTextures].ptr;
    d.textures.texels = (const float*)A[kArrTexels].ptr;
    d.lights = (const LightRecord*)A[kArrLights].ptr;
    d.light_tris = (const u32*)A[kArrLightTris].ptr;
    d.light_tri_cdf = (const float*)A[kArrLightCdf].ptr;
    d.light_select.cdf = (const float*)A[kArrSelCdf].ptr;
    if (plan.full[kArrBvhNodes]) c->bvh_on_device = false;  // a host-built tree was uploaded
    if (c->bvh_on_device) {
        d.bvh.nodes = c->bvh.wide_nodes();
        d.bvh.blocks = c->bvh.blocks();
        d.bvh.num_nodes = c->bvh.num_wide;
    } else {
        d.bvh.nodes = (const BvhWideNode*)A[kArrBvhNodes].ptr;
        d.bvh.blocks = (const TriBlock*)A[kArrBvhBlocks].ptr;
    }
    d.bvh.shapes = (const ShapeRecord*)A[kArrShapes].ptr;
    d.bvh.shape_prims = (const ShapePrim*)A[kArrShapePrims].ptr;
    d.bvh.shape_data = (const float*)A[kArrShapeData].ptr;
    d.media.media = (const MediumRecord*)A[kArrMedia].ptr;
    d.media.data = (const float*)A[kArrMediaData].ptr;
    // The wide tree changed: uploaded from the host, or built / refit on the device
    // (cuda_bvh_build, cuda_bvh_from_tree and cuda_bvh_refit clear cw_valid).
    const bool wide_changed = plan.full[kArrBvhNodes] || plan.full[kArrBvhBlocks] || !plan.copies[kArrBvhNodes].empty() ||
                              !plan.copies[kArrBvhBlocks].empty();
    return cuda_attach_cwbvh(c, z.cwbvh, wide_changed, c->bvh_on_device ? c->bvh.num_blocks : z.bvh_blocks, err, len);
}

u64 cuda_pipeline_bytes(const IntegratorParams& ip, u64 pixels) {
    const BdptLimits lim = bdpt_limits(ip);
    const u32 wave = cuda::pipeline_wave();
    const u32 paths = (u32)cuda::paths_in_flight(wave, cuda::kWaveChunk);
    return cuda::pipeline_layout(wave, paths, lim.smax, lim.tmax, pixels).bytes;
}

bool cuda_memory_free(CudaContext*, u64* free_bytes) {
    size_t f = 0, t = 0;
    if (cudaMemGetInfo(&f, &t) != cudaSuccess) { cudaGetLastError(); return false; }
    *free_bytes = f;
    return true;
}

bool cuda_render_pass(CudaContext* c, const CameraRecord& cam, FilmView hf, u64 seed, u32 sample_offset, u32 spp,
                      const IntegratorParams& ip, CropWindow crop, u32 inject_invalid, char* err, int len) {
    const size_t np = (size_t)hf.width * hf.height;
    if (!c->film_sum.ensure("film sums", 3 * np * sizeof(ExactSum), err, len) ||
        !c->film_sumsq.ensure("film squared sums", 3 * np * sizeof(double), err, len) ||
        !c->film_rays.ensure("film ray counts", np * sizeof(u32), err, len) ||
        !c->film_invalid.ensure("film invalid-sample counts", np * sizeof(u32), err, len) ||
        !check_call(cudaMemset(c->film_invalid.ptr, 0, np * sizeof(u32)), "cudaMemset(film invalid-sample counts)", err, len) ||
        !check_call(cudaMemset(c->film_sum.ptr, 0, 3 * np * sizeof(ExactSum)), "cudaMemset(film sums)", err, len) ||
        !check_call(cudaMemset(c->film_sumsq.ptr, 0, 3 * np * sizeof(double)), "cudaMemset(film squared sums)", err, len) ||
        !check_call(cudaMemset(c->film_rays.ptr, 0, np * sizeof(u32)), "cudaMemset(film ray counts)", err, len))
        return false;
    if (hf.aov && (!c->film_aov.ensure("AOV sums", kAovChannels * np * sizeof(double), err, len) ||
                   !check_call(cudaMemset(c->film_aov.ptr, 0, kAovChannels * np * sizeof(double)), "cudaMemset(AOV sums)", err, len)))
        return false;
    if (hf.prim_id && (!c->film_prim.ensure("AOV primitive ids", np * sizeof(i32), err, len) ||
                       !check_call(cudaMemset(c->film_prim.ptr, 0, np * sizeof(i32)), "cudaMemset(AOV primitive ids)", err, len)))
        return false;
    FilmView df{(ExactSum*)c->film_sum.ptr, (double*)c->film_sumsq.ptr, (u32*)c->film_rays.ptr, hf.width, hf.height,
                hf.aov ? (double*)c->film_aov.ptr : nullptr, hf.prim_id ? (i32*)c->film_prim.ptr : nullptr,
                (u32*)c->film_invalid.ptr};
    cuda::PassParams pp{seed, sample_offset, spp, ip, crop, inject_invalid};
    cuda::PipelineBuffers b{};
    if (ip.type == kIntegratorBdpt) {
        const BdptLimits lim = bdpt_limits(ip);
        const u32 wave = cuda::pipeline_wave();
        const u32 paths = (u32)cuda::paths_in_flight(wave, cuda::kWaveChunk);
        const cuda::PipelineLayout l = cuda::pipeline_layout(wave, paths, lim.smax, lim.tmax, np);
        if (!c->arena.ensure("BDPT pipeline buffers", l.bytes, err, len)) return false;
        b = cuda::pipeline_buffers((unsigned char*)c->arena.ptr, l, wave, paths, lim.smax, lim.tmax, np);
    }
    if (!check_call(cuda::render_pass(c->view, cam, df, pp, &b), "render kernel (launch and run)", err, len)) return false;
    std::vector<ExactSum> s(3 * np);
    std::vector<double> s2(3 * np);
    if (!check_call(cudaMemcpy(s.data(), df.sum, 3 * np * sizeof(ExactSum), cudaMemcpyDeviceToHost), "cudaMemcpy(film sums to the host)", err, len) ||
        !check_call(cudaMemcpy(s2.data(), df.sumsq, 3 * np * sizeof(double), cudaMemcpyDeviceToHost), "cudaMemcpy(film squared sums to the host)", err, len) ||
        !check_call(cudaMemcpy(hf.rays, df.rays, np * sizeof(u32), cudaMemcpyDeviceToHost), "cudaMemcpy(film ray counts to the host)", err, len) ||
        !check_call(cudaMemcpy(hf.invalid, df.invalid, np * sizeof(u32), cudaMemcpyDeviceToHost),
                    "cudaMemcpy(film invalid-sample counts to the host)", err, len))
        return false;
    for (size_t i = 0; i < 3 * np; ++i) { exact_add(hf.sum[i], s[i]); hf.sumsq[i] += s2[i]; }
    if (hf.aov) {
        std::vector<double> a(kAovChannels * np);
        if (!check_call(cudaMemcpy(a.data(), df.aov, a.size() * sizeof(double), cudaMemcpyDeviceToHost), "cudaMemcpy(AOV sums to the host)", err, len))
            return false;
        for (size_t i = 0; i < a.size(); ++i) hf.aov[i] += a[i];
    }
    if (hf.prim_id &&
        !check_call(cudaMemcpy(hf.prim_id, df.prim_id, np * sizeof(i32), cudaMemcpyDeviceToHost), "cudaMemcpy(AOV primitive ids to the host)", err, len))
        return false;
    return true;
}

}  // namespace hg
