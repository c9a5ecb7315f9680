// Host-only. Binned SAH with spatial splits (SBVH: Stich, Friedrich, Dietrich 2009, "Spatial Splits in
// Bounding Volume Hierarchies"), the counterpart of Embree's HIGH build quality.
//
// Per node, as the binned builder (binned_sah_builder.h, whose binning, object-split sweep and
// partition it reuses): the best object split over 32 centroid bins. Where that split's two children
// overlap by more than alpha of the root's area (Stich et al.'s restriction, section 4.5, alpha =
// 1e-5), it also bins the node's box spatially: each reference is clipped to the bins it crosses
// (triangles by their edges, other primitives by their box), entering bin b0 and leaving bin b1. The
// cheaper of the two splits wins; a spatial split sends the references on one side of the plane to
// that child and splits those crossing it, unless putting one whole into a child is cheaper (their
// "reference unsplitting", section 4.4). A split reference is a triangle in both children's leaves,
// with each child's box clipped, so the leaves reference some triangles more than once (prim_index
// has duplicates); traversal needs no change.
//
// Duplicates are bounded: a budget of extra references (SbvhConfig::split_budget of the input count)
// is handed down the tree, each child getting the parent's remainder in proportion to its references
// (as Embree's extended ranges), so the tree depends on the input only, not on the thread count or
// the order tasks run in. Spatial splits are never tried once a task's budget is spent.
//
// Parallel as the binned builder's two phases, more simply: tasks above binned_job_size(n) are
// split one at a time (the children as OpenMP tasks), the rest are jobs built depth-first on one
// thread each, largest first; every task owns its references (a vector), since a spatial split grows
// them.
#pragma once
#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>
#include "binned_sah_builder.h"

namespace hg {

// Where the triangles' vertices are (ids < num_tris are triangles of indices/positions): spatial
// splits clip triangles by their edges. Without it (or for ids >= num_tris) a reference is clipped
// by its box, which is also correct, only looser.
struct SplitGeometry {
    const Vec3f* positions = nullptr;
    const u32* indices = nullptr;
    u32 num_tris = 0;
};

// Defaults measured with bench/bvh_harness.cpp (docs/bvh.md, "Spatial splits"): spatial bins on all
// three axes at every node made the tree only 2-3% faster on Sibenik than these, at 7x the build time.
struct SbvhConfig {
    float split_budget = 0.3f;    // extra references allowed, as a fraction of the primitives
    float overlap_alpha = 1e-5f;  // try spatial splits where the object split's children overlap more (x root area)
    int spatial_bins = 16;        // as Embree's spatial binning
    u32 min_refs = 256;           // no spatial splits of smaller nodes
    bool largest_axis = true;     // spatial bins along the node's longest axis only
    // No spatial split at a node holding a reference whose box has more than this fraction of the
    // root's area (0: none). Such a triangle (Conference's floor and ceiling, 0.55 of the root) is met
    // by most rays anyway: kept whole it ends, as in the binned tree, in one leaf near the root, where
    // split its pieces share leaves with small geometry and camera rays test 6.3-6.7 blocks instead of
    // 4.0. Measured 0.02-0.3 (docs/bvh.md): at 0.1 Sibenik's tree is unchanged and Conference's camera
    // rays are 1.3x faster than without it (harness medians).
    float keep_whole_area = 0.1f;
};

namespace detail {

// The spatial bins of one node: bin k of axis a is [k][a]; a reference enters the bin of its low
// side and leaves from the bin of its high side.
struct SpatialBins {
    Box4 box[kMaxBins][3];
    u32 enter[kMaxBins][3], leave[kMaxBins][3];
    u32 enter_sh[kMaxBins][3], leave_sh[kMaxBins][3];
    void clear(int nb) {
        for (int k = 0; k < nb; ++k)
            for (int a = 0; a < 3; ++a) { box[k][a] = Box4::empty(); enter[k][a] = leave[k][a] = enter_sh[k][a] = leave_sh[k][a] = 0; }
    }
};

struct SpatialSplit {
    int axis = -1;
    int bin = 0;  // the plane between bin `bin` and bin + 1
    float cost = kInf;
    u32 nl = 0, nr = 0;  // references on each side, split ones on both
    Box4 bl, br;         // the sides' boxes from the bins
};

// A task: its own references and their bounds.
struct SbvhTask {
    std::vector<PrimRef> refs;
    Box4 box, cbox;
    u32 shapes = 0, depth = 0, extra = 0;  // extra: references it may still add by spatial splits
    float max_area = 0.f;                  // the largest reference box's half-area
};

inline float box4_half_area(const Box4& b, F4 as4) {
    if (f4_get(b.lo, 0) > f4_get(b.hi, 0)) return 0.f;
    return f4_half_area(b.lo, b.hi, as4);
}

inline bool box4_finite(const Box4& b) {
    for (int a = 0; a < 3; ++a) {
        const float l = f4_get(b.lo, a), h = f4_get(b.hi, a);
        if (!(l - l == 0.f) || !(h - h == 0.f)) return false;
    }
    return true;
}

struct SbvhBuild {
    const BuildConfig& cfg;
    const SbvhConfig& sc;
    SplitGeometry geo;
    int B;
    float as;
    F4 as4;
    float rootA;

