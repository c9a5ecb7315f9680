// Host-only. Parallel binned SAH BVH builder (Wald 2007, "On fast Construction of
// SAH-based Bounding Volume Hierarchies"; the binned build of the paper's [16]).
//
// Two phases (as Embree's builders: data-parallel at the top, one thread per subtree below), all in
// one OpenMP parallel region of tasks, so a thread that the (shared) machine does not schedule for a
// while delays no barrier: the others take its work.
// 1. A task larger than binned_job_size(n) is binned and partitioned in fixed chunks of kChunk
//    primitives (taskloops: each chunk bins into its own bins, merged; each chunk partitions itself
//    in place, then the misplaced primitives trade places across mid); its two children are tasks.
// 2. Every smaller task is a job: one thread builds its whole subtree depth-first, in place, into a
//    local node array (its working set is in cache). The jobs run once phase 1 has found them all,
//    one taskloop, largest first (run inside phase 1's task tree, one thread took them all on some
//    scenes).
// At the end phase 1's nodes are numbered breadth-first from the root and the jobs' subtrees
// appended in that order. Which tasks are jobs depends only on n, the chunks only on the counts, and
// binning is exact (min/max, integer sums): the tree is the same bit for bit for any thread count.
//
// The split decisions are those of the level-by-level builder this replaced (the same 32 bins,
// fewer for small nodes, the same block cost and leaf rule, the same float arithmetic), so the
// leaves hold the same primitive sets and the SAH cost is the same; only the numbering of the nodes
// and the order of the primitives inside a leaf differ (issue #19; docs/bvh.md, "Binned SAH").
#pragma once
#include <algorithm>
#include <chrono>
#include <cstring>
#include <memory>
#include <vector>
#include "build_result.h"
#include "node.h"
#include "../parallel/parallel_cpu.h"
#if defined(__SSE2__)
#include <immintrin.h>
#endif

