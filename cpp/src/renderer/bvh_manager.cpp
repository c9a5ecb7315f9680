// The renderer's BVH: builder and update policy, build or refit on the host
// or where the geometry is (bvh/device_bvh.h), host copies of a device-kept
// tree, and which traversal the kernels use (docs/bvh.md).
#include "bindings/options.h"
#include "renderer/renderer.h"

namespace hg::bind {

void Renderer::set_bvh_options(const std::string& builder, const std::string& update, float refit_limit,
                     const std::string& device, int ploc_radius, int morton_bits) {
    // Name lookups (Python checks the user's builder, update and refit_limit first: scene/graph.py BvhSettings;
    // a refit_limit below 1 or NaN only means "always rebuild", so the core takes it as it is).
    option_value(kBvhBuilderOptions, builder, "bvh_builder");
    option_value(kBvhUpdateOptions, update, "bvh_update");
    // "cpu-device": the GPU's path (bvh/device_bvh.h) on cpu::Backend, for tests.
    require(device == "cpu" || device == "cuda" || device == "cpu-device",
            "bvh device must be 'cpu' or 'cuda', got '" + device + "'");
    require(device == "cpu" || builder == "ploc", "the GPU builder is 'ploc' (binned SAH runs on the CPU only)");
    // Test-only arguments: the neighbour search's window (work per cluster, index arithmetic) and the Morton
    // code width (two encoders).
    require(ploc_radius >= 1 && ploc_radius <= 256, "ploc radius must be in 1..256");
    require(morton_bits == 30 || morton_bits == 60, "morton_bits must be 30 or 60");
    bvh_opts_.builder = builder;
    bvh_opts_.ploc.radius = ploc_radius;
    bvh_opts_.ploc.morton_bits = morton_bits;
    bvh_update_ = update;
    refit_limit_ = refit_limit;
    if (device != bvh_device_) bvh_node_count_ = 0;  // the next set_scene builds where asked
    bvh_device_ = device;
}

void Renderer::set_bvh_max_depth(int depth) {
    require(depth >= 1 && depth <= 60, "bvh max_depth must be in 1..60 (the traversal stacks are sized for 60)");
    bvh_opts_.cfg.max_depth = depth;
    bvh_node_count_ = 0;
}

void Renderer::set_traversal(const std::string& traversal, const std::string& device) {
    option_value(kTraversalOptions, traversal, "bvh_traversal");  // Python: render.py _resolve_traversal
    require(device == "cpu" || device == "cuda", "traversal device must be 'cpu' or 'cuda', got '" + device + "'");
    traversal_ = traversal;
    traversal_device_ = device;
    attach_traversal();
    cuda_dirty_ = true;
}

std::string Renderer::convert_cwbvh(CwbvhBuffers<cpu::Backend>& cw) const {
    u32 bad = 0;
    if (!build_cwbvh<cpu::Backend>(cw, bvh_wide_.nodes.data(), (u32)bvh_wide_.nodes.size(), bvh_wide_.blocks.data(),
                                   (u32)bvh_wide_.blocks.size(), &bad))
        return "out of host memory";
    if (bad & kCwErrLeafTooLarge) return "a leaf has more than 60 triangles or shapes";
    if (bad & kCwErrGrid) return "a node's box is not finite or too large for the 8-bit grid";
    if (bad) return "the wide tree is malformed";
    return "";
}

void Renderer::attach_traversal() {
    cw_note_.clear();
    view_.bvh.cw_nodes = nullptr; view_.bvh.cw_blocks = nullptr;
    sizes_.cwbvh = traversal_ == "cwbvh" && traversal_device_ == "cuda";
    cw_deferred_ = false;
    if (traversal_ != "cwbvh" || traversal_device_ != "cpu") return;
    // A device-kept BVH ("cpu-device"): the host wide tree arrives lazily, so convert at the next CPU render.
    if (device_bvh() && host_wide_stale_) { cw_deferred_ = true; return; }
    if (bvh_wide_.nodes.empty()) return;
    std::string why;
    {
        nb::gil_scoped_release nogil;
        why = convert_cwbvh(cw_);
    }
    if (!why.empty()) { cw_note_ = "cwbvh traversal not used (" + why + "): wide traversal"; return; }
    view_.bvh.cw_nodes = cw_.nodes.get();
    view_.bvh.cw_blocks = cw_.blocks.get();
}

Renderer::BvhUpdate Renderer::update_bvh(const std::vector<BBox>& boxes, const std::vector<Vec3f>& centers, std::vector<u32> ids,
                     const Vec3f* P, const u32* I, const u32* TM, size_t T, size_t V, size_t S) {
    BvhUpdate u;
    auto t0 = std::chrono::steady_clock::now();
    const bool same_topology = bvh_node_count_ > 0 && S == topo_shapes_ && V == topo_vertices_ && ids == topo_ids_ &&
                               topo_indices_.size() == 3 * T && std::memcmp(topo_indices_.data(), I, 3 * T * sizeof(u32)) == 0;
    if (device_bvh()) {
        update_bvh_device(u, same_topology, boxes, centers, ids, P, I, TM, T);
        if (!u.error.empty()) { bvh_node_count_ = 0; return u; }
        if (u.kind == "build") note_topology(ids, I, T, V, S);
        build_ms_total_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        return u;
    }
    if (same_topology && bvh_update_ != "rebuild") {
        auto r0 = std::chrono::steady_clock::now();
        refit_parents_.resize(nodes_.size());
        refit_counters_.resize(nodes_.size());
        bvh_parents<cpu::Backend>(nodes_.data(), (u32)nodes_.size(), refit_parents_.data());
        refit_bvh2<cpu::Backend>(nodes_.data(), (u32)nodes_.size(), refit_parents_.data(), prim_index_.data(),
                                 boxes.data(), refit_counters_.data());
        refit_wide<cpu::Backend>(bvh_wide_.nodes.data(), (u32)bvh_wide_.nodes.size(), bvh_wide_.src.data(), nodes_.data(),
                                 bvh_wide_.blocks.data(), P, I);
        BuildConfig cfg = bvh_opts_.cfg;
        cfg.first_shape = (u32)T;  // shapes costed as the builders cost them, so refit and build SAH compare
        double sah = bvh_sah_cost(nodes_, cfg, prim_index_.data());
        double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - r0).count();
        if (bvh_update_ == "refit" || sah <= refit_limit_ * built_sah_) {
            u.kind = "refit"; u.builder = last_builder_; u.ms = ms; u.sah = sah; u.depth = last_depth_;
            build_ms_total_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            return u;
        }
        u.note = "refit SAH " + std::to_string(sah) + " > " + std::to_string(refit_limit_) + " x built " +
                 std::to_string(built_sah_) + ": rebuilt";
    }
    BuildResult br;
    BvhOptions o = bvh_opts_;
    o.cfg.first_shape = (u32)T;  // ids >= T are shape primitives (costed per shape)
    br = build_bvh(boxes.data(), centers.data(), boxes.size(), ids, o, &ploc_ws_, SplitGeometry{P, I, (u32)T});
    nodes_ = std::move(br.nodes);
    prim_index_ = std::move(br.prim_index);
    bvh_wide_ = collapse_to_wide(nodes_, prim_index_, P, I, (u32)T);
    bvh_node_count_ = nodes_.size(); bvh_prim_count_ = ids.size(); bvh_ref_count_ = prim_index_.size();  // sbvh: refs >= prims
    bvh_wide_count_ = bvh_wide_.nodes.size(); bvh_block_count_ = bvh_wide_.blocks.size();
    host_tree_stale_ = host_wide_stale_ = false;
    note_topology(ids, I, T, V, S);
    built_sah_ = br.sah_cost;
    last_builder_ = br.builder;
    last_depth_ = br.depth;
    u.kind = "build"; u.builder = last_builder_; u.ms = br.build_ms; u.device_ms = br.device_ms;
    u.sah = br.sah_cost; u.depth = br.depth; u.iterations = br.iterations;
    if (!br.note.empty()) u.note = u.note.empty() ? br.note : u.note + "; " + br.note;
    build_ms_total_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return u;
}

