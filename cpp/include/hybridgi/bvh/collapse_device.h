// Device-portable collapse of the binary tree into the 8-wide traversal tree
// and its leaf blocks (the same output as bvh/collapse.h's host collapse_to_wide,
// byte for byte). Written like ploc_builder.h: a host driver around kernels that
// see only raw pointers and fixed-size locals; all parallel work is the
// backend's parallel_for / exclusive_scan (cpu::Backend or cuda::Backend), and
// the scratch lives in a workspace reused by every rebuild.
//
// Greedy rule (cf. Wald et al. 2008, "Getting rid of packets"): a wide node
// takes its binary node's two children and opens the largest-area interior
// child until it has kBvhWidth children. Numbering is breadth-first: wide nodes
// level by level, each node's interior children consecutive in lane order
// (one scan per level gives the next level's positions); leaf blocks in wide
// node order, then lane order (one scan over the wide nodes); within a leaf its
// triangles in prim_index order, then its shapes. A FIFO walk on the host
// (collapse.h) gives exactly this order, so the two are compared for equality.
#pragma once
#include "node.h"
#include "tri_block.h"
#include "wide.h"
#include "../parallel/buffer.h"

namespace hg {

namespace collapse {

// Half surface area as the greedy rule compares it, with the extents scaled
// by as (the root's BBox::area_scale, exact): without it, extents past ~1e19
// overflowed and flat boxes gave inf * 0 = nan. Each operation is rounded alone
// (no FMA: the _rn intrinsics on the GPU, `rounded` on the host, which the build
// lets contract elsewhere), so device and host agree bit for bit.
HG_HD HG_INLINE float node_area(const BvhNode& n, float as) {
    if (n.lo[0] > n.hi[0]) return 0.f;  // an empty box has area 0
#if defined(__CUDA_ARCH__)
    const float ex = __fsub_rn(__fmul_rn(n.hi[0], as), __fmul_rn(n.lo[0], as));
    const float ey = __fsub_rn(__fmul_rn(n.hi[1], as), __fmul_rn(n.lo[1], as));
    const float ez = __fsub_rn(__fmul_rn(n.hi[2], as), __fmul_rn(n.lo[2], as));
    return __fadd_rn(__fadd_rn(__fmul_rn(ex, ey), __fmul_rn(ey, ez)), __fmul_rn(ez, ex));
#else
    const float ex = rounded(n.hi[0] * as) - rounded(n.lo[0] * as), ey = rounded(n.hi[1] * as) - rounded(n.lo[1] * as),
                ez = rounded(n.hi[2] * as) - rounded(n.lo[2] * as);
    return rounded(rounded(ex * ey) + rounded(ey * ez)) + rounded(ez * ex);
#endif
}

// The children of the wide node made from binary node n2 (kids[0..return)):
// a leaf n2 (a one-leaf tree) is its own single child.
HG_HD HG_INLINE int open_kids(const BvhNode* b2, u32 n2, u32 kids[kBvhWidth]) {
    if (b2[n2].is_leaf()) { kids[0] = n2; return 1; }
    int nk = 0;
    kids[nk++] = b2[n2].first;
    kids[nk++] = b2[n2].first + 1;
    const float as = b2[0].bbox().area_scale();
    while (nk < kBvhWidth) {
        int best = -1;
        float ba = -1.f;
        for (int i = 0; i < nk; ++i) {
            if (b2[kids[i]].is_leaf()) continue;
            const float a = node_area(b2[kids[i]], as);
            if (a > ba) { ba = a; best = i; }
        }
        if (best < 0) break;
        const u32 c = kids[best];
        kids[best] = b2[c].first;
        kids[nk++] = b2[c].first + 1;
    }
    return nk;
}

// A leaf's triangle and shape counts (ids >= num_tris are shapes).
HG_HD HG_INLINE void leaf_split(const BvhNode& leaf, const u32* prim_index, u32 num_tris, u32* tris, u32* shapes) {
    u32 t = 0;
    for (u32 k = 0; k < leaf.count; ++k) t += prim_index[leaf.first + k] < num_tris ? 1u : 0u;
    *tris = t;
    *shapes = leaf.count - t;
}

HG_HD HG_INLINE u32 leaf_blocks(const BvhNode& leaf, const u32* prim_index, u32 num_tris) {
    u32 t, s;
    leaf_split(leaf, prim_index, num_tris, &t, &s);
    return blocks_for(t) + blocks_for(s);
}

// Writes a leaf's blocks from out[0]: triangles (with their vertices) first,
// then shape blocks (prim only); unused lanes kNoPrim, unused floats 0.
HG_HD HG_INLINE void pack_leaf(const BvhNode& leaf, const u32* prim_index, u32 num_tris, const Vec3f* positions,
                               const u32* indices, TriBlock* out) {
    u32 nt, ns;
    leaf_split(leaf, prim_index, num_tris, &nt, &ns);
    const u32 nb = blocks_for(nt) + blocks_for(ns);
    for (u32 b = 0; b < nb; ++b) {
        TriBlock& z = out[b];
        for (int v = 0; v < 3; ++v)
            for (int a = 0; a < 3; ++a)
                for (int l = 0; l < kTriBlockWidth; ++l) z.v[v][a][l] = 0.f;
        for (int l = 0; l < kTriBlockWidth; ++l) z.prim[l] = kNoPrim;
    }
    u32 it = 0, is = 0;
    const u32 shape0 = blocks_for(nt) * kTriBlockWidth;  // first shape slot
    for (u32 k = 0; k < leaf.count; ++k) {
        const u32 id = prim_index[leaf.first + k];
        if (id < num_tris) {
            TriBlock& b = out[it / kTriBlockWidth];
            const int lane = (int)(it % kTriBlockWidth);
            b.prim[lane] = id;
            for (int v = 0; v < 3; ++v) {
                const Vec3f p = positions[indices[3 * (u64)id + v]];
                b.v[v][0][lane] = p.x; b.v[v][1][lane] = p.y; b.v[v][2][lane] = p.z;
            }
            ++it;
        } else {
            const u32 slot = shape0 + is++;
            out[slot / kTriBlockWidth].prim[slot % kTriBlockWidth] = id - num_tris;
        }
    }
}

// One lane of a wide node: the binary child's box (or the empty slot's box at +infinity).
HG_HD HG_INLINE void set_lane(BvhWideNode& n, int i, const BvhNode* c, u32 child, u32 count) {
    if (!c) {
        // A box at +infinity: its slabs give (+inf, +inf) or (-inf, -inf), so
        // the slab test misses it without a separate check.
        n.lo_x[i] = n.lo_y[i] = n.lo_z[i] = kInf;
        n.hi_x[i] = n.hi_y[i] = n.hi_z[i] = kInf;
        n.child[i] = 0; n.count[i] = kEmptySlot;
        return;
    }
    n.lo_x[i] = c->lo[0]; n.lo_y[i] = c->lo[1]; n.lo_z[i] = c->lo[2];
    n.hi_x[i] = c->hi[0]; n.hi_y[i] = c->hi[1]; n.hi_z[i] = c->hi[2];
    n.child[i] = child; n.count[i] = count;
}

}  // namespace collapse

// Scratch and output of the device collapse; keep it to rebuild without reallocating.
template <class B>
struct CollapseWorkspace {
    BackendArray<B, u32> wnode;       // per wide node: the binary node it is made from
    BackendArray<B, u32> child_base;  // per wide node: its first interior child's wide index
    BackendArray<B, u32> scan;        // per-level counts, then per-node block counts (scanned in place)
    BackendArray<B, u32> src;         // output: kBvhWidth per wide node, the binary node of each lane (refit)
    BackendArray<B, BvhWideNode> nodes;  // output
    BackendArray<B, TriBlock> blocks;    // output
};

struct CollapseStats {
    u32 num_nodes = 0, num_blocks = 0;
    int levels = 0;
};

// Collapses b2 (num_b2 nodes, backend memory; children adjacent, after their
// parent) into ws.nodes / ws.blocks / ws.src. prim_index, positions and
// indices are backend memory; ids >= num_tris are shape primitives.
template <class B>
typename B::status_t collapse_to_wide_device(CollapseWorkspace<B>& ws, const BvhNode* b2, u32 num_b2, const u32* prim_index,
                                             const Vec3f* positions, const u32* indices, u32 num_tris, CollapseStats* st) {
#define HG_CTRY(x) do { auto s_ = (x); if (!B::ok(s_)) return s_; } while (0)
    *st = CollapseStats{};
    if (num_b2 == 0) return B::success();
    // Every wide node but a leaf root is an interior binary node.
    const u64 cap = num_b2 > 1 ? (num_b2 - 1) / 2 : 1;
    HG_CTRY(ws.wnode.reserve(cap)); HG_CTRY(ws.child_base.reserve(cap)); HG_CTRY(ws.scan.reserve(cap));
    HG_CTRY(ws.src.reserve(cap * kBvhWidth));
    u32 *wnode = ws.wnode.get(), *child_base = ws.child_base.get(), *cnt = ws.scan.get(), *src = ws.src.get();

    // Top-down, one level of wide nodes at a time: open each node's children,
    // count the interior ones, scan, and place them in the next level.
    HG_CTRY(B::parallel_for(1, [=] HG_HD(u64) { wnode[0] = 0; }));
    u32 b = 0, e = 1;
    int levels = 0;
    while (b < e) {
        const u32 lb = b, le = e;
        HG_CTRY(B::parallel_for(le - lb, [=] HG_HD(u64 t) {
            const u32 w = lb + (u32)t;
            u32 kids[kBvhWidth];
            const int nk = collapse::open_kids(b2, wnode[w], kids);
            u32 inner = 0;
            for (int i = 0; i < kBvhWidth; ++i) {
                const u32 k = i < nk ? kids[i] : kEmptySlot;
                src[(u64)w * kBvhWidth + i] = k;
                if (i < nk && !b2[k].is_leaf()) ++inner;
            }
            cnt[t] = inner;
        }));
        u32 added = 0;
        HG_CTRY(B::exclusive_scan(cnt, le - lb, &added));
        HG_CTRY(B::parallel_for(le - lb, [=] HG_HD(u64 t) {
            const u32 w = lb + (u32)t, base = le + cnt[t];
            child_base[w] = base;
            u32 r = 0;
            for (int i = 0; i < kBvhWidth; ++i) {
                const u32 k = src[(u64)w * kBvhWidth + i];
                if (k != kEmptySlot && !b2[k].is_leaf()) wnode[base + r++] = k;
            }
        }));
        b = le;
        e = le + added;
        ++levels;
    }
    const u32 num_wide = e;

    // Leaf blocks in wide-node order: one scan of the per-node block counts.
    HG_CTRY(B::parallel_for(num_wide, [=] HG_HD(u64 w) {
        u32 nb = 0;
        for (int i = 0; i < kBvhWidth; ++i) {
            const u32 k = src[w * kBvhWidth + i];
            if (k != kEmptySlot && b2[k].is_leaf()) nb += collapse::leaf_blocks(b2[k], prim_index, num_tris);
        }
        cnt[w] = nb;
    }));
    u32 num_blocks = 0;
    HG_CTRY(B::exclusive_scan(cnt, num_wide, &num_blocks));
    HG_CTRY(ws.nodes.reserve(num_wide));
    HG_CTRY(ws.blocks.reserve(num_blocks));
    BvhWideNode* out = ws.nodes.get();
    TriBlock* blocks = ws.blocks.get();
    HG_CTRY(B::parallel_for(num_wide, [=] HG_HD(u64 w) {
        BvhWideNode n;
        u32 inner = child_base[w], blk = cnt[w];
        for (int i = 0; i < kBvhWidth; ++i) {
            const u32 k = src[w * kBvhWidth + i];
            if (k == kEmptySlot) { collapse::set_lane(n, i, nullptr, 0, 0); continue; }
            const BvhNode& c = b2[k];
            if (c.is_leaf()) {
                u32 t, s;
                collapse::leaf_split(c, prim_index, num_tris, &t, &s);
                collapse::set_lane(n, i, &c, blk, leaf_count(t, s));
                blk += blocks_for(t) + blocks_for(s);
            } else {
                collapse::set_lane(n, i, &c, inner++, 0);
            }
        }
        out[w] = n;
    }));
    // One item per lane: a leaf lane packs its blocks where its node points.
    HG_CTRY(B::parallel_for((u64)num_wide * kBvhWidth, [=] HG_HD(u64 l) {
        const u32 k = src[l];
        if (k == kEmptySlot || !b2[k].is_leaf()) return;
        const u32 first = out[l / kBvhWidth].child[l % kBvhWidth];
        collapse::pack_leaf(b2[k], prim_index, num_tris, positions, indices, blocks + first);
    }));
    st->num_nodes = num_wide;
    st->num_blocks = num_blocks;
    st->levels = levels;
    return B::synchronize();
#undef HG_CTRY
}

}  // namespace hg