namespace hg {

namespace detail {

constexpr int kMaxBins = 256;  // BuildConfig::bins is clamped to this
constexpr u32 kChunk = 16384;  // phase 1: primitives per work item (512 KB of PrimRefs)

// Four floats, lane 3 unused: a box corner or a centroid in one SSE register (a scalar
// stand-in without SSE). Every operation rounds as the scalar Vec3f code did (no FMA).
#if defined(__SSE2__)
struct F4 {
    __m128 v;
};
HG_INLINE F4 f4_load(const float* p) { return {_mm_load_ps(p)}; }  // 16-byte aligned
HG_INLINE F4 f4_set(float x, float y, float z) { return {_mm_setr_ps(x, y, z, 0.f)}; }
HG_INLINE F4 f4_splat(float x) { return {_mm_set1_ps(x)}; }
HG_INLINE F4 operator+(F4 a, F4 b) { return {_mm_add_ps(a.v, b.v)}; }
HG_INLINE F4 operator-(F4 a, F4 b) { return {_mm_sub_ps(a.v, b.v)}; }
HG_INLINE F4 operator*(F4 a, F4 b) { return {_mm_mul_ps(a.v, b.v)}; }
HG_INLINE F4 f4_min(F4 a, F4 b) { return {_mm_min_ps(a.v, b.v)}; }  // a < b ? a : b, as minf
HG_INLINE F4 f4_max(F4 a, F4 b) { return {_mm_max_ps(a.v, b.v)}; }
HG_INLINE F4 f4_xyz(F4 a) { return {_mm_and_ps(a.v, _mm_castsi128_ps(_mm_setr_epi32(-1, -1, -1, 0)))}; }
HG_INLINE float f4_get(F4 a, int i) { alignas(16) float f[4]; _mm_store_ps(f, a.v); return f[i]; }
// Bin indices of the three lanes: trunc(clamp(x, 0, hi)) (x >= 0 here, so the same as the old
// clamp((int)x, 0, nb - 1)).
HG_INLINE void f4_bins(F4 x, F4 hi, int out[4]) {
    _mm_store_si128(reinterpret_cast<__m128i*>(out), _mm_cvttps_epi32(_mm_min_ps(_mm_max_ps(x.v, _mm_setzero_ps()), hi.v)));
}
// Half area with the extents scaled by s (BBox::half_area's arithmetic: (ex*ey + ey*ez) + ez*ex).
HG_INLINE float f4_half_area(F4 lo, F4 hi, F4 s) {
    const __m128 e = _mm_sub_ps(_mm_mul_ps(f4_xyz(hi).v, s.v), _mm_mul_ps(f4_xyz(lo).v, s.v));
    const __m128 p = _mm_mul_ps(e, _mm_shuffle_ps(e, e, _MM_SHUFFLE(3, 0, 2, 1)));  // (x*y, y*z, z*x, 0)
    return (_mm_cvtss_f32(p) + _mm_cvtss_f32(_mm_shuffle_ps(p, p, 1))) + _mm_cvtss_f32(_mm_movehl_ps(p, p));
}
#else
struct F4 {
    float v[4];
};
HG_INLINE F4 f4_load(const float* p) { return {{p[0], p[1], p[2], 0.f}}; }
HG_INLINE F4 f4_set(float x, float y, float z) { return {{x, y, z, 0.f}}; }
HG_INLINE F4 f4_splat(float x) { return {{x, x, x, x}}; }
HG_INLINE F4 operator+(F4 a, F4 b) { return {{a.v[0] + b.v[0], a.v[1] + b.v[1], a.v[2] + b.v[2], 0.f}}; }
HG_INLINE F4 operator-(F4 a, F4 b) { return {{a.v[0] - b.v[0], a.v[1] - b.v[1], a.v[2] - b.v[2], 0.f}}; }
HG_INLINE F4 operator*(F4 a, F4 b) { return {{a.v[0] * b.v[0], a.v[1] * b.v[1], a.v[2] * b.v[2], 0.f}}; }
HG_INLINE F4 f4_min(F4 a, F4 b) { return {{minf(a.v[0], b.v[0]), minf(a.v[1], b.v[1]), minf(a.v[2], b.v[2]), 0.f}}; }
HG_INLINE F4 f4_max(F4 a, F4 b) { return {{maxf(a.v[0], b.v[0]), maxf(a.v[1], b.v[1]), maxf(a.v[2], b.v[2]), 0.f}}; }
HG_INLINE F4 f4_xyz(F4 a) { return a; }
HG_INLINE float f4_get(F4 a, int i) { return a.v[i]; }
HG_INLINE void f4_bins(F4 x, F4 hi, int out[4]) {
    for (int a = 0; a < 3; ++a) out[a] = (int)minf(maxf(x.v[a], 0.f), hi.v[a]);
}
HG_INLINE float f4_half_area(F4 lo, F4 hi, F4 s) {
    const float ex = hi.v[0] * s.v[0] - lo.v[0] * s.v[0], ey = hi.v[1] * s.v[1] - lo.v[1] * s.v[1],
                ez = hi.v[2] * s.v[2] - lo.v[2] * s.v[2];
    return ex * ey + ey * ez + ez * ex;
}
#endif

struct Box4 {
    F4 lo, hi;
    static Box4 empty() { return {f4_splat(kInf), f4_splat(-kInf)}; }
    HG_INLINE void extend(F4 l, F4 h) { lo = f4_min(lo, l); hi = f4_max(hi, h); }
    HG_INLINE void extend(const Box4& b) { extend(b.lo, b.hi); }
    BBox bbox() const { return {{f4_get(lo, 0), f4_get(lo, 1), f4_get(lo, 2)}, {f4_get(hi, 0), f4_get(hi, 1), f4_get(hi, 2)}}; }
};

// A primitive's box and id in 32 aligned bytes (as Embree's PrimRef): binned and partitioned in
// place, so every pass reads memory in order. Its centroid is never stored: lo + hi is twice the
// box centre exactly, and the builder bins those doubled centroids (scaling by two changes no
// bin index: every product and quotient of the binning is scaled by an exact power of two).
struct alignas(16) PrimRef {
    float lo[3];
    u32 id;
    float hi[3];
    u32 pad;
    HG_INLINE F4 l() const { return f4_load(lo); }
    HG_INLINE F4 h() const { return f4_load(hi); }
};
static_assert(sizeof(PrimRef) == 32, "PrimRef layout");

// The bins of one task (or one chunk of it): bin k of axis a is [k][a], so the split sweep reads
// the three axes' bin k together.
struct Bins {
    Box4 box[kMaxBins][3];
    alignas(16) u32 count[kMaxBins][4];   // lane 3 unused
    alignas(16) u32 shapes[kMaxBins][4];  // of count: non-triangle shapes (ids >= BuildConfig::first_shape)
    void clear(int nb) {
        for (int k = 0; k < nb; ++k)
            for (int a = 0; a < 4; ++a) {
                if (a < 3) box[k][a] = Box4::empty();
                count[k][a] = 0; shapes[k][a] = 0;
            }
    }
    void merge(const Bins& o, int nb) {
        for (int k = 0; k < nb; ++k)
            for (int a = 0; a < 3; ++a) {
                box[k][a].extend(o.box[k][a]); count[k][a] += o.count[k][a]; shapes[k][a] += o.shapes[k][a];
            }
    }
};

struct Task {
    u32 node, begin, end, depth;
    Box4 box, cbox;  // primitive bounds and doubled-centroid bounds
    u32 shapes;      // non-triangle shapes among [begin, end)
    bool known;      // bounds known (false after an index split: computed from the primitives)
};

struct Split {
    int axis = -1;
    int bin = 0;  // bins 0..bin go left
    float cost = kInf;
};

// How a task is binned (and partitioned by the same bin index, so that each child is exactly the
// union of its bins).
struct Binning {
    int nb;
    F4 lo, scale, top;  // bin = trunc(clamp((c - lo) * scale, 0, nb - 1))
};

inline void set_node_box(BvhNode& n, const BBox& b) {
    n.lo[0] = b.lo.x; n.lo[1] = b.lo.y; n.lo[2] = b.lo.z;
    n.hi[0] = b.hi.x; n.hi[1] = b.hi.y; n.hi[2] = b.hi.z;
}

// Everything one build shares; the per-task steps as members.
struct BinnedBuild {
    const BuildConfig& cfg;
    PrimRef* refs;
    int B;     // bins for a large task
    float as;  // BBox::area_scale of the root: areas in float without overflow (bbox.h)
    F4 as4;
    float rootA;

