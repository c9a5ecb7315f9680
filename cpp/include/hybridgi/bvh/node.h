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
struct CwNode;       // bvh/cwbvh.h

struct ShapeRecord;  // core/records.h
struct ShapePrim;

struct BvhView {
    const BvhWideNode* nodes;  // traversal uses the collapsed wide tree
    const TriBlock* blocks;
    u32 num_nodes;
    // Leaves may also hold non-triangle primitives (bvh/wide.h); they are
    // intersected by the caller's leaf intersector (bvh/traverse.h; shapes/trace.h for the shape kinds).
    const ShapeRecord* shapes;
    const ShapePrim* shape_prims;
    const float* shape_data;
    // Optional compressed wide tree (bvh/cwbvh.h, one node per wide node) and
    // its own copy of the leaf blocks: when set, intersect_closest/_any use the
    // compressed traversal (bvh/cwbvh_traverse.h); `nodes` must stay valid too
    // (its traversal is the fallback when the small stack would overflow).
    const CwNode* cw_nodes = nullptr;
    const TriBlock* cw_blocks = nullptr;
};

}  // namespace hg
