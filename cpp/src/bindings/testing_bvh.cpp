// Test hooks on the BVH, its traversals and the surfaces it finds.
#include "bindings/options.h"
#include "renderer/renderer.h"
#include "hybridgi/shapes/surface.h"
#include "hybridgi/shapes/trace.h"

namespace hg::bind {

using namespace nb::literals;

nb::tuple Renderer::trace_test(In<float> o, In<float> d, In<float> tmax, const std::string& traversal, int stack) {
    const RayArrays rays = ray_arrays(o, d, tmax);
    const Vec3f* O = rays.o;
    const Vec3f* D = rays.d;
    const size_t n = rays.n;
    // "packet": the wide tree's packet traversal (bvh/packet.h) over groups of kPacketSize consecutive rays
    const bool packet = traversal == "packet";
    if (!packet) option_value(kTraversalOptions, traversal, "traversal");
    require(stack == 2 || stack == kCwStackSize, "stack must be 2 or " + std::to_string(kCwStackSize));
    BvhView bv = view_.bvh;
    bv.cw_nodes = nullptr; bv.cw_blocks = nullptr;
    if (traversal == "cwbvh") {
        std::string why = convert_cwbvh(test_cw_);
        require(why.empty(), "cwbvh conversion failed: " + why);
        bv.cw_nodes = test_cw_.nodes.get(); bv.cw_blocks = test_cw_.blocks.get();
    }
    SceneView sv = view_;
    sv.bvh = bv;
    const ShapeLeaves leaves{&bv};
    std::vector<float> t(n), b1(n), b2(n); std::vector<int64_t> prim(n); std::vector<uint8_t> occ(n);
    u32 overflows = 0;
    const float* TM = tmax.data();
    {
        nb::gil_scoped_release nogil;
        for (size_t i0 = 0; packet && i0 < n; i0 += kPacketSize) {
            const RayPacket pk = RayPacket::of(O, D, TM, n, i0);
            const auto filter = [&](int k) { return AlphaFilter{&sv, hash_ray(pk.ray(k))}; };
            Hit hc[kPacketSize], scratch[kPacketSize];
            const u32 found = bvh_traverse_packet<false>(bv, leaves, pk, hc, filter);
            const u32 occluded = bvh_traverse_packet<true>(bv, leaves, pk, scratch, filter);
            for (int k = 0; k < kPacketSize && i0 + k < n; ++k) {
                const bool ok = (found >> k) & 1u;
                const size_t i = i0 + k;
                t[i] = ok ? hc[k].t : kInf; b1[i] = ok ? hc[k].b1 : 0.f; b2[i] = ok ? hc[k].b2 : 0.f;
                prim[i] = ok ? (int64_t)hc[k].prim : -1;
                occ[i] = (occluded >> k) & 1u;
            }
        }
        for (size_t i = 0; !packet && i < n; ++i) {
            Ray r{O[i], D[i], TM[i]};
            Hit h;
            h.prim = kInvalidPrim;
            const AlphaFilter f{&sv, hash_ray(r)};
            bool ok, any;
            if (traversal == "wide") {
                ok = bvh_traverse<false>(bv, leaves, r, &h, f);
                Hit h2;
                any = bvh_traverse<true>(bv, leaves, r, &h2, f);
            } else if (stack == 2) {
                ok = cwbvh_traverse_sized<false, 2>(bv, leaves, r, &h, f, &overflows);
                Hit h2;
                any = cwbvh_traverse_sized<true, 2>(bv, leaves, r, &h2, f, &overflows);
            } else {
                ok = cwbvh_traverse_sized<false, kCwStackSize>(bv, leaves, r, &h, f, &overflows);
                Hit h2;
                any = cwbvh_traverse_sized<true, kCwStackSize>(bv, leaves, r, &h2, f, &overflows);
            }
            t[i] = ok ? h.t : kInf; b1[i] = ok ? h.b1 : 0.f; b2[i] = ok ? h.b2 : 0.f;
            prim[i] = ok ? (int64_t)h.prim : -1;
            occ[i] = any ? 1 : 0;
        }
    }
    return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}), make_array(std::move(b1), {n}),
                          make_array(std::move(b2), {n}), make_array(std::move(occ), {n}), overflows);
}

