// Entry points of the backends, called by the bindings. Plain C++ types only,
// so the CUDA translation unit never sees nanobind.
#pragma once
#include <memory>
#include "hybridgi/film/film.h"
#include "hybridgi/integrators/common.h"
#include "hybridgi/scene/scene_view.h"

namespace hg {

// Element counts of every array a SceneView points to (for device uploads).
struct SceneSizes {
    u64 vertices, tris, materials, components, textures, texels, lights, light_tris, light_cdf, bvh_nodes, bvh_blocks;
    bool has_normals, has_uvs;
};

// Host memory for the pipeline's buffers (BDPT), owned by the caller and grown on demand, so
// that passes after the first reuse warm pages instead of faulting in fresh ones.
struct CpuArena {
    std::unique_ptr<unsigned char[]> data;
    size_t bytes = 0;
};

// One pass of spp samples per pixel added into the film (integrator ip.type).
void cpu_render_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, u64 seed, u32 sample_offset,
                     u32 spp, const IntegratorParams& ip, CpuArena& arena);

struct CudaContext;  // device copies of a scene; defined only in the CUDA build
bool cuda_available();
int cuda_device_count(char* err, int err_len);
CudaContext* cuda_create();
void cuda_destroy(CudaContext*);
bool cuda_upload_scene(CudaContext*, const SceneView& host, const SceneSizes& sizes, char* err, int err_len);
// Renders one pass on the GPU and adds it into the host film.
bool cuda_render_pass(CudaContext*, const CameraRecord& cam, FilmView host_film, u64 seed, u32 sample_offset,
                      u32 spp, const IntegratorParams& ip, char* err, int err_len);

}  // namespace hg
