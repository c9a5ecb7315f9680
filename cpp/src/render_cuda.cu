// CUDA instantiation of the shared render kernels, plus the device copies of
// the scene. Plain cudaMalloc buffers (no managed memory); every call checked.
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

namespace {
std::string mib(u64 bytes) {
    char b[32];
    snprintf(b, sizeof b, "%.1f MiB", bytes / 1048576.0);
    return b;
}

// Every CUDA call is checked; a failure names the call and the array.
bool check_call(cudaError_t e, const std::string& what, char* err, int len) {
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
}  // namespace

struct CudaContext {
    DeviceBuffer arr[kSceneArrayCount];
    DeviceBuffer film_sum, film_sumsq, film_rays, film_aov, film_prim;
    DeviceBuffer arena;  // BDPT pipeline buffers (grown on demand, reused across passes)
    SceneView view{};
    PlocWorkspace<cuda::Backend> ploc;  // the GPU builder's scratch, reused by every rebuild (cuda_build_bvh)
    DeviceBvh<cuda::Backend> bvh;       // the BVH built and refit on the GPU (cuda_bvh_*), read by the kernels
    bool bvh_on_device = false;         // the kernels read bvh's wide tree, not the uploaded arrays
    CwbvhBuffers<cuda::Backend> cw;     // compressed wide BVH (bvh/cwbvh.h), built on the device
    bool cw_valid = false;              // cw matches the device's wide tree
    std::string cw_note;                // why a requested compressed tree is not used
};

// ---- compressed wide BVH (bvh/cwbvh.h): converted on the device from the wide
// tree in device memory whenever that tree changed, and attached to the device
// view. Kept apart from the upload: a device-side collapse calls it the same way
// once its wide tree is in c->view.bvh.nodes / .blocks (num_blocks of them).
namespace {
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
}  // namespace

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

bool cuda_build_bvh(CudaContext* c, const BBox* boxes, const Vec3f* centers, u64 num_boxes, const std::vector<u32>& ids,
                    const BuildConfig& cfg, const PlocConfig& pc, BuildResult* out, char* err, int len) {
    std::string e;
    if (!build_ploc(c->ploc, boxes, centers, num_boxes, ids, cfg, pc, out, &e)) {
        snprintf(err, len, "%s", e.c_str());
        return false;
    }
    return true;
}

namespace {
// The geometry the device BVH is made from: the arrays of the device copy.
DeviceBvhInputs device_inputs(CudaContext* c, u32 num_tris) {
    return DeviceBvhInputs{(const Vec3f*)c->arr[kArrPositions].ptr, (const u32*)c->arr[kArrIndices].ptr,
                           (const u32*)c->arr[kArrTriMaterial].ptr, num_tris, nullptr, nullptr, 0};
}
bool bvh_step(cudaError_t s, const char* what, const DeviceBvhReport* rep, char* err, int len) {
    if (!check_call(s, std::string("BVH on the GPU: ") + what, err, len)) return false;
    if (rep && rep->error) { snprintf(err, len, "BVH on the GPU: %s", rep->error); return false; }
    return true;
}
}  // namespace

bool cuda_bvh_build(CudaContext* c, u32 num_tris, const BBox* shape_boxes, const Vec3f* shape_centers, u32 num_shapes,
                    const BuildConfig& cfg, const PlocConfig& pc, DeviceBvhReport* rep, char* err, int len) {
    DeviceBvhInputs in = device_inputs(c, num_tris);
    in.shape_boxes = shape_boxes; in.shape_centers = shape_centers; in.num_shapes = num_shapes;
    const char* what = "";
    c->bvh_on_device = false;
    c->cw_valid = false;  // the compressed tree follows the new wide tree at the next upload
    if (!bvh_step(cudaDeviceSynchronize(), "before the build", nullptr, err, len)) return false;  // time the build alone
    if (!bvh_step(device_bvh_build<cuda::Backend>(c->bvh, in, cfg, pc, rep, &what), what, rep, err, len)) return false;
    device_bvh_counts(c->bvh, rep);
    c->bvh_on_device = !rep->too_deep;
    return true;
}

bool cuda_bvh_from_tree(CudaContext* c, u32 num_tris, const std::vector<BvhNode>& nodes, const std::vector<u32>& prims,
                        DeviceBvhReport* rep, char* err, int len) {
    const char* what = "";
    c->bvh_on_device = false;
    c->cw_valid = false;
    if (!bvh_step(device_bvh_from_tree<cuda::Backend>(c->bvh, device_inputs(c, num_tris), nodes, prims, rep, &what), what, rep, err, len))
        return false;
    device_bvh_counts(c->bvh, rep);
    c->bvh_on_device = true;
    return true;
}

bool cuda_bvh_refit(CudaContext* c, u32 num_tris, const BBox* shape_boxes, u32 num_shapes, const BuildConfig& cfg, double* sah,
                    double* ms, char* err, int len) {
    const char* what = "";
    if (!c->bvh_on_device) { snprintf(err, len, "BVH on the GPU: refit without a device tree"); return false; }
    c->cw_valid = false;  // refit boxes: the quantized planes are converted again
    DeviceBvhInputs in = device_inputs(c, num_tris);
    in.shape_boxes = shape_boxes;  // host boxes, uploaded by the refit
    in.num_shapes = num_shapes;
    return bvh_step(device_bvh_refit<cuda::Backend>(c->bvh, in, cfg, sah, ms, &what), what, nullptr, err, len);
}

bool cuda_bvh_download(CudaContext* c, std::vector<BvhNode>* nodes, std::vector<u32>* prims, BvhWide* wide, char* err, int len) {
    const char* what = "";
    if (nodes && !bvh_step(device_bvh_download_tree<cuda::Backend>(c->bvh, nodes, prims, &what), what, nullptr, err, len)) return false;
    if (wide && !bvh_step(device_bvh_download_wide<cuda::Backend>(c->bvh, wide, &what), what, nullptr, err, len)) return false;
    return true;
}

bool cuda_collapse(const std::vector<BvhNode>& nodes, const std::vector<u32>& prims, const Vec3f* positions, u64 num_vertices,
                   const u32* indices, u64 num_index_tris, u32 num_tris, BvhWide* out, double* ms, char* err, int len) {
    using B = cuda::Backend;
    BackendArray<B, BvhNode> n;
    BackendArray<B, u32> p, I;
    BackendArray<B, Vec3f> P;
    if (!check_call(n.reserve(nodes.size()), "cudaMalloc(collapse: binary tree)", err, len) ||
        !check_call(p.reserve(prims.size()), "cudaMalloc(collapse: prim_index)", err, len) ||
        !check_call(P.reserve(num_vertices), "cudaMalloc(collapse: positions)", err, len) ||
        !check_call(I.reserve(3 * num_index_tris), "cudaMalloc(collapse: indices)", err, len) ||
        !check_call(B::to_device(n.get(), nodes.data(), nodes.size() * sizeof(BvhNode)), "cudaMemcpy(collapse: binary tree to the device)", err, len) ||
        !check_call(B::to_device(p.get(), prims.data(), prims.size() * sizeof(u32)), "cudaMemcpy(collapse: prim_index to the device)", err, len) ||
        !check_call(B::to_device(P.get(), positions, num_vertices * sizeof(Vec3f)), "cudaMemcpy(collapse: positions to the device)", err, len) ||
        !check_call(B::to_device(I.get(), indices, 3 * num_index_tris * sizeof(u32)), "cudaMemcpy(collapse: indices to the device)", err, len) ||
        !check_call(cudaDeviceSynchronize(), "cudaDeviceSynchronize(before the collapse)", err, len))
        return false;
    DeviceBvh<B> d;  // its collapse workspace; the tree is the uploaded one
    d.nodes = n.get(); d.prim_index = p.get(); d.num_nodes = (u32)nodes.size(); d.num_prims = (u32)prims.size();
    DeviceBvhReport rep;
    const char* what = "";
    const DeviceBvhInputs in{P.get(), I.get(), nullptr, num_tris, nullptr, nullptr, 0};
    if (!bvh_step(device_bvh_collapse<B>(d, in, &rep, &what), what, &rep, err, len)) return false;
    *ms = rep.collapse_ms;
    return bvh_step(device_bvh_download_wide<B>(d, out, &what), what, nullptr, err, len);
}

namespace {
template <class K>
bool device_sort(K* keys, u32* values, u64 n, int bits, char* err, int len) {
    BackendArray<cuda::Backend, K> k, kt;
    BackendArray<cuda::Backend, u32> v, vt;
    return check_call(k.reserve(n), "cudaMalloc(sort keys)", err, len) && check_call(kt.reserve(n), "cudaMalloc(sort keys)", err, len) &&
           check_call(v.reserve(n), "cudaMalloc(sort values)", err, len) && check_call(vt.reserve(n), "cudaMalloc(sort values)", err, len) &&
           check_call(cudaMemcpy(k.get(), keys, n * sizeof(K), cudaMemcpyHostToDevice), "cudaMemcpy(sort keys to the device)", err, len) &&
           check_call(cudaMemcpy(v.get(), values, n * sizeof(u32), cudaMemcpyHostToDevice), "cudaMemcpy(sort values to the device)", err, len) &&
           check_call(cuda::Backend::radix_sort_pairs(k.get(), v.get(), kt.get(), vt.get(), n, bits), "radix_sort_pairs (CUB)", err, len) &&
           check_call(cudaMemcpy(keys, k.get(), n * sizeof(K), cudaMemcpyDeviceToHost), "cudaMemcpy(sorted keys to the host)", err, len) &&
           check_call(cudaMemcpy(values, v.get(), n * sizeof(u32), cudaMemcpyDeviceToHost), "cudaMemcpy(sorted values to the host)", err, len);
}
}  // namespace

bool cuda_radix_sort_pairs(u32* keys, u32* values, u64 n, int bits, char* err, int len) { return device_sort(keys, values, n, bits, err, len); }
bool cuda_radix_sort_pairs(u64* keys, u32* values, u64 n, int bits, char* err, int len) { return device_sort(keys, values, n, bits, err, len); }

bool cuda_exclusive_scan(u32* data, u64 n, u32* total, char* err, int len) {
    BackendArray<cuda::Backend, u32> d;
    return check_call(d.reserve(n), "cudaMalloc(scan data)", err, len) &&
           check_call(cudaMemcpy(d.get(), data, n * sizeof(u32), cudaMemcpyHostToDevice), "cudaMemcpy(scan data to the device)", err, len) &&
           check_call(cuda::Backend::exclusive_scan(d.get(), n, total), "exclusive_scan (CUB)", err, len) &&
           check_call(cudaMemcpy(data, d.get(), n * sizeof(u32), cudaMemcpyDeviceToHost), "cudaMemcpy(scan result to the host)", err, len);
}

bool cuda_render_pass(CudaContext* c, const CameraRecord& cam, FilmView hf, u64 seed, u32 sample_offset, u32 spp,
                      const IntegratorParams& ip, CropWindow crop, char* err, int len) {
    const size_t np = (size_t)hf.width * hf.height;
    if (!c->film_sum.ensure("film sums", 3 * np * sizeof(ExactSum), err, len) ||
        !c->film_sumsq.ensure("film squared sums", 3 * np * sizeof(double), err, len) ||
        !c->film_rays.ensure("film ray counts", np * sizeof(u32), err, len) ||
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
                hf.aov ? (double*)c->film_aov.ptr : nullptr, hf.prim_id ? (i32*)c->film_prim.ptr : nullptr};
    cuda::PassParams pp{seed, sample_offset, spp, ip, crop};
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
        !check_call(cudaMemcpy(hf.rays, df.rays, np * sizeof(u32), cudaMemcpyDeviceToHost), "cudaMemcpy(film ray counts to the host)", err, len))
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
