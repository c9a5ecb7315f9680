// Host-only: what every builder returns (a binary tree in BvhNode form, the
// leaf-entry -> primitive map) and tree measures shared by the builders' tests.
#pragma once
#include <algorithm>
#include <string>
#include <vector>
#include "build_config.h"
#include "node.h"

namespace hg {

struct BuildResult {
    std::vector<BvhNode> nodes;
    std::vector<u32> prim_index;  // leaf entries -> input primitive index
    double build_ms = 0.0;
    double device_ms = 0.0;  // time on the device (GPU builds: kernels only, no transfers)
    double sah_cost = 0.0;
    int depth = 0;
    int iterations = 0;      // PLOC: clustering iterations
    std::string builder = "binned";
    std::string note;        // e.g. why a fallback builder ran
};

inline u32 blocks_of(u32 count, int block) { return (count + (u32)block - 1) / (u32)block; }

// SAH cost relative to the root's area (the measure the binned builder
// minimises): traversal_cost per interior node, intersection_cost per leaf
// block, each weighted by the node's area / root area.
inline double bvh_sah_cost(const std::vector<BvhNode>& nodes, const BuildConfig& cfg = {}) {
    if (nodes.empty()) return 0.0;
    const float as = nodes[0].bbox().area_scale();  // no overflow in float (bbox.h)
    const double root = nodes[0].bbox().half_area(as);
    double c = 0;
    for (const BvhNode& n : nodes) {
        double rel = root > 0 ? n.bbox().half_area(as) / root : 1.0;
        c += n.is_leaf() ? cfg.intersection_cost * rel * blocks_of(n.count, cfg.block) : cfg.traversal_cost * rel;
    }
    return c;
}

// Depth of the deepest node (root = 0).
inline int bvh_depth(const std::vector<BvhNode>& nodes) {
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