    BinnedBuild binned(PrimRef* refs) const { return BinnedBuild{cfg, refs, B, as, as4, rootA}; }
    float blocks(u32 n, u32 shapes) const { return leaf_blocks(n, shapes, (u32)cfg.block, cfg.shape_cost); }
    bool is_shape(u32 id) const { return id >= cfg.first_shape; }
    // A triangle's vertices (false for shapes, or without geometry: those are clipped by their boxes).
    bool vertices(u32 id, Vec3f v[3]) const {
        if (!geo.positions || id >= geo.num_tris || is_shape(id)) return false;
        for (int k = 0; k < 3; ++k) v[k] = geo.positions[geo.indices[3 * (size_t)id + k]];
        return true;
    }
    // Where edge p-q crosses the plane x_a = x, widened by a few ulps so that rounding never shrinks
    // a clipped box below the triangle.
    static BBox crossing(Vec3f p, Vec3f q, int a, float x) {
        const float dq = q[a] - p[a];
        Vec3f c = p + (q - p) * (dq != 0.f ? clamp((x - p[a]) / dq, 0.f, 1.f) : 0.f);
        c[a] = x;
        const Vec3f w = vabs(c) * 4e-7f + vec3(1e-30f);
        return {c - w, c + w};
    }

    // The node's spatial bins along axis a: lo + (hi - lo) * k / nb, bin index trunc((x - lo) * scale)
    // clamped (a NaN goes to bin 0).
    struct Axis {
        float lo, ext, scale;
        int nb;
        int bin(float x) const {
            float v = (x - lo) * scale;
            if (!(v >= 0.f)) v = 0.f;
            if (v > (float)(nb - 1)) v = (float)(nb - 1);
            return (int)v;
        }
        float plane(int k) const { return lo + ext * ((float)(k + 1) / (float)nb); }  // between bins k and k + 1
    };

    // r clipped to x_a <= pos (l) and x_a >= pos (r); an empty side gets an empty box. A triangle's
    // sides are the boxes of its vertices and edge crossings on each side, intersected with r's box;
    // any other primitive's are r's box cut at pos.
    void split_ref(const PrimRef& r, int a, float pos, PrimRef* l, PrimRef* rr) const {
        *l = r; *rr = r;
        Vec3f v[3];
        if (vertices(r.id, v)) {
            BBox L = BBox::empty(), R = BBox::empty();
            for (int e = 0; e < 3; ++e) {
                const Vec3f v0 = v[e], v1 = v[e == 2 ? 0 : e + 1];
                const float c0 = v0[a], c1 = v1[a];
                if (c0 <= pos) L.extend(v0);
                if (c0 >= pos) R.extend(v0);
                if ((c0 < pos && c1 > pos) || (c0 > pos && c1 < pos)) {
                    const BBox pb = crossing(v0, v1, a, pos);
                    L.extend(pb); R.extend(pb);
                }
            }
            for (int k = 0; k < 3; ++k) {
                l->lo[k] = maxf(L.lo[k], r.lo[k]); l->hi[k] = minf(L.hi[k], r.hi[k]);
                rr->lo[k] = maxf(R.lo[k], r.lo[k]); rr->hi[k] = minf(R.hi[k], r.hi[k]);
            }
        }
        l->hi[a] = minf(l->hi[a], pos);
        rr->lo[a] = maxf(rr->lo[a], pos);
    }
    static bool ref_empty(const PrimRef& r) { return !(r.lo[0] <= r.hi[0] && r.lo[1] <= r.hi[1] && r.lo[2] <= r.hi[2]); }