void Renderer::note_topology(const std::vector<u32>& ids, const u32* I, size_t T, size_t V, size_t S) {
    topo_ids_ = ids;
    topo_shapes_ = S;
    topo_indices_.assign(I, I + 3 * T);
    topo_vertices_ = V;
}

void Renderer::update_bvh_device(BvhUpdate& u, bool same_topology, const std::vector<BBox>& boxes, const std::vector<Vec3f>& centers,
                       const std::vector<u32>& ids, const Vec3f* P, const u32* I, const u32* TM, size_t T) {
    char err[512] = {0};
    if (on_gpu()) {
        if (!cuda_) cuda_ = cuda_create();
        if (!cuda_) { u.error = "CUDA: hybridgi was built without CUDA"; return; }
        if (!upload_geometry(err, sizeof err)) { u.error = std::string("CUDA: ") + err; return; }
    }
    const DeviceBvhInputs in{P, I, TM, (u32)T, boxes.data() + T, centers.data() + T, (u32)(boxes.size() - T)};
    auto fail = [&](const char* what, const std::string& e) { u.error = std::string(on_gpu() ? "CUDA: " : "") + what + e; };
    if (same_topology && bvh_update_ != "rebuild") {
        double sah = 0, ms = 0;
        BuildConfig rcfg = bvh_opts_.cfg;
        rcfg.first_shape = (u32)T;
        if (on_gpu()) {
            if (!cuda_bvh_refit(cuda_, (u32)T, in.shape_boxes, in.num_shapes, rcfg, &sah, &ms, err, sizeof err))
                return fail("", err);
        } else {
            const char* what = "";
            device_bvh_refit<cpu::Backend>(cpu_bvh_, in, rcfg, &sah, &ms, &what);
        }
        host_tree_stale_ = host_wide_stale_ = true;
        if (bvh_update_ == "refit" || sah <= refit_limit_ * built_sah_) {
            u.kind = "refit"; u.builder = last_builder_; u.ms = ms; u.device_ms = ms; u.sah = sah; u.depth = last_depth_;
            return;
        }
        u.note = "refit SAH " + std::to_string(sah) + " > " + std::to_string(refit_limit_) + " x built " +
                 std::to_string(built_sah_) + ": rebuilt";
    }
    BuildConfig cfg = bvh_opts_.cfg;
    cfg.first_shape = (u32)T;
    DeviceBvhReport rep;
    if (on_gpu()) {
        if (!cuda_bvh_build(cuda_, (u32)T, in.shape_boxes, in.shape_centers, in.num_shapes, cfg, bvh_opts_.ploc, &rep, err,
                            sizeof err))
            return fail("", err);
    } else {
        const char* what = "";
        device_bvh_build<cpu::Backend>(cpu_bvh_, in, cfg, bvh_opts_.ploc, &rep, &what);
        if (rep.error) return fail("", rep.error);
        device_bvh_counts(cpu_bvh_, &rep);
    }
    last_builder_ = std::string("ploc") + (on_gpu() ? " (cuda)" : " (cpu-device)");
    u.ms = rep.build_ms; u.device_ms = rep.build_ms; u.ploc_ms = rep.ploc_ms; u.collapse_ms = rep.collapse_ms;
    u.depth = rep.depth; u.iterations = rep.iterations; u.sah = rep.sah_cost;
    if (rep.too_deep) {
        // As build_bvh does on the CPU: a binned tree instead (built on the host), collapsed on the device.
        BuildResult br = build_binned_sah(boxes.data(), centers.data(), ids, cfg);
        const std::string note = "PLOC tree depth " + std::to_string(rep.depth) + " > " + std::to_string(cfg.max_depth) +
                                 ": built with binned SAH instead";
        if (on_gpu()) {
            if (!cuda_bvh_from_tree(cuda_, (u32)T, br.nodes, br.prim_index, &rep, err, sizeof err)) return fail("", err);
        } else {
            const char* what = "";
            device_bvh_from_tree<cpu::Backend>(cpu_bvh_, in, br.nodes, br.prim_index, &rep, &what);
            device_bvh_counts(cpu_bvh_, &rep);
        }
        last_builder_ = "binned";
        u.note = u.note.empty() ? note : u.note + "; " + note;
        u.ms = br.build_ms + rep.build_ms; u.device_ms = rep.build_ms;  // rep.build_ms: PLOC try, upload, collapse
        u.collapse_ms = rep.collapse_ms;
        u.depth = br.depth; u.iterations = 0; u.sah = br.sah_cost;
        nodes_ = std::move(br.nodes); prim_index_ = std::move(br.prim_index);
        host_tree_stale_ = false;
    } else {
        host_tree_stale_ = true;
    }
    host_wide_stale_ = true;
    bvh_node_count_ = rep.num_nodes; bvh_prim_count_ = bvh_ref_count_ = rep.num_prims;
    bvh_wide_count_ = rep.num_wide; bvh_block_count_ = rep.num_blocks;
    built_sah_ = u.sah;
    last_depth_ = u.depth;
    u.kind = "build"; u.builder = last_builder_;
}

void Renderer::ensure_host_bvh(bool tree) const {
    if (!device_bvh()) return;
    const bool want_tree = tree && host_tree_stale_, want_wide = host_wide_stale_;
    if (!want_tree && !want_wide) return;
    if (on_gpu()) {
        char err[512] = {0};
        if (!cuda_bvh_download(cuda_, want_tree ? &nodes_ : nullptr, &prim_index_, want_wide ? &bvh_wide_ : nullptr, err, sizeof err))
            throw std::runtime_error(std::string("CUDA: ") + err);
    } else {
        const char* what = "";
        if (want_tree) device_bvh_download_tree<cpu::Backend>(cpu_bvh_, &nodes_, &prim_index_, &what);
        if (want_wide) device_bvh_download_wide<cpu::Backend>(cpu_bvh_, &bvh_wide_, &what);
    }
    if (want_tree) host_tree_stale_ = false;
    if (want_wide) {
        host_wide_stale_ = false;
        view_.bvh.nodes = bvh_wide_.nodes.data();
        view_.bvh.blocks = bvh_wide_.blocks.data();
        view_.bvh.num_nodes = (u32)bvh_wide_.nodes.size();
    }
}

}  // namespace hg::bind
