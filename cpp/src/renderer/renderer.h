// The renderer behind _core.Renderer: the scene's device data, its BVH, the
// film, and the device copy. One class, its parts one file each (named at
// each group below); the light setup is free functions (light_setup.h).
#pragma once
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <initializer_list>
#include <map>
#include <stdexcept>
#include <optional>
#include <string>
#include <vector>

#include "bindings/common.h"
#include "hybridgi/bvh/build.h"
#include "hybridgi/bvh/collapse.h"
#include "hybridgi/bvh/cwbvh.h"
#include "hybridgi/bvh/refit.h"
#include "hybridgi/shapes/trace.h"
#include "render_api.h"

namespace hg::bind {

// ---- memory budget (memory_budget.cpp)
// An allocation the budget refused: the message gives what it needs, the limit or the free memory, and
// the largest part. Bound as _core.MemoryLimitError (a MemoryError); hybridgi.errors.MemoryLimitError in Python.
struct MemoryLimitError : std::runtime_error {
    using std::runtime_error::runtime_error;
};
struct HostMemory {
    u64 bytes = 0;
    bool known = false;
    const char* source = "";
};
// What the host can still allocate: /proc/meminfo's MemAvailable, or less where a cgroup v2 limit is nearer.
HostMemory host_memory_available();
// The BVH build and its trees for `prims` primitives (bytes, an upper estimate).
u64 bvh_bytes_estimate(u64 prims);
u64 mem_mul(u64 a, u64 b);  // saturating
constexpr const char* kSceneArraysPart = "scene arrays";
// Host bytes per pixel: the film (exact sums 3 x 16, squared sums 3 x 8, sample, ray and invalid counts 3 x 4),
// a readout (image or variance, 3 x 4 each, both at once), the AOVs (7 doubles, an id and a sample count, and
// their readout),
// and a CUDA pass's host copies of the device sums (3 x 16 + 3 x 8).
constexpr u64 kFilmBytesPerPixel = 84, kReadoutBytesPerPixel = 24, kAovBytesPerPixel = 64 + 36, kCudaCopyBytesPerPixel = 72;
// Device bytes per pixel: the film (sums, squared sums, ray and invalid counts) and the AOVs.
constexpr u64 kDeviceFilmBytesPerPixel = 80, kDeviceAovBytesPerPixel = 60;

class Renderer {
public:
    ~Renderer() { cuda_destroy(cuda_); }
    u32 spp() const { return spp_; }

    // ---- scene upload and validation (scene_upload.cpp)
    // The scene's arrays by name (kSceneArrayNames, render_api.h): positions (V, 3),
    // normals and uvs (optional), indices (T, 3), tri_material, tri_light,
    // materials, components, textures and lights (record bytes, uint8), texels,
    // light_tris, shapes and shape_data (optional). Arrays are used in place.
    nb::dict set_scene(nb::dict arrays, const std::string& light_selection, int threads);

    // ---- camera, film and AOVs (film.cpp)
    void set_camera(In<double> to_world, float tan_half_x, float tan_half_y, u32 width, u32 height,
                    const std::string& filter, float radius, float stddev);
    void reset();
    // Mean AOVs of the passes with AOVs since the film restarted (any integrator: integrators/aov.h):
    // depth (H, W), normal and albedo (H, W, 3); what the pixel centre sees: prim_id (H, W) the
    // triangle or -1, shape_id (H, W) the shape record or -1.
    nb::dict aovs() const;
    // Samples per pixel in the AOV sums (0 before any pass with AOVs).
    u32 aov_spp() const { return aov_spp_; }
    Out<float> image() const;
    // The film's raw state, for exact merges (cluster batches, tiles) and checkpoints: the exact sums
    // (film/exact_sum.h) as sum_hi (H, W, 3) int64 and sum_lo (H, W, 3) uint64, sumsq (H, W, 3) float64,
    // count (H, W) uint32 samples per pixel, spp the samples of every pass (the next default sample offset).
    nb::dict film_sums() const;
    void set_film_sums(In<int64_t> hi, In<uint64_t> lo, In<double> sumsq, In<uint32_t> count, u32 spp);
    // Per-pixel variance of the mean (sample variance / n).
    Out<float> variance() const;

    // ---- passes and ray queries (render.cpp)
    // One pass, settings by name: spp, seed, max_depth, rr_depth (required);
    // threads (0), device ("cpu"), path_flags (0), integrator ("path"),
    // light_length and eye_length (-1), mis ("power"), strategy ((s, t) or None),
    // aovs (False), sampler ("independent").
    nb::dict render_pass(nb::dict settings);
    // Batch ray queries for tests and tools.
    nb::tuple intersect(In<float> o, In<float> d, In<float> tmax, bool coherent = false) const;
    Out<bool> occluded(In<float> o, In<float> d, In<float> tmax, bool coherent = false) const;

