// The render kernels, written once. render_cpu.h includes this file with
// HG_BACKEND = cpu, render_cuda.cuh with HG_BACKEND = cuda (single source); the
// passes are instantiated one integrator per translation unit (integrator_pass, at the end).
//
// Two drivers:
//  - megakernel_pass<I>: ray casting, Whitted and path tracing, one work item
//    per pixel running I::radiance for each of its samples;
//  - bdpt_pass: the paper's pipeline (Fig. 1) as explicit stages with ray
//    queues between them (wavefront, Laine, Karras & Aila 2013): the light
//    stage (generate light rays, intersect, extend or end, loop) and the view
//    stage (primary rays, intersect, connect to every light-path prefix, test
//    the shadow rays, add the contributions, extend or end, loop). Queues are
//    compacted with exclusive_scan. All buffers are allocated by the host
//    before the pass (PipelineBuffers); the kernels allocate nothing.
// With AOVs on (the film has AOV sums), either driver adds the aux walk of integrators/aov.h for each
// camera sample it keeps, on its own random stream.
#include <type_traits>

#include "hybridgi/camera/filter.h"
#include "hybridgi/camera/perspective.h"
#include "hybridgi/film/film.h"
#include "hybridgi/generated/integrator_list.h"  // every file with an HG_REGISTER(integrator, ...) line
#include "hybridgi/integrators/aov.h"
#include "hybridgi/parallel/atomic.h"

#ifndef HG_PASS_EXPORT
#define HG_PASS_EXPORT
#endif

