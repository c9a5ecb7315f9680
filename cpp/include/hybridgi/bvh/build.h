// Host-only: the one entry point that picks a BVH builder for the CPU backend
// ("binned": bvh/binned_sah_builder.h, "sbvh": the same with spatial splits,
// bvh/sbvh_builder.h, "ploc": bvh/ploc_builder.h on cpu::Backend). All return
// the same BvhNode tree + prim_index form (sbvh's prim_index may repeat ids).
#pragma once
#include <stdexcept>
#include <string>
#include <vector>
#include "binned_sah_builder.h"
#include "ploc_builder.h"
#include "sbvh_builder.h"
#include "../parallel/parallel_cpu.h"

namespace hg {

struct BvhOptions {
    std::string builder = "binned";  // "binned", "sbvh" or "ploc"
    BuildConfig cfg;
    PlocConfig ploc;
    SbvhConfig sbvh;
};

inline bool is_bvh_builder(const std::string& b) { return b == "binned" || b == "sbvh" || b == "ploc"; }

// boxes/centers: num_boxes entries indexed by primitive id; ids: the primitives
// to include. A PLOC tree deeper than cfg.max_depth (the traversal stack's
// bound; only for pathological inputs, e.g. exponentially spaced primitives)
// is replaced by a binned build, and `note` says so. geo: the triangles, which
// sbvh clips by their edges (without it, by their boxes).
inline BuildResult build_bvh(const BBox* boxes, const Vec3f* centers, u64 num_boxes, std::vector<u32> ids,
                             const BvhOptions& o, PlocWorkspace<cpu::Backend>* ws = nullptr,
                             const SplitGeometry& geo = {}) {
    if (!is_bvh_builder(o.builder))
        throw std::invalid_argument("bvh builder must be 'binned', 'sbvh' or 'ploc', got '" + o.builder + "'");
    if (o.builder == "binned") return build_binned_sah(boxes, centers, std::move(ids), o.cfg);
    if (o.builder == "sbvh") return build_sbvh(boxes, std::move(ids), geo, o.cfg, o.sbvh);
    PlocWorkspace<cpu::Backend> local;
    BuildResult r;
    std::string err;
    std::string note;
    if (build_ploc(ws ? *ws : local, boxes, centers, num_boxes, ids, o.cfg, o.ploc, &r, &err)) {
        if (r.depth <= o.cfg.max_depth) return r;
        note = "PLOC tree depth " + std::to_string(r.depth) + " > " + std::to_string(o.cfg.max_depth) +
               ": built with binned SAH instead";
    } else {
        note = err + ": built with binned SAH instead";
    }
    BuildResult b = build_binned_sah(boxes, centers, std::move(ids), o.cfg);
    b.build_ms += r.build_ms;
    b.note = note;
    return b;
}

}  // namespace hg
