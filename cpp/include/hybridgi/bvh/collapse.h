// Host-only: collapse the binary SAH tree into the wide traversal tree and
// pack leaf triangles into SIMD blocks (a plain FIFO walk). The device-portable
// collapse (collapse_device.h) produces the same arrays byte for byte; the
// per-node rule (greedy opening, leaf packing) is shared with it.
#pragma once
#include <vector>
#include "collapse_device.h"
#include "../parallel/host_vector.h"
#include "../parallel/parallel_cpu.h"

namespace hg {

struct BvhWide {
    HostVec<BvhWideNode> nodes;
    HostVec<TriBlock> blocks;
    std::vector<u32> src;  // per wide lane: the binary node it came from (kEmptySlot: unused), for refit
};

// Greedy collapse (open the largest-area interior child until kBvhWidth
// children; cf. Wald et al. 2008, "Getting rid of packets"), numbered
// breadth-first: wide nodes in FIFO order, so each node's interior children
// are consecutive; leaf blocks in wide-node, then lane order. Each leaf's
// triangles (b2 leaf entries -> prim_index -> vertices) come first, then its
// shapes: builder ids >= num_tris are shape primitives (id - num_tris indexes
// shape_prims).
inline BvhWide collapse_to_wide(const HostVec<BvhNode>& b2, const std::vector<u32>& prim_index,
                                const Vec3f* positions, const u32* indices, u32 num_tris = 0xffffffffu) {
    BvhWide res;
    if (b2.empty()) return res;
    std::vector<u32> queue{0};  // binary node of each wide node, in wide-node order
    // Upper bounds reserved up front (a binary tree of m nodes has (m + 1) / 2 leaves), the slack
    // given back at the end: growing these one leaf at a time was a quarter of the collapse.
    queue.reserve(b2.size() / 2 + 1);
    res.nodes.reserve(b2.size() / 2 + 1);
    res.src.reserve((b2.size() / 2 + 1) * kBvhWidth);
    // The walk numbers nodes and blocks; the leaves' blocks (their vertices gathered from all over the
    // mesh: most of the collapse's time) are packed afterwards, in parallel, in binary node order: the
    // builders number nodes mostly in the order of their primitives, so neighbouring leaves read
    // neighbouring triangles (in the walk's breadth-first order every leaf missed the cache).
    std::vector<u32> first_block(b2.size(), kEmptySlot);
    // Without shape primitives (the common case) a leaf's triangle count is its count: the walk then
    // reads no prim_index entries (one sequential pass here instead).
    bool shapes = false;
    for (const u32 id : prim_index) shapes |= id >= num_tris;
    u32 nblocks = 0;
    for (size_t w = 0; w < queue.size(); ++w) {
        u32 kids[kBvhWidth];
        const int nk = collapse::open_kids(b2.data(), queue[w], kids);
        BvhWideNode n{};
        for (int i = 0; i < kBvhWidth; ++i) {
            res.src.push_back(i < nk ? kids[i] : kEmptySlot);
            if (i >= nk) { collapse::set_lane(n, i, nullptr, 0, 0); continue; }
            const BvhNode& c = b2[kids[i]];
            if (!c.is_leaf()) {
                collapse::set_lane(n, i, &c, (u32)queue.size(), 0);
                queue.push_back(kids[i]);
                continue;
            }
            u32 t = c.count, s = 0;
            if (shapes) collapse::leaf_split(c, prim_index.data(), num_tris, &t, &s);
            collapse::set_lane(n, i, &c, nblocks, leaf_count(t, s));
            first_block[kids[i]] = nblocks;
            nblocks += blocks_for(t) + blocks_for(s);
        }
        res.nodes.push_back(n);
    }
    res.blocks.resize(nblocks);
    auto pack = [&](uint64_t i) {
        if (first_block[i] != kEmptySlot)
            collapse::pack_leaf(b2[i], prim_index.data(), num_tris, positions, indices, res.blocks.data() + first_block[i]);
    };
    // Small trees on this thread: a parallel region's end waits for every thread, and on a shared
    // machine a sleeping one can take a time slice to arrive (longer than packing 64k triangles).
    if (prim_index.size() < 65536) { for (size_t i = 0; i < b2.size(); ++i) pack(i); }
    else cpu::parallel_for(b2.size(), pack, 1024);
    res.nodes.shrink_to_fit(); res.src.shrink_to_fit();
    return res;
}

}  // namespace hg
