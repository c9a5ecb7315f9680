// nanobind module hybridgi._core: the boundary between the Python host side
// (scene graph, storages) and the C++ core (device data, BVH, kernels).
// Arrays arrive as NumPy views and are used without copying on the CPU.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/optional.h>
#include <cmath>
#include <cstring>
#include <omp.h>
#include <chrono>
#include <cstddef>
#include <stdexcept>
#include <vector>

#include "hybridgi/bvh/binned_sah_builder.h"
#include "hybridgi/bvh/traverse.h"
#include "hybridgi/bvh/collapse.h"
#include "hybridgi/bsdfs/components.h"
#include "hybridgi/core/sampling.h"
#include "hybridgi/integrators/bdpt.h"
#include "hybridgi/integrators/path.h"
#include "hybridgi/lights/light.h"
#include "hybridgi/shapes/mesh.h"
#include "render_api.h"

namespace nb = nanobind;
using namespace nb::literals;
using namespace hg;

template <class T> using In = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
template <class T> using Out = nb::ndarray<nb::numpy, T>;

namespace {

template <class T>
Out<T> make_array(std::vector<T>&& v, std::initializer_list<size_t> shape) {
    auto* heap = new std::vector<T>(std::move(v));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    return Out<T>(heap->data(), shape, owner);
}

void require(bool ok, const std::string& msg) { if (!ok) throw std::invalid_argument(msg); }

template <class A> size_t rows(const A& a) { return a.ndim() ? a.shape(0) : 0; }

template <class T>
const T* rows_of(const In<float>& a, size_t cols, const char* what) {
    require(a.ndim() == 2 && a.shape(1) == cols, std::string(what) + ": expected an (N, " + std::to_string(cols) + ") float32 array");
    return reinterpret_cast<const T*>(a.data());
}

// Triangle bounds and centroids for the builder, skipping freed slots.
void triangle_boxes(const Vec3f* P, const u32* I, const u32* live_mask_material, size_t T, std::vector<BBox>& boxes,
                    std::vector<Vec3f>& centers, std::vector<u32>& ids) {
    boxes.resize(T); centers.resize(T); ids.clear(); ids.reserve(T);
    for (size_t t = 0; t < T; ++t) {
        BBox b = BBox::empty();
        b.extend(P[I[3 * t]]); b.extend(P[I[3 * t + 1]]); b.extend(P[I[3 * t + 2]]);
        boxes[t] = b; centers[t] = b.center();
        if (!live_mask_material || live_mask_material[t] != 0xffffffffu) ids.push_back((u32)t);
    }
}

std::vector<float> normalized_cdf(const std::vector<double>& w) {
    std::vector<float> cdf(w.size() + 1, 0.f);
    double total = 0; for (double x : w) total += x;
    double acc = 0;
    for (size_t i = 0; i < w.size(); ++i) { acc += w[i]; cdf[i + 1] = total > 0 ? (float)(acc / total) : (float)(i + 1) / w.size(); }
    if (!w.empty()) cdf.back() = 1.f;
    return cdf;
}

nb::dict record_layouts() {
    nb::dict d;
    auto field = [](const char* name, size_t off, const char* fmt, size_t count) { return nb::make_tuple(name, off, fmt, count); };
    nb::list m;
    m.append(field("first_component", offsetof(MaterialRecord, first_component), "u4", 1));
    m.append(field("num_components", offsetof(MaterialRecord, num_components), "u4", 1));
    m.append(field("flags", offsetof(MaterialRecord, flags), "u4", 1));
    m.append(field("normal_map", offsetof(MaterialRecord, normal_map), "i4", 1));
    m.append(field("bump_map", offsetof(MaterialRecord, bump_map), "i4", 1));
    m.append(field("alpha_map", offsetof(MaterialRecord, alpha_map), "i4", 1));
    m.append(field("bump_scale", offsetof(MaterialRecord, bump_scale), "f4", 1));
    d["MaterialRecord"] = nb::make_tuple(sizeof(MaterialRecord), m);
    nb::list l;
    l.append(field("type", offsetof(LightRecord, type), "u4", 1));
    l.append(field("flags", offsetof(LightRecord, flags), "u4", 1));
    l.append(field("tri_offset", offsetof(LightRecord, tri_offset), "u4", 1));
    l.append(field("tri_count", offsetof(LightRecord, tri_count), "u4", 1));
    l.append(field("value", offsetof(LightRecord, value), "f4", 3));
    l.append(field("position", offsetof(LightRecord, position), "f4", 3));
    l.append(field("area", offsetof(LightRecord, area), "f4", 1));
    l.append(field("cdf_offset", offsetof(LightRecord, cdf_offset), "u4", 1));
    l.append(field("direction", offsetof(LightRecord, direction), "f4", 3));
    l.append(field("cos_cutoff", offsetof(LightRecord, cos_cutoff), "f4", 1));
    l.append(field("cutoff", offsetof(LightRecord, cutoff), "f4", 1));
    l.append(field("beam", offsetof(LightRecord, beam), "f4", 1));
    l.append(field("shape", offsetof(LightRecord, shape), "u4", 1));
    l.append(field("frame", offsetof(LightRecord, frame), "f4", 9));
    l.append(field("texture", offsetof(LightRecord, texture), "u4", 1));
    d["LightRecord"] = nb::make_tuple(sizeof(LightRecord), l);
    nb::list c;
    c.append(field("type", offsetof(ComponentRecord, type), "u4", 1));
    c.append(field("flags", offsetof(ComponentRecord, flags), "u4", 1));
    c.append(field("weight", offsetof(ComponentRecord, weight), "f4", 3));
    c.append(field("p", offsetof(ComponentRecord, p), "f4", 8));
    c.append(field("weight_texture", offsetof(ComponentRecord, weight_texture), "i4", 1));
    d["ComponentRecord"] = nb::make_tuple(sizeof(ComponentRecord), c);
    nb::list t;
    t.append(field("offset", offsetof(TextureRecord, offset), "u8", 1));
    t.append(field("width", offsetof(TextureRecord, width), "u4", 1));
    t.append(field("height", offsetof(TextureRecord, height), "u4", 1));
    t.append(field("filter", offsetof(TextureRecord, filter), "u4", 1));
    t.append(field("wrap", offsetof(TextureRecord, wrap), "u4", 1));
    t.append(field("scale", offsetof(TextureRecord, scale), "f4", 4));
    d["TextureRecord"] = nb::make_tuple(sizeof(TextureRecord), t);
    nb::dict comp;
    comp["lambert"] = (u32)kLambert;
    comp["oren_nayar"] = (u32)kOrenNayar;
    comp["ward"] = (u32)kWard;
    comp["blinn"] = (u32)kBlinn;
    comp["rough_conductor"] = (u32)kRoughConductor;
    comp["rough_dielectric"] = (u32)kRoughDielectric;
    comp["mirror"] = (u32)kMirror;
    comp["dielectric"] = (u32)kDielectric;
    comp["conductor"] = (u32)kConductor;
    d["components"] = comp;
    nb::dict consts;
    consts["MAX_COMPONENTS"] = kMaxComponents;
    consts["PATH_NO_ABSORPTION"] = (u32)kPathNoAbsorption;
    consts["PATH_ALL_LIGHTS"] = (u32)kPathAllLights;
    consts["FILTER_NEAREST"] = (u32)kFilterNearest;
    consts["FILTER_BILINEAR"] = (u32)kFilterBilinear;
    consts["WRAP_REPEAT"] = (u32)kWrapRepeat;
    consts["WRAP_CLAMP"] = (u32)kWrapClamp;
    consts["MATERIAL_SELECT_BY_WEIGHT"] = (u32)kMaterialSelectByWeight;
    consts["MATERIAL_ANISOTROPIC"] = (u32)kMaterialAnisotropic;
    consts["LIGHT_AREA"] = (u32)kLightArea;
    consts["LIGHT_POINT"] = (u32)kLightPoint;
    consts["LIGHT_SPOT"] = (u32)kLightSpot;
    consts["LIGHT_DIRECTIONAL"] = (u32)kLightDirectional;
    consts["LIGHT_CONSTANT"] = (u32)kLightConstant;
    consts["LIGHT_ENVMAP"] = (u32)kLightEnvmap;
    consts["MATERIAL_TWO_SIDED"] = (u32)kMaterialTwoSided;
    consts["LIGHT_TWO_SIDED"] = (u32)kLightTwoSided;
    consts["FREED_TRIANGLE"] = 0xffffffffu;
    d["constants"] = consts;
    return d;
}

// ------------------------------------------------------------------ renderer
class Renderer {
public:
    ~Renderer() { cuda_destroy(cuda_); }

