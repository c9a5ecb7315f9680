// Renderer::set_scene: checks the scene arrays (indices, sizes, ranges: what
// protects memory), fills the core's fields of the shape records, sets up the
// lights (light_setup.h), points the SceneView at the arrays (no copy on the
// CPU) and makes the BVH (bvh_manager.cpp).
#include "renderer/renderer.h"
#include "renderer/light_setup.h"
#include "hybridgi/media/media.h"

namespace hg::bind {

namespace {


// Triangle bounds and centroids for the builder, skipping freed slots.
void triangle_boxes(const Vec3f* P, const u32* I, const u32* live_mask_material, size_t T, std::vector<BBox>& boxes,
                    std::vector<Vec3f>& centers, std::vector<u32>& ids) {
    boxes.resize(T); centers.resize(T); ids.clear(); ids.reserve(T);
    auto range = [&](size_t b0, size_t e) {
        for (size_t t = b0; t < e; ++t) {
            BBox b = BBox::empty();
            b.extend(P[I[3 * t]]); b.extend(P[I[3 * t + 1]]); b.extend(P[I[3 * t + 2]]);
            boxes[t] = b; centers[t] = b.center();
        }
    };
    // In chunks on all threads from 64k triangles on (7 ms of one thread for 1M); smaller meshes on this
    // one, where waking the others costs more (as the collapse's packing, bvh/collapse.h).
    constexpr size_t kChunk = 8192;
    if (T < 65536) range(0, T);
    else cpu::parallel_for((T + kChunk - 1) / kChunk, [&](uint64_t c) { range(c * kChunk, std::min(T, (size_t)(c + 1) * kChunk)); });
    for (size_t t = 0; t < T; ++t)
        if (!live_mask_material || live_mask_material[t] != 0xffffffffu) ids.push_back((u32)t);
}

// Rotation * uniform scale (+ translation): columns orthogonal, equal length.
bool is_similarity(const float* m) {
    Vec3f c[3] = {{m[0], m[4], m[8]}, {m[1], m[5], m[9]}, {m[2], m[6], m[10]}};
    float s2 = dot(c[0], c[0]);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            if (std::fabs(dot(c[i], c[j]) - (i == j ? s2 : 0.f)) > 1e-5f * s2) return false;
    return true;
}


}  // namespace

nb::dict Renderer::set_scene(nb::dict arrays, const std::string& light_selection, int threads) {
    Fields f(arrays, "set_scene arrays");
    In<float> positions = f.get<In<float>>("positions");
    std::optional<In<float>> normals = f.maybe<In<float>>("normals"), uvs = f.maybe<In<float>>("uvs");
    In<uint32_t> indices = f.get<In<uint32_t>>("indices"), tri_material = f.get<In<uint32_t>>("tri_material");
    In<int32_t> tri_light = f.get<In<int32_t>>("tri_light");
    In<uint8_t> materials = f.get<In<uint8_t>>("materials"), components = f.get<In<uint8_t>>("components");
    In<uint8_t> textures = f.get<In<uint8_t>>("textures"), lights = f.get<In<uint8_t>>("lights");
    In<float> texels = f.get<In<float>>("texels");
    In<uint32_t> light_tris = f.get<In<uint32_t>>("light_tris");
    std::optional<In<uint8_t>> shapes_opt = f.maybe<In<uint8_t>>("shapes");
    std::optional<In<float>> shape_data_opt = f.maybe<In<float>>("shape_data");
    std::optional<In<uint8_t>> media_opt = f.maybe<In<uint8_t>>("media");
    std::optional<In<float>> media_data_opt = f.maybe<In<float>>("media_data");
    const i32 camera_medium = f.maybe<i32>("camera_medium").value_or(-1);
    f.done();
    const size_t V = positions.ndim() == 2 ? positions.shape(0) : 0;
    const Vec3f* P = rows_of<Vec3f>(positions, 3, "positions");
    require(indices.ndim() == 2 && indices.shape(1) == 3, "indices: expected an (T, 3) uint32 array");
    const size_t T = indices.shape(0);
    require(rows(tri_material) == T && rows(tri_light) == T, "tri_material and tri_light need one entry per triangle");
    require(materials.size() % sizeof(MaterialRecord) == 0, "materials: byte size is not a multiple of MaterialRecord");
    require(lights.size() % sizeof(LightRecord) == 0, "lights: byte size is not a multiple of LightRecord");
    const size_t M = materials.size() / sizeof(MaterialRecord), L = lights.size() / sizeof(LightRecord);
    const u32* I = indices.data();
    const u32* TM = tri_material.data();
    const i32* TL = tri_light.data();
    const auto* mats = reinterpret_cast<const MaterialRecord*>(materials.data());
    require(components.size() % sizeof(ComponentRecord) == 0, "components: byte size is not a multiple of ComponentRecord");
    const size_t C = components.size() / sizeof(ComponentRecord);
    const auto* comps = reinterpret_cast<const ComponentRecord*>(components.data());
    require(textures.size() % sizeof(TextureRecord) == 0, "textures: byte size is not a multiple of TextureRecord");
    const size_t X = textures.size() / sizeof(TextureRecord);
    const auto* texs = reinterpret_cast<const TextureRecord*>(textures.data());
    for (size_t k = 0; k < X; ++k)
        require(texs[k].width >= 1 && texs[k].height >= 1 && texs[k].filter <= kFilterBilinear && texs[k].wrap <= kWrapClamp &&
                    texs[k].offset + 4ull * texs[k].width * texs[k].height <= texels.size(),
                "texture " + std::to_string(k) + ": bad size, mode or texel range");
    for (size_t c = 0; c < C; ++c) {
        require(comps[c].type < kComponentTypeCount, "component " + std::to_string(c) + ": unknown type");
        require(comps[c].weight_texture >= -1 && comps[c].weight_texture < (i32)X, "component " + std::to_string(c) + ": texture index out of range");
        require(!(comps[c].flags & kComponentResolved),  // (side_data would read a pointer past the record)
                "component " + std::to_string(c) + ": flag kComponentResolved is for material_at's copies only");
        require(comps[c].type != kRoughPlastic || (comps[c].flags & kComponentSideData) ||
                    (comps[c].data >= 1 && c + comps[c].data + kRoughPlasticDataRecords <= C),
                "component " + std::to_string(c) + ": rough_plastic side data out of range");
        if ((comps[c].flags & (kComponentTexturedParams | kComponentWeightFactor)) && !(comps[c].flags & kComponentSideData)) {
            const u32 off = binding_offset(comps[c]), n = binding_count(comps[c]);
            const size_t recs = (n + kBindingsPerRecord - 1) / kBindingsPerRecord;
            require(n >= 1 && n <= 8 && off >= 1 && c + off + recs <= C,
                    "component " + std::to_string(c) + ": textured-parameter records out of range");
            for (u32 j = 0; j < n; ++j) {
                const float* e = comps[c + off + j / kBindingsPerRecord].p + 4 * (j % kBindingsPerRecord);
                // a weight binding (bit 128) writes no slot: its slot bits are 0
                require(e[0] >= 0.f && e[0] < 256.f && e[0] == (float)(u32)e[0] && ((u32)e[0] >> 3 & 7u) <= kBindingChannelLuminance &&
                            (!((u32)e[0] & kBindingWeight) || ((u32)e[0] & 7u) == 0) &&
                            e[1] >= 0.f && e[1] < (float)X && e[1] == (float)(u32)e[1],
                        "component " + std::to_string(c) + ": textured parameter " + std::to_string(j) +
                            ": bad slot, channel or texture index");
            }
        }
    }
    // Media (docs/media.md): every record's type, phase and grid ranges, and every index into them.
    const size_t media_bytes = media_opt ? media_opt->size() : 0, media_floats = media_data_opt ? media_data_opt->size() : 0;
    require(media_bytes % sizeof(MediumRecord) == 0, "media: byte size is not a multiple of MediumRecord");
    const size_t NM = media_bytes / sizeof(MediumRecord);
    const auto* med = NM ? reinterpret_cast<const MediumRecord*>(media_opt->data()) : nullptr;
    for (size_t k = 0; k < NM; ++k)
        if (const char* why = check_media_record(med[k], media_floats)) require(false, "medium " + std::to_string(k) + ": " + why);
    require(camera_medium >= -1 && camera_medium < (long long)NM, "camera_medium: medium index out of range");
    bool any_alpha = false, any_null = false;
    for (size_t m = 0; m < M; ++m) {
        any_null |= (mats[m].flags & kMaterialNull) != 0;
        if (mats[m].flags & kMaterialMediumInterface)
            for (i32 k : {mats[m].medium_interior, mats[m].medium_exterior})
                require(k >= -1 && k < (long long)NM, "material " + std::to_string(m) + ": medium index out of range");
        require(mats[m].num_components >= 1 && mats[m].num_components <= kMaxComponents &&
                    (size_t)mats[m].first_component + mats[m].num_components <= C,
                "material " + std::to_string(m) + ": component range out of bounds");
        for (i32 t : {mats[m].normal_map, mats[m].bump_map, mats[m].alpha_map})
            require(t >= -1 && t < (i32)X, "material " + std::to_string(m) + ": texture index out of range");
        any_alpha |= mats[m].alpha_map >= 0;
    }
    for (size_t t = 0; t < T; ++t) {
        if (TM[t] == 0xffffffffu) continue;  // freed storage slot
        require(I[3 * t] < V && I[3 * t + 1] < V && I[3 * t + 2] < V, "triangle " + std::to_string(t) + ": vertex index out of range");
        require(TM[t] < M, "triangle " + std::to_string(t) + ": material index out of range");
        require(TL[t] >= -1 && TL[t] < (i32)L, "triangle " + std::to_string(t) + ": light index out of range");
    }
    const Vec3f* N = nullptr; const Vec2f* UV = nullptr;
    if (normals) { N = rows_of<Vec3f>(*normals, 3, "normals"); require(normals->shape(0) == V, "normals: one per vertex"); }
    if (uvs) { UV = rows_of<Vec2f>(*uvs, 2, "uvs"); require(uvs->shape(0) == V, "uvs: one per vertex"); }

    // Shapes: copy records, mark similarity transforms, list their BVH primitives.
    static const float no_data[1] = {0.f};
    const size_t shape_bytes = shapes_opt ? shapes_opt->size() : 0;
    const size_t shape_floats = shape_data_opt ? shape_data_opt->size() : 0;
    require(shape_bytes % sizeof(ShapeRecord) == 0, "shapes: byte size is not a multiple of ShapeRecord");
    const size_t S = shape_bytes / sizeof(ShapeRecord);
    const auto* srec = S ? reinterpret_cast<const ShapeRecord*>(shapes_opt->data()) : nullptr;
    shapes_.assign(srec, srec + S);
    shape_prims_.clear();
    const float* SD = shape_floats ? shape_data_opt->data() : no_data;
    for (size_t k = 0; k < S; ++k) {
        ShapeRecord& r = shapes_[k];
        const std::string what = "shape " + std::to_string(k);
        if (r.material == 0xffffffffu) { r.prim_offset = (u32)shape_prims_.size(); r.prim_count = 0; continue; }  // freed slot
        require(shape_type_valid(r.type), what + ": unknown type (not a shape kind of this build)");
        require(r.material < M, what + ": material index out of range");
        require(r.light >= -1 && r.light < (i32)L, what + ": light index out of range");
        require((size_t)r.data_offset + r.data_count <= shape_floats, what + ": data range out of bounds");
        bool finite = true;
        for (float v : r.to_world) finite &= std::isfinite(v);
        for (float v : r.to_object) finite &= std::isfinite(v);
        require(finite && std::fabs(det3(r.to_world)) > 0.f, what + ": transform is singular or not finite");
        r.flags = (r.flags & ~(u32)kShapeSimilarity) | (is_similarity(r.to_world) ? (u32)kShapeSimilarity : 0u);
        const float* data = SD + r.data_offset;
        u32 n = shape_num_prims(r, data);
        // (A kind may legitimately have no primitives: an isosurface whose iso is out of range.)
        r.prim_offset = (u32)shape_prims_.size();
        r.prim_count = n;
        for (u32 i = 0; i < n; ++i) shape_prims_.push_back(ShapePrim{(u32)k, i});
    }
    require(T + shape_prims_.size() < kShapePrimBit, "too many primitives");
    // Memory: the scene's arrays (NumPy's, counted towards the limit) and the BVH build, before it allocates.
    {
        const u64 scene_bytes = positions.nbytes() + (normals ? normals->nbytes() : 0) + (uvs ? uvs->nbytes() : 0) +
                                indices.nbytes() + tri_material.nbytes() + tri_light.nbytes() + materials.nbytes() +
                                components.nbytes() + textures.nbytes() + lights.nbytes() + texels.nbytes() +
                                light_tris.nbytes() + shape_bytes + shape_floats * sizeof(float) + media_bytes +
                                media_floats * sizeof(float);
        const u64 prims = T + shape_prims_.size();
        reserve_memory(false, "a scene of " + std::to_string(prims) + " primitives",
                       {{kSceneArraysPart, scene_bytes}, {"BVH", bvh_bytes_estimate(prims)}});
    }
    std::vector<BBox> boxes; std::vector<Vec3f> centers; std::vector<u32> ids;
    triangle_boxes(P, I, TM, T, boxes, centers, ids);
    BBox scene_box = BBox::empty();
    for (u32 id : ids) scene_box.extend(boxes[id]);
    for (size_t i = 0; i < shape_prims_.size(); ++i) {
        const ShapeRecord& r = shapes_[shape_prims_[i].shape];
        BBox b = shape_bounds(r, SD + r.data_offset, shape_prims_[i].sub);
        require(!b.is_empty() && is_finite(b.lo) && is_finite(b.hi), "shape " + std::to_string(shape_prims_[i].shape) + ": empty or infinite bounds");
        boxes.push_back(b); centers.push_back(b.center()); ids.push_back((u32)(T + i));
        scene_box.extend(b);
    }
    // Radius of the scene's bounding sphere (half the box diagonal, triangles and
    // shapes): infinite and directional lights' power is the power they send into it.
    const float scene_r = scene_box.is_empty() ? 1.f : 0.5f * length(scene_box.hi - scene_box.lo);

    // Lights: copy records, fill their core fields, CDFs and powers (light_setup.cpp).
    const auto* lrec = reinterpret_cast<const LightRecord*>(lights.data());
    lights_.assign(lrec, lrec + L);
    const u32* LT = light_tris.data();
    const size_t NLT = light_tris.size();
    LightSetup ls;
    setup_lights(lights_, LightSetupInputs{P, I, TM, T, LT, NLT, shapes_.data(), S, SD, TextureView{texs, texels.data(), (u32)X},
                                           scene_r},
                 &ls);
    light_cdf_ = std::move(ls.cdf);
    sel_cdf_ = light_selection_cdf(ls, light_selection);
    const std::vector<double>& power = ls.power;
    const i32 env_light = ls.env_light;

    for (size_t k = 0; k < S; ++k)
        require(shapes_[k].light < 0 || (lights_[shapes_[k].light].type == kLightShape &&
                                         ShapeAreaLight::shape_of(lights_[shapes_[k].light]) == k),
                "shape " + std::to_string(k) + ": its light is not a shape light of this shape");
    // The same link for triangles: a hit triangle's emission is read through its light's area payload, so its
    // tri_light must be an area light that lists it (found by fuzzing, issue #20: a box triangle pointing at a
    // point light read that record as an area light's: a segfault). setup_lights checked the lists' ranges.
    {
        std::vector<i32> owner(T, -1);
        for (size_t k = 0; k < L; ++k)
            if (lights_[k].type == kLightArea) {
                const AreaPayload q = light_payload<AreaPayload>(lights_[k]);
                for (u32 j = 0; j < q.tri_count; ++j) owner[LT[q.tri_offset + j]] = (i32)k;
            }
        for (size_t t = 0; t < T; ++t)
            require(TL[t] < 0 || TM[t] == 0xffffffffu || owner[t] == TL[t],
                    "triangle " + std::to_string(t) + ": its light is not an area light listing this triangle");
    }

    view_ = SceneView{};
    view_.positions = P; view_.normals = N; view_.uvs = UV; view_.indices = I;
    view_.tri_material = TM; view_.tri_light = TL; view_.num_tris = (u32)T;
    view_.materials = mats; view_.num_materials = (u32)M;
    view_.components = comps; view_.num_components = (u32)C;
    view_.textures = TextureView{texs, texels.data(), (u32)X};
    view_.any_alpha = any_alpha ? 1u : 0u;
    view_.any_null = any_null ? 1u : 0u;
    view_.env_light = env_light;
    view_.lights = lights_.data(); view_.num_lights = (u32)L;
    view_.light_tris = LT; view_.light_tri_cdf = light_cdf_.data();
    view_.light_select = DiscreteView{sel_cdf_.data(), (u32)std::max<size_t>(L, 1)};
    // bounding sphere of the geometry (triangles and shapes): where light paths of infinite lights start
    view_.scene_center = scene_box.is_empty() ? vec3(0.f) : (scene_box.lo + scene_box.hi) * 0.5f;
    view_.scene_radius = scene_box.is_empty() ? 1.f : std::max(scene_r, 1e-4f) * 1.01f;
    view_.bvh = BvhView{nullptr, nullptr, 0, shapes_.data(), shape_prims_.data(), SD};
    static const float no_media_data[1] = {0.f};
    view_.media = MediaView{med, (u32)NM, media_floats ? media_data_opt->data() : no_media_data};
    view_.camera_medium = camera_medium;
    sizes_ = SceneSizes{V, T, M, C, X, texels.size(), L, NLT, light_cdf_.size(), 0, 0,
                        S, shape_prims_.size(), shape_floats, NM, media_floats, N != nullptr, UV != nullptr};
    cuda_dirty_ = true;
    note_scene_arrays();  // before the BVH: a GPU build uploads the geometry it reads first

    // One BVH over the live triangles and the shape primitives: built, or refit when only vertices moved.
    cpu::set_num_threads(threads);
    BvhUpdate bu;
    {
        nb::gil_scoped_release nogil;
        bu = update_bvh(boxes, centers, std::move(ids), P, I, TM, T, V, S);
    }
    if (!bu.error.empty()) throw std::runtime_error(bu.error);
    sizes_.bvh_nodes = bvh_wide_count_;
    sizes_.bvh_blocks = bvh_block_count_;
    host_bytes_[kArrBvhNodes] = bvh_wide_count_ * sizeof(BvhWideNode);
    host_bytes_[kArrBvhBlocks] = bvh_block_count_ * sizeof(TriBlock);
    if (!device_bvh()) view_.bvh = BvhView{bvh_wide_.nodes.data(), bvh_wide_.blocks.data(), (u32)bvh_wide_.nodes.size(),
                                           shapes_.data(), shape_prims_.data(), SD};
    attach_traversal();  // after the BVH: the compressed tree is converted from the wide one
    if (!cw_note_.empty()) bu.note = bu.note.empty() ? cw_note_ : bu.note + "; " + cw_note_;
    keep_ = nb::make_tuple(positions, normals ? nb::cast(*normals) : nb::none(), uvs ? nb::cast(*uvs) : nb::none(), indices,
                           tri_material, tri_light, materials, components, textures, texels, lights, light_tris,
                           shapes_opt ? nb::cast(*shapes_opt) : nb::none(), shape_data_opt ? nb::cast(*shape_data_opt) : nb::none(),
                           media_opt ? nb::cast(*media_opt) : nb::none(), media_data_opt ? nb::cast(*media_data_opt) : nb::none());
    nb::dict st;
    st["primitives"] = (u64)bvh_prim_count_;
    st["bvh_references"] = (u64)bvh_ref_count_;  // leaf entries: more than primitives where sbvh split some
    st["bvh_nodes"] = (u64)bvh_node_count_;
    st["bvh_wide_nodes"] = (u64)bvh_wide_count_;
    st["bvh_ploc_ms"] = bu.ploc_ms;
    st["bvh_collapse_ms"] = bu.collapse_ms;
    st["bvh_build_ms"] = bu.ms;
    st["bvh_device_ms"] = bu.device_ms;
    st["bvh_total_ms"] = build_ms_total_;
    st["sah_cost"] = bu.sah;
    st["bvh_depth"] = bu.depth;
    st["bvh_builder"] = bu.builder;
    st["bvh_update"] = bu.kind;
    st["bvh_note"] = bu.note;
    st["bvh_iterations"] = bu.iterations;
    st["bvh_traversal"] = view_.bvh.cw_nodes ? "cwbvh" : "wide";  // on the CPU (the GPU's: render_pass stats)
    st["light_power"] = power;  // what power-proportional selection uses (W, R + G + B)
    return st;
}

}  // namespace hg::bind