nb::dict Renderer::cwbvh_arrays(int threads) {
    cpu::set_num_threads(threads);
    CwbvhBuffers<cpu::Backend> cw;
    std::string why;
    {
        nb::gil_scoped_release nogil;
        why = convert_cwbvh(cw);
    }
    require(why.empty(), "cwbvh conversion failed: " + why);
    auto bytes = [](const void* p, size_t n, size_t row) {
        std::vector<uint8_t> v(n * row);
        if (n) std::memcpy(v.data(), p, n * row);
        return make_array(std::move(v), {n, row});
    };
    const size_t N = bvh_wide_.nodes.size();
    nb::dict r;
    r["nodes"] = bytes(cw.nodes.get(), cw.num_nodes, sizeof(CwNode));
    r["blocks"] = bytes(cw.blocks.get(), cw.num_blocks, sizeof(TriBlock));
    r["wide_nodes"] = bytes(bvh_wide_.nodes.data(), N, sizeof(BvhWideNode));
    r["wide_blocks"] = bytes(bvh_wide_.blocks.data(), bvh_wide_.blocks.size(), sizeof(TriBlock));
    r["new_index"] = make_array(std::vector<u32>(cw.new_index.get(), cw.new_index.get() + N), {N});
    r["perm"] = make_array(std::vector<u32>(cw.perm.get(), cw.perm.get() + N), {N});
    return r;
}

nb::tuple Renderer::surfaces(In<float> o, In<float> d, In<float> tmax) const {
    ensure_host_bvh(false);
    const RayArrays rays = ray_arrays(o, d, tmax);
    const Vec3f* O = rays.o;
    const Vec3f* D = rays.d;
    const size_t n = rays.n;
    std::vector<float> t(n), p(3 * n), ng(3 * n), uv(2 * n);
    std::vector<int64_t> prim(n);
    const float* TM = tmax.data();
    {
        nb::gil_scoped_release nogil;
        cpu::parallel_for(n, [&](uint64_t i) {
            Ray r{O[i], D[i], TM[i]};
            Hit h;
            bool ok = trace_closest(view_, r, &h);
            t[i] = ok ? h.t : kInf;
            prim[i] = ok ? (int64_t)h.prim : -1;
            SurfaceHit sh{};
            if (ok) sh = surface_at(view_, r, h);
            p[3 * i] = sh.p.x; p[3 * i + 1] = sh.p.y; p[3 * i + 2] = sh.p.z;
            ng[3 * i] = sh.ng.x; ng[3 * i + 1] = sh.ng.y; ng[3 * i + 2] = sh.ng.z;
            uv[2 * i] = sh.uv.x; uv[2 * i + 1] = sh.uv.y;
        }, 256);
    }
    return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}), make_array(std::move(p), {n, 3}),
                          make_array(std::move(ng), {n, 3}), make_array(std::move(uv), {n, 2}));
}

nb::tuple Renderer::tangents(In<float> o, In<float> d, In<float> tmax) const {
    ensure_host_bvh(false);
    const RayArrays rays = ray_arrays(o, d, tmax);
    const Vec3f* O = rays.o;
    const Vec3f* D = rays.d;
    const size_t n = rays.n;
    std::vector<float> du(3 * n, 0.f), dv(3 * n, 0.f);
    const float* TM = tmax.data();
    {
        nb::gil_scoped_release nogil;
        cpu::parallel_for(n, [&](uint64_t i) {
            Ray r{O[i], D[i], TM[i]};
            Hit h;
            if (!trace_closest(view_, r, &h)) return;
            SurfaceHit sh = surface_at(view_, r, h);
            Vec3f a, b;
            if (!surface_tangents(view_, sh, &a, &b)) return;
            du[3 * i] = a.x; du[3 * i + 1] = a.y; du[3 * i + 2] = a.z;
            dv[3 * i] = b.x; dv[3 * i + 1] = b.y; dv[3 * i + 2] = b.z;
        }, 256);
    }
    return nb::make_tuple(make_array(std::move(du), {n, 3}), make_array(std::move(dv), {n, 3}));
}