    Axis axis_of(const SbvhTask& t, int a, int nb) const {
        const float lo = f4_get(t.box.lo, a), ext = f4_get(t.box.hi, a) - lo;
        return Axis{lo, ext, ext > 0.f ? (float)nb / ext : 0.f, nb};
    }

    // r's part in each bin b0..b1 of axis a, added to the bins' boxes. A triangle's part in a bin is
    // bounded by its vertices there and its edges' crossings of the bin's planes (each edge walks the
    // planes it crosses once), then cut to r's box; any other
    // primitive's is r's box cut to the bin.
    void clip_to_bins(const PrimRef& r, const Vec3f* v, int a, const Axis& ax, int b0, int b1, SpatialBins& sb) const {
        BBox piece[kMaxBins];
        for (int b = b0; b <= b1; ++b) piece[b] = BBox::empty();
        if (v) {
            for (int e = 0; e < 3; ++e) {
                Vec3f p = v[e], q = v[e == 2 ? 0 : e + 1];
                if (p[a] > q[a]) std::swap(p, q);
                const int bp = ax.bin(p[a]), bq = ax.bin(q[a]);
                if (bp >= b0 && bp <= b1) piece[bp].extend(p);
                if (bq >= b0 && bq <= b1) piece[bq].extend(q);
                for (int b = std::max(bp, b0 - 1); b < bq && b <= b1; ++b) {  // the plane between b and b + 1
                    const BBox cb = crossing(p, q, a, ax.plane(b));
                    if (b >= b0) piece[b].extend(cb);
                    if (b + 1 <= b1) piece[b + 1].extend(cb);
                }
            }
        } else {
            for (int b = b0; b <= b1; ++b) piece[b] = BBox{{r.lo[0], r.lo[1], r.lo[2]}, {r.hi[0], r.hi[1], r.hi[2]}};
        }
        for (int b = b0; b <= b1; ++b) {
            BBox& x = piece[b];
            for (int k = 0; k < 3; ++k) { x.lo[k] = maxf(x.lo[k], r.lo[k]); x.hi[k] = minf(x.hi[k], r.hi[k]); }
            if (b > b0) x.lo[a] = maxf(x.lo[a], ax.plane(b - 1));
            if (b < b1) x.hi[a] = minf(x.hi[a], ax.plane(b));
            if (x.lo.x <= x.hi.x && x.lo.y <= x.hi.y && x.lo.z <= x.hi.z)
                sb.box[b][a].extend(f4_set(x.lo.x, x.lo.y, x.lo.z), f4_set(x.hi.x, x.hi.y, x.hi.z));
        }
    }

    // The cheapest spatial plane of the node (SAH over the clipped bins, the binned sweep's costs).
    SpatialSplit best_spatial(const SbvhTask& t, int nb, SpatialBins& sb) const {
        SpatialSplit best;
        sb.clear(nb);
        Axis ax[3];
        for (int a = 0; a < 3; ++a) ax[a] = axis_of(t, a, nb);
        if (sc.largest_axis) {
            int m = 0;
            for (int a = 1; a < 3; ++a) if (ax[a].ext > ax[m].ext) m = a;
            for (int a = 0; a < 3; ++a) if (a != m) ax[a].ext = 0.f;
        }
        for (const PrimRef& r : t.refs) {
            const u32 s = is_shape(r.id) ? 1u : 0u;
            Vec3f v[3];
            const bool tri = vertices(r.id, v);
            for (int a = 0; a < 3; ++a) {
                if (!(ax[a].ext > 0.f)) continue;
                const int b0 = ax[a].bin(r.lo[a]), b1 = std::max(b0, ax[a].bin(r.hi[a]));
                sb.enter[b0][a]++; sb.leave[b1][a]++;
                sb.enter_sh[b0][a] += s; sb.leave_sh[b1][a] += s;
                if (b0 == b1) { sb.box[b0][a].extend(r.l(), r.h()); continue; }
                clip_to_bins(r, tri ? v : nullptr, a, ax[a], b0, b1, sb);
            }
        }
        for (int a = 0; a < 3; ++a) {
            if (!(ax[a].ext > 0.f)) continue;
            float right_area[kMaxBins];
            u32 right_n[kMaxBins], right_s[kMaxBins];
            Box4 acc = Box4::empty();
            u32 n = 0, s = 0;
            for (int k = nb - 1; k > 0; --k) {
                acc.extend(sb.box[k][a]); n += sb.leave[k][a]; s += sb.leave_sh[k][a];
                right_area[k] = n ? box4_half_area(acc, as4) : 0.f; right_n[k] = n; right_s[k] = s;
            }
            acc = Box4::empty(); n = 0; s = 0;
            for (int k = 0; k < nb - 1; ++k) {
                acc.extend(sb.box[k][a]); n += sb.enter[k][a]; s += sb.enter_sh[k][a];
                if (n == 0 || right_n[k + 1] == 0) continue;
                const float c = box4_half_area(acc, as4) * blocks(n, s) + right_area[k + 1] * blocks(right_n[k + 1], right_s[k + 1]);
                if (c < best.cost) {
                    best.cost = c; best.axis = a; best.bin = k; best.nl = n; best.nr = right_n[k + 1];
                    best.bl = acc;
                }
            }
        }
        if (best.axis >= 0) {  // the right side's box again (not kept per plane above)
            best.br = Box4::empty();
            for (int k = best.bin + 1; k < nb; ++k) best.br.extend(sb.box[k][best.axis]);
        }
        return best;
    }