namespace hg::HG_BACKEND {

struct PassParams {
    u64 seed;
    u32 sample_offset;  // index of the first sample of this pass
    u32 spp;
    IntegratorParams integ;
    CropWindow crop;  // the pixels rendered (megakernels; BDPT renders the whole film)
    u32 inject_invalid;  // test hook: period of injected invalid samples (film.h inject_invalid_sample), 0 = off
};

// ------------------------------------------------------------------ AOVs (both drivers)
// What the pixel centre sees (an id cannot be averaged): a triangle, or kShapePrimBit | shape; -1 none.
HG_HD HG_INLINE i32 pixel_centre_prim(const SceneView& scene, const CameraRecord& cam, u32 x, u32 y) {
    Ray rc = camera_ray(cam, (x + 0.5f) / cam.width, (y + 0.5f) / cam.height);
    Hit h;
    u32 id = 0xffffffffu;
    if (trace_closest(scene, rc, &h))
        id = is_shape_prim(h.prim) ? kShapePrimBit | scene.bvh.shape_prims[h.prim & ~kShapePrimBit].shape : h.prim;
    return (i32)id;
}

// Adds sample `sample` of pixel idx on camera ray r to a pixel's AOV sums: the aux walk (aov.h) on its own
// random stream, so the image's stream is untouched (`primary`: r's closest hit, if the integrator traced
// it). A non-finite walk (none is expected) adds 0s.
HG_HD HG_INLINE void add_aov_sample(const SceneView& scene, const PassParams& pp, u64 idx, u32 sample, const Ray& r,
                                    double* aov, const Hit* primary = nullptr) {
    Sampler arng = make_sampler(pp.integ.sampler, aux_seed(pp.seed), idx, sample);
    const AovSample a = aux_walk(scene, r, arng, primary);
    if (!(finite_value(a.depth) && is_finite(a.normal) && is_finite(a.albedo))) return;
    aov[kAovDepth] += a.depth;
    for (int c = 0; c < 3; ++c) { aov[kAovNormal + c] += a.normal[c]; aov[kAovAlbedo + c] += a.albedo[c]; }
}

// ------------------------------------------------------------------ megakernel
// Integrators whose radiance() can hand the camera ray's closest hit to the AOV walk (raycast) say so.
template <class I, class = void> struct HandsPrimaryHit : std::false_type {};
template <class I> struct HandsPrimaryHit<I, std::void_t<decltype(I::kHandsPrimaryHit)>> : std::bool_constant<I::kHandsPrimaryHit> {};
// Integrators that can start from the camera ray's closest hit traced by the driver have
// radiance_from(scene, ray, rng, params, rays, const Hit& first) (raycast, whitted, path).
template <class I, class = void> struct TakesPrimaryHit : std::false_type {};
template <class I> struct TakesPrimaryHit<I, std::void_t<decltype(&I::radiance_from)>> : std::true_type {};
// I's estimate for camera ray r; `primary` (or nullptr) gets r's closest hit from integrators that hand it over.
// (Outside the kernel lambda: nvcc's extended lambdas cannot first-capture a variable inside `if constexpr`.)
template <class I>
HG_HD HG_INLINE Vec3f radiance_of(const SceneView& scene, const Ray& r, Sampler& rng, const IntegratorParams& p, u32* rays,
                                  Hit* primary) {
    if constexpr (HandsPrimaryHit<I>::value) return I::radiance(scene, r, rng, p, rays, primary);
    else return I::radiance(scene, r, rng, p, rays);
}

// One pixel's sums over the samples of a work item, written to the film once at its end.
// A dropped sample adds exactly 0.
struct PixelSums {
    ExactSum acc[3];
    double acc2[3];
    double aov[kAovChannels];
    u32 rays, bad;
    HG_HD HG_INLINE void clear() {
        for (int c = 0; c < 3; ++c) { acc[c] = ExactSum{0, 0}; acc2[c] = 0; }
        for (u32 c = 0; c < kAovChannels; ++c) aov[c] = 0;
        rays = bad = 0;
    }
    // Sample `sample` of pixel idx: L on camera ray r (primary: r's closest hit where it was traced, or null).
    HG_HD HG_INLINE void add(const SceneView& scene, const PassParams& pp, FilmView film, u64 idx, u32 sample, Vec3f L,
                             const Ray& r, const Hit* primary) {
        L = inject_invalid_sample(L, idx, sample, pp.inject_invalid);
        // An invalid sample (NaN, Inf, a negative channel; film.h valid_sample) is counted and dropped whole:
        // the sums, the squared sums and the AOVs all leave it out.
        if (!valid_sample(L)) { ++bad; return; }
        exact_add(acc[0], exact_from_double(L.x));
        exact_add(acc[1], exact_from_double(L.y));
        exact_add(acc[2], exact_from_double(L.z));
        acc2[0] += (double)L.x * L.x; acc2[1] += (double)L.y * L.y; acc2[2] += (double)L.z * L.z;
        if (film.aov) add_aov_sample(scene, pp, idx, sample, r, aov, primary);  // after radiance(): r as it was
    }
    HG_HD HG_INLINE void store(const SceneView& scene, const CameraRecord& cam, FilmView film, u64 idx, u32 x, u32 y) const {
        for (int c = 0; c < 3; ++c) { exact_add(film.sum[3 * idx + c], acc[c]); film.sumsq[3 * idx + c] += acc2[c]; }
        film.rays[idx] = rays;
        film.invalid[idx] = bad;  // per work item: no contention; the host sums them (Renderer::render_pass)
        if (film.aov)
            for (u32 c = 0; c < kAovChannels; ++c) film.aov[kAovChannels * idx + c] += aov[c];
        if (film.prim_id) film.prim_id[idx] = pixel_centre_prim(scene, cam, x, y);
    }
};

// Pixel (x, y)'s camera ray for sample s, with the reconstruction filter by importance sampling
// (camera/filter.h) and its weight fw; rng is the sample's stream, left where the integrator goes on.
HG_HD HG_INLINE Ray camera_sample_ray(const CameraRecord& cam, FilmView film, u32 x, u32 y, Sampler& rng, float* fw) {
    const Vec2f uf = rng.next_2d();
    Vec2f f = filter_sample(cam, x, y, uf.x, uf.y, fw);
    return camera_ray(cam, f.x / film.width, f.y / film.height);
}

// The CPU traces camera rays in packets (bvh/packet.h) for integrators that take the hit: a work item
// is then a tile of kTileW x kTileH pixels (one packet), each pixel's samples in order as before, so
// the film is the same up to the order in which equal hit distances are met (packet.h).
#ifndef HG_PACKET_PRIMARY
#define HG_PACKET_PRIMARY 0
#endif
constexpr u32 kTileW = 4, kTileH = 2;
static_assert(kTileW * kTileH == kPacketSize, "a tile is one packet");

// One progressive pass: spp jittered samples per pixel added to the film.
// A pixel belongs to one work item, so the sum order is fixed whatever the schedule; the sums are exact
// (film/exact_sum.h), so any split of the samples into passes gives the same film.
template <class I>
inline status_t megakernel_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, const PassParams& pp) {
    const CropWindow cw = pp.crop;
#if HG_PACKET_PRIMARY  // (not `if constexpr` alone: nvcc's extended lambdas cannot first-capture inside it)
    if constexpr (TakesPrimaryHit<I>::value) {
        const u32 tx = (cw.width + kTileW - 1) / kTileW, ty = (cw.height + kTileH - 1) / kTileH;
        return parallel_for((u64)tx * ty, [=] HG_HD(u64 t) {
            const u32 x0 = cw.x0 + (u32)(t % tx) * kTileW, y0 = cw.y0 + (u32)(t / tx) * kTileH;
            u32 xs[kPacketSize], ys[kPacketSize];
            u64 idx[kPacketSize];
            PixelSums sums[kPacketSize];
            u32 lanes = 0;
            for (u32 k = 0; k < kPacketSize; ++k) {
                xs[k] = x0 + k % kTileW; ys[k] = y0 + k / kTileW;
                idx[k] = (u64)ys[k] * film.width + xs[k];
                sums[k].clear();
                if (xs[k] < cw.x0 + cw.width && ys[k] < cw.y0 + cw.height) lanes |= 1u << k;
            }
            for (u32 s = 0; s < pp.spp; ++s) {
                const u32 sample = pp.sample_offset + s;
                Sampler rng[kPacketSize];
                float fw[kPacketSize];
                Ray r[kPacketSize];
                RayPacket pk;
                pk.valid = 0;
                for (u32 m = lanes; m; m &= m - 1) {
                    const int k = lowest_bit(m);
                    rng[k] = make_sampler(pp.integ.sampler, pp.seed, idx[k], sample);
                    r[k] = camera_sample_ray(cam, film, xs[k], ys[k], rng[k], &fw[k]);
                    pk.set(k, r[k]);
                }
                Hit hits[kPacketSize];
                trace_closest_packet(scene, pk, hits);
                for (u32 m = lanes; m; m &= m - 1) {
                    const int k = lowest_bit(m);
                    const Vec3f L = I::radiance_from(scene, r[k], rng[k], pp.integ, &sums[k].rays, hits[k]) * fw[k];
                    sums[k].add(scene, pp, film, idx[k], sample, L, r[k], &hits[k]);
                }
            }
            for (u32 m = lanes; m; m &= m - 1) {
                const int k = lowest_bit(m);
                sums[k].store(scene, cam, film, idx[k], xs[k], ys[k]);
            }
        }, 2);
    }
#endif
    {
        const u64 n = (u64)cw.width * cw.height;
        return parallel_for(n, [=] HG_HD(u64 k) {
            const u32 x = cw.x0 + (u32)(k % cw.width), y = cw.y0 + (u32)(k / cw.width);
            const u64 idx = (u64)y * film.width + x;
            PixelSums sums;
            sums.clear();
            for (u32 s = 0; s < pp.spp; ++s) {
                Sampler rng = make_sampler(pp.integ.sampler, pp.seed, idx, pp.sample_offset + s);
                float fw;
                const Ray r = camera_sample_ray(cam, film, x, y, rng, &fw);
                Hit ph{-1.f, 0.f, 0.f, kInvalidPrim};  // t < 0: the integrator did not trace r (a traced hit or miss has t >= 0)
                const Vec3f L = radiance_of<I>(scene, r, rng, pp.integ, &sums.rays, film.aov ? &ph : nullptr) * fw;
                sums.add(scene, pp, film, idx, pp.sample_offset + s, L, r, ph.t >= 0.f ? &ph : nullptr);
            }
            sums.store(scene, cam, film, idx, x, y);
        }, 16);
    }
}

