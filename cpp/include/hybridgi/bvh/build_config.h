// Builder settings shared by every BVH builder (plain data, kernel-safe).
#pragma once
#include "../core/device.h"

namespace hg {

struct BuildConfig {
    int bins = 32;
    int max_leaf = 16;
    // Leaves are intersected in SIMD blocks of this many triangles, so the SAH
    // counts blocks, not triangles (as Embree's builders do for triangle4/8).
    int block = 4;
    int max_depth = 60;  // < kBvhStackSize, so traversal stacks never overflow
    // A node visit costs 2 block tests, leaves hold up to 16 triangles (4 blocks): measured against
    // (1, 8) on the same rays (bench/bvh_harness.cpp; docs/benchmarks.md, "Session 13"),
    // it halves the wide nodes (14-17 -> 6-8 bytes per triangle) and builds 20-25% faster, and
    // traversal is as fast or faster (primary, diffuse and shadow rays, 4 scenes).
    float traversal_cost = 2.0f;
    float intersection_cost = 1.0f;
    // Primitive ids >= first_shape are non-triangle shapes (bvh/wide.h leaves:
    // triangle blocks, then shapes). Traversal tests each shape alone (through
    // its affine map and kind dispatch), so the binned builder costs a shape as
    // shape_cost triangle blocks; counted like triangles, a room's five wall
    // rectangles shared one leaf. Twice the traversal cost measured best
    // (docs/benchmarks.md: analytic Cornell box +30%, 1000 spheres +21%, with
    // traversal_cost 1; kept at that ratio when traversal_cost became 2). Both
    // builders (binned SAH and PLOC's leaf choices and treelet costs) use it.
    u32 first_shape = 0xffffffffu;
    float shape_cost = 4.0f;
};

// Leaf cost in block tests, the one model every builder and the SAH measure
// use: the triangles in SIMD blocks of `block`, each shape as shape_cost blocks.
HG_HD HG_INLINE float leaf_blocks(u32 count, u32 shapes, u32 block, float shape_cost) {
    const u32 tris = count - shapes;
    // blocks of 4 (the CPU's and GPU's TriBlock) by shift: the builders' split sweeps call this for
    // every candidate plane, and an integer division there was a measurable share of the build
    const u32 nblocks = block == 4 ? (tris + 3) >> 2 : (tris + block - 1) / block;
    return (float)nblocks + shape_cost * shapes;
}

// PLOC (bvh/ploc_builder.h) on top of BuildConfig's leaf and cost settings.
struct PlocConfig {
    // Neighbours searched on each side in Morton order. Meister & Bittner 2018
    // (Table 2) find r = 16..25 close to full quality; tests/test_ploc.py checks
    // the SAH stays within 10% of the binned builder's.
    int radius = 8;
    int morton_bits = 60;  // 30 (32-bit keys, 4 sort passes) or 60 (64-bit keys, 8 passes)
    int treelet_passes = 3;  // bottom-up treelet restructuring passes (Karras & Aila 2013 use 3)
};

}  // namespace hg
