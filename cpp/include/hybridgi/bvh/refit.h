// Refit for deforming geometry: the same tree, the boxes recomputed for moved
// primitives (Wald, Boulos & Shirley 2007, "Ray Tracing Deformable Scenes
// Using Dynamic Bounding Volume Hierarchies"). Device-portable like
// ploc_builder.h: parallel_for over the leaves, each climbing towards the root;
// an atomic counter per interior node lets only the second child to arrive
// compute the parent (the bottom-up pass of Karras 2012, §4), so every node is
// written once, after both children. Then the wide tree and the leaf blocks
// are refreshed from the binary tree and the vertices, one item per node/block.
#pragma once
#include "bbox.h"
#include "node.h"
#include "wide.h"
#include "../parallel/atomic.h"

namespace hg {

constexpr u32 kNoParent = 0xffffffffu;

template <class B>
typename B::status_t bvh_parents(const BvhNode* nodes, u32 num, u32* parent) {
    return B::parallel_for(num, [=] HG_HD(u64 i) {
        const u32 v = (u32)i;
        if (v == 0) parent[0] = kNoParent;
        if (!nodes[v].is_leaf()) { parent[nodes[v].first] = v; parent[nodes[v].first + 1] = v; }
    });
}

// prim_boxes are indexed by primitive id (prim_index maps leaf entries to ids).
// counters: num scratch entries.
template <class B>
typename B::status_t refit_bvh2(BvhNode* nodes, u32 num, const u32* parent, const u32* prim_index,
                                const BBox* prim_boxes, u32* counters) {
    auto s = B::parallel_for(num, [=] HG_HD(u64 i) { counters[i] = 0; });
    if (!B::ok(s)) return s;
    return B::parallel_for(num, [=] HG_HD(u64 i) {
        const u32 v = (u32)i;
        BvhNode& leaf = nodes[v];
        if (!leaf.is_leaf()) return;
        BBox b = BBox::empty();
        for (u32 k = leaf.first; k < leaf.first + leaf.count; ++k) b.extend(prim_boxes[prim_index[k]]);
        leaf.lo[0] = b.lo.x; leaf.lo[1] = b.lo.y; leaf.lo[2] = b.lo.z;
        leaf.hi[0] = b.hi.x; leaf.hi[1] = b.hi.y; leaf.hi[2] = b.hi.z;
        for (u32 p = parent[v]; p != kNoParent; p = parent[p]) {
            if (atomic_add_acq_rel(&counters[p], 1u) == 0) return;  // the sibling is not done: it continues
            BvhNode& n = nodes[p];
            const BvhNode& l = nodes[n.first];
            const BvhNode& r = nodes[n.first + 1];
            for (int a = 0; a < 3; ++a) {
                n.lo[a] = minf(load_coherent(&l.lo[a]), load_coherent(&r.lo[a]));
                n.hi[a] = maxf(load_coherent(&l.hi[a]), load_coherent(&r.hi[a]));
            }
        }
    });
}

// Wide nodes take their lanes' boxes from the binary nodes they were collapsed
// from (src: kBvhWidth entries per wide node, kEmptySlot for unused lanes);
// each leaf lane's triangle blocks take the moved vertices of their triangles.
// Its shape blocks (after them, bvh/wide.h) hold only shape primitive ids, so
// they stay: a shape's intersection reads its current record.
template <class B>
typename B::status_t refit_wide(BvhWideNode* wide, u32 num_wide, const u32* src, const BvhNode* nodes, TriBlock* blocks,
                                const Vec3f* positions, const u32* indices) {
    auto s = B::parallel_for(num_wide, [=] HG_HD(u64 w) {
        BvhWideNode& n = wide[w];
        for (int i = 0; i < kBvhWidth; ++i) {
            const u32 c = src[w * kBvhWidth + i];
            if (c == kEmptySlot) continue;
            const BvhNode& b = nodes[c];
            n.lo_x[i] = b.lo[0]; n.lo_y[i] = b.lo[1]; n.lo_z[i] = b.lo[2];
            n.hi_x[i] = b.hi[0]; n.hi_y[i] = b.hi[1]; n.hi_z[i] = b.hi[2];
        }
    });
    if (!B::ok(s)) return s;
    return B::parallel_for(num_wide, [=] HG_HD(u64 w) {
        const BvhWideNode& n = wide[w];
        for (int i = 0; i < kBvhWidth; ++i) {
            const u32 c = n.count[i];
            if (c == 0 || c == kEmptySlot) continue;  // interior or unused lane
            for (u32 k = n.child[i], e = k + blocks_for(leaf_triangles(c)); k < e; ++k) {
                TriBlock& b = blocks[k];
                for (int lane = 0; lane < kTriBlockWidth; ++lane) {
                    const u32 t = b.prim[lane];
                    if (t == kNoPrim) continue;
                    for (int v = 0; v < 3; ++v) {
                        const Vec3f p = positions[indices[3 * (u64)t + v]];
                        b.v[v][0][lane] = p.x; b.v[v][1][lane] = p.y; b.v[v][2][lane] = p.z;
                    }
                }
            }
        }
    });
}

}  // namespace hg
