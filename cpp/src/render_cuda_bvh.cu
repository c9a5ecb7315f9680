// The BVH on the GPU (PLOC build, collapse, refit, downloads: bvh/device_bvh.h on
// cuda::Backend) and the device parallel primitives for the tests: their own
// translation unit, compiled beside the render passes.
#define HG_PASSES_ELSEWHERE
#include "render_cuda.cuh"

namespace hg {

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

bool cuda_bvh_from_tree(CudaContext* c, u32 num_tris, const HostVec<BvhNode>& nodes, const std::vector<u32>& prims,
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

bool cuda_bvh_download(CudaContext* c, HostVec<BvhNode>* nodes, std::vector<u32>* prims, BvhWide* wide, char* err, int len) {
    const char* what = "";
    if (nodes && !bvh_step(device_bvh_download_tree<cuda::Backend>(c->bvh, nodes, prims, &what), what, nullptr, err, len)) return false;
    if (wide && !bvh_step(device_bvh_download_wide<cuda::Backend>(c->bvh, wide, &what), what, nullptr, err, len)) return false;
    return true;
}

bool cuda_collapse(const HostVec<BvhNode>& nodes, const std::vector<u32>& prims, const Vec3f* positions, u64 num_vertices,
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

}  // namespace hg
