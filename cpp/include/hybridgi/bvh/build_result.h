// Host-only: what every builder returns (a binary tree in BvhNode form, the
// leaf-entry -> primitive map) and tree measures shared by the builders' tests.
#pragma once
#include <algorithm>
#include <string>
#include <vector>
#include "build_config.h"
#include "node.h"
#include "../parallel/host_vector.h"

namespace hg {

struct BuildResult {
    HostVec<BvhNode> nodes;
    std::vector<u32> prim_index;  // leaf entries -> input primitive index
    double build_ms = 0.0;
    double device_ms = 0.0;  // time on the device (GPU builds: kernels only, no transfers)
    double sah_cost = 0.0;
    int depth = 0;
    int iterations = 0;      // PLOC: clustering iterations
    std::string builder = "binned";
    std::string note;        // e.g. why a fallback builder ran
};

// A leaf's cost in block tests (leaf_blocks, build_config.h): its shape
// primitives are ids >= cfg.first_shape, named by prim_index; without
// prim_index every primitive counts as a triangle.
HG_HD HG_INLINE double leaf_block_cost(const BvhNode& n, const u32* prim_index, const BuildConfig& cfg) {
    u32 shapes = 0;
    if (prim_index)
        for (u32 k = 0; k < n.count; ++k) shapes += prim_index[n.first + k] >= cfg.first_shape ? 1u : 0u;
    return leaf_blocks(n.count, shapes, (u32)cfg.block, cfg.shape_cost);
}

// SAH cost relative to the root's area (the measure the builders minimise):
// traversal_cost per interior node, intersection_cost per leaf block (shapes
// as leaf_block_cost counts them), each weighted by the node's area / root
// area. Refits compare it with the built tree's cost, so the two must agree.
inline double bvh_sah_cost(const HostVec<BvhNode>& nodes, const BuildConfig& cfg = {}, const u32* prim_index = nullptr) {
    if (nodes.empty()) return 0.0;
    const float as = nodes[0].bbox().area_scale();  // no overflow in float (bbox.h)
    const double root = nodes[0].bbox().half_area(as);
    double c = 0;
    for (const BvhNode& n : nodes) {
        double rel = root > 0 ? n.bbox().half_area(as) / root : 1.0;
        c += n.is_leaf() ? cfg.intersection_cost * rel * leaf_block_cost(n, prim_index, cfg) : cfg.traversal_cost * rel;
    }
    return c;
}

// Depth of the deepest node (root = 0).
inline int bvh_depth(const HostVec<BvhNode>& nodes) {
    if (nodes.empty()) return 0;
    std::vector<int> d(nodes.size(), 0);
    int m = 0;
    for (size_t i = 0; i < nodes.size(); ++i) {  // children always follow their parent in both builders
        m = std::max(m, d[i]);
        if (!nodes[i].is_leaf()) d[nodes[i].first] = d[nodes[i].first + 1] = d[i] + 1;
    }
    return m;
}

}  // namespace hg