    nb::dict set_scene(In<float> positions, std::optional<In<float>> normals, std::optional<In<float>> uvs,
                       In<uint32_t> indices, In<uint32_t> tri_material, In<int32_t> tri_light,
                       In<uint8_t> materials, In<uint8_t> components, In<uint8_t> textures, In<float> texels,
                       In<uint8_t> lights, In<uint32_t> light_tris,
                       const std::string& light_selection, int threads) {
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
        }
        bool any_alpha = false;
        for (size_t m = 0; m < M; ++m) {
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

        // Lights: copy records, fill areas and per-light triangle CDFs (p(y|k)).
        const auto* lrec = reinterpret_cast<const LightRecord*>(lights.data());
        lights_.assign(lrec, lrec + L);
        const u32* LT = light_tris.data();
        const size_t NLT = light_tris.size();
        light_cdf_.clear();
        std::vector<double> power(L, 0.0);
        i32 env_light = -1;
        for (size_t k = 0; k < L; ++k) {
            LightRecord& l = lights_[k];
            require(l.type < kLightTypeCount, "light " + std::to_string(k) + ": unknown type");
            if (l.type == kLightArea) {
                require((size_t)l.tri_offset + l.tri_count <= NLT && l.tri_count > 0, "light " + std::to_string(k) + ": triangle range out of bounds");
                std::vector<double> areas(l.tri_count);
                double total = 0;
                for (u32 i = 0; i < l.tri_count; ++i) {
                    u32 t = LT[l.tri_offset + i];
                    require(t < T && TM[t] != 0xffffffffu, "light " + std::to_string(k) + ": bad triangle index");
                    areas[i] = triangle_area(P[I[3 * t]], P[I[3 * t + 1]], P[I[3 * t + 2]]);
                    total += areas[i];
                }
                require(total > 0, "light " + std::to_string(k) + ": emitting mesh has zero area");
                l.area = (float)total;
                l.cdf_offset = (u32)light_cdf_.size();
                auto c = normalized_cdf(areas);
                light_cdf_.insert(light_cdf_.end(), c.begin(), c.end());
                power[k] = total * (l.value[0] + l.value[1] + l.value[2]) * kPi;
            } else if (l.type == kLightPoint) {
                power[k] = 4 * kPi * (l.value[0] + l.value[1] + l.value[2]);
            } else if (l.type == kLightSpot) {
                require(l.cutoff > 0.f && l.beam >= 0.f && l.beam <= l.cutoff, "light " + std::to_string(k) + ": spot angles out of range");
                power[k] = 2 * kPi * (1 - std::cos(0.5 * (l.cutoff + l.beam))) * (l.value[0] + l.value[1] + l.value[2]);
            } else if (l.type == kLightEnvmap) {
                require(env_light < 0, "only one environment light (constant or envmap) is supported");
                require(l.texture < X, "light " + std::to_string(k) + ": envmap texture index out of range");
                env_light = (i32)k;
                const TextureRecord& tr = texs[l.texture];
                l.width = tr.width; l.height = tr.height;
                // Marginal over rows, then one conditional CDF per row, weights = luminance * sin(theta).
                std::vector<double> rows(tr.height), cond(tr.width);
                std::vector<float> all;
                all.reserve((tr.height + 1) + (size_t)tr.height * (tr.width + 1));
                std::vector<std::vector<float>> conds(tr.height);
                double total = 0;
                for (u32 y = 0; y < tr.height; ++y) {
                    double st = std::sin(kPi * (y + 0.5) / tr.height);
                    double rs = 0;
                    for (u32 x = 0; x < tr.width; ++x) {
                        const float* px = texels.data() + tr.offset + 4 * ((u64)y * tr.width + x);
                        cond[x] = (0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2]) * st + 1e-12;
                        rs += cond[x];
                    }
                    conds[y] = normalized_cdf(cond);
                    rows[y] = rs;
                    total += rs;
                }
                auto marg = normalized_cdf(rows);
                l.cdf_offset = (u32)light_cdf_.size();
                light_cdf_.insert(light_cdf_.end(), marg.begin(), marg.end());
                for (auto& c : conds) light_cdf_.insert(light_cdf_.end(), c.begin(), c.end());
                BBox b = BBox::empty();
                for (size_t v = 0; v < V; ++v) b.extend(P[v]);
                float r = b.is_empty() ? 1.f : 0.5f * length(b.hi - b.lo);
                power[k] = 4 * kPi * kPi * r * r * (total / ((double)tr.width * tr.height)) * (l.value[0] + l.value[1] + l.value[2]);
            } else if (l.type == kLightConstant) {
                require(env_light < 0, "only one environment light (constant or envmap) is supported");
                env_light = (i32)k;
                BBox b = BBox::empty();
                for (size_t v = 0; v < V; ++v) b.extend(P[v]);
                float r = b.is_empty() ? 1.f : 0.5f * length(b.hi - b.lo);
                power[k] = 4 * kPi * kPi * r * r * (l.value[0] + l.value[1] + l.value[2]);
            } else {  // directional: the power crossing the scene's bounding disk
                BBox b = BBox::empty();
                for (size_t v = 0; v < V; ++v) b.extend(P[v]);
                float r = b.is_empty() ? 1.f : 0.5f * length(b.hi - b.lo);
                power[k] = kPi * r * r * (l.value[0] + l.value[1] + l.value[2]);
            }
        }
        require(light_selection == "uniform" || light_selection == "power", "light_selection must be 'uniform' or 'power'");
        std::vector<double> sel(L, 1.0);
        if (light_selection == "power") sel = power;
        sel_cdf_ = normalized_cdf(sel);
        if (sel_cdf_.size() < 2) sel_cdf_ = {0.f, 1.f};

