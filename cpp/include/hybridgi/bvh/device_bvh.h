// The BVH kept on a backend (cuda::Backend in render_cuda.cu; cpu::Backend in
// the tests): a rebuild and a refit run where the geometry already is, with
// no host round trip. Host drivers around device-portable kernels, like
// ploc_builder.h:
//   build: triangle boxes and centroids from the positions there, the live ids
//          by a scan, PLOC (ploc_builder.h), the wide tree and leaf blocks
//          (collapse_device.h) written into the buffers traversal reads;
//   refit: triangle boxes again, refit_bvh2 + refit_wide (refit.h), and the
//          SAH cost the update policy compares (a reduction).
// The host reads back only scan totals and a few scalars; whole arrays come
// back only through download_* (lazily, when host code needs a host copy).
#pragma once
#include <chrono>
#include <string>
#include <vector>
#include "collapse.h"
#include "collapse_device.h"
#include "ploc_builder.h"
#include "refit.h"

namespace hg {

template <class B>
struct DeviceBvh {
    PlocWorkspace<B> ploc;
    CollapseWorkspace<B> wide;
    BackendArray<B, BBox> boxes;      // per primitive id: triangles, then shape primitives
    BackendArray<B, Vec3f> centers;
    BackendArray<B, u32> live, ids;   // live flags (scanned), the live ids
    BackendArray<B, u32> parents, counters;
    BackendArray<B, BvhNode> tree_nodes;  // a tree made on the host (the deep-PLOC fallback), uploaded
    BackendArray<B, u32> tree_prims;
    BvhNode* nodes = nullptr;  // the binary tree in use (ploc's output or tree_nodes)
    const u32* prim_index = nullptr;
    u32 num_nodes = 0, num_prims = 0, num_wide = 0, num_blocks = 0;
    bool parents_valid = false;
    const BvhWideNode* wide_nodes() const { return wide.nodes.get(); }
    const TriBlock* blocks() const { return wide.blocks.get(); }
};

// Triangles in backend memory; shape primitives' boxes on the host (uploaded:
// few, and their bounds come from host code). Ids >= num_tris are shapes.
struct DeviceBvhInputs {
    const Vec3f* positions;
    const u32* indices;
    const u32* tri_material;  // kFreed (0xffffffff) marks a freed triangle slot
    u32 num_tris;
    const BBox* shape_boxes;
    const Vec3f* shape_centers;
    u32 num_shapes;
};

struct DeviceBvhReport {
    double ploc_ms = 0, collapse_ms = 0, build_ms = 0;  // each ends with a device synchronisation
    double sah_cost = 0;
    int depth = 0, iterations = 0, levels = 0;
    bool too_deep = false;  // depth > cfg.max_depth: the caller builds on the host instead
    const char* error = nullptr;  // a failure that is not the backend's (status success)
    u32 num_nodes = 0, num_prims = 0, num_wide = 0, num_blocks = 0;  // what the device holds now
};

template <class B>
void device_bvh_counts(const DeviceBvh<B>& d, DeviceBvhReport* r) {
    r->num_nodes = d.num_nodes; r->num_prims = d.num_prims; r->num_wide = d.num_wide; r->num_blocks = d.num_blocks;
}

namespace devbvh {
template <class B>
typename B::status_t triangle_boxes(const DeviceBvhInputs& in, BBox* boxes, Vec3f* centers) {
    const Vec3f* P = in.positions;
    const u32* I = in.indices;
    return B::parallel_for(in.num_tris, [=] HG_HD(u64 t) {
        BBox b = BBox::empty();
        b.extend(P[I[3 * t]]); b.extend(P[I[3 * t + 1]]); b.extend(P[I[3 * t + 2]]);
        boxes[t] = b;
        if (centers) centers[t] = b.center();
    });
}

// SAH cost relative to the root's area, as bvh_sah_cost (build_result.h;
// prim_index in backend memory); a reduction in fixed chunks, so the sum may
// round differently from the host's.
template <class B>
typename B::status_t sah_cost(const BvhNode* nodes, u32 num, const u32* prim_index, const BuildConfig& cfg, double* out) {
    *out = 0;
    if (num == 0) return B::success();
    BvhNode root;
    auto s = B::to_host(&root, nodes, sizeof(BvhNode));
    if (!B::ok(s)) return s;
    const float as = root.bbox().area_scale();  // no overflow in float (bbox.h)
    const double ra = root.bbox().half_area(as);
    const double ct = cfg.traversal_cost, ci = cfg.intersection_cost;
    return B::parallel_reduce(
        num, 0.0,
        [=] HG_HD(u64 b, u64 e) {
            double c = 0;
            for (u64 i = b; i < e; ++i) {
                const BvhNode& n = nodes[i];
                const double rel = ra > 0 ? n.bbox().half_area(as) / ra : 1.0;
                c += n.is_leaf() ? ci * rel * leaf_block_cost(n, prim_index, cfg) : ct * rel;
            }
            return c;
        },
        [] HG_HD(double a, double c) { return a + c; }, out);
}
}  // namespace devbvh

using ms_clock = std::chrono::steady_clock;
inline double ms_since(ms_clock::time_point t) { return std::chrono::duration<double, std::milli>(ms_clock::now() - t).count(); }

#define HG_DTRY(x, step) do { auto s_ = (x); if (!B::ok(s_)) { *what = step; return s_; } } while (0)

// Collapses the binary tree in use (d.nodes) into d.wide.
template <class B>
typename B::status_t device_bvh_collapse(DeviceBvh<B>& d, const DeviceBvhInputs& in, DeviceBvhReport* rep, const char** what) {
    auto t = ms_clock::now();
    CollapseStats cs;
    HG_DTRY(collapse_to_wide_device<B>(d.wide, d.nodes, d.num_nodes, d.prim_index, in.positions, in.indices, in.num_tris, &cs),
            "collapsing to the wide tree");
    d.num_wide = cs.num_nodes;
    d.num_blocks = cs.num_blocks;
    d.parents_valid = false;
    rep->levels = cs.levels;
    rep->collapse_ms = ms_since(t);
    return B::success();
}

// Builds with PLOC and collapses. A tree deeper than cfg.max_depth is not
// collapsed (rep->too_deep): the caller builds on the host and hands the tree
// to device_bvh_from_tree.
template <class B>
typename B::status_t device_bvh_build(DeviceBvh<B>& d, const DeviceBvhInputs& in, const BuildConfig& cfg, const PlocConfig& pc,
                                      DeviceBvhReport* rep, const char** what) {
    *rep = DeviceBvhReport{};
    *what = "";
    auto t0 = ms_clock::now();
    const u32 T = in.num_tris, total = in.num_tris + in.num_shapes;
    d.nodes = nullptr; d.prim_index = nullptr;
    d.num_nodes = d.num_prims = d.num_wide = d.num_blocks = 0;
    d.parents_valid = false;
    HG_DTRY(d.boxes.reserve(total), "allocating primitive boxes");
    HG_DTRY(d.centers.reserve(total), "allocating primitive centroids");
    HG_DTRY(d.live.reserve(total), "allocating live flags");
    HG_DTRY(d.ids.reserve(total), "allocating primitive ids");
    BBox* boxes = d.boxes.get();
    Vec3f* centers = d.centers.get();
    HG_DTRY(devbvh::triangle_boxes<B>(in, boxes, centers), "triangle boxes");
    HG_DTRY(B::to_device(boxes + T, in.shape_boxes, (u64)in.num_shapes * sizeof(BBox)), "uploading shape boxes");
    HG_DTRY(B::to_device(centers + T, in.shape_centers, (u64)in.num_shapes * sizeof(Vec3f)), "uploading shape centroids");
    // Live ids in increasing order (as the host lists them): flags, scan, scatter.
    u32 *live = d.live.get(), *ids = d.ids.get();
    const u32* TM = in.tri_material;
    HG_DTRY(B::parallel_for(total, [=] HG_HD(u64 i) { live[i] = i >= T || TM[i] != 0xffffffffu ? 1u : 0u; }), "live flags");
    u32 n = 0;
    HG_DTRY(B::exclusive_scan(live, total, &n), "scanning live flags");
    const u32 nlive = n;
    HG_DTRY(B::parallel_for(total, [=] HG_HD(u64 i) {
        const u32 next = i + 1 < total ? live[i + 1] : nlive;  // after the scan: live iff the next prefix is larger
        if (next != live[i]) ids[live[i]] = (u32)i;
    }), "compacting live ids");
    if (n == 0) { rep->build_ms = ms_since(t0); return B::synchronize(); }
    PlocStats st;
    HG_DTRY((pc.morton_bits <= 30 ? build_ploc_device<B, u32>(d.ploc, boxes, centers, ids, n, cfg, pc, &st)
                                  : build_ploc_device<B, u64>(d.ploc, boxes, centers, ids, n, cfg, pc, &st)),
            "PLOC");
    if (st.num_nodes == 0) { rep->error = "PLOC: clustering made no progress (non-finite boxes?)"; return B::success(); }
    rep->ploc_ms = ms_since(t0);
    rep->depth = st.depth;
    rep->iterations = st.iterations;
    d.nodes = d.ploc.out_nodes.get();
    d.prim_index = d.ploc.out_prims.get();
    d.num_nodes = st.num_nodes;
    d.num_prims = n;
    if (st.sah_cost >= 0) rep->sah_cost = st.sah_cost;
    else HG_DTRY(devbvh::sah_cost<B>(d.nodes, d.num_nodes, d.prim_index, cfg, &rep->sah_cost), "SAH cost");
    if (st.depth > cfg.max_depth) { rep->too_deep = true; rep->build_ms = ms_since(t0); return B::success(); }
    auto s = device_bvh_collapse(d, in, rep, what);
    rep->build_ms = ms_since(t0);
    return s;
}

// A binary tree made on the host (the fallback for a too deep PLOC tree):
// uploaded, then collapsed on the device like a PLOC tree.
template <class B>
typename B::status_t device_bvh_from_tree(DeviceBvh<B>& d, const DeviceBvhInputs& in, const HostVec<BvhNode>& nodes,
                                          const std::vector<u32>& prims, DeviceBvhReport* rep, const char** what) {
    *what = "";
    auto t0 = ms_clock::now();
    HG_DTRY(d.tree_nodes.reserve(nodes.size()), "allocating the binary tree");
    HG_DTRY(d.tree_prims.reserve(prims.size()), "allocating prim_index");
    HG_DTRY(B::to_device(d.tree_nodes.get(), nodes.data(), nodes.size() * sizeof(BvhNode)), "uploading the binary tree");
    HG_DTRY(B::to_device(d.tree_prims.get(), prims.data(), prims.size() * sizeof(u32)), "uploading prim_index");
    d.nodes = d.tree_nodes.get();
    d.prim_index = d.tree_prims.get();
    d.num_nodes = (u32)nodes.size();
    d.num_prims = (u32)prims.size();
    auto s = device_bvh_collapse(d, in, rep, what);
    rep->build_ms += ms_since(t0);  // upload and collapse, after the PLOC try that was too deep
    return s;
}

// Refit for moved vertices and shapes (same triangles and shape primitives):
// triangle boxes from the positions on the backend, shape boxes uploaded from
// in.shape_boxes (host), the binary tree bottom-up, the wide lanes and the
// triangle blocks; *sah gets the refit tree's SAH cost (cfg.first_shape set).
template <class B>
typename B::status_t device_bvh_refit(DeviceBvh<B>& d, const DeviceBvhInputs& in, const BuildConfig& cfg, double* sah,
                                      double* ms, const char** what) {
    *what = "";
    auto t0 = ms_clock::now();
    HG_DTRY(d.boxes.reserve((u64)in.num_tris + in.num_shapes), "allocating primitive boxes");
    HG_DTRY(devbvh::triangle_boxes<B>(in, d.boxes.get(), nullptr), "triangle boxes");
    HG_DTRY(B::to_device(d.boxes.get() + in.num_tris, in.shape_boxes, (u64)in.num_shapes * sizeof(BBox)), "uploading shape boxes");
    if (!d.parents_valid) {
        HG_DTRY(d.parents.reserve(d.num_nodes), "allocating parents");
        HG_DTRY(d.counters.reserve(d.num_nodes), "allocating refit counters");
        HG_DTRY(bvh_parents<B>(d.nodes, d.num_nodes, d.parents.get()), "parents");
        d.parents_valid = true;
    }
    HG_DTRY(refit_bvh2<B>(d.nodes, d.num_nodes, d.parents.get(), d.prim_index, d.boxes.get(), d.counters.get()), "refit (binary tree)");
    HG_DTRY(refit_wide<B>(d.wide.nodes.get(), d.num_wide, d.wide.src.get(), d.nodes, d.wide.blocks.get(), in.positions,
                          in.indices),
            "refit (wide tree and blocks)");
    HG_DTRY(devbvh::sah_cost<B>(d.nodes, d.num_nodes, d.prim_index, cfg, sah), "SAH cost");
    HG_DTRY(B::synchronize(), "refit");
    *ms = ms_since(t0);
    return B::success();
}

// Host copies, for host code that needs them (ray queries from Python, the
// binary tree for tests): downloaded on demand only.
template <class B>
typename B::status_t device_bvh_download_tree(const DeviceBvh<B>& d, HostVec<BvhNode>* nodes, std::vector<u32>* prims,
                                              const char** what) {
    nodes->resize(d.num_nodes);
    prims->resize(d.num_prims);
    HG_DTRY(B::to_host(nodes->data(), d.nodes, nodes->size() * sizeof(BvhNode)), "downloading the binary tree");
    HG_DTRY(B::to_host(prims->data(), d.prim_index, prims->size() * sizeof(u32)), "downloading prim_index");
    return B::success();
}

template <class B>
typename B::status_t device_bvh_download_wide(const DeviceBvh<B>& d, BvhWide* w, const char** what) {
    w->nodes.resize(d.num_wide);
    w->blocks.resize(d.num_blocks);
    w->src.resize((size_t)d.num_wide * kBvhWidth);
    HG_DTRY(B::to_host(w->nodes.data(), d.wide.nodes.get(), w->nodes.size() * sizeof(BvhWideNode)), "downloading the wide tree");
    HG_DTRY(B::to_host(w->blocks.data(), d.wide.blocks.get(), w->blocks.size() * sizeof(TriBlock)), "downloading the leaf blocks");
    HG_DTRY(B::to_host(w->src.data(), d.wide.src.get(), w->src.size() * sizeof(u32)), "downloading the lane map");
    return B::success();
}
#undef HG_DTRY

}  // namespace hg
