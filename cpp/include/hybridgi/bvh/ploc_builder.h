// PLOC: Parallel Locally-Ordered Clustering (Meister & Bittner 2018, "Parallel
// Locally-Ordered Clustering for Bounding Volume Hierarchy Construction",
// IEEE TVCG 24(3)), with treelet restructuring (Karras & Aila 2013, "Fast
// Parallel Construction of High-Quality Bounding Volume Hierarchies").
// Device-portable: written only with a backend's parallel_for /
// parallel_reduce / exclusive_scan / radix_sort_pairs and an atomic add
// (cpu::Backend in parallel_cpu.h, cuda::Backend in parallel_cuda.cuh), so the
// one source runs on the CPU now and as CUDA kernels on the GPU. Kernels touch
// raw pointers and fixed-size locals only; memory is allocated by the host.
//
// Input: one box and one centroid per primitive (any shape), and the ids of
// the primitives to include. Output: the same BvhNode tree + prim_index as the
// binned builder, so collapse and traversal are shared.
//
//  1. Morton codes of the centroids (as in Karras 2012's LBVH), radix-sorted.
//  2. Clustering (paper Alg. 1): every cluster finds its nearest neighbour among
//     `radius` clusters on each side in Morton order (distance = surface area of
//     the merged box); mutual nearest neighbours merge; the cluster array is
//     compacted with a scan. Repeats until one cluster is left.
//  3. Bottom-up passes, each thread climbing from a leaf and an atomic counter
//     letting the second child through (Karras 2012 §4): per node, count, box,
//     height and SAH cost with the leaf choice (a subtree of <= max_leaf
//     primitives becomes one leaf when cheaper, intersection counted in blocks
//     like the binned builder; small subtrees also try a sweep split into two
//     leaves); in optimisation passes, the treelet of up to 7 leaves under the
//     node is rebuilt in its SAH-optimal form by dynamic programming over leaf
//     subsets (Karras & Aila 2013 §3). Clustering ignores the block cost
//     model; these passes bring the SAH cost to the binned builder's.
//  4. Layout, top-down by height levels (a parent is always higher than its
//     children): primitive offsets (left before right), depth, and a "pair"
//     index per output interior node, whose children go to slots 1 + 2 pair
//     and 2 + 2 pair (adjacent, as BvhNode requires); the root is slot 0.
// Every step is integer scans or per-node work, so the tree does not depend on
// the thread count or the backend.
#pragma once
#include <chrono>
#include <cstring>
#include <vector>
#include "bbox.h"
#include "build_config.h"
#include "build_result.h"
#include "node.h"
#include "../parallel/atomic.h"
#include "../parallel/buffer.h"

