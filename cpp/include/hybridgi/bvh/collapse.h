// Host-only: collapse the binary SAH tree into the wide traversal tree and
// pack leaf triangles into SIMD blocks.
#pragma once
#include <vector>
#include "wide.h"

namespace hg {

struct BvhWide {
    std::vector<BvhWideNode> nodes;
    std::vector<TriBlock> blocks;
    std::vector<u32> src;  // per wide lane: the binary node it came from (kEmptySlot: unused), for refit
};

// Host-side collapse (greedy: open the largest-area interior child until
// kBvhWidth children; cf. Wald et al. 2008, "Getting rid of packets"), packing each
// leaf's triangles (b2 leaf entries -> prim_index -> vertices) into blocks.
// Builder ids >= num_tris are shape primitives (id - num_tris indexes
// shape_prims); a leaf lists its triangles first, then its shapes.
inline BvhWide collapse_to_wide(const std::vector<BvhNode>& b2, const std::vector<u32>& prim_index,
                             const Vec3f* positions, const u32* indices, u32 num_tris = 0xffffffffu) {
    BvhWide res;
    std::vector<BvhWideNode>& out = res.nodes;
    if (b2.empty()) return res;
    // Returns the first block; *count gets the leaf_count() encoding.
    auto pack_leaf = [&](const BvhNode& leaf, u32* count) {
        u32 first = (u32)res.blocks.size();
        std::vector<u32> tris, shapes;
        for (u32 k = 0; k < leaf.count; ++k) {
            u32 id = prim_index[leaf.first + k];
            if (id < num_tris) tris.push_back(id); else shapes.push_back(id - num_tris);
        }
        for (size_t k = 0; k < tris.size(); k += kTriBlockWidth) {
            TriBlock b{};
            for (int lane = 0; lane < kTriBlockWidth; ++lane) {
                b.prim[lane] = kNoPrim;
                if (k + lane >= tris.size()) continue;
                u32 t = tris[k + lane];
                b.prim[lane] = t;
                for (int v = 0; v < 3; ++v) {
                    Vec3f p = positions[indices[3 * (size_t)t + v]];
                    b.v[v][0][lane] = p.x; b.v[v][1][lane] = p.y; b.v[v][2][lane] = p.z;
                }
            }
            res.blocks.push_back(b);
        }
        for (size_t k = 0; k < shapes.size(); k += kTriBlockWidth) {
            TriBlock b{};
            for (int lane = 0; lane < kTriBlockWidth; ++lane)
                b.prim[lane] = k + lane < shapes.size() ? shapes[k + lane] : kNoPrim;
            res.blocks.push_back(b);
        }
        *count = leaf_count((u32)tris.size(), (u32)shapes.size());
        return first;
    };
    auto area = [&](u32 i) { return b2[i].bbox().half_area(); };
    auto make = [&](auto&& self, u32 n2) -> u32 {
        u32 kids[kBvhWidth];
        int nk = 0;
        if (b2[n2].is_leaf()) {
            kids[nk++] = n2;
        } else {
            kids[nk++] = b2[n2].first;
            kids[nk++] = b2[n2].first + 1;
            while (nk < kBvhWidth) {
                int best = -1;
                float ba = -1.f;
                for (int i = 0; i < nk; ++i)
                    if (!b2[kids[i]].is_leaf() && area(kids[i]) > ba) { ba = area(kids[i]); best = i; }
                if (best < 0) break;
                u32 c = kids[best];
                kids[best] = b2[c].first;
                kids[nk++] = b2[c].first + 1;
            }
        }
        u32 idx = (u32)out.size();
        out.push_back(BvhWideNode{});
        for (int i = 0; i < kBvhWidth; ++i) res.src.push_back(i < nk ? kids[i] : kEmptySlot);
        for (int i = 0; i < kBvhWidth; ++i) {
            BvhWideNode& n = out[idx];
            if (i >= nk) {
                // A box at +infinity: its slabs give (+inf, +inf) or (-inf, -inf),
                // so the slab test misses it without a separate check.
                n.lo_x[i] = n.lo_y[i] = n.lo_z[i] = kInf;
                n.hi_x[i] = n.hi_y[i] = n.hi_z[i] = kInf;
                n.child[i] = 0; n.count[i] = kEmptySlot;
                continue;
            }
            const BvhNode& c = b2[kids[i]];
            n.lo_x[i] = c.lo[0]; n.lo_y[i] = c.lo[1]; n.lo_z[i] = c.lo[2];
            n.hi_x[i] = c.hi[0]; n.hi_y[i] = c.hi[1]; n.hi_z[i] = c.hi[2];
            if (c.is_leaf()) { u32 cnt; u32 f = pack_leaf(c, &cnt); out[idx].child[i] = f; out[idx].count[i] = cnt; }
            else {
                u32 ci = self(self, kids[i]);
                out[idx].child[i] = ci;  // out may have grown: index again
                out[idx].count[i] = 0;
            }
        }
        return idx;
    };
    make(make, 0);
    return res;
}

}  // namespace hg
