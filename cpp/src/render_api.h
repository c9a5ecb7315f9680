// Entry points of the backends, called by the bindings. Plain C++ types only,
// so the CUDA translation unit never sees nanobind.
#pragma once
#include <vector>
#include "hybridgi/bvh/build_result.h"
#include "hybridgi/bvh/device_bvh.h"
#include <memory>
#include "hybridgi/film/film.h"
#include "hybridgi/integrators/common.h"
#include "hybridgi/scene/scene_view.h"

namespace hg {

// Element counts of every array a SceneView points to (for device uploads).
struct SceneSizes {
    u64 vertices, tris, materials, components, textures, texels, lights, light_tris, light_cdf, bvh_nodes, bvh_blocks;
    u64 shapes, shape_prims, shape_data;
    u64 media, media_data;  // MediumRecords, floats of their grids
    bool has_normals, has_uvs;
    bool cwbvh = false;  // the device builds a compressed wide BVH (bvh/cwbvh.h) and traverses it
};

// Host memory for the pipeline's buffers (BDPT), owned by the caller and grown on demand, so
// that passes after the first reuse warm pages instead of faulting in fresh ones.
struct CpuArena {
    std::unique_ptr<unsigned char[]> data;
    size_t bytes = 0;
};

// One pass of spp samples per pixel added into the film (integrator ip.type);
// false if ip.type is not an integrator (nothing rendered).
// inject_invalid: the test hook's period (film.h inject_invalid_sample), 0 in renders.
bool cpu_render_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, u64 seed, u32 sample_offset,
                     u32 spp, const IntegratorParams& ip, CropWindow crop, CpuArena& arena, u32 inject_invalid);
// Bytes of the BDPT pipeline buffers a pass of ip on `pixels` pixels allocates (pipeline_layout), on the CPU
// (with the current thread count) and on the GPU (0 without CUDA).
u64 cpu_pipeline_bytes(const IntegratorParams& ip, u64 pixels);
u64 cuda_pipeline_bytes(const IntegratorParams& ip, u64 pixels);

// The arrays of a SceneView as the device copy sees them.
enum SceneArray : int {
    kArrPositions, kArrNormals, kArrUvs, kArrIndices, kArrTriMaterial, kArrTriLight, kArrMaterials, kArrComponents,
    kArrTextures, kArrTexels, kArrLights, kArrLightTris, kArrLightCdf, kArrSelCdf, kArrBvhNodes, kArrBvhBlocks,
    kArrShapes, kArrShapePrims, kArrShapeData, kArrMedia, kArrMediaData,
    kSceneArrayCount
};
constexpr const char* kSceneArrayNames[kSceneArrayCount] = {
    "positions", "normals", "uvs", "indices", "tri_material", "tri_light", "materials", "components",
    "textures", "texels", "lights", "light_tris", "light_cdf", "light_select_cdf", "bvh_nodes", "bvh_blocks",
    "shapes", "shape_prims", "shape_data", "media", "media_data"};

// One host-to-device copy of bytes [offset, offset + bytes) of an array.
struct ByteRange { u64 offset, bytes; };

// What the next upload copies: per array its size, and either all of it
// (`full`: new or resized, or changed without known rows) or only `copies`
// (the rows the storages wrote since the last upload). Arrays with neither
// are unchanged on the device.
struct UploadPlan {
    u64 bytes[kSceneArrayCount] = {};
    bool full[kSceneArrayCount] = {};
    std::vector<ByteRange> copies[kSceneArrayCount];
};

struct CudaContext;  // device copies of a scene; defined only in the CUDA build
bool cuda_available();
int cuda_device_count(char* err, int err_len);
CudaContext* cuda_create();
void cuda_destroy(CudaContext*);
// Brings the device copy up to date following `plan` (plain cudaMalloc
// buffers; a resized array is reallocated). `uploaded` gets the bytes copied.
bool cuda_upload_scene(CudaContext*, const SceneView& host, const SceneSizes& sizes, const UploadPlan& plan,
                       u64* uploaded, char* err, int err_len);
// Which traversal the device renders with: "cwbvh" once the upload built the
// compressed tree (SceneSizes::cwbvh), else "wide"; `note` says why a
// requested compressed tree was not built ("" otherwise).
const char* cuda_traversal(const CudaContext*, const char** note);
// Builds the BVH with PLOC on the GPU (bvh/ploc_builder.h on cuda::Backend):
// boxes/centers/ids are uploaded, the tree comes back for the host collapse.
bool cuda_build_bvh(CudaContext*, const BBox* boxes, const Vec3f* centers, u64 num_boxes, const std::vector<u32>& ids,
                    const BuildConfig& cfg, const PlocConfig& ploc, BuildResult* out, char* err, int err_len);
// The BVH kept on the GPU (bvh/device_bvh.h on cuda::Backend): built or refit
// from the positions, indices and tri_material already in the device copy (a
// cuda_upload_scene of those arrays first), written into the buffers the
// kernels read; later uploads leave the BVH arrays alone. Shape primitives'
// boxes come from the host. `rep` gets the counts, times (each ends with a
// device synchronisation) and SAH cost; rep->too_deep: no wide tree was made,
// build on the host and pass the tree to cuda_bvh_from_tree.
bool cuda_bvh_build(CudaContext*, u32 num_tris, const BBox* shape_boxes, const Vec3f* shape_centers, u32 num_shapes,
                    const BuildConfig& cfg, const PlocConfig& ploc, DeviceBvhReport* rep, char* err, int err_len);
bool cuda_bvh_from_tree(CudaContext*, u32 num_tris, const HostVec<BvhNode>& nodes, const std::vector<u32>& prims,
                        DeviceBvhReport* rep, char* err, int err_len);
// Refit on the GPU (same triangles, no shapes); *sah: the refit tree's SAH cost.
bool cuda_bvh_refit(CudaContext*, u32 num_tris, const BBox* shape_boxes, u32 num_shapes, const BuildConfig& cfg, double* sah,
                    double* ms, char* err, int err_len);
// Host copies of the GPU's BVH (any pointer may be null): for host-side ray queries and tests.
bool cuda_bvh_download(CudaContext*, HostVec<BvhNode>* nodes, std::vector<u32>* prims, BvhWide* wide, char* err,
                       int err_len);
// The device collapse on host arrays (upload, collapse, download), for exact
// tests and timings; *ms: the collapse alone, ending with a synchronisation.
bool cuda_collapse(const HostVec<BvhNode>& nodes, const std::vector<u32>& prims, const Vec3f* positions, u64 num_vertices,
                   const u32* indices, u64 num_index_tris, u32 num_tris, BvhWide* out, double* ms, char* err, int err_len);
// The device parallel primitives on host arrays (upload, run, download), for exact tests.
bool cuda_radix_sort_pairs(u32* keys, u32* values, u64 n, int bits, char* err, int err_len);
bool cuda_radix_sort_pairs(u64* keys, u32* values, u64 n, int bits, char* err, int err_len);
bool cuda_exclusive_scan(u32* data, u64 n, u32* total, char* err, int err_len);
// Renders one pass on the GPU and adds it into the host film.
bool cuda_render_pass(CudaContext*, const CameraRecord& cam, FilmView host_film, u64 seed, u32 sample_offset,
                      u32 spp, const IntegratorParams& ip, CropWindow crop, u32 inject_invalid, char* err, int err_len);
// The device's free memory (cudaMemGetInfo); false where it cannot be read.
bool cuda_memory_free(CudaContext*, u64* free_bytes);

}  // namespace hg