namespace hg {

namespace ploc {

constexpr u32 kNone = 0xffffffffu;
// flags: kLeaf: an output leaf; kKept: in the output; kResplit: an output
// node whose children are two leaves re-partitioned by a sweep (below);
// kCovered: a primitive whose slot a kResplit ancestor writes. Bits 4-5: the
// sweep axis, bits 8-15: the left leaf's size.
constexpr u32 kLeaf = 1u, kKept = 2u, kResplit = 4u, kCovered = 8u;
constexpr u32 kSmall = 16;  // subtrees up to this size may be re-partitioned

// The primitives (leaf nodes) of a subtree of <= kSmall of them, in tree order.
struct SmallSet {
    u32 node[kSmall];
    u32 c;
};
HG_HD HG_INLINE void gather_small(u32 v, u32 n, const u32* left, const u32* right, SmallSet* s) {
    u32 stack[kSmall];
    int sp = 0;
    s->c = 0;
    stack[sp++] = v;
    while (sp > 0) {
        const u32 u = stack[--sp];
        if (u < n) { s->node[s->c++] = u; continue; }
        stack[sp++] = load_coherent(&right[u]);  // left popped first: tree order
        stack[sp++] = load_coherent(&left[u]);
    }
}
// A box another thread may have written during the same kernel.
HG_HD HG_INLINE BBox load_box(const BBox* box, u32 v) {
    const float* f = &box[v].lo.x;
    return BBox{{load_coherent(f), load_coherent(f + 1), load_coherent(f + 2)},
                {load_coherent(f + 3), load_coherent(f + 4), load_coherent(f + 5)}};
}
static_assert(sizeof(BBox) == 6 * sizeof(float), "BBox is six floats");

// Indices of s sorted by box centre along `axis` (insertion sort; ties keep tree order).
HG_HD HG_INLINE void sort_small(const SmallSet& s, const BBox* box, int axis, u32 idx[kSmall]) {
    float key[kSmall];
    for (u32 i = 0; i < s.c; ++i) {
        const BBox b = load_box(box, s.node[i]);
        key[i] = b.lo[axis] + b.hi[axis];
        idx[i] = i;
        for (u32 j = i; j > 0 && key[idx[j - 1]] > key[i]; --j) { idx[j] = idx[j - 1]; idx[j - 1] = i; }
    }
}

constexpr int kTreelet = 7;  // leaves per restructured treelet (Karras & Aila: 7 is the sweet spot)

HG_HD HG_INLINE u32 float_bits(float f) { u32 u; memcpy(&u, &f, 4); return u; }  // order of non-negative floats

// A well-mixed symmetric-use hash of an ordered pair (lo < hi): the
// multiply-xorshift finaliser of MurmurHash3 over both indices.
HG_HD HG_INLINE u32 pair_hash(u32 lo, u32 hi) {
    u32 h = lo * 0x9e3779b1u ^ (hi + 0x7f4a7c15u + (lo << 6) + (lo >> 2));
    h ^= h >> 16; h *= 0x85ebca6bu; h ^= h >> 13; h *= 0xc2b2ae35u; h ^= h >> 16;
    return h;
}

// Spread the low 10 / 21 bits of v so that two zero bits follow each one.
HG_HD HG_INLINE u32 spread3_10(u32 v) {
    v &= 0x3ffu;
    v = (v | (v << 16)) & 0x030000ffu;
    v = (v | (v << 8)) & 0x0300f00fu;
    v = (v | (v << 4)) & 0x030c30c3u;
    v = (v | (v << 2)) & 0x09249249u;
    return v;
}
HG_HD HG_INLINE u64 spread3_21(u64 v) {
    v &= 0x1fffffull;
    v = (v | (v << 32)) & 0x001f00000000ffffull;
    v = (v | (v << 16)) & 0x001f0000ff0000ffull;
    v = (v | (v << 8)) & 0x100f00f00f00f00full;
    v = (v | (v << 4)) & 0x10c30c30c30c30c3ull;
    v = (v | (v << 2)) & 0x1249249249249249ull;
    return v;
}
template <class K> HG_HD HG_INLINE K morton(const float q[3]);
template <> HG_HD HG_INLINE u32 morton<u32>(const float q[3]) {
    u32 x = (u32)minf(maxf(q[0] * 1024.f, 0.f), 1023.f), y = (u32)minf(maxf(q[1] * 1024.f, 0.f), 1023.f),
        z = (u32)minf(maxf(q[2] * 1024.f, 0.f), 1023.f);
    return (spread3_10(x) << 2) | (spread3_10(y) << 1) | spread3_10(z);
}
template <> HG_HD HG_INLINE u64 morton<u64>(const float q[3]) {
    // 20 bits per axis (60 bits): 2^20 levels are exact in a float scale.
    const float s = 1048576.f, top = 1048575.f;
    u64 x = (u64)minf(maxf(q[0] * s, 0.f), top), y = (u64)minf(maxf(q[1] * s, 0.f), top),
        z = (u64)minf(maxf(q[2] * s, 0.f), top);
    return (spread3_21(x) << 2) | (spread3_21(y) << 1) | spread3_21(z);
}

HG_HD HG_INLINE void store_box(BvhNode& n, const BBox& b) {
    n.lo[0] = b.lo.x; n.lo[1] = b.lo.y; n.lo[2] = b.lo.z;
    n.hi[0] = b.hi.x; n.hi[1] = b.hi.y; n.hi[2] = b.hi.z;
}


// Centroid and box bounds in one reduction (a namespace-scope type: nvcc's
// extended lambdas cannot return a function-local one).
struct Bounds { BBox c, b; };

// The tree under construction, by value in kernels (raw pointers + settings).
struct TreeView {
    BBox* box;
    u32 *left, *right, *parent, *count, *flags, *height;
    u32* shapes;  // non-triangle shapes under each node (leaf nodes: 0 or 1)
    float* cost;
    u32 n;
    float ct, ci;
    u32 max_leaf, blk;
    float shape_cost;
    float as;  // area scale (BBox::area_scale of the scene's box)

    // Leaf cost in block tests: c primitives of which s are shapes (as the binned builder).
    HG_HD HG_INLINE float blocks(u32 c, u32 s) const { return leaf_blocks(c, s, blk, shape_cost); }