nb::tuple Renderer::bvh_arrays() const {
    ensure_host_bvh(true);
    std::vector<float> raw(nodes_.size() * 8);
    std::memcpy(raw.data(), nodes_.data(), nodes_.size() * sizeof(BvhNode));
    std::vector<u32> pi(prim_index_);
    return nb::make_tuple(make_array(std::move(raw), {nodes_.size(), 8}), make_array(std::move(pi), {prim_index_.size()}));
}

nb::tuple Renderer::wide_arrays() const {
    ensure_host_bvh(false);
    const size_t W = bvh_wide_.nodes.size(), B = bvh_wide_.blocks.size();
    std::vector<u32> n(W * 64), b(B * 40), src(bvh_wide_.src);
    std::memcpy(n.data(), bvh_wide_.nodes.data(), W * sizeof(BvhWideNode));
    std::memcpy(b.data(), bvh_wide_.blocks.data(), B * sizeof(TriBlock));
    return nb::make_tuple(make_array(std::move(n), {W, 64}), make_array(std::move(b), {B, 40}), make_array(std::move(src), {8 * W}));
}

// ------------------------------------------------------------------ test hooks
nb::tuple brute_force_intersect(In<float> positions, In<uint32_t> indices, In<float> o, In<float> d) {
    const Vec3f* P = rows_of<Vec3f>(positions, 3, "positions");
    const u32* I = indices.data();
    size_t T = indices.size() / 3, n = o.shape(0);
    const Vec3f* O = rows_of<Vec3f>(o, 3, "origins");
    const Vec3f* D = rows_of<Vec3f>(d, 3, "directions");
    std::vector<float> t(n); std::vector<int64_t> prim(n);
    {
        nb::gil_scoped_release nogil;
        cpu::parallel_for(n, [&](uint64_t i) {
            WatertightRay w = WatertightRay::make(O[i], D[i]);
            float best = kInf; int64_t bp = -1;
            for (size_t k = 0; k < T; ++k) {
                float tt, b1, b2;
                if (intersect_triangle(w, P[I[3 * k]], P[I[3 * k + 1]], P[I[3 * k + 2]], best, &tt, &b1, &b2)) { best = tt; bp = (int64_t)k; }
            }
            t[i] = best; prim[i] = bp;
        }, 64);
    }
    return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}));
}

// Parallel-primitive hooks for exact tests against NumPy's stable sort / cumsum.
template <class K>
nb::tuple radix_sort_hook(nb::ndarray<const K, nb::c_contig, nb::device::cpu> keys, In<uint32_t> values, int bits,
                          const std::string& device) {
    size_t n = keys.size();
    require(values.size() == n, "radix_sort_pairs: keys and values need the same length");
    require(bits >= 1 && bits <= (int)(8 * sizeof(K)), "radix_sort_pairs: bits out of range");
    require(device == "cpu" || device == "cuda", "device must be 'cpu' or 'cuda'");
    std::vector<K> k(keys.data(), keys.data() + n), kt(n);
    std::vector<u32> v(values.data(), values.data() + n), vt(n);
    char err[512] = {0};
    bool ok = true;
    {
        nb::gil_scoped_release nogil;
        if (device == "cpu") cpu::radix_sort_pairs(k.data(), v.data(), kt.data(), vt.data(), n, bits);
        else ok = cuda_radix_sort_pairs(k.data(), v.data(), n, bits, err, sizeof err);
    }
    if (!ok) throw std::runtime_error(std::string("CUDA: ") + err);
    return nb::make_tuple(make_array(std::move(k), {n}), make_array(std::move(v), {n}));
}

