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
    u32 count[kBvhWidth];  // 0: interior child; n > 0: leaf of n triangles in blocks_for(n) blocks; kEmptySlot: unused
};
static_assert(sizeof(BvhWideNode) == 32 * kBvhWidth, "BvhWideNode layout");

}  // namespace hg