    // Count, box, height, and the cheapest of: interior node, one leaf, or a
    // sweep split of a small subtree into two leaves. Children are final.
    HG_HD void finish(u32 v, bool resplit) const {
        const u32 l = load_coherent(&left[v]), r = load_coherent(&right[v]);
        BBox b = load_box(box, l);
        b.extend(load_box(box, r));
        box[v] = b;
        const u32 c = load_coherent(&count[l]) + load_coherent(&count[r]);
        count[v] = c;
        const u32 sh = load_coherent(&shapes[l]) + load_coherent(&shapes[r]);
        shapes[v] = sh;
        const u32 hl = load_coherent(&height[l]), hr = load_coherent(&height[r]);
        height[v] = 1 + (hl > hr ? hl : hr);
        const float a = b.half_area(as);
        const float sub = ct * a + load_coherent(&cost[l]) + load_coherent(&cost[r]);
        const float leaf = c <= max_leaf ? ci * a * blocks(c, sh) : kInf;
        u32 f = leaf <= sub ? kLeaf : 0u;
        float best = leaf <= sub ? leaf : sub;
        // Clustering does not know that leaves are intersected in blocks, so
        // small subtrees also try the binned builder's bottom choice.
        if (resplit && c <= kSmall && c <= 2 * max_leaf) {
            SmallSet set;
            gather_small(v, n, left, right, &set);
            for (int ax = 0; ax < 3; ++ax) {
                u32 idx[kSmall];
                sort_small(set, box, ax, idx);
                float right_area[kSmall];
                BBox acc = BBox::empty();
                for (u32 i = c; i-- > 1;) { acc.extend(load_box(box, set.node[idx[i]])); right_area[i] = acc.half_area(as); }
                acc = BBox::empty();
                u32 sl = 0;  // shapes among the first k
                for (u32 k = 1; k < c; ++k) {
                    acc.extend(load_box(box, set.node[idx[k - 1]]));
                    sl += load_coherent(&shapes[set.node[idx[k - 1]]]);
                    if (k > max_leaf || c - k > max_leaf) continue;
                    const float sc = ct * a + ci * (acc.half_area(as) * blocks(k, sl) + right_area[k] * blocks(c - k, sh - sl));
                    if (sc < best) { best = sc; f = kResplit | ((u32)ax << 4) | (k << 8); }
                }
            }
        }
        flags[v] = f;
        cost[v] = best;
    }