        // BVH over the live triangles.
        cpu::set_num_threads(threads);
        std::vector<BBox> boxes; std::vector<Vec3f> centers; std::vector<u32> ids;
        BuildResult br;
        {
            nb::gil_scoped_release nogil;
            auto t0 = std::chrono::steady_clock::now();
            triangle_boxes(P, I, TM, T, boxes, centers, ids);
            br = build_binned_sah(boxes.data(), centers.data(), std::move(ids));
            nodes_ = std::move(br.nodes);
            bvh_wide_ = collapse_to_wide(nodes_, br.prim_index, P, I);
            build_ms_total_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        }
        prim_index_ = std::move(br.prim_index);

        view_ = SceneView{};
        view_.positions = P; view_.normals = N; view_.uvs = UV; view_.indices = I;
        view_.tri_material = TM; view_.tri_light = TL; view_.num_tris = (u32)T;
        view_.materials = mats; view_.num_materials = (u32)M;
        view_.components = comps; view_.num_components = (u32)C;
        view_.textures = TextureView{texs, texels.data(), (u32)X};
        view_.any_alpha = any_alpha ? 1u : 0u;
        view_.env_light = env_light;
        view_.lights = lights_.data(); view_.num_lights = (u32)L;
        view_.light_tris = LT; view_.light_tri_cdf = light_cdf_.data();
        view_.light_select = DiscreteView{sel_cdf_.data(), (u32)std::max<size_t>(L, 1)};
        {   // bounding sphere of the geometry: where light paths of infinite lights start
            BBox sb = BBox::empty();
            for (size_t v = 0; v < V; ++v) sb.extend(P[v]);
            view_.scene_center = sb.is_empty() ? vec3(0.f) : (sb.lo + sb.hi) * 0.5f;
            view_.scene_radius = sb.is_empty() ? 1.f : std::max(0.5f * length(sb.hi - sb.lo), 1e-4f) * 1.01f;
        }
        view_.bvh = BvhView{bvh_wide_.nodes.data(), bvh_wide_.blocks.data(), (u32)bvh_wide_.nodes.size()};
        sizes_ = SceneSizes{V, T, M, C, X, texels.size(), L, NLT, light_cdf_.size(), bvh_wide_.nodes.size(), bvh_wide_.blocks.size(), N != nullptr, UV != nullptr};
        cuda_dirty_ = true;
        keep_ = nb::make_tuple(positions, normals ? nb::cast(*normals) : nb::none(), uvs ? nb::cast(*uvs) : nb::none(), indices,
                               tri_material, tri_light, materials, components, textures, texels, lights, light_tris);
        nb::dict st;
        st["primitives"] = (u64)prim_index_.size();
        st["bvh_nodes"] = (u64)nodes_.size();
        st["bvh_wide_nodes"] = (u64)bvh_wide_.nodes.size();
        st["bvh_build_ms"] = br.build_ms;
        st["bvh_total_ms"] = build_ms_total_;
        st["sah_cost"] = br.sah_cost;
        st["bvh_depth"] = br.depth;
        return st;
    }

    void set_camera(In<double> to_world, float tan_half_x, float tan_half_y, u32 width, u32 height) {
        require(to_world.ndim() == 2 && to_world.shape(0) == 4 && to_world.shape(1) == 4, "camera to_world: expected 4x4");
        require(width >= 1 && height >= 1 && width <= 16384 && height <= 16384, "camera size out of range");
        for (int i = 0; i < 16; ++i) cam_.to_world[i] = (float)to_world.data()[i];
        cam_.tan_half_x = tan_half_x; cam_.tan_half_y = tan_half_y;
        cam_.width = width; cam_.height = height;
        reset();
    }

    void reset() {
        size_t np = (size_t)cam_.width * cam_.height;
        sum_.assign(3 * np, 0.0); sumsq_.assign(3 * np, 0.0); rays_.assign(np, 0);
        spp_ = 0;
        aov_.clear(); prim_.clear(); aov_spp_ = 0;
    }

    // Mean AOVs of the raycast passes so far: depth (H, W), normal and albedo (H, W, 3), prim_id (H, W).
    nb::dict aovs() const {
        require(aov_spp_ > 0, "no AOVs rendered yet (render a raycast pass with aovs=True)");
        const size_t np = (size_t)cam_.width * cam_.height;
        std::vector<float> depth(np), normal(3 * np), albedo(3 * np);
        for (size_t i = 0; i < np; ++i) {
            depth[i] = (float)(aov_[kAovChannels * i + kAovDepth] / aov_spp_);
            for (int c = 0; c < 3; ++c) {
                normal[3 * i + c] = (float)(aov_[kAovChannels * i + kAovNormal + c] / aov_spp_);
                albedo[3 * i + c] = (float)(aov_[kAovChannels * i + kAovAlbedo + c] / aov_spp_);
            }
        }
        std::vector<int32_t> prim(prim_);
        nb::dict d;
        d["depth"] = make_array(std::move(depth), {cam_.height, cam_.width});
        d["normal"] = make_array(std::move(normal), {cam_.height, cam_.width, 3});
        d["albedo"] = make_array(std::move(albedo), {cam_.height, cam_.width, 3});
        d["prim_id"] = make_array(std::move(prim), {cam_.height, cam_.width});
        return d;
    }