// ------------------------------------------------------------------ BDPT pipeline
// A shadow ray between stages, in a fixed slot per (path, light-subpath prefix).
struct ShadowItem {
    Ray ray;
    Vec3f value;  // MIS-weighted contribution if unoccluded
    u32 cell0;    // t = 1: the first cell of this path's iteration (iteration x pixels)
    float film_x, film_y;  // t = 1: the splat's film position (pixels), spread by the filter
    u32 state;    // 0 empty, 1 to test, 2 visible
    Vec3f r;      // media: the subpaths' spectral ratios (Connection::r)
    i32 medium;   // media: the medium the ray starts in
    u32 hero;     // media: the path's hero channel
    u64 key;      // media: the ratio-tracking stream (bdpt_shadow_key)
};

// Everything the stages read and write, allocated by the host for a pass
// (pipeline_layout gives the sizes). `wave` paths run through the stages at
// once. An iteration is one light and one eye subpath per pixel (the paper's
// "a light ray for each pixel"); work index g = iteration * pixels + pixel.
// Small images run several iterations per wave (a batch), large ones split an
// iteration into several waves: either way each stage launch has enough work.
struct PipelineBuffers {
    u32 wave, slots;         // work indices per wave; shadow slots per path = max(smax, 1)
    u32 paths;               // path buffer entries (paths in flight at once)
    i32 smax, tmax;          // vertex capacities per path
    BdptVertex* Y;           // wave * smax light-subpath vertices
    BdptVertex* Z;           // wave * tmax eye-subpath vertices
    u32 *ylen, *zlen;        // vertices per subpath
    LightRayState* lstate;
    EyeState* estate;
    u32 *queue, *queue_next; // path ids
    u32* alive;              // per queue entry: goes on
    u32 *flags, *offsets;    // compaction scratch, wave * slots entries
    Hit* hits;               // per queue entry
    ShadowItem* shadows;     // wave * slots
    u32* shadow_queue;       // slot ids of the shadow rays to test
    double *main, *splat;    // 3 per (iteration of the batch, pixel): camera-path values and light-path splats
    u32* cell_rays;          // per (iteration of the batch, pixel): rays traced (statistics)
    u32* cell_invalid;       // per (iteration of the batch, pixel): the camera path dropped a contribution
    u32 batch;               // iterations per batch (capacity of main, splat, cell_rays)
    ScanScratch scan;
};

