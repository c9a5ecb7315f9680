// Entry points of the backends, called by the bindings. Plain C++ types only,
// so the CUDA translation unit never sees nanobind.
#pragma once
#include <vector>
#include "hybridgi/bvh/build_result.h"
#include "hybridgi/film/film.h"
#include "hybridgi/scene/scene_view.h"

namespace hg {

// Element counts of every array a SceneView points to (for device uploads).
struct SceneSizes {
    u64 vertices, tris, materials, components, textures, texels, lights, light_tris, light_cdf, bvh_nodes, bvh_blocks;
    bool has_normals, has_uvs;
};

void cpu_render_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, u64 seed, u32 sample_offset,
                     u32 spp, i32 max_depth, i32 rr_depth, u32 path_flags);

struct CudaContext;  // device copies of a scene; defined only in the CUDA build
bool cuda_available();
int cuda_device_count(char* err, int err_len);
CudaContext* cuda_create();
void cuda_destroy(CudaContext*);
bool cuda_upload_scene(CudaContext*, const SceneView& host, const SceneSizes& sizes, char* err, int err_len);
// Builds the BVH with PLOC on the GPU (bvh/ploc_builder.h on cuda::Backend):
// boxes/centers/ids are uploaded, the tree comes back for the host collapse.
bool cuda_build_bvh(CudaContext*, const BBox* boxes, const Vec3f* centers, u64 num_boxes, const std::vector<u32>& ids,
                    const BuildConfig& cfg, const PlocConfig& ploc, BuildResult* out, char* err, int err_len);
// Renders one pass on the GPU and adds it into the host film.
bool cuda_render_pass(CudaContext*, const CameraRecord& cam, FilmView host_film, u64 seed, u32 sample_offset,
                      u32 spp, i32 max_depth, i32 rr_depth, u32 path_flags, char* err, int err_len);

}  // namespace hg