    // Karras & Aila 2013 §3: grow a treelet under v (open the largest-area
    // interior leaf until kTreelet leaves), find its SAH-optimal topology over
    // all leaf subsets (§3.3's dynamic programme), and rebuild it from the same
    // interior nodes when that is cheaper. v stays the treelet root.
    HG_HD void restructure(u32 v) const {
        u32 leaf[kTreelet], inner[kTreelet - 1];
        int nl = 2, ni = 1;
        leaf[0] = load_coherent(&left[v]); leaf[1] = load_coherent(&right[v]); inner[0] = v;
        while (nl < kTreelet) {
            int pick = -1;
            float pa = -1.f;
            for (int i = 0; i < nl; ++i) {
                if (leaf[i] < n) continue;
                const float a = load_box(box, leaf[i]).half_area(as);
                if (a > pa) { pa = a; pick = i; }
            }
            if (pick < 0) break;
            const u32 u = leaf[pick];
            inner[ni++] = u;
            leaf[pick] = load_coherent(&left[u]);
            leaf[nl++] = load_coherent(&right[u]);
        }
        if (nl < 3) return;  // two leaves have one topology
        BBox lb[kTreelet];
        u32 lc[kTreelet], lsh[kTreelet];
        float copt[1 << kTreelet];
        unsigned char part[1 << kTreelet];
        for (int i = 0; i < nl; ++i) {
            lb[i] = load_box(box, leaf[i]);
            lc[i] = load_coherent(&count[leaf[i]]);
            lsh[i] = load_coherent(&shapes[leaf[i]]);
            copt[1 << i] = load_coherent(&cost[leaf[i]]);
        }
        const u32 full = (1u << nl) - 1;
        BBox sbox[1 << kTreelet];  // subset boxes and counts, each from its subset without the lowest leaf
        u32 scount[1 << kTreelet], sshapes[1 << kTreelet];
        for (int i = 0; i < nl; ++i) { sbox[1 << i] = lb[i]; scount[1 << i] = lc[i]; sshapes[1 << i] = lsh[i]; }
        for (u32 s = 3; s <= full; ++s) {
            const u32 low = s & (0u - s);
            if (s == low) continue;  // singletons are set
            int li = 0;
            while (!(low & (1u << li))) ++li;
            BBox bs = sbox[s ^ low];
            bs.extend(lb[li]);
            const u32 cs = scount[s ^ low] + lc[li], ss = sshapes[s ^ low] + lsh[li];
            sbox[s] = bs;
            scount[s] = cs;
            sshapes[s] = ss;
            float best = kInf;
            u32 bp = 0;
            for (u32 q = (s - 1) & s; q; q = (q - 1) & s) {  // every split {q, s \ q} once: q holds the lowest leaf
                if (!(q & low)) continue;
                const float c = copt[q] + copt[s ^ q];
                if (c < best) { best = c; bp = q; }
            }
            const float a = bs.half_area(as);
            float c = ct * a + best;
            if (cs <= max_leaf) { const float lf = ci * a * blocks(cs, ss); c = lf < c ? lf : c; }
            copt[s] = c;
            part[s] = (unsigned char)bp;
        }
        if (!(copt[full] < load_coherent(&cost[v]) * (1.f - 1e-5f))) return;
        // Rebuild top-down from the partitions, reusing the interior node ids,
        // then finish the nodes children-first (reverse of the creation order).
        u32 made[kTreelet - 1], stack_s[kTreelet], stack_v[kTreelet];
        int sp = 0, nm = 0, next = 1;
        stack_s[sp] = full; stack_v[sp] = v; ++sp;
        while (sp > 0) {
            --sp;
            const u32 s = stack_s[sp], u = stack_v[sp];
            made[nm++] = u;
            const u32 halves[2] = {part[s], s ^ part[s]};
            u32 kid[2];
            for (int h = 0; h < 2; ++h) {
                const u32 q = halves[h];
                if ((q & (q - 1)) == 0) {
                    int i = 0;
                    while (!(q & (1u << i))) ++i;
                    kid[h] = leaf[i];
                } else {
                    kid[h] = inner[next++];
                    stack_s[sp] = q; stack_v[sp] = kid[h]; ++sp;
                }
                parent[kid[h]] = u;
            }
            left[u] = kid[0];
            right[u] = kid[1];
        }
        for (int i = nm - 1; i >= 0; --i) finish(made[i], false);
    }
};

}  // namespace ploc

// Scratch and output of one builder; keep it to rebuild without reallocating.
template <class B>
struct PlocWorkspace {
    BackendArray<B, u64> keys, keys_tmp;
    BackendArray<B, u32> order, order_tmp;       // primitive of each leaf, in Morton order
    BackendArray<B, BBox> box;                   // per node (2n - 1): leaves 0..n-1, then in creation order
    BackendArray<B, u32> left, right, parent;    // per node
    BackendArray<B, u32> cluster, cluster_next;  // per cluster: node index
    BackendArray<B, BBox> cbox, cbox_next;       // per cluster: its box (kept next to it for the search)
    BackendArray<B, u32> nn, merge_scan;
    BackendArray<B, u64> pair_scan;  // clustering: merges (low 32 bits) and kept clusters (high), scanned together
    BackendArray<B, u32> count, offset, pair, depth, flags, height, counter, shapes;
    BackendArray<B, u32> level_key, level_key_tmp, level_node, level_node_tmp, level_begin;
    BackendArray<B, float> cost;
    BackendArray<B, BvhNode> out_nodes;
    BackendArray<B, u32> out_prims;
    BackendArray<B, BBox> in_boxes;    // inputs copied to the device (device backends only)
    BackendArray<B, Vec3f> in_centers;
    BackendArray<B, u32> in_ids;
};

struct PlocStats {
    u32 num_nodes = 0;  // output BvhNodes
    int depth = 0;
    int iterations = 0;
    double sah_cost = 0.0;
};

// Builds into ws.out_nodes / ws.out_prims (backend memory). boxes and centers
// are indexed by primitive id; ids (n entries) are in backend memory.
template <class B, class K = u64>
typename B::status_t build_ploc_device(PlocWorkspace<B>& ws, const BBox* boxes, const Vec3f* centers, const u32* ids,
                                       u32 n, const BuildConfig& cfg, const PlocConfig& pc, PlocStats* st) {
    using namespace ploc;
#define HG_BTRY(x) do { auto s_ = (x); if (!B::ok(s_)) return s_; } while (0)
    *st = PlocStats{};
    if (n == 0) return B::success();
    const u64 cap = 2 * (u64)n - 1;
    HG_BTRY(ws.keys.reserve(n)); HG_BTRY(ws.keys_tmp.reserve(n));
    HG_BTRY(ws.order.reserve(n)); HG_BTRY(ws.order_tmp.reserve(n));
    HG_BTRY(ws.box.reserve(cap)); HG_BTRY(ws.left.reserve(cap)); HG_BTRY(ws.right.reserve(cap));
    HG_BTRY(ws.parent.reserve(cap));
    HG_BTRY(ws.cluster.reserve(n)); HG_BTRY(ws.cluster_next.reserve(n));
    HG_BTRY(ws.cbox.reserve(n)); HG_BTRY(ws.cbox_next.reserve(n));
    HG_BTRY(ws.nn.reserve(n)); HG_BTRY(ws.merge_scan.reserve(n)); HG_BTRY(ws.pair_scan.reserve(n));
    for (auto* a : {&ws.count, &ws.offset, &ws.pair, &ws.depth, &ws.flags, &ws.height, &ws.counter, &ws.shapes, &ws.level_key,
                    &ws.level_key_tmp, &ws.level_node, &ws.level_node_tmp})
        HG_BTRY(a->reserve(cap));
    HG_BTRY(ws.cost.reserve(cap));
    HG_BTRY(ws.out_nodes.reserve(cap)); HG_BTRY(ws.out_prims.reserve(n));

    K* keys = reinterpret_cast<K*>(ws.keys.get());
    K* keys_tmp = reinterpret_cast<K*>(ws.keys_tmp.get());
    u32 *order = ws.order.get(), *left = ws.left.get(), *right = ws.right.get(), *parent = ws.parent.get();
    u32 *count = ws.count.get(), *offset = ws.offset.get(), *pair = ws.pair.get(), *depth = ws.depth.get();
    u32 *flags = ws.flags.get(), *nn = ws.nn.get(), *merge_scan = ws.merge_scan.get();
    u64* pair_scan = ws.pair_scan.get();
    u32 *height = ws.height.get(), *counter = ws.counter.get(), *shapes = ws.shapes.get();
    BBox* box = ws.box.get();
    float* cost = ws.cost.get();

    // 1. Morton codes over the centroid bounds, sorted. The same pass bounds
    // the boxes, for the scale that keeps the areas finite in float (bbox.h).
    Bounds bounds{BBox::empty(), BBox::empty()};
    HG_BTRY(B::parallel_reduce(
        n, Bounds{BBox::empty(), BBox::empty()},
        [=] HG_HD(u64 b, u64 e) {
            Bounds r{BBox::empty(), BBox::empty()};
            for (u64 i = b; i < e; ++i) { r.c.extend(centers[ids[i]]); r.b.extend(boxes[ids[i]]); }
            return r;
        },
        [] HG_HD(Bounds a, Bounds c) { a.c.extend(c.c); a.b.extend(c.b); return a; }, &bounds));
    const BBox cb = bounds.c;
    const float as = bounds.b.area_scale();
    // One scale for all axes (a cube around the centroids): Morton order then
    // follows Euclidean proximity, which the fixed search window relies on.
    const Vec3f lo = cb.lo;
    const Vec3f ext = cb.hi - cb.lo;
    const float e = maxf(ext.x, maxf(ext.y, ext.z));
    const float sc = e > 0 ? 1.f / e : 0.f;
    HG_BTRY(B::parallel_for(n, [=] HG_HD(u64 i) {
        const u32 p = ids[i];
        const Vec3f c = centers[p];
        const float q[3] = {(c.x - lo.x) * sc, (c.y - lo.y) * sc, (c.z - lo.z) * sc};
        keys[i] = morton<K>(q);
        order[i] = p;
    }));
    HG_BTRY(B::radix_sort_pairs(keys, order, keys_tmp, ws.order_tmp.get(), n, sizeof(K) == 4 ? 30 : 60));

    // Leaves: node i holds primitive order[i].
    const float ct = cfg.traversal_cost, ci = cfg.intersection_cost;
    {
        u32* cl = ws.cluster.get();
        BBox* cbx = ws.cbox.get();
        const u32 first_shape = cfg.first_shape;
        const float scost = cfg.shape_cost;
        HG_BTRY(B::parallel_for(n, [=] HG_HD(u64 i) {
            const BBox b = boxes[order[i]];
            box[i] = b; cbx[i] = b; cl[i] = (u32)i;
            parent[i] = kNone;
            count[i] = 1; height[i] = 0; flags[i] = kLeaf;
            const bool shape = order[i] >= first_shape;
            shapes[i] = shape ? 1u : 0u;
            cost[i] = ci * b.half_area(as) * (shape ? scost : 1.f);
        }));
    }

    // 2. Clustering.
    u32 m = n, next = n;
    int iters = 0;
    const u32 r = (u32)(pc.radius < 1 ? 1 : pc.radius);
    u32 *cl = ws.cluster.get(), *cl2 = ws.cluster_next.get();
    BBox *cbx = ws.cbox.get(), *cbx2 = ws.cbox_next.get();
    while (m > 1) {
        const u32 mm = m;
        // Nearest neighbour by merged surface area. Equal areas (coincident or
        // flat primitives) are ordered by a hash of the pair, then by the
        // neighbour's index: a total order on pairs, so the globally closest
        // pair is always mutual (every iteration merges), and among equal
        // boxes the hash leaves many local minima, so such clusters still
        // merge in O(log n) iterations instead of one pair at a time.
        HG_BTRY(B::parallel_for(mm, [=] HG_HD(u64 i64) {
            const u32 i = (u32)i64;
            const BBox bi = cbx[i];
            u32 best_d = 0xffffffffu, best_h = 0xffffffffu, best_j = 0xffffffffu;
            const u32 j0 = i > r ? i - r : 0, j1 = i + r < mm - 1 ? i + r : mm - 1;
            for (u32 j = j0; j <= j1; ++j) {
                if (j == i) continue;
                BBox u = bi;
                u.extend(cbx[j]);
                const u32 d = float_bits(u.half_area(as));
                const u32 h = pair_hash(i < j ? i : j, i < j ? j : i);
                if (d < best_d || (d == best_d && (h < best_h || (h == best_h && j < best_j)))) {
                    best_d = d; best_h = h; best_j = j;
                }
            }
            nn[i] = best_j;
        }));
        // Mutual pairs: the lower index makes the node, the higher one leaves.
        // Both prefix counts in one 64-bit scan (merges in the low half, kept
        // clusters in the high half; neither exceeds 2^32), so each iteration
        // reads one total on the host.
        HG_BTRY(B::parallel_for(mm, [=] HG_HD(u64 i64) {
            const u32 i = (u32)i64, j = nn[i];
            const bool mutual = nn[j] == i;
            pair_scan[i] = (mutual && i < j ? 1ull : 0ull) | ((mutual && i > j ? 0ull : 1ull) << 32);
        }));
        u64 both = 0;
        HG_BTRY(B::exclusive_scan(pair_scan, (u64)mm, &both));
        const u32 merges = (u32)both, kept = (u32)(both >> 32);
        if (merges == 0) return B::success();  // cannot happen (see above); leaves st->num_nodes = 0
        const u32 base = next;
        HG_BTRY(B::parallel_for(mm, [=] HG_HD(u64 i64) {
            const u32 i = (u32)i64, j = nn[i];
            const bool mutual = nn[j] == i;
            if (mutual && i > j) return;
            const u64 ps = pair_scan[i];
            const u32 pos = (u32)(ps >> 32);
            if (mutual) {
                const u32 id = base + (u32)ps, a = cl[i], b = cl[j];
                BBox bx = cbx[i];
                bx.extend(cbx[j]);
                left[id] = a; right[id] = b; parent[a] = id; parent[b] = id;
                box[id] = bx;
                parent[id] = kNone;
                cl2[pos] = id; cbx2[pos] = bx;
            } else {
                cl2[pos] = cl[i]; cbx2[pos] = cbx[i];
            }
        }));
        ++iters;
        next += merges;
        m = kept;
        u32* t = cl; cl = cl2; cl2 = t;
        BBox* tb = cbx; cbx = cbx2; cbx2 = tb;
    }
    const u32 total = next;  // 2n - 1
    const u32 root = total - 1;

    // 3. Bottom-up passes: the last one only measures, the others also restructure.
    const TreeView tv{box, left, right, parent, count, flags, height, shapes, cost, n, ct, ci, (u32)cfg.max_leaf,
                      (u32)cfg.block, cfg.shape_cost, as};
    const int passes = (pc.treelet_passes < 0 ? 0 : pc.treelet_passes) + 1;
    for (int pass = 0; pass < passes && n > 1; ++pass) {
        const bool optimise = pass + 1 < passes;
        HG_BTRY(B::parallel_for(total, [=] HG_HD(u64 i) { counter[i] = 0; }));
        HG_BTRY(B::parallel_for(n, [=] HG_HD(u64 i) {
            for (u32 p = load_coherent(&parent[i]); p != kNone; p = load_coherent(&parent[p])) {
                if (atomic_add_acq_rel(&counter[p], 1u) == 0) return;  // the sibling's thread goes on
                tv.finish(p, !optimise);  // the sweep-split leaves: final pass only (cost)
                if (optimise) tv.restructure(p);
            }
        }));
    }

    // 4. Layout, top-down by height levels: sort nodes by height, find each
    //    level's first position, then walk the levels from the root's down.
    u32 top = 0;
    HG_BTRY(B::to_host(&top, height + root, sizeof(u32)));
    u32 *lkey = ws.level_key.get(), *lnode = ws.level_node.get();
    HG_BTRY(ws.level_begin.reserve((u64)top + 2));
    u32* lbegin = ws.level_begin.get();
    HG_BTRY(B::parallel_for(total, [=] HG_HD(u64 i) { lkey[i] = height[i]; lnode[i] = (u32)i; }));
    int bits = 1;
    while (bits < 32 && (top >> bits) != 0) ++bits;
    HG_BTRY(B::radix_sort_pairs(lkey, lnode, ws.level_key_tmp.get(), ws.level_node_tmp.get(), total, bits));
    HG_BTRY(B::parallel_for(total, [=] HG_HD(u64 i) {  // every height 0..top occurs (follow the higher child)
        if (i == 0 || lkey[i] != lkey[i - 1]) lbegin[lkey[i]] = (u32)i;
        if (i + 1 == total) lbegin[top + 1] = total;
    }));
    std::vector<u32> levels(top + 2);
    HG_BTRY(B::to_host(levels.data(), lbegin, (top + 2) * sizeof(u32)));

    u32 pairs = 0;
    for (int h = (int)top; h >= 0; --h) {
        const u32 b = levels[h], e = levels[h + 1];
        const bool interior = h > 0;
        HG_BTRY(B::parallel_for(e - b, [=] HG_HD(u64 t) {
            const u32 v = lnode[b + t];
            u32 f = flags[v];
            if (v == root) {
                offset[v] = 0; depth[v] = 0; f |= kKept;
            } else {
                const u32 p = parent[v], fp = flags[p];
                offset[v] = offset[p] + (right[p] == v ? count[left[p]] : 0u);
                depth[v] = depth[p] + 1;
                if ((fp & (kKept | kLeaf | kResplit)) == kKept) f |= kKept;
                // Only a kept kResplit node writes its primitives itself.
                if ((fp & kCovered) || (fp & (kKept | kResplit)) == (kKept | kResplit)) f |= kCovered;
            }
            flags[v] = f;
            if (interior) merge_scan[t] = (f & (kKept | kLeaf)) == kKept ? 1u : 0u;
        }));
        if (!interior) continue;
        u32 added = 0;
        HG_BTRY(B::exclusive_scan(merge_scan, e - b, &added));
        const u32 pbase = pairs;
        HG_BTRY(B::parallel_for(e - b, [=] HG_HD(u64 t) {
            const u32 v = lnode[b + t];
            if ((flags[v] & (kKept | kLeaf)) == kKept) pair[v] = pbase + merge_scan[t];
        }));
        pairs += added;
    }

    // Emit the kept nodes and the primitive order.
    BvhNode* out = ws.out_nodes.get();
    u32* prims = ws.out_prims.get();
    HG_BTRY(B::parallel_for(total, [=] HG_HD(u64 t) {
        const u32 v = (u32)t, f = flags[v];
        if (v < n && !(f & kCovered)) prims[offset[v]] = order[v];
        if (!(f & kKept)) return;
        u32 slot = 0;
        if (v != root) { const u32 p = parent[v]; slot = 1 + 2 * pair[p] + (right[p] == v ? 1u : 0u); }
        BvhNode o;
        store_box(o, box[v]);
        if (f & kLeaf) { o.first = offset[v]; o.count = count[v]; }
        else { o.first = 1 + 2 * pair[v]; o.count = 0; }
        out[slot] = o;
        if (f & kResplit) {  // the two leaves of the sweep split, and their primitives
            SmallSet set;
            gather_small(v, n, left, right, &set);
            u32 idx[kSmall];
            sort_small(set, box, (int)((f >> 4) & 3u), idx);
            const u32 kl = (f >> 8) & 0xffu, c = count[v];
            BBox bl = BBox::empty(), br = BBox::empty();
            for (u32 i = 0; i < c; ++i) {
                const u32 u = set.node[idx[i]];
                (i < kl ? bl : br).extend(box[u]);
                prims[offset[v] + i] = order[u];
            }
            BvhNode a, z;
            store_box(a, bl); a.first = offset[v]; a.count = kl;
            store_box(z, br); z.first = offset[v] + kl; z.count = c - kl;
            out[o.first] = a;
            out[o.first + 1] = z;
        }
    }));
    u32 max_depth = 0;
    HG_BTRY(B::parallel_reduce(
        total, 0u,
        [=] HG_HD(u64 b, u64 e) {
            u32 d = 0;
            for (u64 i = b; i < e; ++i) {
                const u32 di = depth[i] + ((flags[i] & kResplit) ? 1u : 0u);
                if ((flags[i] & kKept) && di > d) d = di;
            }
            return d;
        },
        [] HG_HD(u32 a, u32 c) { return a > c ? a : c; }, &max_depth));
    float root_cost = 0.f;
    BBox root_box;
    HG_BTRY(B::to_host(&root_cost, cost + root, sizeof(float)));
    HG_BTRY(B::to_host(&root_box, box + root, sizeof(BBox)));
    st->num_nodes = 1 + 2 * pairs;
    st->depth = (int)max_depth;
    st->iterations = iters;
    const float ra = root_box.half_area(as);
    st->sah_cost = ra > 0 ? root_cost / ra : -1.0;  // flat scene: the host driver measures the tree instead
    return B::synchronize();
#undef HG_BTRY
}

// Host driver: host arrays in, a BuildResult (host vectors) out. A device
// backend gets the inputs uploaded and the tree downloaded; build_ms counts
// all of it, device_ms only the build itself. Returns false with *err set on
// a backend failure (e.g. out of device memory).
template <class B>
bool build_ploc(PlocWorkspace<B>& ws, const BBox* boxes, const Vec3f* centers, u64 num_boxes, const std::vector<u32>& ids,
                const BuildConfig& cfg, const PlocConfig& pc, BuildResult* res, std::string* err) {
    auto t0 = std::chrono::steady_clock::now();
    *res = BuildResult{};
    res->builder = "ploc";
    const u32 n = (u32)ids.size();
    if (n == 0) return true;
    auto fail = [&](typename B::status_t s, const char* what) {
        *err = std::string("PLOC builder (") + B::name + "): " + what + ": " + B::error_string(s);
        return false;
    };
#define HG_PTRY(x, what) do { auto s_ = (x); if (!B::ok(s_)) return fail(s_, what); } while (0)
    const BBox* d_boxes = boxes;
    const Vec3f* d_centers = centers;
    const u32* d_ids = ids.data();
    if (!B::host_memory) {
        HG_PTRY(ws.in_boxes.reserve(num_boxes), "allocating the input boxes");
        HG_PTRY(ws.in_centers.reserve(num_boxes), "allocating the input centroids");
        HG_PTRY(ws.in_ids.reserve(n), "allocating the input ids");
        HG_PTRY(B::to_device(ws.in_boxes.get(), boxes, num_boxes * sizeof(BBox)), "uploading boxes");
        HG_PTRY(B::to_device(ws.in_centers.get(), centers, num_boxes * sizeof(Vec3f)), "uploading centroids");
        HG_PTRY(B::to_device(ws.in_ids.get(), ids.data(), n * sizeof(u32)), "uploading ids");
        d_boxes = ws.in_boxes.get(); d_centers = ws.in_centers.get(); d_ids = ws.in_ids.get();
    }
    PlocStats st;
    auto t1 = std::chrono::steady_clock::now();
    auto s = pc.morton_bits <= 30 ? build_ploc_device<B, u32>(ws, d_boxes, d_centers, d_ids, n, cfg, pc, &st)
                                  : build_ploc_device<B, u64>(ws, d_boxes, d_centers, d_ids, n, cfg, pc, &st);
    HG_PTRY(s, "building");
    auto t2 = std::chrono::steady_clock::now();
    if (st.num_nodes == 0) { *err = "PLOC builder: clustering made no progress (non-finite boxes?)"; return false; }
    res->nodes.resize(st.num_nodes);
    res->prim_index.resize(n);
    HG_PTRY(B::to_host(res->nodes.data(), ws.out_nodes.get(), st.num_nodes * sizeof(BvhNode)), "downloading nodes");
    HG_PTRY(B::to_host(res->prim_index.data(), ws.out_prims.get(), n * sizeof(u32)), "downloading prim_index");
#undef HG_PTRY
    res->depth = st.depth;
    res->iterations = st.iterations;
    res->sah_cost = st.sah_cost >= 0 ? st.sah_cost : bvh_sah_cost(res->nodes, cfg, res->prim_index.data());
    auto t3 = std::chrono::steady_clock::now();
    res->device_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
    res->build_ms = std::chrono::duration<double, std::milli>(t3 - t0).count();
    return true;
}

}  // namespace hg