    nb::dict render_pass(u32 spp, u64 seed, i32 max_depth, i32 rr_depth, int threads, const std::string& device,
                         u32 path_flags, const std::string& integrator, i32 light_length, i32 eye_length,
                         const std::string& mis, std::optional<std::pair<i32, i32>> strategy, bool aovs) {
        require(view_.positions != nullptr || view_.num_tris == 0, "no scene set");
        require(cam_.width > 0, "no camera set");
        require(spp >= 1, "spp must be >= 1");
        require(max_depth == -1 || max_depth >= 1, "max_depth must be -1 or >= 1");
        IntegratorParams ip{};
        if (integrator == "raycast") ip.type = kIntegratorRaycast;
        else if (integrator == "whitted") ip.type = kIntegratorWhitted;
        else if (integrator == "path") ip.type = kIntegratorPath;
        else if (integrator == "bdpt") ip.type = kIntegratorBdpt;
        else throw std::invalid_argument("integrator must be 'raycast', 'whitted', 'path' or 'bdpt', got '" + integrator + "'");
        require(mis == "power" || mis == "balance", "mis must be 'power' or 'balance'");
        ip.max_depth = max_depth; ip.rr_depth = rr_depth; ip.light_length = light_length; ip.eye_length = eye_length;
        ip.flags = path_flags | (mis == "balance" ? (u32)kBdptBalance : 0u);
        if (ip.type == kIntegratorBdpt) {
            require(max_depth >= 1 && max_depth <= kBdptMaxDepth,
                    "bdpt needs a finite max_depth in 1.." + std::to_string(kBdptMaxDepth) + " (it stores every path vertex)");
            require(light_length >= -1 && eye_length >= -1 && eye_length != 0, "light_length must be >= -1, eye_length -1 or >= 1");
            // light tracing maps points to pixels through the inverse camera rotation
            const float* m = cam_.to_world;
            float worst = 0.f;
            for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b) {
                    float d = m[a] * m[b] + m[4 + a] * m[4 + b] + m[8 + a] * m[8 + b];
                    worst = std::max(worst, std::fabs(d - (a == b ? 1.f : 0.f)));
                }
            require(worst < 1e-3f, "bdpt needs a camera to_world without scale or shear (a rotation, possibly mirrored)");
        }
        if (strategy) {
            require(ip.type == kIntegratorBdpt && strategy->first >= 0 && strategy->second >= 1,
                    "strategy (s, t) needs the bdpt integrator, s >= 0 and t >= 1");
            ip.flags |= kBdptNoMis;
            ip.strategy_s = strategy->first; ip.strategy_t = strategy->second;
        }
        const size_t np = (size_t)cam_.width * cam_.height;
        if (aovs) {
            require(ip.type == kIntegratorRaycast, "AOVs come from the raycast integrator");
            if (aov_.size() != kAovChannels * np) { aov_.assign(kAovChannels * np, 0.0); prim_.assign(np, -1); }
        }
        FilmView film{sum_.data(), sumsq_.data(), rays_.data(), cam_.width, cam_.height,
                      aovs ? aov_.data() : nullptr, aovs ? prim_.data() : nullptr};
        char err[512] = {0};
        auto t0 = std::chrono::steady_clock::now();
        if (device == "cpu") {
            cpu::set_num_threads(threads);
            nb::gil_scoped_release nogil;
            cpu_render_pass(view_, cam_, film, seed, spp_, spp, ip, arena_);
        } else if (device == "cuda") {
            bool ok;
            {
                nb::gil_scoped_release nogil;
                if (!cuda_) cuda_ = cuda_create();
                ok = cuda_ != nullptr;
                if (!ok) snprintf(err, sizeof err, "hybridgi was built without CUDA");
                if (ok && cuda_dirty_) ok = cuda_upload_scene(cuda_, view_, sizes_, err, sizeof err);
                if (ok) cuda_dirty_ = false;
                if (ok) ok = cuda_render_pass(cuda_, cam_, film, seed, spp_, spp, ip, err, sizeof err);
            }
            if (!ok) throw std::runtime_error(std::string("CUDA: ") + err);
        } else {
            throw std::invalid_argument("device must be 'cpu' or 'cuda'");
        }
        if (aovs) aov_spp_ += spp;
        double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        spp_ += spp;
        u64 rays = 0;
        for (u32 r : rays_) rays += r;
        nb::dict st;
        st["time_s"] = secs;
        st["rays"] = rays;
        st["samples"] = (u64)cam_.width * cam_.height * spp;
        return st;
    }

    Out<float> image() const {
        size_t np = (size_t)cam_.width * cam_.height;
        std::vector<float> img(3 * np, 0.f);
        if (spp_ > 0) for (size_t i = 0; i < 3 * np; ++i) img[i] = (float)(sum_[i] / spp_);
        return make_array(std::move(img), {cam_.height, cam_.width, 3});
    }

    // Per-pixel variance of the mean (sample variance / n).
    Out<float> variance() const {
        size_t np = (size_t)cam_.width * cam_.height;
        std::vector<float> v(3 * np, 0.f);
        if (spp_ > 1)
            for (size_t i = 0; i < 3 * np; ++i) {
                double m = sum_[i] / spp_;
                double var = (sumsq_[i] - spp_ * m * m) / (spp_ - 1.0);
                v[i] = (float)(std::max(var, 0.0) / spp_);
            }
        return make_array(std::move(v), {cam_.height, cam_.width, 3});
    }

    u32 spp() const { return spp_; }

    // Batch ray queries for tests and tools.
    nb::tuple intersect(In<float> o, In<float> d, In<float> tmax) const {
        const Vec3f* O = rows_of<Vec3f>(o, 3, "origins");
        const Vec3f* D = rows_of<Vec3f>(d, 3, "directions");
        size_t n = o.shape(0);
        require(d.shape(0) == n && tmax.size() == n, "origins, directions and tmax must have the same length");
        std::vector<float> t(n), b1(n), b2(n); std::vector<int64_t> prim(n);
        const float* TM = tmax.data();
        {
            nb::gil_scoped_release nogil;
            cpu::parallel_for(n, [&](uint64_t i) {
                Ray r{O[i], D[i], TM[i]};
                Hit h;
                bool ok = intersect_closest(view_.bvh, r, &h, AlphaFilter{&view_, hash_ray(r)});
                t[i] = ok ? h.t : kInf; b1[i] = ok ? h.b1 : 0.f; b2[i] = ok ? h.b2 : 0.f;
                prim[i] = ok ? (int64_t)h.prim : -1;
            }, 256);
        }
        return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}),
                              make_array(std::move(b1), {n}), make_array(std::move(b2), {n}));
    }

    Out<bool> occluded(In<float> o, In<float> d, In<float> tmax) const {
        const Vec3f* O = rows_of<Vec3f>(o, 3, "origins");
        const Vec3f* D = rows_of<Vec3f>(d, 3, "directions");
        size_t n = o.shape(0);
        require(d.shape(0) == n && tmax.size() == n, "origins, directions and tmax must have the same length");
        std::vector<uint8_t> hit(n);
        const float* TM = tmax.data();
        {
            nb::gil_scoped_release nogil;
            cpu::parallel_for(n, [&](uint64_t i) {
                Ray r{O[i], D[i], TM[i]};
                hit[i] = intersect_any(view_.bvh, r, AlphaFilter{&view_, hash_ray(r)}) ? 1 : 0;
            }, 256);
        }
        std::vector<bool> dummy;
        auto* heap = new std::vector<uint8_t>(std::move(hit));
        nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<uint8_t>*>(p); });
        return Out<bool>(reinterpret_cast<bool*>(heap->data()), {n}, owner);
    }

    // BVH as arrays: nodes (N, 8) float32 view of BvhNode, prim_index (P,).
    nb::tuple bvh_arrays() const {
        std::vector<float> raw(nodes_.size() * 8);
        std::memcpy(raw.data(), nodes_.data(), nodes_.size() * sizeof(BvhNode));
        std::vector<u32> pi(prim_index_);
        return nb::make_tuple(make_array(std::move(raw), {nodes_.size(), 8}), make_array(std::move(pi), {prim_index_.size()}));
    }

    // Light sampling from a point, for chi-square tests: returns (wi, pdf, light index).
    nb::tuple sample_lights(In<float> x, In<float> u) const {
        const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
        require(u.ndim() == 2 && u.shape(1) == 3 && u.shape(0) == x.shape(0), "u: expected (N, 3)");
        size_t n = x.shape(0);
        std::vector<float> wi(3 * n), pdf(n), dist(n);
        const float* U = u.data();
        for (size_t i = 0; i < n; ++i) {
            LightSample ls = sample_light(view_, X[i], U[3 * i], {U[3 * i + 1], U[3 * i + 2]});
            wi[3 * i] = ls.wi.x; wi[3 * i + 1] = ls.wi.y; wi[3 * i + 2] = ls.wi.z;
            pdf[i] = ls.pdf; dist[i] = ls.dist;
        }
        return nb::make_tuple(make_array(std::move(wi), {n, 3}), make_array(std::move(pdf), {n}), make_array(std::move(dist), {n}));
    }

    // Emission sampling of light k for chi-square tests: u (N, 4) = (position u, direction u).
    // Returns (p, n, d (N, 3), pdf_pos, pdf_dir (N,), valid (N,)).
    nb::tuple sample_light_emission(u32 k, In<float> u) const {
        require(k < view_.num_lights, "light index out of range");
        require(u.ndim() == 2 && u.shape(1) == 4, "u: expected (N, 4)");
        const size_t n = u.shape(0);
        std::vector<float> P(3 * n), Nn(3 * n), D(3 * n), pp(n), pd(n);
        std::vector<uint8_t> ok(n);
        const float* U = u.data();
        for (size_t i = 0; i < n; ++i) {
            LightEmission e = hg::sample_light_emission(view_, k, {U[4 * i], U[4 * i + 1]}, {U[4 * i + 2], U[4 * i + 3]});
            for (int c = 0; c < 3; ++c) { P[3 * i + c] = e.p[c]; Nn[3 * i + c] = e.n[c]; D[3 * i + c] = e.d[c]; }
            pp[i] = e.pdf_pos; pd[i] = e.pdf_dir; ok[i] = e.valid;
        }
        return nb::make_tuple(make_array(std::move(P), {n, 3}), make_array(std::move(Nn), {n, 3}),
                              make_array(std::move(D), {n, 3}), make_array(std::move(pp), {n}),
                              make_array(std::move(pd), {n}), make_array(std::move(ok), {n}));
    }
    // Solid-angle density of light k emitting along d (N, 3) from points of normal n (N, 3).
    Out<float> light_emission_pdf(u32 k, In<float> n_, In<float> d_) const {
        require(k < view_.num_lights, "light index out of range");
        const Vec3f* Nn = rows_of<Vec3f>(n_, 3, "n");
        const Vec3f* D = rows_of<Vec3f>(d_, 3, "d");
        require(n_.shape(0) == d_.shape(0), "n and d need the same length");
        const size_t n = d_.shape(0);
        std::vector<float> pdf(n);
        for (size_t i = 0; i < n; ++i) pdf[i] = light_emission_pdf_dir(view_, k, Nn[i], D[i]);
        return make_array(std::move(pdf), {n});
    }

    // Test hook (BDPT MIS, Veach 1997 eq. 10.9 needs sum_s w_{s,t} = 1): n random full paths
    // of k edges, camera to light, made by an eye walk and a light sample. For each, every
    // strategy (s, t = k + 1 - s) the renderer would evaluate gets its weight from the
    // renderer's own connection functions, fed with subpaths whose densities are built here
    // from the path's geometry (the connection vertices' reverse densities are left NaN: the
    // connection functions must recompute them). Returns (weights (n, k + 1), NaN where the
    // renderer does not evaluate that strategy; delta (n,): the path has an interior delta vertex).
    nb::tuple bdpt_mis_check(u32 npaths, i32 k, u64 seed, i32 light_length, i32 eye_length, const std::string& mis) {
        require(k >= 1 && k <= 16, "k must be in 1..16");
        require(view_.num_lights > 0 && cam_.width > 0, "bdpt_mis_check needs a scene with lights and a camera");
        require(mis == "power" || mis == "balance", "mis must be 'power' or 'balance'");
        IntegratorParams ip{};
        ip.type = kIntegratorBdpt; ip.max_depth = k; ip.rr_depth = 1 << 20;
        ip.light_length = light_length; ip.eye_length = eye_length;
        ip.flags = mis == "balance" ? (u32)kBdptBalance : 0u;
        const BdptLimits lim = bdpt_limits(ip);
        const SceneView& sv = view_;
        const Vec3f cam_o = camera_origin(cam_);
        const float nan = std::nanf("");
        std::vector<float> W((size_t)npaths * (k + 1), nan);
        std::vector<uint8_t> any_delta(npaths, 0);
        Pcg32 rng = make_sample_rng(seed, 0x6d6973, 0);
        auto unit = [](Vec3f a) { return a / length(a); };
        u64 attempts = 0;
        for (u32 pi = 0; pi < npaths;) {
            require(++attempts < 1000ull * npaths + 100000, "bdpt_mis_check: the scene yields no paths of this length");
            std::vector<BdptVertex> x(k + 1);
            std::vector<uint8_t> dl(k + 1, 0);
            x[k] = camera_vertex(cam_);
            Ray ray = camera_ray(cam_, rng.next_float(), rng.next_float());
            bool ok = true;
            for (i32 i = k - 1; i >= 1; --i) {  // eye walk: x[k-1] .. x[1]
                Hit h{};
                if (!trace_closest(sv, ray, &h)) { ok = false; break; }
                SurfaceHit sh = surface_at(sv, ray, h);
                x[i] = surface_vertex(sh, -ray.d, vec3(1.f));
                if (i == 1) break;
                ShadingPoint sp = shading_point(sv, sh, x[i].wi);
                VertexSample vs = sample_vertex(sh, sp, x[i].wi, false, lim.absorb, rng);
                if (!vs.valid) { ok = false; break; }
                dl[i] = vs.delta ? 1 : 0;
                ray = Ray{offset_origin(sh.p, sh.ng, vs.d), vs.d, kInf};
            }
            if (!ok) continue;
            float p_sel, ur;
            const u32 lk = sv.light_select.sample(rng.next_float(), &p_sel, &ur);
            const u32 kind = light_kind(sv.lights[lk]);
            if (kind & kLightKindInfinite) continue;  // finite lights only
            const bool point = (kind & kLightKindDeltaPosition) != 0;
            if (point && k == 1) continue;  // a point light is never seen directly
            const Vec3f from = k >= 2 ? x[1].p : cam_o;
            LightSample ls = sample_light_k(sv, lk, from, {rng.next_float(), rng.next_float()});
            if (!(ls.pdf > 0.f) || is_black(ls.value) || !(p_sel > 0.f)) continue;
            ls.pdf *= p_sel;
            Ray lr{k >= 2 ? offset_origin(from, x[1].ng, ls.wi) : from, ls.wi, kInf};
            if (point) {
                lr = k >= 2 ? shadow_ray_to(x[1].p, x[1].ng, ls) : lr;
                if (trace_occluded(sv, lr)) continue;
                x[0] = light_vertex(sv, lk, ls.p, vec3(0.f), p_sel * light_emission_pdf_pos(sv, lk));
            } else {
                Hit h{};
                if (!trace_closest(sv, lr, &h)) continue;
                SurfaceHit sh = surface_at(sv, lr, h);
                if (sh.light != (i32)lk || length(sh.p - ls.p) > 1e-3f * (1.f + length(ls.p))) continue;  // occluded
                x[0] = surface_vertex(sh, vec3(0.f), vec3(1.f));
                if (!AreaLight::emits_towards(sv.lights[lk], sh.ng, -ls.wi)) continue;
                if (k == 1 && !camera_look(cam_, sh.p).valid) continue;
            }
            if (k >= 2) {  // the last eye vertex must reflect towards the light
                ShadingPoint sp = shading_point(sv, vertex_surface(x[1]), x[1].wi);
                if (is_black(vertex_f(sp, x[1].wi, ls.wi))) continue;
            }
            // Densities of every vertex from either side, as the two walks would set them.
            std::vector<float> pfL(k + 1, 0.f), pfE(k + 1, 0.f);
            auto sp_at = [&](i32 i, Vec3f towards) { return shading_point(sv, vertex_surface(x[i]), towards); };
            pfL[0] = p_sel * light_emission_pdf_pos(sv, lk);
            BdptVertex y0 = point ? x[0] : light_vertex(sv, lk, x[0].p, x[0].ng, pfL[0]);
            if (k >= 2) pfL[1] = to_area(light_emission_pdf_dir(sv, lk, y0.ng, unit(x[1].p - x[0].p)), x[0].p, x[1]);
            for (i32 i = 2; i <= k - 1; ++i) {
                if (dl[i - 1]) continue;
                Vec3f g = unit(x[i - 2].p - x[i - 1].p), d = unit(x[i].p - x[i - 1].p);
                pfL[i] = to_area(vertex_pdf(sp_at(i - 1, g), g, d, lim.absorb), x[i - 1].p, x[i]);
            }
            pfE[k - 1] = to_area(camera_pdf_dir(cam_, unit(x[k - 1].p - cam_o)), cam_o, x[k - 1]);
            for (i32 i = k - 2; i >= 0; --i) {
                if (dl[i + 1]) continue;
                Vec3f g = unit(x[i + 2].p - x[i + 1].p), d = unit(x[i].p - x[i + 1].p);
                pfE[i] = to_area(vertex_pdf(sp_at(i + 1, g), g, d, lim.absorb), x[i + 1].p, i == 0 ? y0 : x[i]);
            }
            for (i32 i = 1; i < k; ++i) any_delta[pi] |= dl[i];
            for (i32 s = 0; s <= k; ++s) {
                const i32 t = k + 1 - s;
                bool evaluated = t == 1 ? (s >= 1 && s <= lim.smax) : (t <= lim.tmax && (s <= 1 || s <= lim.smax));
                if (s == 0 && point) evaluated = false;
                // A strategy joining the subpaths at a vertex the walk left through a delta lobe
                // measures that vertex's smooth components only: another path (not this one).
                if ((s >= 1 && dl[s - 1]) || (s <= k - 1 && dl[s])) evaluated = false;
                if (!evaluated) continue;
                std::vector<BdptVertex> Y(std::max(s, 1)), Z(t);
                for (i32 i = 0; i < s; ++i) {
                    Y[i] = i == 0 ? y0 : x[i];
                    if (i > 0) Y[i].wi = unit(x[i - 1].p - x[i].p);
                    Y[i].pdf_fwd = pfL[i];
                    Y[i].pdf_rev = i >= s - 2 ? nan : pfE[i];
                    Y[i].info = (Y[i].info & ~(u32)kVertexDelta) | (dl[i] ? (u32)kVertexDelta : 0u);
                }
                for (i32 j = 0; j < t; ++j) {
                    const i32 i = k - j;
                    Z[j] = x[i];
                    if (j > 0) {
                        Z[j].wi = unit(x[i + 1].p - x[i].p);
                        Z[j].pdf_fwd = pfE[i];
                        Z[j].pdf_rev = (j >= t - 2) ? nan : pfL[i];
                        Z[j].info = (Z[j].info & ~(u32)kVertexDelta) | (dl[i] ? (u32)kVertexDelta : 0u);
                    }
                }
                float w = 0.f;
                if (s == 0) {
                    bdpt_connect_s0(sv, Z.data(), t, lim, &w);
                } else if (t == 1) {
                    bdpt_connect_t1(sv, cam_, Y.data(), s, Z.data(), lim, &w);
                } else if (s == 1) {
                    LightSample l1 = ls;  // from x[1], as sampled above, ending exactly at x[0]
                    l1.p = x[0].p;
                    l1.wi = unit(x[0].p - x[1].p);
                    l1.dist = length(x[0].p - x[1].p);
                    bdpt_connect_s1_at(sv, Z.data(), t, lim, lk, p_sel, l1, &w);
                } else {
                    bdpt_connect_st(sv, Y.data(), s, Z.data(), t, lim, &w);
                }
                W[(size_t)pi * (k + 1) + s] = w;
            }
            ++pi;
        }
        return nb::make_tuple(make_array(std::move(W), {(size_t)npaths, (size_t)(k + 1)}),
                              make_array(std::move(any_delta), {(size_t)npaths}));
    }