// A builder on raw boxes (N, 6: lo, hi) and centroids (N, 3), for tests and benchmarks.
nb::dict build_bvh_hook(In<float> boxes, In<float> centers, const std::string& builder, const std::string& device,
                        int radius, int morton_bits, int max_leaf, int block, int passes, int threads, float split_budget,
                        float keep_whole_area) {
    require(boxes.ndim() == 2 && boxes.shape(1) == 6, "boxes: expected an (N, 6) float32 array (lo, hi)");
    const size_t n = boxes.shape(0);
    const Vec3f* C = rows_of<Vec3f>(centers, 3, "centers");
    require(centers.shape(0) == n, "centers: one per box");
    option_value(kBvhBuilderOptions, builder, "builder");
    require(device == "cpu" || device == "cuda", "device must be 'cpu' or 'cuda'");
    require(morton_bits == 30 || morton_bits == 60, "morton_bits must be 30 or 60");
    require(radius >= 1 && max_leaf >= 1, "radius and max_leaf must be >= 1");
    std::vector<BBox> b(n);
    for (size_t i = 0; i < n; ++i) {
        const float* r = boxes.data() + 6 * i;
        b[i] = BBox{{r[0], r[1], r[2]}, {r[3], r[4], r[5]}};
    }
    std::vector<u32> ids(n);
    for (size_t i = 0; i < n; ++i) ids[i] = (u32)i;
    BvhOptions o;
    o.builder = builder; o.ploc.radius = radius; o.ploc.morton_bits = morton_bits; o.cfg.max_leaf = max_leaf;
    require(block >= 1 && block <= 64, "block must be in 1..64");
    o.cfg.block = block;
    require(passes >= 0 && passes <= 64, "passes must be in 0..64");
    o.ploc.treelet_passes = passes;
    require(split_budget >= 0.f && split_budget <= 4.f, "split_budget must be in 0..4");
    o.sbvh.split_budget = split_budget;
    require(keep_whole_area >= 0.f && keep_whole_area <= 1.f, "keep_whole_area must be in 0..1");
    o.sbvh.keep_whole_area = keep_whole_area;
    BuildResult r;
    std::string err;
    {
        nb::gil_scoped_release nogil;
        cpu::set_num_threads(threads);
        if (device == "cuda") {
            require(builder == "ploc", "the GPU builder is 'ploc'");
            CudaContext* c = cuda_create();
            char e[512] = {0};
            bool ok = c && cuda_build_bvh(c, b.data(), C, n, ids, o.cfg, o.ploc, &r, e, sizeof e);
            if (!ok) err = c ? e : "hybridgi was built without CUDA";
            cuda_destroy(c);
        } else {
            r = build_bvh(b.data(), C, n, std::move(ids), o);
        }
    }
    if (!err.empty()) throw std::runtime_error("CUDA: " + err);
    std::vector<float> raw(r.nodes.size() * 8);
    std::memcpy(raw.data(), r.nodes.data(), r.nodes.size() * sizeof(BvhNode));
    nb::dict d;
    size_t nn = r.nodes.size(), np = r.prim_index.size();
    d["nodes"] = make_array(std::move(raw), {nn, 8});
    d["prim_index"] = make_array(std::move(r.prim_index), {np});
    d["sah_cost"] = r.sah_cost;
    d["depth"] = r.depth;
    d["build_ms"] = r.build_ms;
    d["device_ms"] = r.device_ms;
    d["iterations"] = r.iterations;
    d["builder"] = r.builder;
    d["note"] = r.note;
    return d;
}