    // Small tasks get fewer bins: clearing and sweeping 3 x 32 bins for a handful of primitives
    // dominated the build otherwise.
    int bins_for(u32 count) const { return (int)clamp<u32>(count, 4u, (u32)B); }
    Binning binning(const Task& t) const {
        Binning b;
        b.nb = bins_for(t.end - t.begin);
        b.lo = t.cbox.lo;
        float sc[3];
        for (int a = 0; a < 3; ++a) {
            const float ext = f4_get(t.cbox.hi, a) - f4_get(t.cbox.lo, a);
            sc[a] = ext > 0.f ? b.nb / ext : 0.f;  // a flat axis puts everything in bin 0
        }
        b.scale = f4_set(sc[0], sc[1], sc[2]);
        b.top = f4_splat((float)(b.nb - 1));
        return b;
    }
    float blocks(u32 n, u32 shapes) const { return leaf_blocks(n, shapes, (u32)cfg.block, cfg.shape_cost); }

    // Bin [b, e) into out (cleared first); shape counts only where the task has shapes. With aux,
    // odd primitives go to a second set of bins, merged at the end: neighbouring primitives mostly
    // fall into the same bins, and one set makes every update wait for the previous one's store.
    template <bool kShapes>
    HG_INLINE void bin_one(const Binning& g, const PrimRef& q, Bins& out) const {
        int k[4];
        const F4 l = q.l(), h = q.h();
        f4_bins((f4_xyz(l + h) - g.lo) * g.scale, g.top, k);
        const u32 s = kShapes ? (q.id >= cfg.first_shape) : 0u;
        for (int a = 0; a < 3; ++a) {
            out.box[k[a]][a].extend(l, h);
            out.count[k[a]][a]++;
            if (kShapes) out.shapes[k[a]][a] += s;
        }
    }
    template <bool kShapes>
    void bin_range_t(const Binning& g, u32 b, u32 e, Bins& out, Bins* aux) const {
        out.clear(g.nb);
        if (!aux || e - b < 64) {
            for (u32 i = b; i < e; ++i) bin_one<kShapes>(g, refs[i], out);
            return;
        }
        aux->clear(g.nb);
        u32 i = b;
        for (; i + 1 < e; i += 2) { bin_one<kShapes>(g, refs[i], out); bin_one<kShapes>(g, refs[i + 1], *aux); }
        if (i < e) bin_one<kShapes>(g, refs[i], out);
        out.merge(*aux, g.nb);
    }
    void bin_range(const Task& t, const Binning& g, u32 b, u32 e, Bins& out, Bins* aux) const {
        if (t.shapes) bin_range_t<true>(g, b, e, out, aux);
        else bin_range_t<false>(g, b, e, out, aux);
    }

