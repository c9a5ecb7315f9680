// BVH2 node, 32 bytes: two per 64-byte cache line. Interior nodes keep their
// children adjacent (left = first, right = first + 1), so one index suffices.
#pragma once
#include "bbox.h"

namespace hg {

struct BvhNode {
    float lo[3];
    u32 first;  // interior: left child index; leaf: first entry in prim_index
    float hi[3];
    u32 count;  // 0 for interior nodes
    HG_HD HG_INLINE bool is_leaf() const { return count != 0; }
    HG_HD HG_INLINE BBox bbox() const { return {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}}; }
};
static_assert(sizeof(BvhNode) == 32, "BvhNode layout");

struct BvhWideNode;  // bvh/wide.h
struct TriBlock;     // bvh/tri_block.h

struct ShapeRecord;  // core/records.h
struct ShapePrim;

struct BvhView {
    const BvhWideNode* nodes;  // traversal uses the collapsed wide tree
    const TriBlock* blocks;
    u32 num_nodes;
    // Leaves may also hold non-triangle primitives (bvh/wide.h); they are
    // intersected through the shape dispatch (shapes/shape.h).
    const ShapeRecord* shapes;
    const ShapePrim* shape_prims;
    const float* shape_data;
};

}  // namespace hg
