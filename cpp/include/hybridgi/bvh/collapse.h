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
inline BvhWide collapse_to_wide(const std::vector<BvhNode>& b2, const std::vector<u32>& prim_index,
                             const Vec3f* positions, const u32* indices) {
    BvhWide res;
    std::vector<BvhWideNode>& out = res.nodes;
    if (b2.empty()) return res;
    auto pack_leaf = [&](const BvhNode& leaf) {
        u32 first = (u32)res.blocks.size();
        for (u32 k = 0; k < leaf.count; k += kTriBlockWidth) {
            TriBlock b{};
            for (int lane = 0; lane < kTriBlockWidth; ++lane) {
                b.prim[lane] = kNoPrim;
                if (k + lane >= leaf.count) continue;
                u32 t = prim_index[leaf.first + k + lane];
                b.prim[lane] = t;
                for (int v = 0; v < 3; ++v) {
                    Vec3f p = positions[indices[3 * (size_t)t + v]];
                    b.v[v][0][lane] = p.x; b.v[v][1][lane] = p.y; b.v[v][2][lane] = p.z;
                }
            }
            res.blocks.push_back(b);
        }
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
            if (c.is_leaf()) { u32 f = pack_leaf(c); out[idx].child[i] = f; out[idx].count[i] = c.count; }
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