    // The SAH sweep over the bins' planes (Wald 2007): the cheapest plane of the first axis that has
    // it, axes in order, planes left to right, strictly cheaper only.
    Split best_split(const Task& t, int nb, const Bins& bins) const {
#if defined(__SSE2__)
        if (cfg.block == 4) return best_split4(t, nb, bins);
#endif
        Split s;
        float right_area[kMaxBins];
        u32 right_count[kMaxBins], right_shapes[kMaxBins];
        for (int a = 0; a < 3; ++a) {
            const float ext = f4_get(t.cbox.hi, a) - f4_get(t.cbox.lo, a);
            if (ext <= 0.f) continue;
            Box4 acc = Box4::empty();
            u32 cnt = 0, sh = 0;
            for (int k = nb - 1; k > 0; --k) {  // sweep from the right
                acc.extend(bins.box[k][a]); cnt += bins.count[k][a]; sh += bins.shapes[k][a];
                right_area[k] = cnt ? f4_half_area(acc.lo, acc.hi, as4) : 0.f; right_count[k] = cnt; right_shapes[k] = sh;
            }
            acc = Box4::empty(); cnt = 0; sh = 0;
            for (int k = 0; k < nb - 1; ++k) {  // plane between bin k and k+1
                acc.extend(bins.box[k][a]); cnt += bins.count[k][a]; sh += bins.shapes[k][a];
                if (cnt == 0 || right_count[k + 1] == 0) continue;
                const float c = f4_half_area(acc.lo, acc.hi, as4) * blocks(cnt, sh) +
                                right_area[k + 1] * blocks(right_count[k + 1], right_shapes[k + 1]);
                if (c < s.cost) { s.cost = c; s.axis = a; s.bin = k; }
            }
        }
        return s;
    }
#if defined(__SSE2__)
    // The same sweep with the three axes in the lanes of one register (blocks of 4 only): per lane the
    // same float operations in the same order, so the same costs bit for bit and the same choice.
    static HG_INLINE __m128 areas3(const Box4 b[3], __m128 s) {  // lane a: half area of b[a]
        __m128 e0 = f4_xyz(b[0].hi).v, e1 = f4_xyz(b[1].hi).v, e2 = f4_xyz(b[2].hi).v, e3 = _mm_setzero_ps();
        e0 = _mm_sub_ps(_mm_mul_ps(e0, s), _mm_mul_ps(f4_xyz(b[0].lo).v, s));
        e1 = _mm_sub_ps(_mm_mul_ps(e1, s), _mm_mul_ps(f4_xyz(b[1].lo).v, s));
        e2 = _mm_sub_ps(_mm_mul_ps(e2, s), _mm_mul_ps(f4_xyz(b[2].lo).v, s));
        _MM_TRANSPOSE4_PS(e0, e1, e2, e3);  // e0 = x extents of the three boxes, e1 = y, e2 = z
        return _mm_add_ps(_mm_add_ps(_mm_mul_ps(e0, e1), _mm_mul_ps(e1, e2)), _mm_mul_ps(e2, e0));
    }
    HG_INLINE __m128 blocks3(__m128i cnt, __m128i sh) const {  // leaf_blocks per lane, block = 4
        const __m128i tris = _mm_sub_epi32(cnt, sh);
        const __m128 nb = _mm_cvtepi32_ps(_mm_srli_epi32(_mm_add_epi32(tris, _mm_set1_epi32(3)), 2));
        return _mm_add_ps(nb, _mm_mul_ps(_mm_set1_ps(cfg.shape_cost), _mm_cvtepi32_ps(sh)));
    }
    Split best_split4(const Task& t, int nb, const Bins& bins) const {
        alignas(16) float ra[kMaxBins][4];
        alignas(16) u32 rc[kMaxBins][4], rs[kMaxBins][4];
        const __m128 s = as4.v;
        Box4 acc[3] = {Box4::empty(), Box4::empty(), Box4::empty()};
        __m128i cnt = _mm_setzero_si128(), sh = _mm_setzero_si128();
        for (int k = nb - 1; k > 0; --k) {  // sweep from the right
            for (int a = 0; a < 3; ++a) acc[a].extend(bins.box[k][a]);
            cnt = _mm_add_epi32(cnt, _mm_load_si128(reinterpret_cast<const __m128i*>(bins.count[k])));
            sh = _mm_add_epi32(sh, _mm_load_si128(reinterpret_cast<const __m128i*>(bins.shapes[k])));
            _mm_store_ps(ra[k], areas3(acc, s));
            _mm_store_si128(reinterpret_cast<__m128i*>(rc[k]), cnt);
            _mm_store_si128(reinterpret_cast<__m128i*>(rs[k]), sh);
        }
        // lanes of the axes with extent: the others are skipped, as lane 3 is
        alignas(16) float ext[4];
        _mm_store_ps(ext, _mm_sub_ps(t.cbox.hi.v, t.cbox.lo.v));
        const __m128i axes = _mm_setr_epi32(ext[0] > 0.f ? -1 : 0, ext[1] > 0.f ? -1 : 0, ext[2] > 0.f ? -1 : 0, 0);
        for (int a = 0; a < 3; ++a) acc[a] = Box4::empty();
        cnt = sh = _mm_setzero_si128();
        __m128 best = _mm_set1_ps(kInf);
        __m128i best_k = _mm_set1_epi32(-1);
        const __m128i zero = _mm_setzero_si128();
        for (int k = 0; k < nb - 1; ++k) {  // plane between bin k and k+1
            for (int a = 0; a < 3; ++a) acc[a].extend(bins.box[k][a]);
            cnt = _mm_add_epi32(cnt, _mm_load_si128(reinterpret_cast<const __m128i*>(bins.count[k])));
            sh = _mm_add_epi32(sh, _mm_load_si128(reinterpret_cast<const __m128i*>(bins.shapes[k])));
            const __m128i rcnt = _mm_load_si128(reinterpret_cast<const __m128i*>(rc[k + 1]));
            const __m128i rsh = _mm_load_si128(reinterpret_cast<const __m128i*>(rs[k + 1]));
            const __m128 c = _mm_add_ps(_mm_mul_ps(areas3(acc, s), blocks3(cnt, sh)), _mm_mul_ps(_mm_load_ps(ra[k + 1]), blocks3(rcnt, rsh)));
            const __m128i empty = _mm_or_si128(_mm_cmpeq_epi32(cnt, zero), _mm_cmpeq_epi32(rcnt, zero));
            const __m128i take = _mm_andnot_si128(empty, _mm_and_si128(axes, _mm_castps_si128(_mm_cmplt_ps(c, best))));
            best = _mm_or_ps(_mm_and_ps(_mm_castsi128_ps(take), c), _mm_andnot_ps(_mm_castsi128_ps(take), best));
            best_k = _mm_or_si128(_mm_and_si128(take, _mm_set1_epi32(k)), _mm_andnot_si128(take, best_k));
        }
        alignas(16) float bc[4];
        alignas(16) int bk[4];
        _mm_store_ps(bc, best);
        _mm_store_si128(reinterpret_cast<__m128i*>(bk), best_k);
        Split r;
        for (int a = 0; a < 3; ++a)
            if (bk[a] >= 0 && bc[a] < r.cost) { r.cost = bc[a]; r.axis = a; r.bin = bk[a]; }
        return r;
    }
#endif

