// One render pass on a backend (render_api.h), and batch ray queries.
#include <omp.h>
#include "bindings/options.h"
#include "renderer/renderer.h"
#include "hybridgi/integrators/bdpt.h"

namespace hg::bind {

nb::dict Renderer::render_pass(nb::dict settings) {
    Fields f(settings, "render_pass settings");
    const u32 spp = f.get<u32>("spp");
    const u64 seed = f.get<u64>("seed");
    const i32 max_depth = f.get<i32>("max_depth"), rr_depth = f.get<i32>("rr_depth");
    const int threads = f.get<i32>("threads", 0);
    const std::string device = f.get<std::string>("device", "cpu");
    const u32 path_flags = f.get<u32>("path_flags", 0u);
    const std::string integrator = f.get<std::string>("integrator", "path");
    const i32 light_length = f.get<i32>("light_length", -1), eye_length = f.get<i32>("eye_length", -1);
    const std::string mis = f.get<std::string>("mis", "power");
    const std::optional<std::pair<i32, i32>> strategy = f.maybe<std::pair<i32, i32>>("strategy");
    const bool aovs = f.get<bool>("aovs", false);
    const std::string sampler = f.get<std::string>("sampler", "independent");
    const float step = f.get<float>("step", 0.5f);
    const u32 sample_offset = f.get<u32>("sample_offset", spp_);
    const std::optional<std::vector<u32>> crop_arg = f.maybe<std::vector<u32>>("crop");
    f.done();
    // What the user sets (spp, depths, lengths, the strategy hook) Python checks, naming the
    // option (render.py, scene/graph.py, scene/integrators/); the core keeps the name lookups and the checks
    // that protect memory (docs/contributing.md, "Where input is checked").
    require(view_.positions != nullptr || view_.num_tris == 0, "no scene set");
    require(cam_.width > 0, "no camera set");
    IntegratorParams ip{};
    ip.type = kIntegratorTypeCount;
    std::string names;
    for (u32 t = 0; t < kIntegratorTypeCount; ++t) {
        if (integrator == kIntegratorNames[t].name) ip.type = kIntegratorNames[t].tag;
        names += std::string(t ? ", '" : "'") + kIntegratorNames[t].name + "'";
    }
    require(ip.type < kIntegratorTypeCount, "integrator must be one of " + names + ", got '" + integrator + "'");
    const u32 mis_flag = option_value(kMisOptions, mis, "mis");
    ip.sampler = option_value(kSamplerOptions, sampler, "sampler");
    ip.max_depth = max_depth; ip.rr_depth = rr_depth; ip.light_length = light_length; ip.eye_length = eye_length;
    ip.flags = path_flags | mis_flag;
    // Numerical safety: a dvr step that is not positive and finite would march forever or not at all.
    require(step > 0.f && step < kInf, "step must be a positive number of voxels");
    ip.step = step;
    if (ip.type == kIntegratorBdpt) {
        // Memory: the pipeline's vertex arrays hold max_depth + 1 vertices per path, and an eye subpath of no
        // vertex would leave its paths sharing one slot.
        require(max_depth >= 1 && max_depth <= kBdptMaxDepth,
                "bdpt needs a finite max_depth in 1.." + std::to_string(kBdptMaxDepth) + " (it stores every path vertex)");
        require(eye_length != 0, "bdpt eye_length must be -1 or >= 1 (the camera vertex is stored)");
        // Numerical safety: light tracing maps points to pixels through the inverse (transposed) camera rotation;
        // a singular to_world would splat NaN. Python reports it first (scene/integrators/bdpt.py).
        const float* m = cam_.to_world;
        float worst = 0.f;
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) {
                float d = m[a] * m[b] + m[4 + a] * m[4 + b] + m[8 + a] * m[8 + b];
                worst = std::max(worst, std::fabs(d - (a == b ? 1.f : 0.f)));
            }
        require(worst < 1e-3f, "bdpt needs a camera to_world without scale or shear (a rotation, possibly mirrored)");
    }
    if (strategy) {
        ip.flags |= kBdptNoMis;
        ip.strategy_s = strategy->first; ip.strategy_t = strategy->second;
    }
    const size_t np = (size_t)cam_.width * cam_.height;
    CropWindow crop{0, 0, cam_.width, cam_.height};
    if (crop_arg) {
        // Memory: the window indexes the film. Python checks it against the camera first, naming the field.
        const std::vector<u32>& c = *crop_arg;
        require(c.size() == 4 && c[2] >= 1 && c[3] >= 1 && (u64)c[0] + c[2] <= cam_.width && (u64)c[1] + c[3] <= cam_.height,
                "crop must be (x, y, width, height) inside the film");
        // BDPT's light paths splat anywhere on the film, one per pixel of the whole image: it has no tiles.
        require(ip.type != kIntegratorBdpt, "bdpt renders the whole film (its light paths reach any pixel): no crop");
        crop = CropWindow{c[0], c[1], c[2], c[3]};
        std::fill(rays_.begin(), rays_.end(), 0u);  // the last pass's counts, for its window only
        std::fill(invalid_.begin(), invalid_.end(), 0u);
    }
    // Memory: the sample index of a pass's last sample must not wrap (the sampler keys streams by it).
    require((u64)sample_offset + spp <= 0xffffffffull, "sample_offset + spp must stay below 2^32");
    if (aovs) {
        // Any integrator: both drivers add the aux walk (integrators/aov.h).
        if (aov_.size() != kAovChannels * np) {
            reserve_memory(false, "the AOVs of a " + std::to_string(cam_.width) + "x" + std::to_string(cam_.height) + " film",
                           {{"AOVs", mem_mul(np, kAovBytesPerPixel)}});
            aov_.assign(kAovChannels * np, 0.0); prim_.assign(np, -1); aov_count_.assign(np, 0u);
        }
    }
    FilmView film{sum_.data(), sumsq_.data(), rays_.data(), cam_.width, cam_.height,
                  aovs ? aov_.data() : nullptr, aovs ? prim_.data() : nullptr, invalid_.data()};
    const std::string pass_name = "a " + integrator + " pass on a " + std::to_string(cam_.width) + "x" +
                                  std::to_string(cam_.height) + " film";
    char err[512] = {0};
    auto t0 = std::chrono::steady_clock::now();
    if (device == "cpu") {
        ensure_host_bvh(false);
        if (cw_deferred_) attach_traversal();
        cpu::set_num_threads(threads);
        // Memory: BDPT's vertex arrays, queues and per-pixel batch sums (pipeline_layout), before the arena grows.
        if (ip.type == kIntegratorBdpt)
            reserve_memory(false, pass_name, {{"BDPT pipeline", std::max<u64>(arena_.bytes, cpu_pipeline_bytes(ip, np))}});
        nb::gil_scoped_release nogil;
        if (!cpu_render_pass(view_, cam_, film, seed, sample_offset, spp, ip, crop, arena_, inject_invalid_))
            throw std::invalid_argument("integrator type " + std::to_string(ip.type) + " is not an integrator of this build");
    } else if (device == "cuda") {
        bool ok;
        // Memory on the host: the pass's copies of the device sums.
        reserve_memory(false, pass_name, {{"CUDA host copies", mem_mul(np, kCudaCopyBytesPerPixel + (aovs ? 56 : 0))}});
        {
            nb::gil_scoped_release nogil;
            if (!cuda_) cuda_ = cuda_create();
            ok = cuda_ != nullptr;
            if (!ok) snprintf(err, sizeof err, "hybridgi was built without CUDA");
            if (ok) {
                // Memory on the device: the scene's copies, the BVH, the film and BDPT's pipeline, against
                // cudaMemGetInfo's free bytes and the limit, before any of it is allocated.
                u64 scene = 0, free_b = 0;
                for (int a = 0; a < kSceneArrayCount; ++a) scene += host_bytes_[a];
                const bool known = cuda_memory_free(cuda_, &free_b);
                reserve_memory(true, pass_name,
                               {{"scene copies", scene},
                                {"BVH", on_gpu() ? bvh_bytes_estimate(bvh_prim_count_) : 0},
                                {"film", mem_mul(np, kDeviceFilmBytesPerPixel + (aovs ? kDeviceAovBytesPerPixel : 0))},
                                {"BDPT pipeline", ip.type == kIntegratorBdpt ? cuda_pipeline_bytes(ip, np) : 0}},
                               free_b, known);
            }
            if (ok && device_bvh() && !on_gpu()) ensure_host_bvh(false);  // "cpu-device": upload its host copy
            if (ok && cuda_dirty_) {
                UploadPlan plan = make_upload_plan();
                u64 bytes = 0;
                ok = cuda_upload_scene(cuda_, view_, sizes_, plan, &bytes, err, sizeof err);
                if (ok) uploaded_ = plan, last_upload_bytes_ = bytes + geometry_bytes_, geometry_bytes_ = 0, upload_done();
            }
            if (ok) cuda_dirty_ = false;
            if (ok) ok = cuda_render_pass(cuda_, cam_, film, seed, sample_offset, spp, ip, crop, inject_invalid_, err, sizeof err);
        }
        if (!ok) throw std::runtime_error(std::string("CUDA: ") + err);
    } else {
        throw std::invalid_argument("device must be 'cpu' or 'cuda'");
    }
    if (aovs) {
        aov_spp_ += spp;
        for (u32 y = crop.y0; y < crop.y0 + crop.height; ++y)
            for (u32 x = crop.x0; x < crop.x0 + crop.width; ++x) aov_count_[(size_t)y * cam_.width + x] += spp;
    }
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    spp_ = std::max(spp_, sample_offset + spp);
    for (u32 y = crop.y0; y < crop.y0 + crop.height; ++y)
        for (u32 x = crop.x0; x < crop.x0 + crop.width; ++x) count_[(size_t)y * cam_.width + x] += spp;
    u64 rays = 0;
    for (u32 r : rays_) rays += r;
    // The pass's invalid samples (per pixel, written by each work item without contention), reduced in a fixed order.
    const u32* bad = invalid_.data();
    const u64 invalid = cpu::parallel_reduce<u64>(
        invalid_.size(), 0ull, [=](u64 b, u64 e) { u64 k = 0; for (u64 i = b; i < e; ++i) k += bad[i]; return k; },
        [](u64 x, u64 y) { return x + y; });
    nb::dict st;
    st["invalid_samples"] = invalid;
    st["time_s"] = secs;
    st["rays"] = rays;
    st["samples"] = (u64)cam_.width * cam_.height * spp;
    const char* tnote = "";
    st["traversal"] = device == "cuda" ? cuda_traversal(cuda_, &tnote) : (view_.bvh.cw_nodes ? "cwbvh" : "wide");
    st["traversal_note"] = device == "cuda" ? std::string(tnote) : cw_note_;
    return st;
}