struct PipelineLayout {
    size_t off[20];
    size_t bytes;
};

inline size_t align_up(size_t x) { return (x + 255) & ~size_t(255); }

// Iterations per batch for an image of `pixels` and waves of `wave` paths.
inline u32 pipeline_batch(u32 wave, u64 pixels) { return (u32)hg_max<u64>(1, wave / hg_max<u64>(pixels, 1)); }

constexpr u64 kWaveChunk = 256;  // CPU: paths per task (a chunk's working set stays in L2)

// Buffers for `paths` paths in flight and the per-pixel results of a batch.
inline PipelineLayout pipeline_layout(u32 wave, u32 paths, i32 smax, i32 tmax, u64 pixels) {
    const u64 slots = (u64)hg_max(smax, 1), P = paths;  // per-path arrays: the paths in flight
    const u64 cells = pixels * pipeline_batch(wave, pixels);
    const size_t sizes[] = {
        P * (size_t)hg_max(smax, 1) * sizeof(BdptVertex), P * (size_t)hg_max(tmax, 1) * sizeof(BdptVertex),
        P * sizeof(u32), P * sizeof(u32), P * sizeof(LightRayState), P * sizeof(EyeState),
        P * sizeof(u32), P * sizeof(u32), P * sizeof(u32),
        (P * slots + 1) * sizeof(u32), (P * slots + 1) * sizeof(u32), P * sizeof(Hit),
        P * slots * sizeof(ShadowItem), P * slots * sizeof(u32),
        3 * cells * sizeof(double), 3 * cells * sizeof(double),
        cells * sizeof(u32), cells * sizeof(u32), exclusive_scan_scratch_bytes(P * slots) + 16, 0};
    PipelineLayout l{};
    size_t o = 0;
    for (int i = 0; i < 20; ++i) { l.off[i] = o; o += align_up(sizes[i]); }
    l.bytes = o;
    return l;
}

// Work indices per wave (one launch per stage on the GPU, one task pool on the
// CPU): enough to fill the machine; on the GPU also the paths in flight.
inline u32 pipeline_wave() {
#if defined(HG_PIPELINE_WAVE)
    return HG_PIPELINE_WAVE;
#else
    return 1u << 16;
#endif
}

inline PipelineBuffers pipeline_buffers(unsigned char* base, const PipelineLayout& l, u32 wave, u32 paths, i32 smax,
                                        i32 tmax, u64 pixels) {
    PipelineBuffers b{};
    b.wave = wave; b.paths = paths; b.smax = smax; b.tmax = tmax; b.slots = (u32)hg_max(smax, 1);
    b.batch = pipeline_batch(wave, pixels);
    b.Y = (BdptVertex*)(base + l.off[0]);
    b.Z = (BdptVertex*)(base + l.off[1]);
    b.ylen = (u32*)(base + l.off[2]);
    b.zlen = (u32*)(base + l.off[3]);
    b.lstate = (LightRayState*)(base + l.off[4]);
    b.estate = (EyeState*)(base + l.off[5]);
    b.queue = (u32*)(base + l.off[6]);
    b.queue_next = (u32*)(base + l.off[7]);
    b.alive = (u32*)(base + l.off[8]);
    b.flags = (u32*)(base + l.off[9]);
    b.offsets = (u32*)(base + l.off[10]);
    b.hits = (Hit*)(base + l.off[11]);
    b.shadows = (ShadowItem*)(base + l.off[12]);
    b.shadow_queue = (u32*)(base + l.off[13]);
    b.main = (double*)(base + l.off[14]);
    b.splat = (double*)(base + l.off[15]);
    b.cell_rays = (u32*)(base + l.off[16]);
    b.cell_invalid = (u32*)(base + l.off[17]);
    b.scan.ptr = base + l.off[18];
    b.scan.bytes = l.off[19] - l.off[18];
    return b;
}

#define HG_TRY(x) do { status_t st_ = (x); if (!ok_status(st_)) return st_; } while (0)
inline bool ok_status(status_t s) { return s == kStatusOk; }

// The weight of strategy (s, t): MIS, or 1/0 for the single-strategy test mode.
HG_HD HG_INLINE float strategy_weight(const IntegratorParams& p, i32 s, i32 t, float mis) {
    if (p.flags & kBdptNoMis) return (s == p.strategy_s && t == p.strategy_t) ? 1.f : 0.f;
    return mis;
}

// A contribution to a camera path's value: added if valid (film.h valid_sample), else counted on the path,
// whose whole sample the film then drops (bdpt_pass).
HG_HD HG_INLINE void add_if_valid(EyeState* st, Vec3f v) {
    if (valid_sample(v)) st->L += v;
    else ++st->invalid;
}

