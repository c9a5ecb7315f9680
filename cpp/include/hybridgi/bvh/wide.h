// Wide BVH node for traversal: each node holds its children's boxes in SoA
// lanes (as Embree's BVH4/BVH8 and tinybvh's wide layouts do), so one node
// fetch tests kBvhWidth boxes: one SIMD pass on CPUs (8 lanes = one AVX
// register), a lane loop on GPUs. Built by collapsing the binary SAH tree
// (bvh/collapse.h, host only).
#pragma once
#include "node.h"
#include "tri_block.h"

namespace hg {

constexpr u32 kEmptySlot = 0xffffffffu;
constexpr int kBvhWidth = 8;

struct BvhWideNode {
    float lo_x[kBvhWidth], lo_y[kBvhWidth], lo_z[kBvhWidth];
    float hi_x[kBvhWidth], hi_y[kBvhWidth], hi_z[kBvhWidth];
    u32 child[kBvhWidth];  // interior: BvhWideNode index; leaf: first TriBlock
    // 0: interior child; kEmptySlot: unused; else a leaf of leaf_triangles(c)
    // triangles in blocks_for() TriBlocks, followed by leaf_shapes(c) shape
    // primitives in blocks of the same size (only `prim` used: shape_prims indices).
    u32 count[kBvhWidth];
};
HG_HD HG_INLINE u32 leaf_count(u32 tris, u32 shapes) { return tris | (shapes << 16); }
HG_HD HG_INLINE u32 leaf_triangles(u32 count) { return count & 0xffffu; }
HG_HD HG_INLINE u32 leaf_shapes(u32 count) { return count >> 16; }
static_assert(sizeof(BvhWideNode) == 32 * kBvhWidth, "BvhWideNode layout");

}  // namespace hg