    // The decision for one binned task: 0 = make a leaf, 1 = split at the bins' plane (split filled,
    // the children's boxes from the bins), 2 = split by index at the middle (all centroids coincide).
    int decide(const Task& t, int nb, const Bins& bins, Split* split, Box4 child[2]) const {
        const u32 count = t.end - t.begin;
        if (count <= 1 || (int)t.depth >= cfg.max_depth) return 0;
        const Split s = best_split(t, nb, bins);
        if (s.axis < 0) return (int)count > cfg.max_leaf ? 2 : 0;
        const float parentA = t.box.bbox().half_area(as);
        const float leaf_cost = cfg.intersection_cost * blocks(count, t.shapes);
        const float split_cost = parentA > 0.f ? cfg.traversal_cost + cfg.intersection_cost * s.cost / parentA : kInf;
        if ((int)count <= cfg.max_leaf && leaf_cost <= split_cost) return 0;
        child[0] = child[1] = Box4::empty();
        for (int k = 0; k < nb; ++k) child[k <= s.bin ? 0 : 1].extend(bins.box[k][s.axis]);
        *split = s;
        return 1;
    }

    // The partition's side test, the binning's bin index <= bin without computing it: for x >= 0,
    // trunc(min(x, nb - 1)) <= bin < nb - 1 exactly when x < bin + 1 (and a NaN x, bin 0 in the
    // binning, goes left here too).
    struct Side {
        int a;
        float lo, scale, thr;
        HG_INLINE bool operator()(const PrimRef& q) const { return !(((q.lo[a] + q.hi[a]) - lo) * scale >= thr); }
    };
    static Side side(const Binning& g, const Split& s) {
        return Side{s.axis, f4_get(g.lo, s.axis), f4_get(g.scale, s.axis), (float)(s.bin + 1)};
    }

    // Hoare partition of [b, e) in place by the binning's own bin index, gathering the two sides'
    // doubled-centroid bounds and the left side's shapes; returns where the right side starts.
    u32 partition(const Side& left_of, u32 b, u32 e, Box4* cl_out, Box4* cr_out, u32* sl_out) const {
        u32 i = b, j = e, sl = 0;
        Box4 cl = Box4::empty(), cr = Box4::empty();
        for (;;) {
            while (i < j && left_of(refs[i])) {
                const F4 c = f4_xyz(refs[i].l() + refs[i].h());
                cl.extend(c, c); sl += refs[i].id >= cfg.first_shape; ++i;
            }
            while (i < j && !left_of(refs[j - 1])) {
                const F4 c = f4_xyz(refs[j - 1].l() + refs[j - 1].h());
                cr.extend(c, c); --j;
            }
            if (i >= j) break;
            std::swap(refs[i], refs[j - 1]);
        }
        *cl_out = cl; *cr_out = cr; *sl_out = sl;
        return i;
    }

    // Bounds of [b, e): box, doubled-centroid box, shapes.
    void bounds(u32 b, u32 e, Box4* box, Box4* cbox, u32* shapes) const {
        Box4 bx = Box4::empty(), cb = Box4::empty();
        u32 sh = 0;
        for (u32 i = b; i < e; ++i) {
            const F4 l = refs[i].l(), h = refs[i].h();
            bx.extend(l, h);
            const F4 c = f4_xyz(l + h);
            cb.extend(c, c);
            sh += refs[i].id >= cfg.first_shape;
        }
        *box = bx; *cbox = cb; *shapes = sh;
    }

    // SAH contribution of a node (the builder's measure: leaf blocks and interior nodes weighted by
    // area / root area).
    double node_sah(const Task& t, bool leaf) const {
        const float rel = rootA > 0.f ? t.box.bbox().half_area(as) / rootA : 1.f;
        return leaf ? cfg.intersection_cost * rel * blocks(t.end - t.begin, t.shapes) : cfg.traversal_cost * rel;
    }