// Compaction (Laine et al. 2013): out[k] = src[i] (or i) for the i with flag[i], in order.
template <class Exec>
inline status_t compact(const Exec& ex, const u32* flag, u32* offsets, const u32* src, u64 n, u32* out, u32* count) {
    *count = 0;
    if (n == 0) return kStatusOk;
    HG_TRY(ex.scan(flag, offsets, n, count));
    return ex.for_each(n, [=] HG_HD(u64 i) {
        if (flag[i]) out[offsets[i]] = src ? src[i] : (u32)i;
    });
}

// One range of a wave's paths (all of it on the GPU, a chunk per task on the
// CPU) through the light stage and the view stage: na paths whose work indices
// start at g0, using the path buffers from entry `base` on (the task's own).
template <class Exec>
inline status_t bdpt_wave(const Exec& ex, const SceneView& scene, const CameraRecord& cam, const PassParams& pp,
                          const PipelineBuffers& B, u64 g0, u64 npix, u32 sample0, u32 na, u32 base) {
    const IntegratorParams ip = pp.integ;
    const BdptLimits lim = bdpt_limits(ip);
    const u32 S = B.slots, a = base;
    const u64 seed_light = mix64(pp.seed ^ 0x6c69676874ull);  // the light subpaths' own streams
    u32* const alive = B.alive + a;
    u32* const flags = B.flags + (u64)a * S;
    u32* const offsets = B.offsets + (u64)a * S;
    Hit* const hits = B.hits + a;
    ShadowItem* const shadows = B.shadows + (u64)a * S;
    u32* const shadow_queue = B.shadow_queue + (u64)a * S;
    u32 *q_cur = B.queue + a, *q_next = B.queue_next + a;
    u32 n = 0;
    // Media or null boundaries: shadow rays pass null surfaces and carry the transmittance of the
    // media they cross (volpath.h shadow_transmittance); without either, the plain occlusion test.
    const bool vol = scene.media.count > 0 || scene.any_null;
    const bool spectral = scene.media.count > 0;

    // Test the shadow rays of the slots [0, nslots) flagged by the connect stage (view stage step 4).
    auto shadow_stage = [&](u64 nslots) -> status_t {
        u32 ns = 0;
        HG_TRY(compact(ex, flags, offsets, nullptr, nslots, shadow_queue, &ns));
        return ex.for_each(ns, [=] HG_HD(u64 q) {
            ShadowItem& it = shadows[shadow_queue[q]];
            if (!vol) {
                if (!trace_occluded(scene, it.ray)) it.state = 2;
                return;
            }
            Pcg32 rng;
            rng.seed(it.key, it.key >> 17);
            PathWeights tw = path_weights_start();
            u32 rays = 0;
            if (!shadow_transmittance(scene, it.ray, it.medium, it.hero, rng, tw, &rays)) return;
            // the strategy's one-sample spectral MIS estimate over RGB: f / p_hero / average(r_y r_z r_l)
            const Vec3f v = spectral ? it.value * tw.beta / average(it.r * tw.r_l) : it.value * tw.beta;
            if (is_black(v)) return;
            it.value = v;  // (an invalid value is counted and dropped where it is added)
            it.state = 2;
        });
    };

    // ---- light stage 1: a light ray for each pixel
    HG_TRY(ex.for_each(na, [=] HG_HD(u64 j) {
        const u32 i = a + (u32)j;
        const u64 g = g0 + j;
        LightRayState& st = B.lstate[i];
        st.rng = make_sampler(pp.integ.sampler, seed_light, g % npix, sample0 + g / npix);
        st.rays = 0;
        st.hero = scene.media.count ? bdpt_hero(pp.seed, g % npix, sample0 + g / npix) : 0u;
        B.ylen[i] = 0;
        alive[j] = 0;
        if (lim.smax < 1) return;
        BdptVertex* Y = B.Y + (u64)i * B.smax;
        bool ray = bdpt_light_start(scene, st.rng, Y, &st);
        if (scene.num_lights > 0 && Y[0].pdf_fwd > 0.f) B.ylen[i] = 1;
        alive[j] = (ray && B.ylen[i] == 1 && lim.smax >= 2) ? 1u : 0u;
    }));
    HG_TRY(compact(ex, alive, offsets, nullptr, na, q_cur, &n));
    HG_TRY(ex.for_each(n, [=] HG_HD(u64 q) { q_cur[q] += a; }));  // range-local index -> path buffer entry
    while (n > 0) {
        const u32* Q = q_cur;
        // ---- light stage 2: intersect
        HG_TRY(ex.for_each(n, [=] HG_HD(u64 q) {
            LightRayState& st = B.lstate[Q[q]];
            ++st.rays;
            trace_closest(scene, st.ray, &hits[q]);
        }));
        // ---- light stage 3: store the vertex, generate the secondary ray or end the path
        HG_TRY(ex.for_each(n, [=] HG_HD(u64 q) {
            const u32 id = Q[q];
            const bool found = hits[q].prim != kInvalidPrim;
            alive[q] = bdpt_light_hit(scene, found, hits[q], B.Y + (u64)id * B.smax, &B.ylen[id], &B.lstate[id], ip, lim) ? 1u : 0u;
        }));
        // ---- light stage 4: loop over the rays that go on
        HG_TRY(compact(ex, alive, offsets, Q, n, q_next, &n));
        u32* tmp = q_cur; q_cur = q_next; q_next = tmp;
    }

    // ---- view stage 1: primary rays and the camera vertex z_0
    HG_TRY(ex.for_each(na, [=] HG_HD(u64 j) {
        const u32 i = a + (u32)j;
        const u64 g = g0 + j, pix = g % npix;
        EyeState& st = B.estate[i];
        st.rng = make_sampler(pp.integ.sampler, pp.seed, pix, sample0 + g / npix);
        st.rays = 0;
        st.invalid = 0;
        st.medium = scene.camera_medium;
        st.hero = scene.media.count ? bdpt_hero(pp.seed, pix, sample0 + g / npix) : 0u;
        bdpt_eye_start(cam, (u32)(pix % cam.width), (u32)(pix / cam.width), B.Z + (u64)i * B.tmax, &st);
        B.zlen[i] = 1;
        alive[j] = lim.tmax >= 2 ? 1u : 0u;
    }));
    if (lim.smax >= 1) {
        // ---- view stage 3-5 at z_0: the camera connected to every light-path
        // prefix (t = 1), splatted to the pixel it sees the light vertex in
        HG_TRY(ex.for_each((u64)na * S, [=] HG_HD(u64 slot) {
            const u32 i = a + (u32)(slot / S);
            const i32 sv = (i32)(slot % S) + 1;
            ShadowItem& it = shadows[slot];
            it.state = 0;
            flags[slot] = 0;
            if (sv > (i32)B.ylen[i]) return;
            float mis;
            Connection c = bdpt_connect_t1(scene, cam, B.Y + (u64)i * B.smax, sv, B.Z + (u64)i * B.tmax, lim, &mis);
            float w = c.valid ? strategy_weight(ip, sv, 1, mis) : 0.f;
            if (!(w > 0.f)) return;
            // the splat goes to the seen pixel of this path's own iteration
            const u64 g = g0 + slot / S;
            it.ray = c.shadow; it.value = c.value * w; it.cell0 = (u32)((g / npix) * npix);
            it.film_x = c.film_x; it.film_y = c.film_y;
            it.r = c.r; it.medium = c.medium; it.hero = B.lstate[i].hero;
            it.key = bdpt_shadow_key(pp.seed, g % npix, sample0 + g / npix, 1, sv);
            it.state = 1;
            flags[slot] = 1;
        }));
        HG_TRY(shadow_stage((u64)na * S));
        HG_TRY(ex.for_each(na, [=] HG_HD(u64 j) {
            EyeState& st = B.estate[a + j];
            for (u32 k = 0; k < S; ++k) {
                const ShadowItem& it = shadows[j * S + k];
                if (it.state == 0) continue;
                ++st.rays;
                if (it.state != 2) continue;
                if (!valid_sample(it.value)) { ++st.invalid; continue; }  // dropped, and with it this path's sample
                filter_splat(cam, it.film_x, it.film_y, [&](u32 pixel, float fw) {
                    const u64 cell = (u64)it.cell0 + pixel;
                    for (int c = 0; c < 3; ++c) atomic_add(&B.splat[3 * cell + c], (double)(it.value[c] * fw));
                });
            }
        }));
    }
    HG_TRY(compact(ex, alive, offsets, nullptr, na, q_cur, &n));
    HG_TRY(ex.for_each(n, [=] HG_HD(u64 q) { q_cur[q] += a; }));
    while (n > 0) {
        const u32* Q = q_cur;
        // ---- view stage 2: intersect
        HG_TRY(ex.for_each(n, [=] HG_HD(u64 q) {
            EyeState& st = B.estate[Q[q]];
            ++st.rays;
            trace_closest(scene, st.ray, &hits[q]);
        }));
        // ---- the new eye vertex, the emission it sees (s = 0) and its secondary ray (step 6)
        HG_TRY(ex.for_each(n, [=] HG_HD(u64 q) {
            const u32 id = Q[q];
            BdptVertex* Z = B.Z + (u64)id * B.tmax;
            EyeState& st = B.estate[id];
            const Hit h = hits[q];
            alive[q] = bdpt_eye_hit(scene, h.prim != kInvalidPrim, h, Z, &B.zlen[id], &st, ip, lim) ? 1u : 0u;
            if (!st.fresh) return;  // a null boundary passed (or absorbed in a medium): no new vertex
            const i32 t = (i32)B.zlen[id];
            float mis;
            Vec3f c = bdpt_connect_s0(scene, Z, t, lim, &mis);
            float w = strategy_weight(ip, 0, t, mis);
            if (w > 0.f) add_if_valid(&st, c * w);
        }));
        // ---- view stage 3: connect the vertex to every light-path prefix
        HG_TRY(ex.for_each((u64)n * S, [=] HG_HD(u64 slot) {
            const u32 q = (u32)(slot / S);
            const i32 sv = (i32)(slot % S) + 1;
            const u32 id = Q[q];
            ShadowItem& it = shadows[slot];
            it.state = 0;
            flags[slot] = 0;
            const i32 t = (i32)B.zlen[id];
            if (!B.estate[id].fresh || sv + t - 1 > lim.max_depth) return;
            const BdptVertex* Z = B.Z + (u64)id * B.tmax;
            float mis = 0.f;
            Connection c;
            if (sv == 1) {
                const EyeState& st = B.estate[id];
                c = bdpt_connect_s1(scene, Z, t, lim, st.u_light[0], {st.u_light[1], st.u_light[2]}, &mis);
            } else {
                if (sv > (i32)B.ylen[id]) return;
                c = bdpt_connect_st(scene, B.Y + (u64)id * B.smax, sv, Z, t, lim, &mis);
            }
            float w = c.valid ? strategy_weight(ip, sv, t, mis) : 0.f;
            if (!(w > 0.f)) return;
            it.ray = c.shadow; it.value = c.value * w; it.state = 1;
            it.r = c.r; it.medium = c.medium; it.hero = B.estate[id].hero;
            const u64 g = g0 + (id - a);
            it.key = bdpt_shadow_key(pp.seed, g % npix, sample0 + g / npix, t, sv);
            flags[slot] = 1;
        }));
        // ---- view stage 4: test the shadow rays
        HG_TRY(shadow_stage((u64)n * S));
        // ---- view stage 5: add the contributions (in slot order: deterministic)
        HG_TRY(ex.for_each(n, [=] HG_HD(u64 q) {
            EyeState& st = B.estate[Q[q]];
            for (u32 k = 0; k < S; ++k) {
                const ShadowItem& it = shadows[q * S + k];
                if (it.state == 0) continue;
                ++st.rays;
                if (it.state == 2) add_if_valid(&st, it.value);
            }
        }));
        // ---- view stage 7: loop over the eye subpaths that go on
        HG_TRY(compact(ex, alive, offsets, Q, n, q_next, &n));
        u32* tmp = q_cur; q_cur = q_next; q_next = tmp;
    }
    return ex.for_each(na, [=] HG_HD(u64 j) {
        const u32 i = a + (u32)j;
        const u64 g = g0 + j;
        Vec3f L = B.estate[i].L;
        B.main[3 * g] = L.x; B.main[3 * g + 1] = L.y; B.main[3 * g + 2] = L.z;
        B.cell_rays[g] = B.estate[i].rays + B.lstate[i].rays;
        B.cell_invalid[g] = B.estate[i].invalid;
    });
}

