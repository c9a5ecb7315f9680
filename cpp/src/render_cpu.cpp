// CPU instantiation of the shared render kernels.
#include "hybridgi/parallel/parallel_cpu.h"
#define HG_BACKEND cpu
#include "render_kernels.inl"
#include "render_api.h"

namespace hg {
void cpu_render_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, u64 seed, u32 sample_offset,
                     u32 spp, i32 max_depth, i32 rr_depth, u32 path_flags) {
    cpu::PassParams pp{seed, sample_offset, spp, {max_depth, rr_depth, path_flags}};
    cpu::render_pass(scene, cam, film, pp);
}
}  // namespace hg