    // Phase 2: the whole subtree of t, depth-first, in place; its root goes to out[0], the other
    // nodes follow (children adjacent, after their parent; indices local to out).
    struct Subtree {
        HostVec<BvhNode> nodes;
        double sah = 0.0;
        int depth = 0;
    };
    void build_subtree(const Task& root, Bins* bins, Subtree& out) const {  // bins: two sets
        out.nodes.clear();
        out.nodes.reserve(2 * (size_t)(root.end - root.begin));
        out.nodes.push_back(BvhNode{});
        out.sah = 0.0;
        out.depth = 0;
        // depth-first: at most one pending sibling per level, so at most cfg.max_depth of them
        std::vector<Task> stack;
        stack.reserve((size_t)std::max(cfg.max_depth, 1) + 1);
        Task t = root;
        t.node = 0;
        for (;;) {
            if (!t.known) { bounds(t.begin, t.end, &t.box, &t.cbox, &t.shapes); t.known = true; }
            BvhNode& node = out.nodes[t.node];
            set_node_box(node, t.box.bbox());
            out.depth = std::max(out.depth, (int)t.depth);
            const Binning g = binning(t);
            bin_range(t, g, t.begin, t.end, bins[0], &bins[1]);
            Split s;
            Box4 child[2];
            const int d = decide(t, g.nb, bins[0], &s, child);
            if (d == 0) {
                node.first = t.begin;
                node.count = t.end - t.begin;
                out.sah += node_sah(t, true);
                if (stack.empty()) break;
                t = stack.back();
                stack.pop_back();
                continue;
            }
            out.sah += node_sah(t, false);
            const u32 l = (u32)out.nodes.size();
            node.first = l;
            node.count = 0;
            out.nodes.push_back(BvhNode{});  // invalidates `node`
            out.nodes.push_back(BvhNode{});
            Task left{l, t.begin, 0, t.depth + 1, {}, {}, 0, false}, right{l + 1, 0, t.end, t.depth + 1, {}, {}, 0, false};
            if (d == 1) {
                u32 sl;
                Box4 cl, cr;
                const u32 i = partition(side(g, s), t.begin, t.end, &cl, &cr, &sl);
                left.end = right.begin = i;
                if (i == t.begin || i == t.end) {  // cannot happen: both sides have bins
                    left.end = right.begin = t.begin + (t.end - t.begin) / 2;
                } else {
                    left.box = child[0]; right.box = child[1]; left.cbox = cl; right.cbox = cr;
                    left.shapes = sl; right.shapes = t.shapes - sl;
                    left.known = right.known = true;
                }
            } else {
                left.end = right.begin = t.begin + (t.end - t.begin) / 2;
            }
            stack.push_back(right);
            t = left;
        }
    }
};

// Phase 1's tree: the nodes above the jobs (their tasks finish in any order, so they are numbered
// breadth-first at the end), each job's subtree hanging from one of them.
struct TopNode {
    BBox box;
    int kind = 0;  // 0: leaf, 1: interior, 2: job (sub)
    std::unique_ptr<TopNode> kid[2];
    u32 begin = 0, count = 0, depth = 0;
    double sah = 0.0;
    Task task;  // a job's task, built after phase 1 (TopBuild::run_job)
    BinnedBuild::Subtree sub;
    u32 count_of() const { return task.end - task.begin; }
};

// Phase 1 for one task and, as OpenMP tasks, its descendants (call inside a parallel region).
// Its binning, partition and copy are taskloops over fixed chunks: a thread that the machine did not
// schedule leaves its chunks to the others instead of stalling a barrier.
struct TopBuild {
    const BinnedBuild& bb;
    u32* ids;      // output: prim_index
    u32 job;

    static u32 chunk_at(const Task& t, u32 k, u32 c) { return t.begin + (u32)((u64)(t.end - t.begin) * c / k); }

    void write_ids(u32 b, u32 e) const { for (u32 i = b; i < e; ++i) ids[i] = bb.refs[i].id; }

    // Phase 2: one job's subtree, depth-first and in place on one thread.
    void run_job(TopNode* out) const {
        std::unique_ptr<Bins[]> bins(new Bins[2]);
        bb.build_subtree(out->task, bins.get(), out->sub);
        write_ids(out->task.begin, out->task.end);
    }