private:
    SceneView view_{};
    SceneSizes sizes_{};
    CameraRecord cam_{};
    std::vector<BvhNode> nodes_;    // binary SAH tree (builder output; tests check its invariants)
    BvhWide bvh_wide_;              // collapsed tree and leaf blocks used for traversal
    std::vector<u32> prim_index_;
    std::vector<LightRecord> lights_;
    std::vector<float> light_cdf_, sel_cdf_;
    std::vector<double> sum_, sumsq_;
    std::vector<u32> rays_;
    std::vector<double> aov_;  // raycast AOV sums (kAovChannels per pixel)
    std::vector<i32> prim_;
    u32 aov_spp_ = 0;
    u32 spp_ = 0;
    double build_ms_total_ = 0;
    nb::object keep_;  // keeps the NumPy arrays the view points into alive
    CudaContext* cuda_ = nullptr;
    bool cuda_dirty_ = true;
    CpuArena arena_;  // BDPT pipeline buffers on the CPU
};

// ------------------------------------------------------------------ test hooks
nb::tuple brute_force_intersect(In<float> positions, In<uint32_t> indices, In<float> o, In<float> d) {
    const Vec3f* P = rows_of<Vec3f>(positions, 3, "positions");
    const u32* I = indices.data();
    size_t T = indices.size() / 3, n = o.shape(0);
    const Vec3f* O = rows_of<Vec3f>(o, 3, "origins");
    const Vec3f* D = rows_of<Vec3f>(d, 3, "directions");
    std::vector<float> t(n); std::vector<int64_t> prim(n);
    {
        nb::gil_scoped_release nogil;
        cpu::parallel_for(n, [&](uint64_t i) {
            WatertightRay w = WatertightRay::make(O[i], D[i]);
            float best = kInf; int64_t bp = -1;
            for (size_t k = 0; k < T; ++k) {
                float tt, b1, b2;
                if (intersect_triangle(w, P[I[3 * k]], P[I[3 * k + 1]], P[I[3 * k + 2]], best, &tt, &b1, &b2)) { best = tt; bp = (int64_t)k; }
            }
            t[i] = best; prim[i] = bp;
        }, 64);
    }
    return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}));
}