    // ---- memory budget (memory_budget.cpp)
    // Total bytes the renderer may hold on the host, and on the device, 0 = no limit (only the free memory).
    void set_memory_limit(u64 bytes) { memory_limit_ = bytes; }
    // The estimate the budget keeps: host and device parts (bytes by name), their totals, the limit, and the
    // host memory available now (None where unknown).
    nb::dict memory() const;
    // Test hook (_core.testing.inject_invalid): every `period`-th sample becomes invalid (film.h); 0 = off.
    void set_inject_invalid(u32 period) { inject_invalid_ = period; }
    // Test hook (_core.testing.set_available_memory): the host memory this renderer's budget sees as free
    // (bytes), instead of MemAvailable; -1 = the machine's again.
    void set_available_memory(long long bytes) { available_override_ = bytes; }

    // ---- BVH manager: policy, build or refit, traversal choice (bvh_manager.cpp)
    // How set_scene makes the BVH: builder "binned" | "sbvh" | "ploc"; update "auto"
    // (refit when the topology is unchanged, rebuild when the refit tree's SAH
    // cost exceeds refit_limit x the last build's), "refit" (always refit when
    // possible) or "rebuild"; device "cpu" or "cuda" (the PLOC kernels on the GPU).
    void set_bvh_options(const std::string& builder, const std::string& update, float refit_limit,
                         const std::string& device, int ploc_radius, int morton_bits);
    // Which traversal the kernels use: "wide" (bvh/traverse.h: the CPU's AVX
    // BVH8) or "cwbvh" (bvh/cwbvh_traverse.h: compressed nodes, the GPU-style
    // traversal), for renders on `device` ("cpu": the host view, which ray
    // queries also use; "cuda": the device builds its compressed tree from the
    // uploaded wide tree, the host view stays wide).
    void set_traversal(const std::string& traversal, const std::string& device);

    // ---- device mirror: what the CUDA copy needs uploaded (device_mirror.cpp)
    // What changed in the next set_scene's arrays, for the device copy: per array
    // name True (all of it), False (unchanged) or (K, 2) uint64 [begin, end) rows.
    // Arrays not named count as all changed.
    void set_dirty(nb::dict d);
    // The copies the next CUDA upload would make (the same plan the CUDA path follows).
    nb::dict upload_plan() const;

    // ---- test hooks, bound as functions of _core.testing that take the renderer
    // first: members because they read its private state (view, trees, camera).
    // On the BVH and surfaces (bindings/testing_bvh.cpp):
    // The BVH depth limit (BuildConfig::max_depth, default 60, below the
    // traversal stack). The binned builder makes leaves there; a deeper PLOC
    // tree is replaced by a binned one (build.h, and the device path in
    // bvh_manager.cpp), a fallback no real scene reaches at 60. Takes effect at
    // the next build. (Defined in bvh_manager.cpp.)
    void set_bvh_max_depth(int depth);
    // As after a successful CUDA upload: the device copy counts as current.
    void mark_uploaded() { upload_done(); }
    // Test hook: closest hits (t, prim, b1, b2), any-hit flags and the number of
    // rays whose node-group stack overflowed (they fell back to the wide
    // traversal), on this scene's tree with `traversal` "wide" or "cwbvh" and a
    // compressed-traversal stack of `stack` entries (2 or the default 32),
    // whatever set_traversal chose. One thread, rays in order.
    nb::tuple trace_test(In<float> o, In<float> d, In<float> tmax, const std::string& traversal, int stack);
    // Test hook: the compressed tree of this scene's wide tree with the raw
    // inputs, for independent checks in Python: cw nodes (N, 80) and blocks
    // (B, 160) as bytes, wide nodes (N, 256) and blocks (B', 160) as bytes, the
    // new index of every wide node and its slot permutation (4 bits per slot).
    nb::dict cwbvh_arrays(int threads);
    // Closest hits with their surfaces (any primitive kind), for geometry tests:
    // t, prim (-1: miss), p (N,3), geometric normal (N,3), uv (N,2).
    nb::tuple surfaces(In<float> o, In<float> d, In<float> tmax) const;
    // dp/du and dp/dv (world, N x 3 each) at the closest hits, zero on misses or
    // where a mesh has no uv tangents: tests of the shapes' parametrisations.
    nb::tuple tangents(In<float> o, In<float> d, In<float> tmax) const;
    // BVH as arrays: nodes (N, 8) float32 view of BvhNode, prim_index (P,).
    nb::tuple bvh_arrays() const;
    nb::tuple wide_arrays() const;