// coherent: groups of kPacketSize consecutive rays are traced as packets (bvh/packet.h).
nb::tuple Renderer::intersect(In<float> o, In<float> d, In<float> tmax, bool coherent) const {
    ensure_host_bvh(false);
    const RayArrays rays = ray_arrays(o, d, tmax);
    const Vec3f* O = rays.o;
    const Vec3f* D = rays.d;
    const size_t n = rays.n;
    std::vector<float> t(n), b1(n), b2(n); std::vector<int64_t> prim(n);
    const float* TM = tmax.data();
    {
        nb::gil_scoped_release nogil;
        auto put = [&](size_t i, bool ok, const Hit& h) {
            t[i] = ok ? h.t : kInf; b1[i] = ok ? h.b1 : 0.f; b2[i] = ok ? h.b2 : 0.f;
            prim[i] = ok ? (int64_t)h.prim : -1;
        };
        if (coherent) {
            cpu::parallel_for((n + kPacketSize - 1) / kPacketSize, [&](uint64_t q) {
                const RayPacket pk = RayPacket::of(O, D, TM, n, q * kPacketSize);
                Hit hits[kPacketSize];
                trace_closest_packet(view_, pk, hits);
                for (int k = 0; k < kPacketSize && q * kPacketSize + k < n; ++k)
                    put(q * kPacketSize + k, hits[k].prim != kInvalidPrim, hits[k]);
            }, 32);
        } else {
            cpu::parallel_for(n, [&](uint64_t i) {
                Hit h;
                const bool ok = trace_closest(view_, Ray{O[i], D[i], TM[i]}, &h);
                put(i, ok, h);
            }, 256);
        }
    }
    return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}),
                          make_array(std::move(b1), {n}), make_array(std::move(b2), {n}));
}