template <class F>
Out<float> map_rows(const In<float>& u, size_t in_cols, size_t out_cols, F&& f) {
    require(u.ndim() == 2 && u.shape(1) == in_cols, "expected an (N, " + std::to_string(in_cols) + ") float32 array");
    size_t n = u.shape(0);
    std::vector<float> out(n * out_cols);
    for (size_t i = 0; i < n; ++i) f(u.data() + i * in_cols, out.data() + i * out_cols);
    if (out_cols == 1) return make_array(std::move(out), {n});
    return make_array(std::move(out), {n, out_cols});
}

}  // namespace

// BxDF component hooks for the chi-square and energy tests: one record, one
// wo, many samples.
const ComponentRecord& component_of(const In<uint8_t>& rec) {
    require(rec.size() == sizeof(ComponentRecord), "component record: expected one ComponentRecord");
    const auto& c = *reinterpret_cast<const ComponentRecord*>(rec.data());
    require(c.type < kComponentTypeCount, "component record: unknown type");
    return c;
}
Vec3f vec_of(const In<float>& v) {
    require(v.size() == 3, "expected a 3-vector");
    return {v.data()[0], v.data()[1], v.data()[2]};
}

nb::tuple component_sample(In<uint8_t> rec, In<float> wo_, In<float> u) {
    const ComponentRecord& c = component_of(rec);
    Vec3f wo = vec_of(wo_);
    require(u.ndim() == 2 && u.shape(1) == 3, "u: expected (N, 3)");
    size_t n = u.shape(0);
    std::vector<float> wi(3 * n), w(3 * n), pdf(n), eta(n);
    std::vector<uint8_t> valid(n), delta(n);
    const float* U = u.data();
    for (size_t i = 0; i < n; ++i) {
        ComponentSample cs = Component::sample(c, wo, {U[3 * i], U[3 * i + 1]}, U[3 * i + 2]);
        wi[3 * i] = cs.wi.x; wi[3 * i + 1] = cs.wi.y; wi[3 * i + 2] = cs.wi.z;
        w[3 * i] = cs.weight.x; w[3 * i + 1] = cs.weight.y; w[3 * i + 2] = cs.weight.z;
        pdf[i] = cs.pdf; eta[i] = cs.eta; valid[i] = cs.valid; delta[i] = cs.delta;
    }
    return nb::make_tuple(make_array(std::move(wi), {n, 3}), make_array(std::move(w), {n, 3}),
                          make_array(std::move(pdf), {n}), make_array(std::move(valid), {n}),
                          make_array(std::move(delta), {n}), make_array(std::move(eta), {n}));
}

