// The device copy's bookkeeping: which rows of which arrays changed since
// the last upload (set_dirty), and the copies the next CUDA upload makes
// (render_api.h UploadPlan).
#include "renderer/renderer.h"

namespace hg::bind {

void Renderer::set_dirty(nb::dict d) {
    for (int a = 0; a < kSceneArrayCount; ++a) { incoming_[a].full = true; incoming_[a].rows.clear(); }
    for (auto [k, v] : d) {
        std::string name = nb::cast<std::string>(k);
        int a = 0;
        while (a < kSceneArrayCount && name != kSceneArrayNames[a]) ++a;
        require(a < kSceneArrayCount, "set_dirty: unknown array '" + name + "'");
        if (nb::isinstance<nb::bool_>(v)) { incoming_[a].full = nb::cast<bool>(v); continue; }
        auto r = nb::cast<nb::ndarray<const uint64_t, nb::c_contig, nb::device::cpu>>(v);
        require(r.ndim() == 2 && r.shape(1) == 2, "set_dirty: '" + name + "': expected (K, 2) uint64 row ranges");
        incoming_[a].full = false;
        const uint64_t* rd = r.data();
        for (size_t i = 0; i < r.shape(0); ++i) {
            require(rd[2 * i] <= rd[2 * i + 1], "set_dirty: '" + name + "': a range ends before it begins");
            incoming_[a].rows.push_back({rd[2 * i], rd[2 * i + 1]});
        }
    }
}

nb::dict Renderer::upload_plan() const {
    UploadPlan p = make_upload_plan();
    nb::dict d;
    for (int a = 0; a < kSceneArrayCount; ++a) {
        if (on_gpu() && (a == kArrBvhNodes || a == kArrBvhBlocks)) {  // built there: never uploaded
            d[kSceneArrayNames[a]] = nb::make_tuple("device", p.bytes[a]);
            continue;
        }
        if (p.full[a]) { d[kSceneArrayNames[a]] = nb::make_tuple("full", p.bytes[a]); continue; }
        nb::list l;
        for (const ByteRange& c : p.copies[a]) l.append(nb::make_tuple(c.offset, c.bytes));
        d[kSceneArrayNames[a]] = l;
    }
    d["last_upload_bytes"] = last_upload_bytes_;
    // A GPU build or refit sends the geometry it reads during set_scene: what that copied.
    nb::dict g;
    for (int a : {kArrPositions, kArrIndices, kArrTriMaterial}) {
        const UploadPlan& q = geometry_uploaded_;
        if (q.full[a]) { g[kSceneArrayNames[a]] = nb::make_tuple("full", q.bytes[a]); continue; }
        nb::list l;
        for (const ByteRange& c : q.copies[a]) l.append(nb::make_tuple(c.offset, c.bytes));
        g[kSceneArrayNames[a]] = l;
    }
    d["uploaded_for_bvh"] = g;
    return d;
}

bool Renderer::upload_geometry(char* err, int len) {
    UploadPlan plan = make_upload_plan();
    const int geo[3] = {kArrPositions, kArrIndices, kArrTriMaterial};
    for (int a = 0; a < kSceneArrayCount; ++a) {
        if (a == kArrPositions || a == kArrIndices || a == kArrTriMaterial) continue;
        plan.full[a] = false;
        plan.copies[a].clear();
    }
    u64 bytes = 0;
    if (!cuda_upload_scene(cuda_, view_, sizes_, plan, &bytes, err, len)) return false;
    geometry_uploaded_ = UploadPlan{};
    for (int a : geo) {
        geometry_uploaded_.bytes[a] = plan.bytes[a];
        geometry_uploaded_.full[a] = plan.full[a];
        geometry_uploaded_.copies[a] = plan.copies[a];
        device_bytes_[a] = host_bytes_[a];
        pending_[a].full = false;
        pending_[a].rows.clear();
        device_valid_[a] = true;
    }
    geometry_bytes_ += bytes;
    return true;
}

void Renderer::note_scene_arrays() {
    const SceneSizes& z = sizes_;
    const u64 rows[kSceneArrayCount] = {z.vertices, z.has_normals ? z.vertices : 0, z.has_uvs ? z.vertices : 0, z.tris,
                                        z.tris, z.tris, z.materials, z.components, z.textures, z.texels, z.lights,
                                        z.light_tris, z.light_cdf, z.lights + 1, z.bvh_nodes, z.bvh_blocks,
                                        z.shapes, z.shape_prims, z.shape_data, z.media, z.media_data};
    const u64 size[kSceneArrayCount] = {sizeof(Vec3f), sizeof(Vec3f), sizeof(Vec2f), 3 * sizeof(u32), sizeof(u32),
                                        sizeof(i32), sizeof(MaterialRecord), sizeof(ComponentRecord),
                                        sizeof(TextureRecord), sizeof(float), sizeof(LightRecord), sizeof(u32),
                                        sizeof(float), sizeof(float), sizeof(BvhWideNode), sizeof(TriBlock),
                                        sizeof(ShapeRecord), sizeof(ShapePrim), sizeof(float), sizeof(MediumRecord),
                                        sizeof(float)};
    for (int a = 0; a < kSceneArrayCount; ++a) {
        row_bytes_[a] = size[a];
        host_bytes_[a] = rows[a] * size[a];
        // Derived arrays (light CDFs, the BVH) are remade by every set_scene.
        // (Shape records get core-filled fields and shape_prims is derived from them.)
        const bool derived = a == kArrLightCdf || a == kArrSelCdf || a == kArrBvhNodes || a == kArrBvhBlocks ||
                             a == kArrShapes || a == kArrShapePrims;
        Pending& p = pending_[a];
        if (derived || incoming_[a].full) { p.full = true; p.rows.clear(); }
        else if (!p.full) p.rows.insert(p.rows.end(), incoming_[a].rows.begin(), incoming_[a].rows.end());
        incoming_[a].full = true;
        incoming_[a].rows.clear();
    }
}

UploadPlan Renderer::make_upload_plan() const {
    UploadPlan plan;
    for (int a = 0; a < kSceneArrayCount; ++a) {
        plan.bytes[a] = host_bytes_[a];
        if (on_gpu() && (a == kArrBvhNodes || a == kArrBvhBlocks)) { plan.full[a] = false; continue; }  // made there
        plan.full[a] = !device_valid_[a] || pending_[a].full || device_bytes_[a] != host_bytes_[a];
        if (plan.full[a]) continue;
        std::vector<std::pair<u64, u64>> r = pending_[a].rows;
        std::sort(r.begin(), r.end());
        for (auto [b, e] : r) {
            u64 ob = b * row_bytes_[a], oe = std::min(e * row_bytes_[a], host_bytes_[a]);
            if (ob >= oe) continue;
            auto& c = plan.copies[a];
            if (!c.empty() && ob <= c.back().offset + c.back().bytes)
                c.back().bytes = std::max(c.back().offset + c.back().bytes, oe) - c.back().offset;
            else c.push_back({ob, oe - ob});
        }
    }
    return plan;
}

void Renderer::upload_done() {
    for (int a = 0; a < kSceneArrayCount; ++a) {
        device_bytes_[a] = host_bytes_[a];
        pending_[a].full = false;
        pending_[a].rows.clear();
        device_valid_[a] = true;
    }
}

}  // namespace hg::bind
