// 4-wide BVH node for traversal: each node holds its children's boxes in SoA
// lanes (as Embree's BVH4 and tinybvh's BVH4 layouts do), so one node fetch
// tests four boxes: SIMD on CPUs, a 4-lane loop on GPUs. Built by collapsing
// the binary SAH tree (bvh/collapse.h, host only).
#pragma once
#include "node.h"
#include "tri_block.h"

namespace hg {

constexpr u32 kEmptySlot = 0xffffffffu;

struct Bvh4Node {
    float lo_x[4], lo_y[4], lo_z[4];
    float hi_x[4], hi_y[4], hi_z[4];
    u32 child[4];  // interior: Bvh4Node index; leaf: first TriBlock4
    u32 count[4];  // 0: interior child; n > 0: leaf of n triangles in ceil(n/4) blocks; kEmptySlot: unused
};
static_assert(sizeof(Bvh4Node) == 128, "Bvh4Node layout");

}  // namespace hg
