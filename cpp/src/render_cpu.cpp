// CPU instantiation of the shared render kernels.
#include <memory>
#include "hybridgi/parallel/parallel_cpu.h"
#define HG_BACKEND cpu
#include "render_kernels.inl"
#include "render_api.h"

namespace hg {
void cpu_render_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, u64 seed, u32 sample_offset,
                     u32 spp, const IntegratorParams& ip) {
    cpu::PassParams pp{seed, sample_offset, spp, ip};
    std::unique_ptr<unsigned char[]> arena;  // the pipeline's buffers, for this pass only
    cpu::PipelineBuffers b{};
    if (ip.type == kIntegratorBdpt) {
        const u64 npix = (u64)film.width * film.height;
        const BdptLimits lim = bdpt_limits(ip);
        const u32 wave = cpu::pipeline_wave();
        const cpu::PipelineLayout l = cpu::pipeline_layout(wave, lim.smax, lim.tmax, npix);
        arena.reset(new unsigned char[l.bytes]);
        b = cpu::pipeline_buffers(arena.get(), l, wave, lim.smax, lim.tmax, npix);
    }
    cpu::render_pass(scene, cam, film, pp, &b);
}
}  // namespace hg
