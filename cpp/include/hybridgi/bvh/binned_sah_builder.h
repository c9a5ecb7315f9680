// Host-only. Parallel binned SAH BVH builder (Wald 2007, "On fast Construction of
// SAH-based Bounding Volume Hierarchies"; the binned build of the paper's [16]).
// Host code. It builds breadth-first: a frontier of tasks is split per level
// with parallel_for over tasks; while the frontier is narrower than the thread
// count, each task bins its primitives with parallel_reduce over chunks
// instead. Node numbering follows the frontier order, so the tree is the same
// for any thread count.
#pragma once
#include <algorithm>
#include <chrono>
#include <vector>
#include "build_result.h"
#include "node.h"
#include "../parallel/parallel_cpu.h"

namespace hg {

namespace detail {

constexpr int kMaxBins = 256;  // BuildConfig::bins is clamped to this

struct Bin {
    BBox box = BBox::empty();
    u32 count = 0;
    u32 shapes = 0;  // of count: non-triangle shapes (ids >= BuildConfig::first_shape)
};

struct Task {
    u32 node, begin, end, depth;
    BBox box, cbox;  // primitive bounds and centroid bounds
    u32 shapes;      // non-triangle shapes among [begin, end)
};

struct Split {
    int axis = -1;
    int bin = 0;  // bins 0..bin go left
    float cost = kInf;
};

// Bounds of the two children, filled when a split is made (so the next level
// needs no pass over the primitives to find them).
struct ChildBounds {
    BBox box[2], cbox[2];
    u32 shapes[2] = {0, 0};
    bool known = false;
};

// A primitive's box, centroid and id in one record: the builder bins and
// partitions these in place (as Embree's PrimRefs), so every pass reads memory
// in order instead of gathering boxes[ids[i]] from all over the input.
struct PrimRef {
    BBox box;
    Vec3f c;
    u32 id;
};

inline void set_node_box(BvhNode& n, const BBox& b) {
    n.lo[0] = b.lo.x; n.lo[1] = b.lo.y; n.lo[2] = b.lo.z;
    n.hi[0] = b.hi.x; n.hi[1] = b.hi.y; n.hi[2] = b.hi.z;
}

}  // namespace detail

// boxes/centers: one per primitive; ids: the primitives to include.
inline BuildResult build_binned_sah(const BBox* boxes, const Vec3f* centers, std::vector<u32> ids,
                                    const BuildConfig& cfg = {}) {
    using namespace detail;
    auto t0 = std::chrono::steady_clock::now();
    BuildResult res;
    const u32 n = (u32)ids.size();
    if (n == 0) return res;
    res.nodes.reserve(2 * (size_t)n);
    res.nodes.push_back(BvhNode{});
    std::vector<PrimRef> refs(n);
    cpu::parallel_for(n, [&](uint64_t i) { const u32 p = ids[i]; refs[i] = PrimRef{boxes[p], centers[p], p}; }, 4096);

    auto range_bounds = [&](u32 b, u32 e) {
        struct BB { BBox box, cbox; u32 shapes; };
        return cpu::parallel_reduce(
            e - b, BB{BBox::empty(), BBox::empty(), 0},
            [&](uint64_t cb, uint64_t ce) {
                BB r{BBox::empty(), BBox::empty(), 0};
                for (uint64_t i = b + cb; i < b + ce; ++i) {
                    const PrimRef& q = refs[i];
                    r.box.extend(q.box); r.cbox.extend(q.c); r.shapes += q.id >= cfg.first_shape;
                }
                return r;
            },
            [](BB a, BB c) { a.box.extend(c.box); a.cbox.extend(c.cbox); a.shapes += c.shapes; return a; });
    };
    auto rb = range_bounds(0, n);
    std::vector<Task> frontier{Task{0, 0, n, 0, rb.box, rb.cbox, rb.shapes}}, next;
    const int B = clamp(cfg.bins, 2, kMaxBins);  // the scratch arrays below hold kMaxBins
    const float as = rb.box.area_scale();  // areas in float without overflow (bbox.h)
    const float rootA = rb.box.half_area(as);
    double sah = 0.0;
    int max_depth_seen = 0;

    // Small tasks get fewer bins: clearing and sweeping 3 x 32 bins for a
    // handful of primitives dominated the build otherwise.
    auto bins_for = [&](const Task& t) { return (int)clamp<u32>(t.end - t.begin, 4u, (u32)B); };
    // Bin [b, e) of a task into nb bins per axis (laid out as 3 x nb).
    auto bin_range = [&](const Task& t, int nb, u32 b, u32 e, Bin* out) {
        for (int i = 0; i < 3 * nb; ++i) out[i] = Bin{};
        float scale[3], lo[3] = {t.cbox.lo.x, t.cbox.lo.y, t.cbox.lo.z};
        for (int a = 0; a < 3; ++a) {
            float ext = t.cbox.hi[a] - t.cbox.lo[a];
            scale[a] = ext > 0.f ? nb / ext : 0.f;  // a flat axis puts everything in bin 0
        }
        for (u32 i = b; i < e; ++i) {
            const PrimRef& q = refs[i];
            const float c[3] = {q.c.x, q.c.y, q.c.z};
            const u32 shape = q.id >= cfg.first_shape;
            for (int a = 0; a < 3; ++a) {
                int k = clamp((int)((c[a] - lo[a]) * scale[a]), 0, nb - 1);
                Bin& bin = out[a * nb + k];
                bin.box.extend(q.box);
                bin.count++;
                bin.shapes += shape;
            }
        }
    };
    // Leaf cost in block tests: triangles in SIMD blocks, each shape alone.
    auto blocks = [&](u32 n, u32 shapes) { return leaf_blocks(n, shapes, (u32)cfg.block, cfg.shape_cost); };
    auto best_split = [&](const Task& t, int nb, const Bin* bins) {
        const int B = nb;
        Split s;
        float right_area[kMaxBins];
        u32 right_count[kMaxBins], right_shapes[kMaxBins];
        for (int a = 0; a < 3; ++a) {
            float ext = t.cbox.hi[a] - t.cbox.lo[a];
            if (ext <= 0.f) continue;
            const Bin* ab = bins + a * B;
            BBox acc = BBox::empty();
            u32 cnt = 0, sh = 0;
            for (int k = B - 1; k > 0; --k) {  // sweep from the right
                acc.extend(ab[k].box); cnt += ab[k].count; sh += ab[k].shapes;
                right_area[k] = acc.half_area(as); right_count[k] = cnt; right_shapes[k] = sh;
            }
            acc = BBox::empty(); cnt = 0; sh = 0;
            for (int k = 0; k < B - 1; ++k) {  // plane between bin k and k+1
                acc.extend(ab[k].box); cnt += ab[k].count; sh += ab[k].shapes;
                if (cnt == 0 || right_count[k + 1] == 0) continue;
                float c = acc.half_area(as) * blocks(cnt, sh) + right_area[k + 1] * blocks(right_count[k + 1], right_shapes[k + 1]);
                if (c < s.cost) { s.cost = c; s.axis = a; s.bin = k; }
            }
        }
        return s;
    };
    // Decide and partition one task; returns the split index (0 = make a leaf).
    auto process = [&](const Task& t, int nb, const Bin* bins, ChildBounds* cb) -> u32 {
        cb->known = false;
        u32 count = t.end - t.begin;
        if (count <= 1 || (int)t.depth >= cfg.max_depth) return 0;
        Split s = best_split(t, nb, bins);
        float parentA = t.box.half_area(as);
        float leaf_cost = cfg.intersection_cost * blocks(count, t.shapes);
        float split_cost = parentA > 0.f ? cfg.traversal_cost + cfg.intersection_cost * s.cost / parentA : kInf;
        if (s.axis < 0) {  // all centroids coincide: split by index if too many
            return (int)count > cfg.max_leaf ? t.begin + count / 2 : 0;
        }
        if ((int)count <= cfg.max_leaf && leaf_cost <= split_cost) return 0;
        // Partition by the same bin index the binning computed, so each child is
        // exactly the union of its bins: its box comes from them, and the
        // centroid bounds are gathered on the way.
        const int a = s.axis;
        const float lo = t.cbox.lo[a], scale = nb / (t.cbox.hi[a] - t.cbox.lo[a]);
        auto goes_left = [&](const PrimRef& q) { return clamp((int)((q.c[a] - lo) * scale), 0, nb - 1) <= s.bin; };
        u32 i = t.begin, j = t.end, sl = 0;
        BBox cl = BBox::empty(), cr = BBox::empty();
        while (i < j) {
            if (goes_left(refs[i])) { cl.extend(refs[i].c); sl += refs[i].id >= cfg.first_shape; ++i; }
            else { --j; std::swap(refs[i], refs[j]); cr.extend(refs[j].c); }
        }
        if (i == t.begin || i == t.end) return t.begin + count / 2;  // cannot happen: both sides have bins
        cb->known = true;
        cb->box[0] = cb->box[1] = BBox::empty();
        for (int k = 0; k < nb; ++k) cb->box[k <= s.bin ? 0 : 1].extend(bins[a * nb + k].box);
        cb->cbox[0] = cl; cb->cbox[1] = cr;
        cb->shapes[0] = sl; cb->shapes[1] = t.shapes - sl;
        return i;
    };

    std::vector<u32> mids;
    std::vector<ChildBounds> child_bounds;
    while (!frontier.empty()) {
        mids.assign(frontier.size(), 0);
        child_bounds.assign(frontier.size(), ChildBounds{});
        const int threads = cpu::num_threads();
        if ((int)frontier.size() >= 2 * threads) {
            cpu::parallel_for(frontier.size(), [&](uint64_t i) {
                const Task& t = frontier[i];
                // the bins live only while this task is decided: scratch on the stack (bin_range
                // clears what it uses), not a frontier-sized array (tens of MB to page in)
                alignas(Bin) unsigned char scratch[sizeof(Bin) * 3 * kMaxBins];
                Bin* bins = reinterpret_cast<Bin*>(scratch);
                int nb = bins_for(t);
                bin_range(t, nb, t.begin, t.end, bins);
                mids[i] = process(t, nb, bins, &child_bounds[i]);
            });
        } else {
            const uint64_t chunks = 16;
            std::vector<Bin> part(chunks * 3 * B), merged(3 * B);
            for (size_t i = 0; i < frontier.size(); ++i) {
                const Task& t = frontier[i];
                u32 cnt = t.end - t.begin;
                int nb = bins_for(t);
                cpu::parallel_for(chunks, [&](uint64_t c) {
                    bin_range(t, nb, t.begin + (u32)(cnt * c / chunks), t.begin + (u32)(cnt * (c + 1) / chunks),
                              part.data() + c * 3 * B);
                });
                for (int k = 0; k < 3 * nb; ++k) {
                    Bin m{};
                    for (uint64_t c = 0; c < chunks; ++c) {
                        m.box.extend(part[c * 3 * B + k].box); m.count += part[c * 3 * B + k].count; m.shapes += part[c * 3 * B + k].shapes;
                    }
                    merged[k] = m;
                }
                mids[i] = process(t, nb, merged.data(), &child_bounds[i]);
            }
        }
        // Allocate children in frontier order (a sequential scan: deterministic numbering).
        next.clear();
        for (size_t i = 0; i < frontier.size(); ++i) {
            const Task& t = frontier[i];
            BvhNode& node = res.nodes[t.node];
            set_node_box(node, t.box);
            max_depth_seen = std::max(max_depth_seen, (int)t.depth);
            float rel = rootA > 0.f ? t.box.half_area(as) / rootA : 1.f;
            if (mids[i] == 0) {
                node.first = t.begin;
                node.count = t.end - t.begin;
                sah += cfg.intersection_cost * rel * blocks(node.count, t.shapes);
            } else {
                u32 l = (u32)res.nodes.size();
                res.nodes.push_back(BvhNode{});
                res.nodes.push_back(BvhNode{});
                res.nodes[t.node].first = l;
                res.nodes[t.node].count = 0;
                sah += cfg.traversal_cost * rel;
                const ChildBounds& cb = child_bounds[i];
                // An empty box marks "bounds unknown": computed below.
                next.push_back(Task{l, t.begin, mids[i], t.depth + 1, cb.known ? cb.box[0] : BBox::empty(),
                                    cb.known ? cb.cbox[0] : BBox::empty(), cb.shapes[0]});
                next.push_back(Task{l + 1, mids[i], t.end, t.depth + 1, cb.known ? cb.box[1] : BBox::empty(),
                                    cb.known ? cb.cbox[1] : BBox::empty(), cb.shapes[1]});
            }
        }
        // Child bounds not known from the split (index splits): parallel over
        // the tasks, or over primitives for wide ones.
        if ((int)next.size() >= 2 * threads) {
            cpu::parallel_for(next.size(), [&](uint64_t i) {
                Task& t = next[i];
                if (!t.box.is_empty()) return;
                for (u32 k = t.begin; k < t.end; ++k) {
                    t.box.extend(refs[k].box); t.cbox.extend(refs[k].c); t.shapes += refs[k].id >= cfg.first_shape;
                }
            });
        } else {
            for (Task& t : next) {
                if (!t.box.is_empty()) continue;
                auto r = range_bounds(t.begin, t.end); t.box = r.box; t.cbox = r.cbox; t.shapes = r.shapes;
            }
        }
        frontier.swap(next);
    }
    cpu::parallel_for(n, [&](uint64_t i) { ids[i] = refs[i].id; }, 4096);
    res.prim_index = std::move(ids);
    res.sah_cost = sah;
    res.depth = max_depth_seen;
    res.build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return res;
}

}  // namespace hg