nb::tuple component_eval_pdf(In<uint8_t> rec, In<float> wo_, In<float> wi) {
    const ComponentRecord& c = component_of(rec);
    Vec3f wo = vec_of(wo_);
    const Vec3f* W = rows_of<Vec3f>(wi, 3, "wi");
    size_t n = wi.shape(0);
    std::vector<float> f(3 * n), pdf(n);
    for (size_t i = 0; i < n; ++i) {
        Vec3f v = Component::eval(c, wo, W[i]);
        f[3 * i] = v.x; f[3 * i + 1] = v.y; f[3 * i + 2] = v.z;
        pdf[i] = Component::pdf(c, wo, W[i]);
    }
    return nb::make_tuple(make_array(std::move(f), {n, 3}), make_array(std::move(pdf), {n}));
}

// BDPT's vertex sampling (integrators/bdpt.h) for chi-square tests: a material of the given
// component records (untextured), shading frame = geometric frame = the local one (z up).
MaterialView material_of(const In<uint8_t>& recs) {
    require(recs.size() % sizeof(ComponentRecord) == 0 && recs.size() >= sizeof(ComponentRecord) &&
                recs.size() <= kMaxComponents * sizeof(ComponentRecord), "components: expected 1..8 ComponentRecords");
    MaterialView m{};
    m.c = reinterpret_cast<const ComponentRecord*>(recs.data());
    m.n = (u32)(recs.size() / sizeof(ComponentRecord));
    for (u32 i = 0; i < m.n; ++i) {
        require(m.c[i].type < kComponentTypeCount, "component record: unknown type");
        m.alpha[i] = {m.c[i].weight[0], m.c[i].weight[1], m.c[i].weight[2]};
    }
    return m;
}

nb::tuple bdpt_vertex_sample(In<uint8_t> recs, In<float> given_, In<float> u, bool light_mode, bool absorb) {
    ShadingPoint sp;
    sp.m = material_of(recs);
    sp.fr = Frame::from_normal({0.f, 0.f, 1.f});
    sp.fr.s = {1.f, 0.f, 0.f}; sp.fr.t = {0.f, 1.f, 0.f};
    SurfaceHit sh{};
    sh.ng = {0.f, 0.f, 1.f};
    const Vec3f given = vec_of(given_);
    require(u.ndim() == 2 && u.shape(1) == 4, "u: expected (N, 4)");
    const size_t n = u.shape(0);
    std::vector<float> wi(3 * n), w(3 * n), pdf(n), pdf_rev(n);
    std::vector<uint8_t> valid(n), delta(n);
    const float* U = u.data();
    for (size_t i = 0; i < n; ++i) {
        // the four numbers sample_vertex draws: component choice, direction (2), lobe choice
        struct Fixed { const float* v; int k; float next_float() { return v[k++]; } };
        Fixed f{U + 4 * i, 0};
        VertexSample vs = sample_vertex_with(sh, sp, given, light_mode, absorb, f);
        for (int c = 0; c < 3; ++c) { wi[3 * i + c] = vs.d[c]; w[3 * i + c] = vs.weight[c]; }
        pdf[i] = vs.pdf; pdf_rev[i] = vs.pdf_rev; valid[i] = vs.valid; delta[i] = vs.delta;
    }
    return nb::make_tuple(make_array(std::move(wi), {n, 3}), make_array(std::move(w), {n, 3}),
                          make_array(std::move(pdf), {n}), make_array(std::move(pdf_rev), {n}),
                          make_array(std::move(valid), {n}), make_array(std::move(delta), {n}));
}

nb::tuple bdpt_vertex_eval(In<uint8_t> recs, In<float> wo_, In<float> wi_, bool absorb) {
    ShadingPoint sp;
    sp.m = material_of(recs);
    sp.fr.s = {1.f, 0.f, 0.f}; sp.fr.t = {0.f, 1.f, 0.f}; sp.fr.n = {0.f, 0.f, 1.f};
    const Vec3f wo = vec_of(wo_);
    const Vec3f* W = rows_of<Vec3f>(wi_, 3, "wi");
    const size_t n = wi_.shape(0);
    std::vector<float> f(3 * n), pdf(n);
    for (size_t i = 0; i < n; ++i) {
        Vec3f v = vertex_f(sp, wo, W[i]);
        for (int c = 0; c < 3; ++c) f[3 * i + c] = v[c];
        pdf[i] = vertex_pdf(sp, wo, W[i], absorb);
    }
    return nb::make_tuple(make_array(std::move(f), {n, 3}), make_array(std::move(pdf), {n}));
}