// A template (of nothing) so that only the unit that instantiates BDPT compiles its stages: the device
// lambdas of a plain inline function become kernels in every unit that includes this file. (nvcc's
// extended lambdas need the enclosing template's parameters named.)
template <int kUnused = 0>
inline status_t bdpt_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, const PassParams& pp,
                          const PipelineBuffers& b) {
    const u64 npix = (u64)film.width * film.height;
    const PipelineBuffers B = b;
    HG_TRY(parallel_for(3 * npix * b.batch, [=] HG_HD(u64 i) { B.splat[i] = 0.0; }, 1024));
    HG_TRY(parallel_for(npix, [=] HG_HD(u64 i) { film.rays[i] = 0; film.invalid[i] = 0; }, 1024));
    for (u32 it0 = 0; it0 < pp.spp; it0 += b.batch) {
        const u32 nb = hg_min(b.batch, pp.spp - it0);  // iterations in this batch
        const u64 cells = npix * nb;                   // work indices g = iteration * npix + pixel
        const u32 sample0 = pp.sample_offset + it0;
        for (u64 w0 = 0; w0 < cells; w0 += b.wave) {
            const u32 wn = (u32)hg_min<u64>(b.wave, cells - w0);
            HG_TRY(for_each_chunk(wn, kWaveChunk, b.scan, [&](const auto& ex, u64 ca, u64 cb, u64 slot) {
                return bdpt_wave(ex, scene, cam, pp, B, w0 + ca, npix, sample0, (u32)(cb - ca), (u32)(slot * kWaveChunk));
            }));
        }
        // ---- each iteration's sample per pixel: its camera path plus the splats
        // it received, added in iteration order (deterministic). A sample whose camera path dropped an
        // invalid contribution, or whose value is invalid (film.h valid_sample), is counted and adds nothing.
        const u32 inject = pp.inject_invalid;
        const PassParams pq = pp;
        HG_TRY(parallel_for(npix, [=] HG_HD(u64 pix) {
            double aov[kAovChannels] = {0, 0, 0, 0, 0, 0, 0};
            for (u32 k = 0; k < nb; ++k) {
                const u64 g = k * npix + pix;
                film.rays[pix] += B.cell_rays[g];
                double d[3];
                for (int c = 0; c < 3; ++c) {
                    d[c] = B.main[3 * g + c] + B.splat[3 * g + c];
                    B.splat[3 * g + c] = 0.0;
                }
                const Vec3f v = inject_invalid_sample(vec3((float)d[0], (float)d[1], (float)d[2]), pix, sample0 + k, inject);
                if (B.cell_invalid[g] || !valid_sample(v)) { ++film.invalid[pix]; continue; }
                for (int c = 0; c < 3; ++c) {
                    exact_add(film.sum[3 * pix + c], exact_from_double(d[c]));
                    film.sumsq[3 * pix + c] += d[c] * d[c];
                }
                if (film.aov) {
                    // the AOVs of the sample's camera ray: bdpt_eye_start's, from the first numbers of the eye
                    // subpath's stream (the filter sample), so the walk sees the ray the eye subpath started on
                    Sampler rng = make_sampler(pq.integ.sampler, pq.seed, pix, sample0 + k);
                    const Vec2f uf = rng.next_2d();
                    float fw;
                    const Vec2f f = filter_sample(cam, (u32)(pix % cam.width), (u32)(pix / cam.width), uf.x, uf.y, &fw);
                    add_aov_sample(scene, pq, pix, sample0 + k, camera_ray(cam, f.x / cam.width, f.y / cam.height), aov);
                }
            }
            if (film.aov)
                for (u32 c = 0; c < kAovChannels; ++c) film.aov[kAovChannels * pix + c] += aov[c];
        }, 256));
    }
    if (film.prim_id)
        HG_TRY(parallel_for(npix, [=] HG_HD(u64 pix) {
            film.prim_id[pix] = pixel_centre_prim(scene, cam, (u32)(pix % cam.width), (u32)(pix / cam.width));
        }, 256));
    return kStatusOk;
}
#undef HG_TRY