Out<bool> Renderer::occluded(In<float> o, In<float> d, In<float> tmax, bool coherent) const {
    ensure_host_bvh(false);
    const RayArrays rays = ray_arrays(o, d, tmax);
    const Vec3f* O = rays.o;
    const Vec3f* D = rays.d;
    const size_t n = rays.n;
    std::vector<uint8_t> hit(n);
    const float* TM = tmax.data();
    {
        nb::gil_scoped_release nogil;
        if (coherent) {
            cpu::parallel_for((n + kPacketSize - 1) / kPacketSize, [&](uint64_t q) {
                const u32 occ = trace_occluded_packet(view_, RayPacket::of(O, D, TM, n, q * kPacketSize));
                for (int k = 0; k < kPacketSize && q * kPacketSize + k < n; ++k) hit[q * kPacketSize + k] = (occ >> k) & 1u;
            }, 32);
        } else {
            cpu::parallel_for(n, [&](uint64_t i) { hit[i] = trace_occluded(view_, Ray{O[i], D[i], TM[i]}) ? 1 : 0; }, 256);
        }
    }
    std::vector<bool> dummy;
    auto* heap = new std::vector<uint8_t>(std::move(hit));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<uint8_t>*>(p); });
    return Out<bool>(reinterpret_cast<bool*>(heap->data()), {n}, owner);
}

}  // namespace hg::bind