// The wide tree of a binary tree (nodes (M, 8) as bvh_arrays/build_bvh give
// them): "host" (collapse.h's FIFO walk), "cpu" (collapse_device.h on
// cpu::Backend) or "cuda" (the same kernels on the GPU). Arrays as uint32 bit
// patterns, for exact comparison: nodes (W, 64), blocks (B, 40), src (8 W).
nb::dict collapse_hook(In<float> nodes, In<uint32_t> prim_index, In<float> positions, In<uint32_t> indices, int64_t num_tris,
                       const std::string& mode, int threads) {
    require(nodes.ndim() == 2 && nodes.shape(1) == 8, "nodes: expected an (M, 8) float32 array (BvhNode rows)");
    require(indices.ndim() == 2 && indices.shape(1) == 3, "indices: expected an (T, 3) uint32 array");
    require(mode == "host" || mode == "cpu" || mode == "cuda", "mode must be 'host', 'cpu' or 'cuda'");
    const Vec3f* P = rows_of<Vec3f>(positions, 3, "positions");
    const size_t V = positions.shape(0), T = indices.shape(0), M = nodes.shape(0);
    HostVec<BvhNode> b2(M);
    std::memcpy(b2.data(), nodes.data(), M * sizeof(BvhNode));
    std::vector<u32> pi(prim_index.data(), prim_index.data() + prim_index.size());
    const u32 nt = num_tris < 0 ? (u32)T : (u32)num_tris;
    // The tree must be one the collapse can walk: children after their parent, in range; leaves in prim_index.
    for (size_t i = 0; i < M; ++i) {
        if (b2[i].is_leaf()) require((u64)b2[i].first + b2[i].count <= pi.size(), "node " + std::to_string(i) + ": leaf range out of prim_index");
        else require(b2[i].first > i && (u64)b2[i].first + 1 < M, "node " + std::to_string(i) + ": children out of range");
    }
    for (u32 id : pi) require(id >= nt || id < T, "prim_index: a triangle id out of range");
    for (size_t k = 0; k < 3 * T; ++k) require(indices.data()[k] < V, "indices: vertex index out of range");
    BvhWide w;
    double ms = 0, cpu_ms = 0;
    std::string err;
    {
        nb::gil_scoped_release nogil;
        cpu::set_num_threads(threads);
        const std::clock_t c0 = std::clock();  // process CPU time (all threads)
        auto t0 = std::chrono::steady_clock::now();
        if (mode == "host") {
            w = collapse_to_wide(b2, pi, P, indices.data(), nt);
            ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        } else if (mode == "cpu") {
            DeviceBvh<cpu::Backend> d;
            d.nodes = b2.data(); d.prim_index = pi.data(); d.num_nodes = (u32)M; d.num_prims = (u32)pi.size();
            DeviceBvhReport rep;
            const char* what = "";
            device_bvh_collapse<cpu::Backend>(d, DeviceBvhInputs{P, indices.data(), nullptr, nt, nullptr, nullptr, 0}, &rep, &what);
            ms = rep.collapse_ms;
            device_bvh_download_wide<cpu::Backend>(d, &w, &what);
        } else {
            char e[512] = {0};
            if (!cuda_collapse(b2, pi, P, V, indices.data(), T, nt, &w, &ms, e, sizeof e)) err = e;
        }
        cpu_ms = 1e3 * (double)(std::clock() - c0) / CLOCKS_PER_SEC;  // (includes the download for "cpu")
    }
    if (!err.empty()) throw std::runtime_error("CUDA: " + err);
    const size_t W = w.nodes.size(), B = w.blocks.size();
    std::vector<u32> n(W * 64), b(B * 40);
    std::memcpy(n.data(), w.nodes.data(), W * sizeof(BvhWideNode));
    std::memcpy(b.data(), w.blocks.data(), B * sizeof(TriBlock));
    nb::dict d;
    d["nodes"] = make_array(std::move(n), {W, 64});
    d["blocks"] = make_array(std::move(b), {B, 40});
    d["src"] = make_array(std::move(w.src), {8 * W});
    d["ms"] = ms;
    d["cpu_ms"] = cpu_ms;
    return d;
}