    static void finish(SbvhTask& c, const BuildConfig& cfg, F4 as4) {  // bounds of a task's references
        c.box = Box4::empty(); c.cbox = Box4::empty(); c.shapes = 0; c.max_area = 0.f;
        for (const PrimRef& r : c.refs) {
            const F4 l = r.l(), h = r.h(), m = f4_xyz(l + h);
            c.box.extend(l, h); c.cbox.extend(m, m); c.shapes += r.id >= cfg.first_shape;
            c.max_area = maxf(c.max_area, f4_half_area(l, h, as4));
        }
    }

    // Split t by the spatial plane s into kids (t's references are consumed).
    void spatial_partition(SbvhTask& t, int nb, const SpatialSplit& s, SbvhTask kids[2]) const {
        const Axis ax = axis_of(t, s.axis, nb);
        const float pos = ax.plane(s.bin);
        const float al = box4_half_area(s.bl, as4), ar = box4_half_area(s.br, as4);
        const float nl = (float)s.nl, nr = (float)s.nr;
        kids[0].refs.reserve(s.nl); kids[1].refs.reserve(s.nr);
        u32 dup = 0;
        for (const PrimRef& r : t.refs) {
            const int b0 = ax.bin(r.lo[s.axis]), b1 = std::max(b0, ax.bin(r.hi[s.axis]));
            if (b1 <= s.bin) { kids[0].refs.push_back(r); continue; }
            if (b0 > s.bin) { kids[1].refs.push_back(r); continue; }
            // Crossing the plane: whole into one side where that is cheaper than splitting (Stich et
            // al. 4.4, with the bins' boxes and counts), else split.
            Box4 wl = s.bl, wr = s.br;
            wl.extend(r.l(), r.h()); wr.extend(r.l(), r.h());
            const float c_split = al * nl + ar * nr;
            const float c_left = box4_half_area(wl, as4) * nl + ar * (nr - 1.f);
            const float c_right = al * (nl - 1.f) + box4_half_area(wr, as4) * nr;
            if (c_left < c_split && c_left <= c_right) { kids[0].refs.push_back(r); continue; }
            if (c_right < c_split) { kids[1].refs.push_back(r); continue; }
            PrimRef lp, rp;
            split_ref(r, s.axis, pos, &lp, &rp);
            const bool le = ref_empty(lp), re = ref_empty(rp);
            if (le && re) { kids[0].refs.push_back(r); continue; }  // cannot happen: r is not empty
            if (!le) kids[0].refs.push_back(lp);
            if (!re) kids[1].refs.push_back(rp);
            dup += (!le && !re) ? 1u : 0u;
        }
        hand_down(t, t.extra > dup ? t.extra - dup : 0u, kids);
    }