    // On lights and BDPT (bindings/testing_lights.cpp):
    // Light sampling from a point, for chi-square tests: returns (wi, pdf, light index).
    nb::tuple sample_lights(In<float> x, In<float> u) const;
    // (N, lights) of 1 or 0: light k wholly below the plane through x[i] with normal n[i] (light_below_plane).
    Out<float> lights_below_plane(In<float> x, In<float> n) const;  // 1 or 0
    // Solid-angle pdf (selection included) that sample_lights picks the emitter
    // seen from x along w (first hit), 0 where the ray meets no emitter: the
    // density the chi-square and pdf-consistency tests check sample_lights against.
    Out<float> light_pdfs_along(In<float> x, In<float> w) const;
    // Light samples for the pdf-consistency, chi-square and power tests: points x (N, 3),
    // u (N, 3) = (u_select, u1, u2). k < 0: the light is chosen by p_L(k) (pdf includes
    // it, as sample_light); k >= 0: light k alone (the `all` mode's sample_light_k).
    nb::dict light_samples(In<float> x, In<float> u, int k) const;
    // light_pdf (lights/light.h) of reaching p (normal n) on light k from x along w, as MIS uses it.
    Out<float> light_pdfs(int k, In<float> x, In<float> p, In<float> n, In<float> w, bool all_lights) const;
    // What escaping rays along w (N, 3) see: (radiance (N, 3), env_pdf (N,)); needs an environment light.
    nb::tuple environment(In<float> w) const;
    // Emission sampling of light k for chi-square tests: u (N, 4) = (position u, direction u).
    // Returns (p, n, d (N, 3), pdf_pos, pdf_dir (N,), valid (N,)).
    nb::tuple sample_light_emission(u32 k, In<float> u) const;
    // Solid-angle density of light k emitting along d (N, 3) from points of normal n (N, 3).
    Out<float> light_emission_pdf(u32 k, In<float> n_, In<float> d_) const;
    // Area density of light k's emission origins at points p (N, 3) of normal n (N, 3).
    Out<float> light_emission_pdf_pos_at(u32 k, In<float> p_, In<float> n_) const;
    // Test hook (BDPT MIS, Veach 1997 eq. 10.9 needs sum_s w_{s,t} = 1): n random full paths
    // of k edges, camera to light, made by an eye walk and a light sample. For each, every
    // strategy (s, t = k + 1 - s) the renderer would evaluate gets its weight from the
    // renderer's own connection functions, fed with subpaths whose densities are built here
    // from the path's geometry (the connection vertices' reverse densities are left NaN: the
    // connection functions must recompute them). Returns (weights (n, k + 1), NaN where the
    // renderer does not evaluate that strategy; delta (n,): the path has an interior delta vertex).
    nb::tuple bdpt_mis_check(u32 npaths, i32 k, u64 seed, i32 light_length, i32 eye_length, const std::string& mis);

private:
    // Before an allocation: `parts` (name, bytes) replace those parts of the host (or device) estimate. Throws
    // MemoryLimitError when the new total passes the limit, or what the parts add passes the free memory
    // (device: device_free, where device_known); else keeps the new estimate.
    void reserve_memory(bool device, const std::string& what, std::initializer_list<std::pair<const char*, u64>> parts,
                        u64 device_free = 0, bool device_known = false);
    std::map<std::string, u64> host_mem_, device_mem_;
    u64 memory_limit_ = 0;
    u32 inject_invalid_ = 0;
    long long available_override_ = -1;
    std::vector<u32> invalid_;  // per pixel: invalid samples of the last pass (film.h valid_sample)

    struct BvhUpdate {
        std::string kind, builder, note, error;
        double ms = 0, device_ms = 0, sah = 0, ploc_ms = 0, collapse_ms = 0;
        int depth = 0, iterations = 0;
    };
    // ---- device copy bookkeeping: upload only what changed (render_api.h UploadPlan)
    struct Pending { bool full = true; std::vector<std::pair<u64, u64>> rows; };
    bool device_bvh() const { return bvh_device_ != "cpu"; }
    bool on_gpu() const { return bvh_device_ == "cuda"; }