    void run(Task t, TopNode* out) const {
        const u32 cnt = t.end - t.begin, k = (cnt + kChunk - 1) / kChunk;
        if (!t.known) {  // after an index split
            std::unique_ptr<Task[]> pb(new Task[k]);
#pragma omp taskloop grainsize(1) default(shared) if (k > 1)
            for (u32 c = 0; c < k; ++c) bb.bounds(chunk_at(t, k, c), chunk_at(t, k, c + 1), &pb[c].box, &pb[c].cbox, &pb[c].shapes);
            t.box = pb[0].box; t.cbox = pb[0].cbox; t.shapes = pb[0].shapes;
            for (u32 c = 1; c < k; ++c) { t.box.extend(pb[c].box); t.cbox.extend(pb[c].cbox); t.shapes += pb[c].shapes; }
            t.known = true;
        }
        out->box = t.box.bbox();
        out->depth = t.depth;
        if (cnt <= job) {  // a job: built in phase 2, when every job is known (run_job)
            out->kind = 2;
            out->task = t;
            return;
        }
        const Binning g = bb.binning(t);
        std::unique_ptr<Bins[]> part(new Bins[2 * k]);  // default-initialised: only the bins in use are touched
#pragma omp taskloop grainsize(1) default(shared) if (k > 1)
        for (u32 c = 0; c < k; ++c) bb.bin_range(t, g, chunk_at(t, k, c), chunk_at(t, k, c + 1), part[c], &part[k + c]);
        for (u32 c = 1; c < k; ++c) part[0].merge(part[c], g.nb);
        Split s;
        Box4 child[2];
        const int d = bb.decide(t, g.nb, part[0], &s, child);
        part.reset();
        out->sah = bb.node_sah(t, d == 0);
        if (d == 0) {  // only at the depth limit
            out->kind = 0; out->begin = t.begin; out->count = cnt;
            write_ids(t.begin, t.end);
            return;
        }
        Task c2[2] = {{0, t.begin, 0, t.depth + 1, {}, {}, 0, false}, {0, 0, t.end, t.depth + 1, {}, {}, 0, false}};
        c2[0].end = c2[1].begin = t.begin + cnt / 2;  // index split (d == 2)
        if (d == 1) {
            // In place, as Embree's parallel partition: each chunk partitions itself, then the rights
            // left of mid trade places with the lefts right of it, the i-th with the i-th (one order
            // for a given chunking, and the chunks depend on the count only).
            struct Part { u32 mid, sl; Box4 cl, cr; };
            std::unique_ptr<Part[]> pc(new Part[k]);
            const BinnedBuild::Side left_of = BinnedBuild::side(g, s);
#pragma omp taskloop grainsize(1) default(shared) if (k > 1)
            for (u32 c = 0; c < k; ++c)
                pc[c].mid = bb.partition(left_of, chunk_at(t, k, c), chunk_at(t, k, c + 1), &pc[c].cl, &pc[c].cr, &pc[c].sl);
            u32 mid = t.begin;
            for (u32 c = 0; c < k; ++c) mid += pc[c].mid - chunk_at(t, k, c);
            struct Run { u32 b, e, at; };  // misplaced [b, e), the first being the at-th misplaced one
            std::vector<Run> wr, wl;       // rights before mid, lefts after it, in increasing order
            u32 m = 0, ml = 0;
            for (u32 c = 0; c < k; ++c) {
                const u32 cb = chunk_at(t, k, c), ce = chunk_at(t, k, c + 1), cm = pc[c].mid;
                const u32 rb = std::max(cm, t.begin), re = std::min(ce, mid);  // its rights before mid
                if (rb < re) { wr.push_back({rb, re, m}); m += re - rb; }
                const u32 lb = std::max(cb, mid), le = cm;  // its lefts after mid
                if (lb < le) { wl.push_back({lb, le, ml}); ml += le - lb; }
            }
            const u32 ks = (m + kChunk - 1) / kChunk;  // m == ml
#pragma omp taskloop grainsize(1) default(shared) if (ks > 1)
            for (u32 c = 0; c < ks; ++c) {
                const u32 p0 = (u32)((u64)m * c / ks), p1 = (u32)((u64)m * (c + 1) / ks);
                auto find = [](const std::vector<Run>& w, u32 p) {
                    size_t r = std::upper_bound(w.begin(), w.end(), p, [](u32 x, const Run& q) { return x < q.at; }) - w.begin() - 1;
                    return r;
                };
                size_t ir = find(wr, p0), il = find(wl, p0);
                u32 xr = wr[ir].b + (p0 - wr[ir].at), xl = wl[il].b + (p0 - wl[il].at);
                for (u32 p = p0; p < p1; ++p) {
                    if (xr == wr[ir].e) { ++ir; xr = wr[ir].b; }
                    if (xl == wl[il].e) { ++il; xl = wl[il].b; }
                    std::swap(bb.refs[xr++], bb.refs[xl++]);
                }
            }
            if (mid != t.begin && mid != t.end) {  // always: both sides have bins
                Box4 cl = Box4::empty(), cr = Box4::empty();
                u32 sl = 0;
                for (u32 c = 0; c < k; ++c) { cl.extend(pc[c].cl); cr.extend(pc[c].cr); sl += pc[c].sl; }
                c2[0].end = c2[1].begin = mid;
                c2[0].box = child[0]; c2[1].box = child[1]; c2[0].cbox = cl; c2[1].cbox = cr;
                c2[0].shapes = sl; c2[1].shapes = t.shapes - sl;
                c2[0].known = c2[1].known = true;
            }
        }
        out->kind = 1;
        out->kid[0].reset(new TopNode);
        out->kid[1].reset(new TopNode);
        TopNode* lo = out->kid[0].get();
        const Task left = c2[0];
        const TopBuild* self = this;
#pragma omp task firstprivate(left, lo, self)
        self->run(left, lo);
        run(c2[1], out->kid[1].get());
    }
};

}  // namespace detail

// Primitives at or below which a task is built by one thread (a job). From n only, so the tree does
// not depend on the thread count; 32-64 jobs of large inputs (n / 64 cost 5% more CPU in phase 1's
// passes, n / 16 leaves two threads less to balance).
inline u32 binned_job_size(u32 n) { return std::max<u32>(4096u, n / 32u); }

// boxes: one per primitive; ids: the primitives to include. centers: unused by this builder, which
// bins by box centres (lo + hi, doubled; every caller passes those as centers, as PLOC reads them).
inline BuildResult build_binned_sah(const BBox* boxes, const Vec3f* centers, std::vector<u32> ids,
                                    const BuildConfig& cfg = {}) {
    using namespace detail;
    (void)centers;
    auto t0 = std::chrono::steady_clock::now();
    BuildResult res;
    const u32 n = (u32)ids.size();
    if (n == 0) return res;
    HostVec<PrimRef> refs(n);  // filled in parallel below (host_vector.h)
    // Fill the refs of [b, e) and reduce their bounds.
    struct BB { Box4 box, cbox; u32 shapes; };
    auto fill = [&](u32 b, u32 e) {
        BB r{Box4::empty(), Box4::empty(), 0};
        for (u32 i = b; i < e; ++i) {
            const u32 p = ids[i];
            const BBox& x = boxes[p];
            PrimRef& q = refs[i];
            q.lo[0] = x.lo.x; q.lo[1] = x.lo.y; q.lo[2] = x.lo.z; q.id = p;
            q.hi[0] = x.hi.x; q.hi[1] = x.hi.y; q.hi[2] = x.hi.z; q.pad = 0;
            const F4 l = q.l(), h = q.h(), c = f4_xyz(l + h);
            r.box.extend(l, h); r.cbox.extend(c, c); r.shapes += p >= cfg.first_shape;
        }
        return r;
    };
    BinnedBuild bb{cfg, refs.data(), clamp(cfg.bins, 2, kMaxBins), 1.f, f4_splat(1.f), 0.f};
    auto start = [&](const BB& rb) {  // the root task, once its bounds are known
        const BBox root_box = rb.box.bbox();
        bb.as = root_box.area_scale();
        bb.as4 = f4_splat(bb.as);
        bb.rootA = root_box.half_area(bb.as);
        return Task{0, 0, n, 0, rb.box, rb.cbox, rb.shapes, true};
    };
    const u32 job = binned_job_size(n);

    if (n <= job) {  // one job: the whole tree on the calling thread (no parallel region to wake)
        const Task root = start(fill(0, n));
        std::unique_ptr<Bins[]> bins(new Bins[2]);
        BinnedBuild::Subtree sub;
        bb.build_subtree(root, bins.get(), sub);
        res.nodes = std::move(sub.nodes);
        res.sah_cost = sub.sah;
        res.depth = sub.depth;
        for (u32 i = 0; i < n; ++i) ids[i] = refs[i].id;
        res.prim_index = std::move(ids);
        res.build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        return res;
    }
    // Everything else in one parallel region: every region's end waits for all its threads, and on
    // a shared machine a sleeping thread can take a time slice to arrive.
    TopNode top;
    const TopBuild tb{bb, ids.data(), job};
    struct Q { const TopNode* t; u32 slot; };
    std::vector<Q> queue{{&top, 0}}, jobs;
    std::vector<u64> base;
    double sah = 0.0;
    int depth = 0;
#pragma omp parallel num_threads(cpu::num_threads())
#pragma omp single
    {
        const u32 k = (n + kChunk - 1) / kChunk;
        std::unique_ptr<BB[]> parts(new BB[k]);
#pragma omp taskloop grainsize(1) default(shared)
        for (u32 c = 0; c < k; ++c) parts[c] = fill((u32)((u64)n * c / k), (u32)((u64)n * (c + 1) / k));
        BB rb = parts[0];
        for (u32 c = 1; c < k; ++c) { rb.box.extend(parts[c].box); rb.cbox.extend(parts[c].cbox); rb.shapes += parts[c].shapes; }
        const Task root = start(rb);
#pragma omp taskgroup
        tb.run(root, &top);
        // Number phase 1's nodes breadth-first (from the root, as the old level-by-level builder did),
        // then append the jobs' subtrees in that order: a job's root takes its slot, its other nodes
        // follow (interior children renumbered; leaves index the shared refs).
        res.nodes.assign(1, BvhNode{});
        for (size_t i = 0; i < queue.size(); ++i) {
            const TopNode* t = queue[i].t;
            BvhNode& node = res.nodes[queue[i].slot];
            set_node_box(node, t->box);
            depth = std::max(depth, (int)t->depth);
            if (t->kind == 2) { jobs.push_back(queue[i]); continue; }
            sah += t->sah;
            if (t->kind == 0) { node.first = t->begin; node.count = t->count; continue; }
            const u32 l = (u32)res.nodes.size();
            node.first = l; node.count = 0;
            res.nodes.push_back(BvhNode{}); res.nodes.push_back(BvhNode{});  // invalidates `node`
            queue.push_back({t->kid[0].get(), l}); queue.push_back({t->kid[1].get(), l + 1});
        }
        // Phase 2: the jobs, largest first (longest processing time first: the last to start are the
        // shortest, so the threads finish together). Built inside phase 1's task tree they all ran on one
        // thread of two on some scenes (bunny + buddha, the 1M torus: no speed-up from a second thread):
        // the thread that took the largest subtree's chain of splits also took the jobs it spawned.
        {
            std::vector<u32> order(jobs.size());
            for (u32 j = 0; j < (u32)order.size(); ++j) order[j] = j;
            std::stable_sort(order.begin(), order.end(), [&](u32 a, u32 b) { return jobs[a].t->count_of() > jobs[b].t->count_of(); });
            const u32 nj = (u32)order.size();
#pragma omp taskloop grainsize(1) default(shared)
            for (u32 j = 0; j < nj; ++j) tb.run_job(const_cast<TopNode*>(jobs[order[j]].t));
        }
        base.resize(jobs.size() + 1);
        base[0] = res.nodes.size();
        for (size_t j = 0; j < jobs.size(); ++j) {
            const BinnedBuild::Subtree& st = jobs[j].t->sub;
            base[j + 1] = base[j] + st.nodes.size() - 1;
            sah += st.sah;
            depth = std::max(depth, st.depth);  // absolute depths
        }
        res.nodes.resize(base[jobs.size()]);
        const u32 nj = (u32)jobs.size();
#pragma omp taskloop grainsize(1) default(shared)
        for (u32 j = 0; j < nj; ++j) {
            const HostVec<BvhNode>& st = jobs[j].t->sub.nodes;
            const u32 off = (u32)(base[j] - 1);  // local k >= 1 -> global off + k
            for (size_t x = 0; x < st.size(); ++x) {
                BvhNode nd = st[x];
                if (!nd.is_leaf()) nd.first += off;
                res.nodes[x == 0 ? jobs[j].slot : off + x] = nd;
            }
        }
    }
    res.sah_cost = sah;
    res.depth = depth;
    res.prim_index = std::move(ids);
    res.build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return res;
}

}  // namespace hg