// Integrators that run as the pipeline's stages (BDPT: light and view stages with queues) say
// so with kStages; the others are megakernels over their radiance().
template <class I, class = void> struct RunsAsStages : std::false_type {};
template <class I> struct RunsAsStages<I, std::void_t<decltype(I::kStages)>> : std::bool_constant<I::kStages> {};

// The pass of the registry's integrator K: its megakernel, or BDPT's stages (which need the
// pipeline buffers). Each K is explicitly instantiated in its own translation unit
// (render_cpu_pass.cpp / render_cuda_pass.cu, compiled once per registered integrator: CMakeLists.txt
// makes those units from gen_registry.py's list), so a backend's kernels compile in parallel. A unit
// that only dispatches defines HG_PASSES_ELSEWHERE and sees the declaration alone. The CPU's pass
// units form a library of their own, which exports them (HG_PASS_EXPORT, render_cpu.h).
template <u32 K>
HG_PASS_EXPORT status_t integrator_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, const PassParams& pp,
                                        const PipelineBuffers* b);
#if !defined(HG_PASSES_ELSEWHERE)
template <u32 K>
status_t integrator_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, const PassParams& pp,
                         const PipelineBuffers* b) {
    using I = typename IntegratorOf<K>::type;
    if constexpr (RunsAsStages<I>::value) return bdpt_pass(scene, cam, film, pp, *b);
    else return megakernel_pass<I>(scene, cam, film, pp);
}
#endif
#if defined(HG_INTEGRATOR_UNITS)  // the dispatching unit: CMake made one pass unit per integrator
static_assert(HG_INTEGRATOR_UNITS == kIntegratorTypeCount,
              "the integrator registry changed since CMake made the pass units: re-run cmake");
#endif

// The pass for integrator pp.integ.type, found through the integrator registry (each type's
// HG_REGISTER line): no list of types here. The host checks the type first
// (Renderer::render_pass); an unknown one still never falls back to another.
template <u32 K = 0>
inline status_t render_pass(const SceneView& scene, const CameraRecord& cam, FilmView film, const PassParams& pp,
                            const PipelineBuffers* b) {
    if constexpr (K == kIntegratorTypeCount) {
        return kStatusBadArgument;
    } else {
        if (pp.integ.type != K) return render_pass<K + 1>(scene, cam, film, pp, b);
        return integrator_pass<K>(scene, cam, film, pp, b);
    }
}

}  // namespace hg::HG_BACKEND