    // ---- BVH manager: policy, build or refit, traversal choice (bvh_manager.cpp), internal
    // The compressed tree of the current wide tree on the host ("" or why not).
    std::string convert_cwbvh(CwbvhBuffers<cpu::Backend>& cw) const;
    // After every build or refit: the compressed tree for CPU renders with "cwbvh".
    void attach_traversal();
    // Refit when the triangles are the same ones (indices and live set equal
    // to the last build's) and the policy allows it; otherwise build.
    // boxes/centers: triangles [0, T) then shape primitives; ids: the live ones.
    // Moved shapes refit too: the same shape primitives (ids) with new boxes;
    // leaves hold their ids, and intersection reads the current records.
    BvhUpdate update_bvh(const std::vector<BBox>& boxes, const std::vector<Vec3f>& centers, std::vector<u32> ids,
                         const Vec3f* P, const u32* I, const u32* TM, size_t T, size_t V, size_t S);
    void note_topology(const std::vector<u32>& ids, const u32* I, size_t T, size_t V, size_t S);
    // The GPU's path (bvh/device_bvh.h): build or refit where the geometry is
    // (cuda: the device copy, whose positions/indices/tri_material are brought up
    // to date first, rows only; "cpu-device": the same drivers on cpu::Backend
    // over the host arrays). The host keeps only counts and scalars; its copies
    // of the trees are downloaded when host code asks (ensure_host_bvh).
    void update_bvh_device(BvhUpdate& u, bool same_topology, const std::vector<BBox>& boxes, const std::vector<Vec3f>& centers,
                           const std::vector<u32>& ids, const Vec3f* P, const u32* I, const u32* TM, size_t T);
    // Host copies of a device-kept BVH, for host code (ray queries, the CPU
    // renderer, bvh_arrays): downloaded on first use after a build or refit.
    void ensure_host_bvh(bool tree) const;

    // ---- device mirror: what the CUDA copy needs uploaded (device_mirror.cpp), internal
    // Brings the device copy's positions, indices and tri_material up to date
    // (the rows the storages wrote) before a GPU build or refit reads them.
    bool upload_geometry(char* err, int len);
    void note_scene_arrays();
    UploadPlan make_upload_plan() const;
    void upload_done();

    Pending incoming_[kSceneArrayCount];  // from set_dirty, for the next set_scene
    Pending pending_[kSceneArrayCount];   // accumulated since the last upload
    u64 host_bytes_[kSceneArrayCount] = {}, row_bytes_[kSceneArrayCount] = {}, device_bytes_[kSceneArrayCount] = {};
    bool device_valid_[kSceneArrayCount] = {};
    UploadPlan uploaded_, geometry_uploaded_;  // the last upload; the geometry sent before a GPU build/refit
    u64 last_upload_bytes_ = 0, geometry_bytes_ = 0;

    mutable SceneView view_{};  // (bvh pointers set by ensure_host_bvh for a device-kept BVH)
    SceneSizes sizes_{};
    CameraRecord cam_{};
    // binary SAH tree (builder output; tests check its invariants) and the collapsed
    // tree with its leaf blocks; with a device-kept BVH, host copies made on demand
    mutable HostVec<BvhNode> nodes_;
    mutable BvhWide bvh_wide_;
    mutable bool host_tree_stale_ = false, host_wide_stale_ = false;
    size_t bvh_node_count_ = 0, bvh_prim_count_ = 0, bvh_ref_count_ = 0, bvh_wide_count_ = 0, bvh_block_count_ = 0;
    DeviceBvh<cpu::Backend> cpu_bvh_;  // bvh device "cpu-device": the GPU's path on the CPU (tests)
    std::vector<ShapeRecord> shapes_;   // shape records with core-filled fields (flags, prim ranges)
    std::vector<ShapePrim> shape_prims_;
    mutable std::vector<u32> prim_index_;
    std::vector<LightRecord> lights_;
    std::vector<float> light_cdf_, sel_cdf_;
    std::vector<ExactSum> sum_;
    std::vector<double> sumsq_;
    std::vector<u32> count_;  // samples per pixel (a cropped pass adds to its window only)
    std::vector<u32> rays_;
    std::vector<double> aov_;  // AOV sums (kAovChannels per pixel)
    std::vector<i32> prim_;
    std::vector<u32> aov_count_;  // samples per pixel in aov_ (a cropped pass adds to its window only)
    u32 aov_spp_ = 0;             // samples of the passes with AOVs (the most any pixel has)
    u32 spp_ = 0;
    double build_ms_total_ = 0;
    BvhOptions bvh_opts_;
    std::string bvh_update_ = "auto", bvh_device_ = "cpu", last_builder_;
    float refit_limit_ = 1.3f;
    PlocWorkspace<cpu::Backend> ploc_ws_;
    std::vector<u32> topo_ids_, topo_indices_, refit_parents_, refit_counters_;  // what the last build covered
    size_t topo_vertices_ = 0;
    size_t topo_shapes_ = 0;
    double built_sah_ = 0;
    int last_depth_ = 0;
    nb::object keep_;  // keeps the NumPy arrays the view points into alive
    CudaContext* cuda_ = nullptr;
    bool cuda_dirty_ = true;
    CpuArena arena_;  // BDPT pipeline buffers on the CPU
    std::string traversal_ = "wide", traversal_device_ = "cpu", cw_note_;
    bool cw_deferred_ = false;  // attach_traversal waits for the host copy of a device-kept tree
    CwbvhBuffers<cpu::Backend> cw_, test_cw_;  // the host view's compressed tree; the trace_test hook's
};

}  // namespace hg::bind
