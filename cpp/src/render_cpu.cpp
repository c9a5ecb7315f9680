// CPU entry point of the shared render kernels: the pipeline buffers and the
// dispatch over the integrator registry. Each integrator's pass is compiled in
// its own unit (render_cpu_pass.cpp) of the passes' library (CMakeLists.txt), so this one declares
// them only.
#define HG_PASSES_ELSEWHERE
#include "render_cpu.h"

namespace hg {
bool cpu_render_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, u64 seed, u32 sample_offset,
                     u32 spp, const IntegratorParams& ip, CropWindow crop, CpuArena& arena, u32 inject_invalid) {
    cpu::PassParams pp{seed, sample_offset, spp, ip, crop, inject_invalid};
    cpu::PipelineBuffers b{};
    if (ip.type == kIntegratorBdpt) {
        const u64 npix = (u64)film.width * film.height;
        const BdptLimits lim = bdpt_limits(ip);
        const u32 wave = cpu::pipeline_wave();
        const u32 paths = (u32)cpu::paths_in_flight(wave, cpu::kWaveChunk);
        const cpu::PipelineLayout l = cpu::pipeline_layout(wave, paths, lim.smax, lim.tmax, npix);
        if (arena.bytes < l.bytes) { arena.data.reset(new unsigned char[l.bytes]); arena.bytes = l.bytes; }
        b = cpu::pipeline_buffers(arena.data.get(), l, wave, paths, lim.smax, lim.tmax, npix);
    }
    cpu::set_pass_threads(cpu::num_threads());  // the passes' library has its own copy of the count
    return cpu::render_pass(scene, cam, film, pp, &b) == cpu::kStatusOk;
}

u64 cpu_pipeline_bytes(const IntegratorParams& ip, u64 pixels) {
    const BdptLimits lim = bdpt_limits(ip);
    const u32 wave = cpu::pipeline_wave();
    const u32 paths = (u32)cpu::paths_in_flight(wave, cpu::kWaveChunk);
    return cpu::pipeline_layout(wave, paths, lim.smax, lim.tmax, pixels).bytes;
}
}  // namespace hg
