// The render kernels, written once. render_cpu.cpp includes this file with
// HG_BACKEND = cpu, render_cuda.cu with HG_BACKEND = cuda (single source).
#include "hybridgi/camera/filter.h"
#include "hybridgi/camera/perspective.h"
#include "hybridgi/film/film.h"
#include "hybridgi/integrators/path.h"

namespace hg::HG_BACKEND {

struct PassParams {
    u64 seed;
    u32 sample_offset;  // index of the first sample of this pass
    u32 spp;
    PathParams path;
};

// One progressive pass: spp jittered samples per pixel added to the film.
// A pixel is one work item, so the sum order is fixed whatever the schedule.
inline status_t render_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, const PassParams& pp) {
    const u64 n = (u64)film.width * film.height;
    return parallel_for(n, [=] HG_HD(u64 idx) {
        const u32 x = (u32)(idx % film.width), y = (u32)(idx / film.width);
        double acc[3] = {0, 0, 0}, acc2[3] = {0, 0, 0};
        u32 rays = 0;
        for (u32 s = 0; s < pp.spp; ++s) {
            Pcg32 rng = make_sample_rng(pp.seed, idx, pp.sample_offset + s);
            float fw;
            Vec2f f = filter_sample(cam, x, y, rng.next_float(), rng.next_float(), &fw);
            Ray r = camera_ray(cam, f.x / film.width, f.y / film.height);
            Vec3f L = path_trace(scene, r, rng, pp.path, &rays) * fw;
            // A non-finite sample would poison the running sum forever; drop it.
            if (!is_finite(L)) L = vec3(0.f);
            acc[0] += L.x; acc[1] += L.y; acc[2] += L.z;
            acc2[0] += (double)L.x * L.x; acc2[1] += (double)L.y * L.y; acc2[2] += (double)L.z * L.z;
        }
        for (int c = 0; c < 3; ++c) { film.sum[3 * idx + c] += acc[c]; film.sumsq[3 * idx + c] += acc2[c]; }
        film.rays[idx] = rays;
    }, 16);
}

}  // namespace hg::HG_BACKEND