NB_MODULE(_core, m) {
    m.doc() = "hybridgi C++ core: BVH, kernels, backends";
    m.def("record_layouts", &record_layouts);
    m.def("cuda_available", &cuda_available, "True if this build contains the CUDA backend");
    m.def("cuda_device_count", []() { char err[256] = {0}; int n = cuda_device_count(err, sizeof err); return nb::make_tuple(n, std::string(err)); });
    m.def("default_threads", []() { return omp_get_max_threads(); });

    nb::class_<Renderer>(m, "Renderer")
        .def(nb::init<>())
        .def("set_scene", &Renderer::set_scene, "positions"_a, "normals"_a.none(), "uvs"_a.none(), "indices"_a,
             "tri_material"_a, "tri_light"_a, "materials"_a, "components"_a, "textures"_a, "texels"_a, "lights"_a, "light_tris"_a, "light_selection"_a = "uniform",
             "threads"_a = 0)
        .def("set_camera", &Renderer::set_camera)
        .def("reset", &Renderer::reset)
        .def("render_pass", &Renderer::render_pass, "spp"_a, "seed"_a, "max_depth"_a, "rr_depth"_a, "threads"_a = 0,
             "device"_a = "cpu", "path_flags"_a = 0u, "integrator"_a = "path", "light_length"_a = -1,
             "eye_length"_a = -1, "mis"_a = "power", "strategy"_a.none() = nb::none(), "aovs"_a = false)
        .def("aovs", &Renderer::aovs)
        .def("sample_light_emission", &Renderer::sample_light_emission)
        .def("light_emission_pdf", &Renderer::light_emission_pdf)
        .def("bdpt_mis_check", &Renderer::bdpt_mis_check, "n"_a, "k"_a, "seed"_a = 0, "light_length"_a = -1,
             "eye_length"_a = -1, "mis"_a = "power")
        .def("image", &Renderer::image)
        .def("variance", &Renderer::variance)
        .def_prop_ro("spp", &Renderer::spp)
        .def("intersect", &Renderer::intersect)
        .def("occluded", &Renderer::occluded)
        .def("bvh_arrays", &Renderer::bvh_arrays)
        .def("sample_lights", &Renderer::sample_lights);

    m.def("brute_force_intersect", &brute_force_intersect);
    m.def("texture_lookup", [](In<uint8_t> rec, In<float> texels, In<float> uv) {
        require(rec.size() == sizeof(TextureRecord), "expected one TextureRecord");
        TextureView tv{reinterpret_cast<const TextureRecord*>(rec.data()), texels.data(), 1};
        require(tv.records->offset + 4ull * tv.records->width * tv.records->height <= texels.size(), "texel range");
        return map_rows(uv, 2, 4, [&](const float* a, float* o) {
            Rgba r = texture_lookup(tv, 0, {a[0], a[1]}); o[0] = r.r; o[1] = r.g; o[2] = r.b; o[3] = r.a;
        });
    }, "RGBA lookups of one texture at uv (N, 2), for tests");
    nb::module_ bx = m.def_submodule("bxdf", "BxDF component hooks for tests: sample, eval, pdf");
    bx.def("sample", &component_sample, "record"_a, "wo"_a, "u"_a,
           "(wi, weight, pdf, valid, delta, eta) for samples u (N, 3) = (u1, u2, u_choice)");
    bx.def("eval_pdf", &component_eval_pdf, "record"_a, "wo"_a, "wi"_a, "(f * |cos theta_i| (N, 3), pdf (N,))");
    bx.def("bdpt_sample", &bdpt_vertex_sample, "components"_a, "given"_a, "u"_a, "light_mode"_a, "absorb"_a,
           "BDPT vertex sampling: (wi, weight, pdf, pdf_rev, valid, delta) for u (N, 4)");
    bx.def("bdpt_eval", &bdpt_vertex_eval, "components"_a, "wo"_a, "wi"_a, "absorb"_a,
           "BDPT vertex BSDF: (f |cos wi| (N, 3), mixture pdf (N,))");

    nb::module_ s = m.def_submodule("sampling", "warping functions, exposed for chi-square tests");
    s.def("square_to_cosine_hemisphere", [](In<float> u) {
        return map_rows(u, 2, 3, [](const float* a, float* o) { Vec3f v = square_to_cosine_hemisphere({a[0], a[1]}); o[0] = v.x; o[1] = v.y; o[2] = v.z; });
    });
    s.def("square_to_cosine_hemisphere_pdf", [](In<float> v) {
        return map_rows(v, 3, 1, [](const float* a, float* o) { o[0] = square_to_cosine_hemisphere_pdf({a[0], a[1], a[2]}); });
    });
    s.def("square_to_uniform_disk_concentric", [](In<float> u) {
        return map_rows(u, 2, 2, [](const float* a, float* o) { Vec2f v = square_to_uniform_disk_concentric({a[0], a[1]}); o[0] = v.x; o[1] = v.y; });
    });
    s.def("square_to_uniform_triangle", [](In<float> u) {
        return map_rows(u, 2, 2, [](const float* a, float* o) { Vec2f v = square_to_uniform_triangle({a[0], a[1]}); o[0] = v.x; o[1] = v.y; });
    });
    s.def("discrete_sample", [](In<float> weights, In<float> u) {
        std::vector<double> w(weights.data(), weights.data() + weights.size());
        for (double x : w) require(x >= 0 && std::isfinite(x), "weights must be finite and non-negative");
        auto cdf = normalized_cdf(w);
        DiscreteView dv{cdf.data(), (u32)w.size()};
        size_t n = u.size();
        std::vector<int64_t> idx(n); std::vector<float> pmf(n), rem(n);
        for (size_t i = 0; i < n; ++i) { float p, r; idx[i] = dv.sample(u.data()[i], &p, &r); pmf[i] = p; rem[i] = r; }
        return nb::make_tuple(make_array(std::move(idx), {n}), make_array(std::move(pmf), {n}), make_array(std::move(rem), {n}));
    });
    s.def("sample_triangle", [](In<float> tri, In<float> u) {
        require(tri.size() == 9, "tri: expected 3x3 vertices");
        const float* t = tri.data();
        Vec3f v0{t[0], t[1], t[2]}, v1{t[3], t[4], t[5]}, v2{t[6], t[7], t[8]};
        float inv_area = 1.f / triangle_area(v0, v1, v2);
        return map_rows(u, 2, 4, [&](const float* a, float* o) {
            float b1, b2; Vec3f p = sample_triangle(v0, v1, v2, {a[0], a[1]}, &b1, &b2);
            o[0] = p.x; o[1] = p.y; o[2] = p.z; o[3] = inv_area;
        });
    });
}