    // After a split: the budget left to the children in proportion to their references (Embree's
    // extended ranges), t's references released, the children's bounds.
    void hand_down(SbvhTask& t, u32 extra, SbvhTask kids[2]) const {
        const u64 n0 = kids[0].refs.size(), n1 = kids[1].refs.size();
        kids[0].extra = (u32)(extra * n0 / std::max<u64>(n0 + n1, 1));
        kids[1].extra = extra - kids[0].extra;
        std::vector<PrimRef>().swap(t.refs);
        finish(kids[0], cfg, as4); finish(kids[1], cfg, as4);
    }
    static void split_by_index(const SbvhTask& t, SbvhTask kids[2]) {
        const size_t mid = t.refs.size() / 2;
        kids[0].refs.assign(t.refs.begin(), t.refs.begin() + mid);
        kids[1].refs.assign(t.refs.begin() + mid, t.refs.end());
    }

    // One node: 0 = leaf (t untouched), 1 = split into kids (t's references consumed).
    int step(SbvhTask& t, Bins* bins, SpatialBins& sb, SbvhTask kids[2]) const {
        const u32 count = (u32)t.refs.size();
        kids[0].depth = kids[1].depth = t.depth + 1;
        if (count <= 1 || (int)t.depth >= cfg.max_depth) return 0;
        const BinnedBuild bb = binned(t.refs.data());
        const Task tk{0, 0, count, t.depth, t.box, t.cbox, t.shapes, true};
        const Binning g = bb.binning(tk);
        bb.bin_range(tk, g, 0, count, bins[0], &bins[1]);
        const Split os = bb.best_split(tk, g.nb, bins[0]);
        const float parentA = box4_half_area(t.box, as4);
        float best = os.cost;
        SpatialSplit ss;
        const int snb = std::min(g.nb, clamp(sc.spatial_bins, 2, kMaxBins));
        const bool whole = sc.keep_whole_area > 0.f && t.max_area > sc.keep_whole_area * rootA;
        if (!whole && os.axis >= 0 && t.extra > 0 && count >= sc.min_refs && box4_finite(t.box)) {
            Box4 c0 = Box4::empty(), c1 = Box4::empty();
            for (int k = 0; k < g.nb; ++k) (k <= os.bin ? c0 : c1).extend(bins[0].box[k][os.axis]);
            const Box4 ov{f4_max(c0.lo, c1.lo), f4_min(c0.hi, c1.hi)};
            bool overlap = true;
            for (int a = 0; a < 3; ++a) overlap &= f4_get(ov.lo, a) <= f4_get(ov.hi, a);
            if (overlap && f4_half_area(ov.lo, ov.hi, as4) > sc.overlap_alpha * rootA) {
                ss = best_spatial(t, snb, sb);
                // within the budget (the split references before unsplitting), and both sides smaller
                if (ss.axis >= 0 && ss.cost < best && ss.nl + ss.nr - count <= t.extra && ss.nl < count && ss.nr < count)
                    best = ss.cost;
                else
                    ss.axis = -1;
            }
        }
        if (os.axis < 0 && ss.axis < 0) {
            if ((int)count <= cfg.max_leaf) return 0;
            split_by_index(t, kids);  // every centroid in one place
        } else {
            const float leaf_cost = cfg.intersection_cost * blocks(count, t.shapes);
            const float split_cost = parentA > 0.f ? cfg.traversal_cost + cfg.intersection_cost * best / parentA : kInf;
            if ((int)count <= cfg.max_leaf && leaf_cost <= split_cost) return 0;
            if (ss.axis >= 0) {
                spatial_partition(t, snb, ss, kids);
                return 1;
            }
            Box4 cl, cr;
            u32 sl;
            const u32 i = bb.partition(BinnedBuild::side(g, os), 0, count, &cl, &cr, &sl);
            if (i == 0 || i == count) {  // cannot happen: both sides have bins
                split_by_index(t, kids);
            } else {
                kids[1].refs.assign(t.refs.begin() + i, t.refs.end());
                t.refs.resize(i);
                kids[0].refs = std::move(t.refs);
            }
        }
        hand_down(t, t.extra, kids);
        return 1;
    }

    double node_sah(const SbvhTask& t, bool leaf) const {
        const float rel = rootA > 0.f ? box4_half_area(t.box, as4) / rootA : 1.f;
        return leaf ? cfg.intersection_cost * rel * blocks((u32)t.refs.size(), t.shapes) : cfg.traversal_cost * rel;
    }