void bind_testing_bvh(nb::module_& m) {
    m.def("set_bvh_max_depth", &Renderer::set_bvh_max_depth, "renderer"_a, "depth"_a);
    m.def("mark_uploaded", &Renderer::mark_uploaded, "renderer"_a,
          "Act as if the device copy were now current (what a successful CUDA upload does)");
    m.def("trace_test", &Renderer::trace_test, "renderer"_a, "o"_a, "d"_a, "tmax"_a, "traversal"_a, "stack"_a);
    m.def("cwbvh_arrays", &Renderer::cwbvh_arrays, "renderer"_a, "threads"_a = 0);
    m.def("surfaces", &Renderer::surfaces, "renderer"_a, "o"_a, "d"_a, "tmax"_a);
    m.def("tangents", &Renderer::tangents, "renderer"_a, "o"_a, "d"_a, "tmax"_a);
    m.def("bvh_arrays", &Renderer::bvh_arrays, "renderer"_a);
    m.def("wide_arrays", &Renderer::wide_arrays, "renderer"_a,
          "The wide tree traversal uses as uint32 bits: nodes (W, 64), blocks (B, 40), src (8 W) (downloaded if kept on a device)");
    m.def("brute_force_intersect", &brute_force_intersect);
    m.def("radix_sort_pairs", &radix_sort_hook<uint32_t>, "keys"_a, "values"_a, "bits"_a = 32, "device"_a = "cpu",
          "Stable radix sort of (u32 key, u32 value) pairs by the low `bits` bits on a backend (test hook)");
    m.def("radix_sort_pairs", &radix_sort_hook<uint64_t>, "keys"_a, "values"_a, "bits"_a = 64, "device"_a = "cpu",
          "Stable radix sort of (u64 key, u32 value) pairs by the low `bits` bits on a backend (test hook)");
    m.def("exclusive_scan", [](In<uint32_t> x, const std::string& device) {
        require(device == "cpu" || device == "cuda", "device must be 'cpu' or 'cuda'");
        std::vector<u32> v(x.data(), x.data() + x.size());
        u32 total = 0;
        char err[512] = {0};
        if (device == "cpu") total = cpu::exclusive_scan(v.data(), v.size());
        else if (!cuda_exclusive_scan(v.data(), v.size(), &total, err, sizeof err)) throw std::runtime_error(std::string("CUDA: ") + err);
        size_t n = v.size();
        return nb::make_tuple(make_array(std::move(v), {n}), total);
    }, "x"_a, "device"_a = "cpu", "Exclusive prefix sum of u32 on a backend (test hook): (scanned, total)");
    m.def("build_bvh", &build_bvh_hook, "boxes"_a, "centers"_a, "builder"_a = "binned", "device"_a = "cpu",
          "radius"_a = 8, "morton_bits"_a = 60, "max_leaf"_a = 8, "block"_a = 4, "passes"_a = 3, "threads"_a = 0,
          "split_budget"_a = 0.3f, "keep_whole_area"_a = SbvhConfig{}.keep_whole_area,
          "Build a BVH over boxes (N, 6) with centroids (N, 3) (sbvh: clipping boxes, split_budget extra references per "
          "box, no spatial split at nodes holding a box of more than keep_whole_area of the root's area): dict of nodes (M, 8), prim_index, sah_cost, "
          "depth, build_ms, device_ms, iterations, builder, note (test and benchmark hook)");
    m.def("collapse_bvh", &collapse_hook, "nodes"_a, "prim_index"_a, "positions"_a, "indices"_a, "num_tris"_a = -1,
          "mode"_a = "host", "threads"_a = 0,
          "Collapse a binary tree into the wide tree: dict of nodes (W, 64), blocks (B, 40) and src (8 W) as uint32 "
          "bits, ms (test and benchmark hook; mode 'host', 'cpu' (the device code on the CPU) or 'cuda')");
    m.def("bvh_sah_cost", [](In<float> nodes) {
        require(nodes.ndim() == 2 && nodes.shape(1) == 8, "nodes: expected (M, 8)");
        HostVec<BvhNode> v(nodes.shape(0));
        std::memcpy(v.data(), nodes.data(), v.size() * sizeof(BvhNode));
        return bvh_sah_cost(v);
    }, "SAH cost of a BvhNode array (test hook)");
}

}  // namespace hg::bind
