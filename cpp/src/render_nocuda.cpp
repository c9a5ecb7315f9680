// Stand-ins used when the module is built without nvcc: report that CUDA is
// absent so `--device cuda` fails with a clear message.
#include <cstdio>
#include "render_api.h"

namespace hg {
struct CudaContext {};
bool cuda_available() { return false; }
int cuda_device_count(char* err, int len) { snprintf(err, len, "hybridgi was built without CUDA (nvcc not found at build time)"); return 0; }
CudaContext* cuda_create() { return nullptr; }
void cuda_destroy(CudaContext*) {}
bool cuda_upload_scene(CudaContext*, const SceneView&, const SceneSizes&, const UploadPlan&, u64*, char* err, int len) {
    snprintf(err, len, "hybridgi was built without CUDA"); return false;
}
const char* cuda_traversal(const CudaContext*, const char** note) { *note = ""; return "wide"; }
bool cuda_build_bvh(CudaContext*, const BBox*, const Vec3f*, u64, const std::vector<u32>&, const BuildConfig&,
                    const PlocConfig&, BuildResult*, char* err, int len) {
    snprintf(err, len, "hybridgi was built without CUDA"); return false;
}
bool cuda_bvh_build(CudaContext*, u32, const BBox*, const Vec3f*, u32, const BuildConfig&, const PlocConfig&, DeviceBvhReport*,
                    char* err, int len) {
    snprintf(err, len, "hybridgi was built without CUDA"); return false;
}
bool cuda_bvh_from_tree(CudaContext*, u32, const HostVec<BvhNode>&, const std::vector<u32>&, DeviceBvhReport*, char* err,
                        int len) {
    snprintf(err, len, "hybridgi was built without CUDA"); return false;
}
bool cuda_bvh_refit(CudaContext*, u32, const BBox*, u32, const BuildConfig&, double*, double*, char* err, int len) {
    snprintf(err, len, "hybridgi was built without CUDA"); return false;
}
bool cuda_bvh_download(CudaContext*, HostVec<BvhNode>*, std::vector<u32>*, BvhWide*, char* err, int len) {
    snprintf(err, len, "hybridgi was built without CUDA"); return false;
}
bool cuda_collapse(const HostVec<BvhNode>&, const std::vector<u32>&, const Vec3f*, u64, const u32*, u64, u32, BvhWide*,
                   double*, char* err, int len) {
    snprintf(err, len, "hybridgi was built without CUDA"); return false;
}
bool cuda_radix_sort_pairs(u32*, u32*, u64, int, char* err, int len) { snprintf(err, len, "hybridgi was built without CUDA"); return false; }
bool cuda_radix_sort_pairs(u64*, u32*, u64, int, char* err, int len) { snprintf(err, len, "hybridgi was built without CUDA"); return false; }
bool cuda_exclusive_scan(u32*, u64, u32*, char* err, int len) { snprintf(err, len, "hybridgi was built without CUDA"); return false; }
bool cuda_render_pass(CudaContext*, const CameraRecord&, FilmView, u64, u32, u32, const IntegratorParams&, CropWindow, u32, char* err,
                      int len) {
    snprintf(err, len, "hybridgi was built without CUDA"); return false;
}
u64 cuda_pipeline_bytes(const IntegratorParams&, u64) { return 0; }
bool cuda_memory_free(CudaContext*, u64*) { return false; }
}  // namespace hg