    // A job: the whole subtree of t, depth-first, on this thread; nodes and leaf entries local (root
    // at 0, children adjacent after their parent).
    struct Subtree {
        HostVec<BvhNode> nodes;
        std::vector<u32> prims;
        double sah = 0.0;
        int depth = 0;
    };
    void build_subtree(SbvhTask root, Subtree& out) const {
        std::unique_ptr<Bins[]> bins(new Bins[2]);
        std::unique_ptr<SpatialBins> sb(new SpatialBins);
        out.nodes.assign(1, BvhNode{});
        struct Pending { SbvhTask t; u32 node; };
        std::vector<Pending> stack;
        SbvhTask t = std::move(root);
        u32 at = 0;
        for (;;) {
            set_node_box(out.nodes[at], t.box.bbox());
            out.depth = std::max(out.depth, (int)t.depth);
            SbvhTask kids[2];
            if (step(t, bins.get(), *sb, kids) == 0) {
                out.sah += node_sah(t, true);
                BvhNode& n = out.nodes[at];
                n.first = (u32)out.prims.size();
                n.count = (u32)t.refs.size();
                for (const PrimRef& r : t.refs) out.prims.push_back(r.id);
                if (stack.empty()) break;
                t = std::move(stack.back().t);
                at = stack.back().node;
                stack.pop_back();
                continue;
            }
            out.sah += node_sah(t, false);
            const u32 l = (u32)out.nodes.size();
            out.nodes[at].first = l;
            out.nodes[at].count = 0;
            out.nodes.push_back(BvhNode{});
            out.nodes.push_back(BvhNode{});
            stack.push_back({std::move(kids[1]), l + 1});
            t = std::move(kids[0]);
            at = l;
        }
    }
};

// Phase 1's tree (above the jobs), numbered breadth-first at the end.
struct SbvhTop {
    BBox box;
    int kind = 0;  // 0: leaf, 1: interior, 2: job
    std::unique_ptr<SbvhTop> kid[2];
    std::vector<u32> prims;  // a leaf's (only at the depth limit)
    u32 depth = 0;
    double sah = 0.0;
    SbvhTask task;  // a job's, until it is built
    u32 job_size = 0;
    SbvhBuild::Subtree sub;
};

inline void sbvh_top(const SbvhBuild& b, SbvhTask t, SbvhTop* out, u32 job) {
    out->box = t.box.bbox();
    out->depth = t.depth;
    if (t.refs.size() <= job) {
        out->kind = 2;
        out->job_size = (u32)t.refs.size();
        out->task = std::move(t);
        return;
    }
    std::unique_ptr<Bins[]> bins(new Bins[2]);
    std::unique_ptr<SpatialBins> sb(new SpatialBins);
    SbvhTask kids[2];
    const int d = b.step(t, bins.get(), *sb, kids);
    bins.reset(); sb.reset();
    out->sah = b.node_sah(t, d == 0);
    if (d == 0) {
        out->kind = 0;
        for (const PrimRef& r : t.refs) out->prims.push_back(r.id);
        return;
    }
    out->kind = 1;
    out->kid[0].reset(new SbvhTop);
    out->kid[1].reset(new SbvhTop);
    SbvhTop* lo = out->kid[0].get();
    SbvhTask* left = new SbvhTask(std::move(kids[0]));
    const SbvhBuild* self = &b;
#pragma omp task firstprivate(left, lo, self, job)
    {
        sbvh_top(*self, std::move(*left), lo, job);
        delete left;
    }
    sbvh_top(b, std::move(kids[1]), out->kid[1].get(), job);
}

}  // namespace detail

// boxes: one per primitive; ids: the primitives to include; geo: the triangles (ids < geo.num_tris)
// for clipping. Returns the BvhNode tree and prim_index (with duplicates where references were split).
inline BuildResult build_sbvh(const BBox* boxes, std::vector<u32> ids, const SplitGeometry& geo,
                              const BuildConfig& cfg = {}, const SbvhConfig& sc = {}) {
    using namespace detail;
    auto t0 = std::chrono::steady_clock::now();
    BuildResult res;
    res.builder = "sbvh";
    const u32 n = (u32)ids.size();
    if (n == 0) return res;
    SbvhTask root;
    root.refs.resize(n);
    for (u32 i = 0; i < n; ++i) {
        const BBox& x = boxes[ids[i]];
        PrimRef& q = root.refs[i];
        q.lo[0] = x.lo.x; q.lo[1] = x.lo.y; q.lo[2] = x.lo.z; q.id = ids[i];
        q.hi[0] = x.hi.x; q.hi[1] = x.hi.y; q.hi[2] = x.hi.z; q.pad = 0;
    }
    SbvhBuild::finish(root, cfg, f4_splat(1.f));  // the root's box, which gives the area scale
    const float budget = sc.split_budget > 0.f ? sc.split_budget : 0.f;  // NaN: none
    root.extra = (u32)std::min<double>((double)n * budget, 4.0e9 - n);
    const BBox root_box = root.box.bbox();
    SbvhBuild b{cfg, sc, geo, clamp(cfg.bins, 2, kMaxBins), root_box.area_scale(), f4_splat(1.f), 0.f};
    b.as4 = f4_splat(b.as);
    b.rootA = root_box.half_area(b.as);
    SbvhBuild::finish(root, cfg, b.as4);  // its largest reference's area in that scale
    const u32 job = binned_job_size(n);
    if (n <= job) {
        SbvhBuild::Subtree sub;
        b.build_subtree(std::move(root), sub);
        res.nodes = std::move(sub.nodes);
        res.prim_index = std::move(sub.prims);
        res.sah_cost = sub.sah;
        res.depth = sub.depth;
        res.build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        return res;
    }
    SbvhTop top;
    struct Q { SbvhTop* t; u32 slot; };
    std::vector<Q> queue{{&top, 0}}, jobs;
    double sah = 0.0;
    int depth = 0;
#pragma omp parallel num_threads(cpu::num_threads())
#pragma omp single
    {
#pragma omp taskgroup
        sbvh_top(b, std::move(root), &top, job);
        // Number phase 1's nodes breadth-first (finding the jobs), build the jobs largest first (see
        // build_binned_sah), then append their subtrees in breadth-first order.
        res.nodes.assign(1, BvhNode{});
        for (size_t i = 0; i < queue.size(); ++i) {
            SbvhTop* t = queue[i].t;
            BvhNode& node = res.nodes[queue[i].slot];
            set_node_box(node, t->box);
            depth = std::max(depth, (int)t->depth);
            if (t->kind == 2) { jobs.push_back(queue[i]); continue; }
            sah += t->sah;
            if (t->kind == 0) {
                node.first = (u32)res.prim_index.size(); node.count = (u32)t->prims.size();
                res.prim_index.insert(res.prim_index.end(), t->prims.begin(), t->prims.end());
                continue;
            }
            const u32 l = (u32)res.nodes.size();
            node.first = l; node.count = 0;
            res.nodes.push_back(BvhNode{}); res.nodes.push_back(BvhNode{});  // invalidates `node`
            queue.push_back({t->kid[0].get(), l}); queue.push_back({t->kid[1].get(), l + 1});
        }
        std::vector<SbvhTop*> order(jobs.size());
        for (size_t j = 0; j < jobs.size(); ++j) order[j] = jobs[j].t;
        std::stable_sort(order.begin(), order.end(), [](const SbvhTop* p, const SbvhTop* q) { return p->job_size > q->job_size; });
        const u32 nj = (u32)order.size();
#pragma omp taskloop grainsize(1) default(shared)
        for (u32 j = 0; j < nj; ++j) b.build_subtree(std::move(order[j]->task), order[j]->sub);
    }
    for (const Q& q : jobs) {
        const SbvhBuild::Subtree& st = q.t->sub;
        const u32 off = (u32)res.nodes.size() - 1, poff = (u32)res.prim_index.size();  // local k >= 1 -> off + k
        res.nodes.resize(res.nodes.size() + st.nodes.size() - 1);
        for (size_t x = 0; x < st.nodes.size(); ++x) {
            BvhNode nd = st.nodes[x];
            nd.first += nd.is_leaf() ? poff : off;
            res.nodes[x == 0 ? q.slot : off + x] = nd;
        }
        res.prim_index.insert(res.prim_index.end(), st.prims.begin(), st.prims.end());
        sah += st.sah;
        depth = std::max(depth, st.depth);
    }
    res.sah_cost = sah;
    res.depth = depth;
    res.build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return res;
}

}  // namespace hg
