// nanobind module hybridgi._core: the boundary between the Python host side
// (scene graph, storages) and the C++ core (device data, BVH, kernels).
// Arrays arrive as NumPy views and are used without copying on the CPU.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/optional.h>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <omp.h>
#include <chrono>
#include <ctime>
#include <cstddef>
#include <stdexcept>
#include <vector>

#include "hybridgi/bvh/build.h"
#include "hybridgi/bvh/traverse.h"
#include "hybridgi/bvh/collapse.h"
#include "hybridgi/bvh/cwbvh.h"
#include "hybridgi/bvh/refit.h"
#include "hybridgi/bsdfs/components.h"
#include "hybridgi/core/sampling.h"
#include "hybridgi/integrators/bdpt.h"
#include "hybridgi/integrators/path.h"
#include "hybridgi/lights/light.h"
#include "hybridgi/shapes/surface.h"
#include "render_api.h"
#include "sky_setup.h"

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

// Rotation * uniform scale (+ translation): columns orthogonal, equal length.
bool is_similarity(const float* m) {
    Vec3f c[3] = {{m[0], m[4], m[8]}, {m[1], m[5], m[9]}, {m[2], m[6], m[10]}};
    float s2 = dot(c[0], c[0]);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            if (std::fabs(dot(c[i], c[j]) - (i == j ? s2 : 0.f)) > 1e-5f * s2) return false;
    return true;
}

// Integral of R + G + B of an environment map's radiance over the sphere, from the
// kernel's own lookup at S x S points per texel cell (about 4M lookups, S in [2, 64]:
// fine enough for nearest-filtered maps, whose texel edges do not fall on cell edges).
double envmap_integral(const LightRecord& l, const TextureView& tv) {
    SceneView s{};
    s.textures = tv;
    const u32 W = l.width, H = l.height;
    const u32 S = (u32)std::clamp(std::sqrt(4.0e6 / ((double)W * H)), 2.0, 64.0);
    double sum = 0;
    for (u32 y = 0; y < H; ++y)
        for (u32 a = 0; a < S; ++a) {
            float v = (y + (a + 0.5f) / S) / H;
            double row = 0;
            for (u32 x = 0; x < W; ++x)
                for (u32 b = 0; b < S; ++b) {
                    Vec3f L = EnvmapLight::radiance(s, l, EnvmapLight::to_world(l, EnvmapLight::local_dir((x + (b + 0.5f) / S) / W, v)));
                    row += L.x + L.y + L.z;
                }
            sum += row * std::sin(kPi * v);
        }
    return sum * (2 * kPi / (W * S)) * (kPi / (H * S));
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
    c.append(field("data", offsetof(ComponentRecord, data), "u4", 1));
    d["ComponentRecord"] = nb::make_tuple(sizeof(ComponentRecord), c);
    nb::list t;
    t.append(field("offset", offsetof(TextureRecord, offset), "u8", 1));
    t.append(field("width", offsetof(TextureRecord, width), "u4", 1));
    t.append(field("height", offsetof(TextureRecord, height), "u4", 1));
    t.append(field("filter", offsetof(TextureRecord, filter), "u4", 1));
    t.append(field("wrap", offsetof(TextureRecord, wrap), "u4", 1));
    t.append(field("scale", offsetof(TextureRecord, scale), "f4", 4));
    t.append(field("uv_m", offsetof(TextureRecord, uv_m), "f4", 6));
    d["TextureRecord"] = nb::make_tuple(sizeof(TextureRecord), t);
    nb::list sr;
    sr.append(field("type", offsetof(ShapeRecord, type), "u4", 1));
    sr.append(field("material", offsetof(ShapeRecord, material), "u4", 1));
    sr.append(field("light", offsetof(ShapeRecord, light), "i4", 1));
    sr.append(field("flags", offsetof(ShapeRecord, flags), "u4", 1));
    sr.append(field("to_world", offsetof(ShapeRecord, to_world), "f4", 12));
    sr.append(field("to_object", offsetof(ShapeRecord, to_object), "f4", 12));
    sr.append(field("p", offsetof(ShapeRecord, p), "f4", 8));
    sr.append(field("data_offset", offsetof(ShapeRecord, data_offset), "u4", 1));
    sr.append(field("data_count", offsetof(ShapeRecord, data_count), "u4", 1));
    d["ShapeRecord"] = nb::make_tuple(sizeof(ShapeRecord), sr);
    // name -> tag of each closed set, from the generated tables (core/type_registry.h)
    auto names = [](const auto& table) {
        nb::dict t;
        for (const TypeName& e : table) t[e.name] = e.tag;
        return t;
    };
    d["shapes"] = names(kShapeNames);
    d["components"] = names(kComponentNames);
    d["lights"] = names(kLightNames);
    d["integrators"] = names(kIntegratorNames);
    nb::dict consts;
    consts["MAX_COMPONENTS"] = kMaxComponents;
    consts["PATH_NO_ABSORPTION"] = (u32)kPathNoAbsorption;
    consts["PATH_ALL_LIGHTS"] = (u32)kPathAllLights;
    consts["HIDE_EMITTERS"] = (u32)kHideEmitters;
    consts["FILTER_NEAREST"] = (u32)kFilterNearest;
    consts["FILTER_BILINEAR"] = (u32)kFilterBilinear;
    consts["WRAP_REPEAT"] = (u32)kWrapRepeat;
    consts["WRAP_CLAMP"] = (u32)kWrapClamp;
    consts["MATERIAL_SELECT_BY_WEIGHT"] = (u32)kMaterialSelectByWeight;
    consts["MATERIAL_ANISOTROPIC"] = (u32)kMaterialAnisotropic;
    consts["MATERIAL_FLIP_INVALID_NORMALS"] = (u32)kMaterialFlipInvalidNormals;
    consts["MATERIAL_SHADOW_TERMINATOR"] = (u32)kMaterialShadowTerminator;
    consts["COMPONENT_BECKMANN"] = (u32)kComponentBeckmann;
    consts["COMPONENT_NONLINEAR"] = (u32)kComponentNonlinear;
    consts["COMPONENT_SIDE_DATA"] = (u32)kComponentSideData;
    consts["ROUGH_PLASTIC_DATA_RECORDS"] = kRoughPlasticDataRecords;
    consts["SHAPE_FLIP_NORMALS"] = (u32)kShapeFlipNormals;
    consts["SHAPE_PRIM_BIT"] = kShapePrimBit;
    consts["LIGHT_SUN_UNIFORM"] = (u32)kLightSunUniform;
    consts["MATERIAL_TWO_SIDED"] = (u32)kMaterialTwoSided;
    consts["LIGHT_TWO_SIDED"] = (u32)kLightTwoSided;
    consts["FREED_TRIANGLE"] = 0xffffffffu;
    for (const TypeName& e : kLightNames) {  // LIGHT_AREA, LIGHT_POINT, ...: what the light storage writes
        std::string k = "LIGHT_";
        for (const char* c = e.name; *c; ++c) k += (char)std::toupper((unsigned char)*c);
        consts[k.c_str()] = e.tag;
    }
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
                       In<uint8_t> lights, In<uint32_t> light_tris, std::optional<In<uint8_t>> shapes_opt, std::optional<In<float>> shape_data_opt,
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
            require(comps[c].type != kRoughPlastic || (comps[c].flags & kComponentSideData) ||
                        (comps[c].data >= 1 && c + comps[c].data + kRoughPlasticDataRecords <= C),
                    "component " + std::to_string(c) + ": rough_plastic side data out of range");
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

        // Lights: copy records, fill areas and per-light triangle CDFs (p(y|k)).
        const auto* lrec = reinterpret_cast<const LightRecord*>(lights.data());
        lights_.assign(lrec, lrec + L);
        const u32* LT = light_tris.data();
        const size_t NLT = light_tris.size();
        light_cdf_.clear();
        std::vector<double> power(L, 0.0);
        std::vector<char> samplable(L, 1);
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
                power[k] = total * (l.value[0] + l.value[1] + l.value[2]) * kPi * ((l.flags & kLightTwoSided) ? 2 : 1);
            } else if (l.type == kLightShape) {
                require(l.shape < S && shapes_[l.shape].light == (i32)k, "light " + std::to_string(k) + ": shape index does not point back to this light");
                const ShapeRecord& r = shapes_[l.shape];
                // World area: exact for similarities, |det|^(2/3)-scaled otherwise
                // (used only for the power-proportional light choice).
                l.area = shape_object_area(r, SD + r.data_offset) * std::pow(std::fabs(det3(r.to_world)), 2.f / 3.f);
                // Kinds without area sampling (quadrics, Bezier patches, isosurfaces, SDFs,
                // fractals) emit only where rays hit them: not selectable for light sampling
                // (selection weight 0 below, so their light-sampling density is 0 and MIS gives
                // the BSDF-sampled hit full weight). Power 0 for the same reason.
                samplable[k] = l.area > 0.f;
                power[k] = l.area * (l.value[0] + l.value[1] + l.value[2]) * kPi * ((l.flags & kLightTwoSided) ? 2 : 1);
            } else if (l.type == kLightPoint) {
                power[k] = 4 * kPi * (l.value[0] + l.value[1] + l.value[2]);
            } else if (l.type == kLightSpot) {
                require(l.cutoff > 0.f && l.beam >= 0.f && l.beam <= l.cutoff, "light " + std::to_string(k) + ": spot angles out of range");
                // I times the falloff's solid angle: 2 pi (1 - (sin c - sin b) / (c - b)), linear falloff from b to c
                double c = l.cutoff, b = l.beam;
                double sa = c - b > 1e-6 ? 2 * kPi * (1 - (std::sin(c) - std::sin(b)) / (c - b)) : 2 * kPi * (1 - std::cos(c));
                power[k] = sa * (l.value[0] + l.value[1] + l.value[2]);
            } else if (l.type == kLightEnvmap) {
                require(env_light < 0, "only one environment light (constant, envmap or sky) is supported");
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
                float r = scene_r;
                power[k] = kPi * r * r * envmap_integral(l, TextureView{texs, texels.data(), (u32)X});
            } else if (l.type == kLightSky) {
                require(env_light < 0, "only one environment light (constant, envmap or sky) is supported");
                env_light = (i32)k;
                SkyBuild sb = build_sky_light(l, light_cdf_, "light " + std::to_string(k) + " (sky)");
                power[k] = kPi * std::pow(scene_r, 2) * (sb.sky_integral + sb.sun_integral);
            } else if (l.type == kLightConstant) {
                require(env_light < 0, "only one environment light (constant, envmap or sky) is supported");
                env_light = (i32)k;
                float r = scene_r;
                power[k] = 4 * kPi * kPi * r * r * (l.value[0] + l.value[1] + l.value[2]);
            } else {  // directional: the power crossing the scene's bounding disk
                float r = scene_r;
                power[k] = kPi * r * r * (l.value[0] + l.value[1] + l.value[2]);
            }
        }
        require(light_selection == "uniform" || light_selection == "power", "light_selection must be 'uniform' or 'power'");
        std::vector<double> sel(L, 1.0);
        if (light_selection == "power") sel = power;
        for (size_t k = 0; k < L; ++k)
            if (!samplable[k]) sel[k] = 0.0;  // all zero: normalized_cdf falls back to uniform, and every sample fails
        sel_cdf_ = normalized_cdf(sel);
        if (sel_cdf_.size() < 2) sel_cdf_ = {0.f, 1.f};

        for (size_t k = 0; k < S; ++k)
            require(shapes_[k].light < 0 || (lights_[shapes_[k].light].type == kLightShape && lights_[shapes_[k].light].shape == k),
                    "shape " + std::to_string(k) + ": its light is not a shape light of this shape");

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
        // bounding sphere of the geometry (triangles and shapes): where light paths of infinite lights start
        view_.scene_center = scene_box.is_empty() ? vec3(0.f) : (scene_box.lo + scene_box.hi) * 0.5f;
        view_.scene_radius = scene_box.is_empty() ? 1.f : std::max(scene_r, 1e-4f) * 1.01f;
        view_.bvh = BvhView{nullptr, nullptr, 0, shapes_.data(), shape_prims_.data(), SD};
        sizes_ = SceneSizes{V, T, M, C, X, texels.size(), L, NLT, light_cdf_.size(), 0, 0,
                            S, shape_prims_.size(), shape_floats, N != nullptr, UV != nullptr};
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
                               shapes_opt ? nb::cast(*shapes_opt) : nb::none(), shape_data_opt ? nb::cast(*shape_data_opt) : nb::none());
        nb::dict st;
        st["primitives"] = (u64)bvh_prim_count_;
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

    // How set_scene makes the BVH: builder "binned" | "ploc"; update "auto"
    // (refit when the topology is unchanged, rebuild when the refit tree's SAH
    // cost exceeds refit_limit x the last build's), "refit" (always refit when
    // possible) or "rebuild"; device "cpu" or "cuda" (the PLOC kernels on the GPU).
    void set_bvh_options(const std::string& builder, const std::string& update, float refit_limit,
                         const std::string& device, int ploc_radius, int morton_bits) {
        require(is_bvh_builder(builder), "bvh_builder must be 'binned' or 'ploc', got '" + builder + "'");
        require(update == "auto" || update == "refit" || update == "rebuild",
                "bvh_update must be 'auto', 'refit' or 'rebuild', got '" + update + "'");
        require(std::isfinite(refit_limit) && refit_limit >= 1.f, "bvh refit_limit must be a number >= 1");
        // "cpu-device": the GPU's path (bvh/device_bvh.h) on cpu::Backend, for tests.
        require(device == "cpu" || device == "cuda" || device == "cpu-device",
                "bvh device must be 'cpu' or 'cuda', got '" + device + "'");
        require(device == "cpu" || builder == "ploc", "the GPU builder is 'ploc' (binned SAH runs on the CPU only)");
        require(ploc_radius >= 1 && ploc_radius <= 256, "ploc radius must be in 1..256");
        require(morton_bits == 30 || morton_bits == 60, "morton_bits must be 30 or 60");
        bvh_opts_.builder = builder;
        bvh_opts_.ploc.radius = ploc_radius;
        bvh_opts_.ploc.morton_bits = morton_bits;
        bvh_update_ = update;
        refit_limit_ = refit_limit;
        if (device != bvh_device_) bvh_node_count_ = 0;  // the next set_scene builds where asked
        bvh_device_ = device;
    }

    // For tests: the BVH depth limit (BuildConfig::max_depth, default 60, below
    // the traversal stack). The binned builder makes leaves there; a deeper PLOC
    // tree is replaced by a binned one (build.h, and the device path below),
    // a fallback no real scene reaches at 60. Takes effect at the next build.
    void set_bvh_max_depth(int depth) {
        require(depth >= 1 && depth <= 60, "bvh max_depth must be in 1..60 (the traversal stacks are sized for 60)");
        bvh_opts_.cfg.max_depth = depth;
        bvh_node_count_ = 0;
    }

    // Which traversal the kernels use: "wide" (bvh/traverse.h: the CPU's AVX
    // BVH8) or "cwbvh" (bvh/cwbvh_traverse.h: compressed nodes, the GPU-style
    // traversal), for renders on `device` ("cpu": the host view, which ray
    // queries also use; "cuda": the device builds its compressed tree from the
    // uploaded wide tree, the host view stays wide).
    void set_traversal(const std::string& traversal, const std::string& device) {
        require(traversal == "wide" || traversal == "cwbvh", "bvh traversal must be 'wide' or 'cwbvh', got '" + traversal + "'");
        require(device == "cpu" || device == "cuda", "traversal device must be 'cpu' or 'cuda', got '" + device + "'");
        traversal_ = traversal;
        traversal_device_ = device;
        attach_traversal();
        cuda_dirty_ = true;
    }

    // Test hook: closest hits (t, prim, b1, b2), any-hit flags and the number of
    // rays whose node-group stack overflowed (they fell back to the wide
    // traversal), on this scene's tree with `traversal` "wide" or "cwbvh" and a
    // compressed-traversal stack of `stack` entries (2 or the default 32),
    // whatever set_traversal chose. One thread, rays in order.
    nb::tuple trace_test(In<float> o, In<float> d, In<float> tmax, const std::string& traversal, int stack) {
        const Vec3f* O = rows_of<Vec3f>(o, 3, "origins");
        const Vec3f* D = rows_of<Vec3f>(d, 3, "directions");
        size_t n = o.shape(0);
        require(d.shape(0) == n && tmax.size() == n, "origins, directions and tmax must have the same length");
        require(traversal == "wide" || traversal == "cwbvh", "traversal must be 'wide' or 'cwbvh'");
        require(stack == 2 || stack == kCwStackSize, "stack must be 2 or " + std::to_string(kCwStackSize));
        BvhView bv = view_.bvh;
        bv.cw_nodes = nullptr; bv.cw_blocks = nullptr;
        if (traversal == "cwbvh") {
            std::string why = convert_cwbvh(test_cw_);
            require(why.empty(), "cwbvh conversion failed: " + why);
            bv.cw_nodes = test_cw_.nodes.get(); bv.cw_blocks = test_cw_.blocks.get();
        }
        SceneView sv = view_;
        sv.bvh = bv;
        std::vector<float> t(n), b1(n), b2(n); std::vector<int64_t> prim(n); std::vector<uint8_t> occ(n);
        u32 overflows = 0;
        const float* TM = tmax.data();
        {
            nb::gil_scoped_release nogil;
            for (size_t i = 0; i < n; ++i) {
                Ray r{O[i], D[i], TM[i]};
                Hit h;
                h.prim = kInvalidPrim;
                const AlphaFilter f{&sv, hash_ray(r)};
                bool ok, any;
                if (traversal == "wide") {
                    ok = bvh_traverse<false>(bv, r, &h, f);
                    Hit h2;
                    any = bvh_traverse<true>(bv, r, &h2, f);
                } else if (stack == 2) {
                    ok = cwbvh_traverse_sized<false, 2>(bv, r, &h, f, &overflows);
                    Hit h2;
                    any = cwbvh_traverse_sized<true, 2>(bv, r, &h2, f, &overflows);
                } else {
                    ok = cwbvh_traverse_sized<false, kCwStackSize>(bv, r, &h, f, &overflows);
                    Hit h2;
                    any = cwbvh_traverse_sized<true, kCwStackSize>(bv, r, &h2, f, &overflows);
                }
                t[i] = ok ? h.t : kInf; b1[i] = ok ? h.b1 : 0.f; b2[i] = ok ? h.b2 : 0.f;
                prim[i] = ok ? (int64_t)h.prim : -1;
                occ[i] = any ? 1 : 0;
            }
        }
        return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}), make_array(std::move(b1), {n}),
                              make_array(std::move(b2), {n}), make_array(std::move(occ), {n}), overflows);
    }

    // Test hook: the compressed tree of this scene's wide tree with the raw
    // inputs, for independent checks in Python: cw nodes (N, 80) and blocks
    // (B, 160) as bytes, wide nodes (N, 256) and blocks (B', 160) as bytes, the
    // new index of every wide node and its slot permutation (4 bits per slot).
    nb::dict cwbvh_arrays(int threads) {
        cpu::set_num_threads(threads);
        CwbvhBuffers<cpu::Backend> cw;
        std::string why;
        {
            nb::gil_scoped_release nogil;
            why = convert_cwbvh(cw);
        }
        require(why.empty(), "cwbvh conversion failed: " + why);
        auto bytes = [](const void* p, size_t n, size_t row) {
            std::vector<uint8_t> v(n * row);
            if (n) std::memcpy(v.data(), p, n * row);
            return make_array(std::move(v), {n, row});
        };
        const size_t N = bvh_wide_.nodes.size();
        nb::dict r;
        r["nodes"] = bytes(cw.nodes.get(), cw.num_nodes, sizeof(CwNode));
        r["blocks"] = bytes(cw.blocks.get(), cw.num_blocks, sizeof(TriBlock));
        r["wide_nodes"] = bytes(bvh_wide_.nodes.data(), N, sizeof(BvhWideNode));
        r["wide_blocks"] = bytes(bvh_wide_.blocks.data(), bvh_wide_.blocks.size(), sizeof(TriBlock));
        r["new_index"] = make_array(std::vector<u32>(cw.new_index.get(), cw.new_index.get() + N), {N});
        r["perm"] = make_array(std::vector<u32>(cw.perm.get(), cw.perm.get() + N), {N});
        return r;
    }

    // What changed in the next set_scene's arrays, for the device copy: per array
    // name True (all of it), False (unchanged) or (K, 2) uint64 [begin, end) rows.
    // Arrays not named count as all changed.
    void set_dirty(nb::dict d) {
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

    void mark_uploaded() { upload_done(); }

    // The copies the next CUDA upload would make (the same plan the CUDA path follows).
    nb::dict upload_plan() const {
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

    void set_camera(In<double> to_world, float tan_half_x, float tan_half_y, u32 width, u32 height,
                    const std::string& filter, float radius, float stddev) {
        require(to_world.ndim() == 2 && to_world.shape(0) == 4 && to_world.shape(1) == 4, "camera to_world: expected 4x4");
        require(width >= 1 && height >= 1 && width <= 16384 && height <= 16384, "camera size out of range");
        for (int i = 0; i < 16; ++i) cam_.to_world[i] = (float)to_world.data()[i];
        cam_.tan_half_x = tan_half_x; cam_.tan_half_y = tan_half_y;
        cam_.width = width; cam_.height = height;
        require(filter == "box" || filter == "tent" || filter == "gaussian", "filter must be 'box', 'tent' or 'gaussian'");
        require(std::isfinite(radius) && radius > 0.f && radius <= 16.f, "filter radius must be in (0, 16] pixels");
        cam_.filter = filter == "box" ? kFilterBox : (filter == "tent" ? kFilterTent : kFilterGaussian);
        cam_.filter_radius = filter == "box" ? 0.5f : radius;
        cam_.filter_stddev = stddev;
        cam_.filter_norm = 1.f;
        if (cam_.filter == kFilterGaussian) {
            require(std::isfinite(stddev) && stddev > 0.f, "gaussian filter stddev must be positive");
            // Z_g = integral of g over [-r, r]; Z_f = Z_g - 2 r g(r).
            double s = stddev, r = radius;
            double zg = s * std::sqrt(2 * M_PI) * std::erf(r / (s * std::sqrt(2.0)));
            double zf = zg - 2 * r * std::exp(-r * r / (2 * s * s));
            cam_.filter_norm = (float)(zg / zf);
        }
        reset();
    }

    void reset() {
        size_t np = (size_t)cam_.width * cam_.height;
        sum_.assign(3 * np, 0.0); sumsq_.assign(3 * np, 0.0); rays_.assign(np, 0);
        spp_ = 0;
        aov_.clear(); prim_.clear(); aov_spp_ = 0;
    }

    // Mean AOVs of the raycast passes so far: depth (H, W), normal and albedo (H, W, 3); what the
    // pixel centre sees: prim_id (H, W) the triangle or -1, shape_id (H, W) the shape record or -1.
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
        std::vector<int32_t> prim(prim_), shape(np, -1);
        for (size_t i = 0; i < np; ++i)
            if (prim[i] != -1 && ((u32)prim[i] & kShapePrimBit)) { shape[i] = (int32_t)((u32)prim[i] & ~kShapePrimBit); prim[i] = -1; }
        nb::dict d;
        d["depth"] = make_array(std::move(depth), {cam_.height, cam_.width});
        d["normal"] = make_array(std::move(normal), {cam_.height, cam_.width, 3});
        d["albedo"] = make_array(std::move(albedo), {cam_.height, cam_.width, 3});
        d["prim_id"] = make_array(std::move(prim), {cam_.height, cam_.width});
        d["shape_id"] = make_array(std::move(shape), {cam_.height, cam_.width});
        return d;
    }

    nb::dict render_pass(u32 spp, u64 seed, i32 max_depth, i32 rr_depth, int threads, const std::string& device,
                         u32 path_flags, const std::string& integrator, i32 light_length, i32 eye_length,
                         const std::string& mis, std::optional<std::pair<i32, i32>> strategy, bool aovs,
                         const std::string& sampler) {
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
        if (sampler == "independent") ip.sampler = kSamplerIndependent;
        else if (sampler == "sobol") ip.sampler = kSamplerSobol;
        else throw std::invalid_argument("sampler must be 'independent' or 'sobol', got '" + sampler + "'");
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
            ensure_host_bvh(false);
            if (cw_deferred_) attach_traversal();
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
                if (ok && device_bvh() && !on_gpu()) ensure_host_bvh(false);  // "cpu-device": upload its host copy
                if (ok && cuda_dirty_) {
                    UploadPlan plan = make_upload_plan();
                    u64 bytes = 0;
                    ok = cuda_upload_scene(cuda_, view_, sizes_, plan, &bytes, err, sizeof err);
                    if (ok) uploaded_ = plan, last_upload_bytes_ = bytes + geometry_bytes_, geometry_bytes_ = 0, upload_done();
                }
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
        const char* tnote = "";
        st["traversal"] = device == "cuda" ? cuda_traversal(cuda_, &tnote) : (view_.bvh.cw_nodes ? "cwbvh" : "wide");
        st["traversal_note"] = device == "cuda" ? std::string(tnote) : cw_note_;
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
        ensure_host_bvh(false);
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
                bool ok = trace_closest(view_, r, &h);
                t[i] = ok ? h.t : kInf; b1[i] = ok ? h.b1 : 0.f; b2[i] = ok ? h.b2 : 0.f;
                prim[i] = ok ? (int64_t)h.prim : -1;
            }, 256);
        }
        return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}),
                              make_array(std::move(b1), {n}), make_array(std::move(b2), {n}));
    }

    // Closest hits with their surfaces (any primitive kind), for geometry tests:
    // t, prim (-1: miss), p (N,3), geometric normal (N,3), uv (N,2).
    nb::tuple surfaces(In<float> o, In<float> d, In<float> tmax) const {
        ensure_host_bvh(false);
        const Vec3f* O = rows_of<Vec3f>(o, 3, "origins");
        const Vec3f* D = rows_of<Vec3f>(d, 3, "directions");
        size_t n = o.shape(0);
        require(d.shape(0) == n && tmax.size() == n, "origins, directions and tmax must have the same length");
        std::vector<float> t(n), p(3 * n), ng(3 * n), uv(2 * n);
        std::vector<int64_t> prim(n);
        const float* TM = tmax.data();
        {
            nb::gil_scoped_release nogil;
            cpu::parallel_for(n, [&](uint64_t i) {
                Ray r{O[i], D[i], TM[i]};
                Hit h;
                bool ok = trace_closest(view_, r, &h);
                t[i] = ok ? h.t : kInf;
                prim[i] = ok ? (int64_t)h.prim : -1;
                SurfaceHit sh{};
                if (ok) sh = surface_at(view_, r, h);
                p[3 * i] = sh.p.x; p[3 * i + 1] = sh.p.y; p[3 * i + 2] = sh.p.z;
                ng[3 * i] = sh.ng.x; ng[3 * i + 1] = sh.ng.y; ng[3 * i + 2] = sh.ng.z;
                uv[2 * i] = sh.uv.x; uv[2 * i + 1] = sh.uv.y;
            }, 256);
        }
        return nb::make_tuple(make_array(std::move(t), {n}), make_array(std::move(prim), {n}), make_array(std::move(p), {n, 3}),
                              make_array(std::move(ng), {n, 3}), make_array(std::move(uv), {n, 2}));
    }

    // dp/du and dp/dv (world, N x 3 each) at the closest hits, zero on misses or
    // where a mesh has no uv tangents: tests of the shapes' parametrisations.
    nb::tuple tangents(In<float> o, In<float> d, In<float> tmax) const {
        ensure_host_bvh(false);
        const Vec3f* O = rows_of<Vec3f>(o, 3, "origins");
        const Vec3f* D = rows_of<Vec3f>(d, 3, "directions");
        size_t n = o.shape(0);
        require(d.shape(0) == n && tmax.size() == n, "origins, directions and tmax must have the same length");
        std::vector<float> du(3 * n, 0.f), dv(3 * n, 0.f);
        const float* TM = tmax.data();
        {
            nb::gil_scoped_release nogil;
            cpu::parallel_for(n, [&](uint64_t i) {
                Ray r{O[i], D[i], TM[i]};
                Hit h;
                if (!trace_closest(view_, r, &h)) return;
                SurfaceHit sh = surface_at(view_, r, h);
                Vec3f a, b;
                if (!surface_tangents(view_, sh, &a, &b)) return;
                du[3 * i] = a.x; du[3 * i + 1] = a.y; du[3 * i + 2] = a.z;
                dv[3 * i] = b.x; dv[3 * i + 1] = b.y; dv[3 * i + 2] = b.z;
            }, 256);
        }
        return nb::make_tuple(make_array(std::move(du), {n, 3}), make_array(std::move(dv), {n, 3}));
    }

    Out<bool> occluded(In<float> o, In<float> d, In<float> tmax) const {
        ensure_host_bvh(false);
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
                hit[i] = trace_occluded(view_, r) ? 1 : 0;
            }, 256);
        }
        std::vector<bool> dummy;
        auto* heap = new std::vector<uint8_t>(std::move(hit));
        nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<uint8_t>*>(p); });
        return Out<bool>(reinterpret_cast<bool*>(heap->data()), {n}, owner);
    }

    // BVH as arrays: nodes (N, 8) float32 view of BvhNode, prim_index (P,).
    nb::tuple bvh_arrays() const {
        ensure_host_bvh(true);
        std::vector<float> raw(nodes_.size() * 8);
        std::memcpy(raw.data(), nodes_.data(), nodes_.size() * sizeof(BvhNode));
        std::vector<u32> pi(prim_index_);
        return nb::make_tuple(make_array(std::move(raw), {nodes_.size(), 8}), make_array(std::move(pi), {prim_index_.size()}));
    }

    nb::tuple wide_arrays() const {
        ensure_host_bvh(false);
        const size_t W = bvh_wide_.nodes.size(), B = bvh_wide_.blocks.size();
        std::vector<u32> n(W * 64), b(B * 40), src(bvh_wide_.src);
        std::memcpy(n.data(), bvh_wide_.nodes.data(), W * sizeof(BvhWideNode));
        std::memcpy(b.data(), bvh_wide_.blocks.data(), B * sizeof(TriBlock));
        return nb::make_tuple(make_array(std::move(n), {W, 64}), make_array(std::move(b), {B, 40}), make_array(std::move(src), {8 * W}));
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

    // Solid-angle pdf (selection included) that sample_lights picks the emitter
    // seen from x along w (first hit), 0 where the ray meets no emitter: the
    // density the chi-square and pdf-consistency tests check sample_lights against.
    Out<float> light_pdfs_along(In<float> x, In<float> w) const {
        ensure_host_bvh(false);
        const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
        const Vec3f* W = rows_of<Vec3f>(w, 3, "directions");
        size_t n = x.shape(0);
        require(w.shape(0) == n, "points and directions must have the same length");
        std::vector<float> pdf(n, 0.f);
        for (size_t i = 0; i < n; ++i) {
            Ray r{X[i], normalize(W[i]), kInf};
            Hit h;
            if (!intersect_closest(view_.bvh, r, &h)) {
                if (view_.env_light >= 0) pdf[i] = light_pdf(view_, (u32)view_.env_light, X[i], X[i], r.d, r.d);
                continue;
            }
            SurfaceHit sh = surface_at(view_, r, h);
            if (sh.light < 0) continue;
            if (!AreaLight::emits_towards(view_.lights[sh.light], sh.ng, -r.d)) continue;
            pdf[i] = light_pdf(view_, (u32)sh.light, X[i], sh.p, sh.ng, r.d);
        }
        return make_array(std::move(pdf), {n});
    }

    // Light samples for the pdf-consistency, chi-square and power tests: points x (N, 3),
    // u (N, 3) = (u_select, u1, u2). k < 0: the light is chosen by p_L(k) (pdf includes
    // it, as sample_light); k >= 0: light k alone (the `all` mode's sample_light_k).
    nb::dict light_samples(In<float> x, In<float> u, int k) const {
        const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
        require(u.ndim() == 2 && u.shape(1) == 3 && u.shape(0) == x.shape(0), "u: expected (N, 3)");
        require(k < (int)view_.num_lights, "light index out of range");
        require(view_.num_lights > 0, "the scene has no lights");
        size_t n = x.shape(0);
        std::vector<float> wi(3 * n), val(3 * n), p(3 * n), nn(3 * n), pdf(n), dist(n);
        std::vector<int32_t> light(n);
        std::vector<uint8_t> delta(n);
        const float* U = u.data();
        for (size_t i = 0; i < n; ++i) {
            LightSample ls;
            if (k < 0) {
                float ps, ur;
                light[i] = (int32_t)view_.light_select.sample(U[3 * i], &ps, &ur);
                ls = sample_light(view_, X[i], U[3 * i], {U[3 * i + 1], U[3 * i + 2]});
            } else {
                light[i] = k;
                ls = sample_light_k(view_, (u32)k, X[i], {U[3 * i + 1], U[3 * i + 2]});
            }
            for (int c = 0; c < 3; ++c) {
                wi[3 * i + c] = ls.wi[c]; val[3 * i + c] = ls.value[c]; p[3 * i + c] = ls.p[c]; nn[3 * i + c] = ls.n[c];
            }
            pdf[i] = ls.pdf; dist[i] = ls.dist; delta[i] = ls.delta;
        }
        nb::dict d;
        d["wi"] = make_array(std::move(wi), {n, 3}); d["value"] = make_array(std::move(val), {n, 3});
        d["p"] = make_array(std::move(p), {n, 3}); d["n"] = make_array(std::move(nn), {n, 3});
        d["pdf"] = make_array(std::move(pdf), {n}); d["dist"] = make_array(std::move(dist), {n});
        d["delta"] = make_array(std::move(delta), {n}); d["light"] = make_array(std::move(light), {n});
        return d;
    }

    // light_pdf (lights/light.h) of reaching p (normal n) on light k from x along w, as MIS uses it.
    Out<float> light_pdfs(int k, In<float> x, In<float> p, In<float> n, In<float> w, bool all_lights) const {
        require(k >= 0 && k < (int)view_.num_lights, "light index out of range");
        const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
        const Vec3f* Pp = rows_of<Vec3f>(p, 3, "light points");
        const Vec3f* Nn = rows_of<Vec3f>(n, 3, "light normals");
        const Vec3f* Ww = rows_of<Vec3f>(w, 3, "directions");
        size_t m = x.shape(0);
        require(p.shape(0) == m && n.shape(0) == m && w.shape(0) == m, "x, p, n and w must have the same length");
        std::vector<float> out(m);
        for (size_t i = 0; i < m; ++i) out[i] = light_pdf(view_, (u32)k, X[i], Pp[i], Nn[i], Ww[i], all_lights);
        return make_array(std::move(out), {m});
    }

    // What escaping rays along w (N, 3) see: (radiance (N, 3), env_pdf (N,)); needs an environment light.
    nb::tuple environment(In<float> w) const {
        require(view_.env_light >= 0, "the scene has no environment light");
        const Vec3f* Ww = rows_of<Vec3f>(w, 3, "directions");
        size_t m = w.shape(0);
        const LightRecord& l = view_.lights[view_.env_light];
        std::vector<float> rad(3 * m), pdf(m);
        for (size_t i = 0; i < m; ++i) {
            Vec3f L = env_radiance(view_, l, Ww[i]);
            rad[3 * i] = L.x; rad[3 * i + 1] = L.y; rad[3 * i + 2] = L.z;
            pdf[i] = env_pdf(view_, l, Ww[i]);
        }
        return nb::make_tuple(make_array(std::move(rad), {m, 3}), make_array(std::move(pdf), {m}));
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

    // Area density of light k's emission origins at points p (N, 3) of normal n (N, 3).
    Out<float> light_emission_pdf_pos_at(u32 k, In<float> p_, In<float> n_) const {
        require(k < view_.num_lights, "light index out of range");
        const Vec3f* Pp = rows_of<Vec3f>(p_, 3, "p");
        const Vec3f* Nn = rows_of<Vec3f>(n_, 3, "n");
        require(n_.shape(0) == p_.shape(0), "p and n need the same length");
        const size_t n = p_.shape(0);
        std::vector<float> pdf(n);
        for (size_t i = 0; i < n; ++i) pdf[i] = light_emission_pdf_pos(view_, k, Pp[i], Nn[i]);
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
        ensure_host_bvh(false);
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
        Sampler rng = make_sampler(kSamplerIndependent, seed, 0x6d6973, 0);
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
                ray = spawn_ray(sh, vs.d);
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
            Ray lr{k >= 2 ? offset_origin(from, x[1].ng, ls.wi, x[1].eps) : from, ls.wi, kInf};
            if (point) {
                lr = k >= 2 ? shadow_ray_to(x[1].p, x[1].ng, x[1].eps, ls) : lr;
                if (trace_occluded(sv, lr)) continue;
                x[0] = light_vertex(sv, lk, ls.p, vec3(0.f), p_sel * light_emission_pdf_pos(sv, lk, ls.p, vec3(0.f)));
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
            pfL[0] = p_sel * light_emission_pdf_pos(sv, lk, x[0].p, x[0].ng);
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
    // The compressed tree of the current wide tree on the host ("" or why not).
    std::string convert_cwbvh(CwbvhBuffers<cpu::Backend>& cw) const {
        u32 bad = 0;
        if (!build_cwbvh<cpu::Backend>(cw, bvh_wide_.nodes.data(), (u32)bvh_wide_.nodes.size(), bvh_wide_.blocks.data(),
                                       (u32)bvh_wide_.blocks.size(), &bad))
            return "out of host memory";
        if (bad & kCwErrLeafTooLarge) return "a leaf has more than 60 triangles or shapes";
        if (bad & kCwErrGrid) return "a node's box is not finite or too large for the 8-bit grid";
        if (bad) return "the wide tree is malformed";
        return "";
    }
    // After every build or refit: the compressed tree for CPU renders with "cwbvh".
    void attach_traversal() {
        cw_note_.clear();
        view_.bvh.cw_nodes = nullptr; view_.bvh.cw_blocks = nullptr;
        sizes_.cwbvh = traversal_ == "cwbvh" && traversal_device_ == "cuda";
        cw_deferred_ = false;
        if (traversal_ != "cwbvh" || traversal_device_ != "cpu") return;
        // A device-kept BVH ("cpu-device"): the host wide tree arrives lazily, so convert at the next CPU render.
        if (device_bvh() && host_wide_stale_) { cw_deferred_ = true; return; }
        if (bvh_wide_.nodes.empty()) return;
        std::string why;
        {
            nb::gil_scoped_release nogil;
            why = convert_cwbvh(cw_);
        }
        if (!why.empty()) { cw_note_ = "cwbvh traversal not used (" + why + "): wide traversal"; return; }
        view_.bvh.cw_nodes = cw_.nodes.get();
        view_.bvh.cw_blocks = cw_.blocks.get();
    }

    struct BvhUpdate {
        std::string kind, builder, note, error;
        double ms = 0, device_ms = 0, sah = 0, ploc_ms = 0, collapse_ms = 0;
        int depth = 0, iterations = 0;
    };

    // Refit when the triangles are the same ones (indices and live set equal
    // to the last build's) and the policy allows it; otherwise build.
    // boxes/centers: triangles [0, T) then shape primitives; ids: the live ones.
    // Moved shapes refit too: the same shape primitives (ids) with new boxes;
    // leaves hold their ids, and intersection reads the current records.
    BvhUpdate update_bvh(const std::vector<BBox>& boxes, const std::vector<Vec3f>& centers, std::vector<u32> ids,
                         const Vec3f* P, const u32* I, const u32* TM, size_t T, size_t V, size_t S) {
        BvhUpdate u;
        auto t0 = std::chrono::steady_clock::now();
        const bool same_topology = bvh_node_count_ > 0 && S == topo_shapes_ && V == topo_vertices_ && ids == topo_ids_ &&
                                   topo_indices_.size() == 3 * T && std::memcmp(topo_indices_.data(), I, 3 * T * sizeof(u32)) == 0;
        if (device_bvh()) {
            update_bvh_device(u, same_topology, boxes, centers, ids, P, I, TM, T);
            if (!u.error.empty()) { bvh_node_count_ = 0; return u; }
            if (u.kind == "build") note_topology(ids, I, T, V, S);
            build_ms_total_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            return u;
        }
        if (same_topology && bvh_update_ != "rebuild") {
            auto r0 = std::chrono::steady_clock::now();
            refit_parents_.resize(nodes_.size());
            refit_counters_.resize(nodes_.size());
            bvh_parents<cpu::Backend>(nodes_.data(), (u32)nodes_.size(), refit_parents_.data());
            refit_bvh2<cpu::Backend>(nodes_.data(), (u32)nodes_.size(), refit_parents_.data(), prim_index_.data(),
                                     boxes.data(), refit_counters_.data());
            refit_wide<cpu::Backend>(bvh_wide_.nodes.data(), (u32)bvh_wide_.nodes.size(), bvh_wide_.src.data(), nodes_.data(),
                                     bvh_wide_.blocks.data(), P, I);
            BuildConfig cfg = bvh_opts_.cfg;
            cfg.first_shape = (u32)T;  // shapes costed as the builders cost them, so refit and build SAH compare
            double sah = bvh_sah_cost(nodes_, cfg, prim_index_.data());
            double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - r0).count();
            if (bvh_update_ == "refit" || sah <= refit_limit_ * built_sah_) {
                u.kind = "refit"; u.builder = last_builder_; u.ms = ms; u.sah = sah; u.depth = last_depth_;
                build_ms_total_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
                return u;
            }
            u.note = "refit SAH " + std::to_string(sah) + " > " + std::to_string(refit_limit_) + " x built " +
                     std::to_string(built_sah_) + ": rebuilt";
        }
        BuildResult br;
        BvhOptions o = bvh_opts_;
        o.cfg.first_shape = (u32)T;  // ids >= T are shape primitives (costed per shape)
        br = build_bvh(boxes.data(), centers.data(), boxes.size(), ids, o, &ploc_ws_);
        nodes_ = std::move(br.nodes);
        prim_index_ = std::move(br.prim_index);
        bvh_wide_ = collapse_to_wide(nodes_, prim_index_, P, I, (u32)T);
        bvh_node_count_ = nodes_.size(); bvh_prim_count_ = prim_index_.size();
        bvh_wide_count_ = bvh_wide_.nodes.size(); bvh_block_count_ = bvh_wide_.blocks.size();
        host_tree_stale_ = host_wide_stale_ = false;
        note_topology(ids, I, T, V, S);
        built_sah_ = br.sah_cost;
        last_builder_ = br.builder;
        last_depth_ = br.depth;
        u.kind = "build"; u.builder = last_builder_; u.ms = br.build_ms; u.device_ms = br.device_ms;
        u.sah = br.sah_cost; u.depth = br.depth; u.iterations = br.iterations;
        if (!br.note.empty()) u.note = u.note.empty() ? br.note : u.note + "; " + br.note;
        build_ms_total_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        return u;
    }

    void note_topology(const std::vector<u32>& ids, const u32* I, size_t T, size_t V, size_t S) {
        topo_ids_ = ids;
        topo_shapes_ = S;
        topo_indices_.assign(I, I + 3 * T);
        topo_vertices_ = V;
    }

    bool device_bvh() const { return bvh_device_ != "cpu"; }
    bool on_gpu() const { return bvh_device_ == "cuda"; }

    // The GPU's path (bvh/device_bvh.h): build or refit where the geometry is
    // (cuda: the device copy, whose positions/indices/tri_material are brought up
    // to date first, rows only; "cpu-device": the same drivers on cpu::Backend
    // over the host arrays). The host keeps only counts and scalars; its copies
    // of the trees are downloaded when host code asks (ensure_host_bvh).
    void update_bvh_device(BvhUpdate& u, bool same_topology, const std::vector<BBox>& boxes, const std::vector<Vec3f>& centers,
                           const std::vector<u32>& ids, const Vec3f* P, const u32* I, const u32* TM, size_t T) {
        char err[512] = {0};
        if (on_gpu()) {
            if (!cuda_) cuda_ = cuda_create();
            if (!cuda_) { u.error = "CUDA: hybridgi was built without CUDA"; return; }
            if (!upload_geometry(err, sizeof err)) { u.error = std::string("CUDA: ") + err; return; }
        }
        const DeviceBvhInputs in{P, I, TM, (u32)T, boxes.data() + T, centers.data() + T, (u32)(boxes.size() - T)};
        auto fail = [&](const char* what, const std::string& e) { u.error = std::string(on_gpu() ? "CUDA: " : "") + what + e; };
        if (same_topology && bvh_update_ != "rebuild") {
            double sah = 0, ms = 0;
            BuildConfig rcfg = bvh_opts_.cfg;
            rcfg.first_shape = (u32)T;
            if (on_gpu()) {
                if (!cuda_bvh_refit(cuda_, (u32)T, in.shape_boxes, in.num_shapes, rcfg, &sah, &ms, err, sizeof err))
                    return fail("", err);
            } else {
                const char* what = "";
                device_bvh_refit<cpu::Backend>(cpu_bvh_, in, rcfg, &sah, &ms, &what);
            }
            host_tree_stale_ = host_wide_stale_ = true;
            if (bvh_update_ == "refit" || sah <= refit_limit_ * built_sah_) {
                u.kind = "refit"; u.builder = last_builder_; u.ms = ms; u.device_ms = ms; u.sah = sah; u.depth = last_depth_;
                return;
            }
            u.note = "refit SAH " + std::to_string(sah) + " > " + std::to_string(refit_limit_) + " x built " +
                     std::to_string(built_sah_) + ": rebuilt";
        }
        BuildConfig cfg = bvh_opts_.cfg;
        cfg.first_shape = (u32)T;
        DeviceBvhReport rep;
        if (on_gpu()) {
            if (!cuda_bvh_build(cuda_, (u32)T, in.shape_boxes, in.shape_centers, in.num_shapes, cfg, bvh_opts_.ploc, &rep, err,
                                sizeof err))
                return fail("", err);
        } else {
            const char* what = "";
            device_bvh_build<cpu::Backend>(cpu_bvh_, in, cfg, bvh_opts_.ploc, &rep, &what);
            if (rep.error) return fail("", rep.error);
            device_bvh_counts(cpu_bvh_, &rep);
        }
        last_builder_ = std::string("ploc") + (on_gpu() ? " (cuda)" : " (cpu-device)");
        u.ms = rep.build_ms; u.device_ms = rep.build_ms; u.ploc_ms = rep.ploc_ms; u.collapse_ms = rep.collapse_ms;
        u.depth = rep.depth; u.iterations = rep.iterations; u.sah = rep.sah_cost;
        if (rep.too_deep) {
            // As build_bvh does on the CPU: a binned tree instead (built on the host), collapsed on the device.
            BuildResult br = build_binned_sah(boxes.data(), centers.data(), ids, cfg);
            const std::string note = "PLOC tree depth " + std::to_string(rep.depth) + " > " + std::to_string(cfg.max_depth) +
                                     ": built with binned SAH instead";
            if (on_gpu()) {
                if (!cuda_bvh_from_tree(cuda_, (u32)T, br.nodes, br.prim_index, &rep, err, sizeof err)) return fail("", err);
            } else {
                const char* what = "";
                device_bvh_from_tree<cpu::Backend>(cpu_bvh_, in, br.nodes, br.prim_index, &rep, &what);
                device_bvh_counts(cpu_bvh_, &rep);
            }
            last_builder_ = "binned";
            u.note = u.note.empty() ? note : u.note + "; " + note;
            u.ms = br.build_ms + rep.build_ms; u.device_ms = rep.build_ms;  // rep.build_ms: PLOC try, upload, collapse
            u.collapse_ms = rep.collapse_ms;
            u.depth = br.depth; u.iterations = 0; u.sah = br.sah_cost;
            nodes_ = std::move(br.nodes); prim_index_ = std::move(br.prim_index);
            host_tree_stale_ = false;
        } else {
            host_tree_stale_ = true;
        }
        host_wide_stale_ = true;
        bvh_node_count_ = rep.num_nodes; bvh_prim_count_ = rep.num_prims;
        bvh_wide_count_ = rep.num_wide; bvh_block_count_ = rep.num_blocks;
        built_sah_ = u.sah;
        last_depth_ = u.depth;
        u.kind = "build"; u.builder = last_builder_;
    }

    // Host copies of a device-kept BVH, for host code (ray queries, the CPU
    // renderer, bvh_arrays): downloaded on first use after a build or refit.
    void ensure_host_bvh(bool tree) const {
        if (!device_bvh()) return;
        const bool want_tree = tree && host_tree_stale_, want_wide = host_wide_stale_;
        if (!want_tree && !want_wide) return;
        if (on_gpu()) {
            char err[512] = {0};
            if (!cuda_bvh_download(cuda_, want_tree ? &nodes_ : nullptr, &prim_index_, want_wide ? &bvh_wide_ : nullptr, err, sizeof err))
                throw std::runtime_error(std::string("CUDA: ") + err);
        } else {
            const char* what = "";
            if (want_tree) device_bvh_download_tree<cpu::Backend>(cpu_bvh_, &nodes_, &prim_index_, &what);
            if (want_wide) device_bvh_download_wide<cpu::Backend>(cpu_bvh_, &bvh_wide_, &what);
        }
        if (want_tree) host_tree_stale_ = false;
        if (want_wide) {
            host_wide_stale_ = false;
            view_.bvh.nodes = bvh_wide_.nodes.data();
            view_.bvh.blocks = bvh_wide_.blocks.data();
            view_.bvh.num_nodes = (u32)bvh_wide_.nodes.size();
        }
    }

    // Brings the device copy's positions, indices and tri_material up to date
    // (the rows the storages wrote) before a GPU build or refit reads them.
    bool upload_geometry(char* err, int len) {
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

    // ---- device copy bookkeeping: upload only what changed (render_api.h UploadPlan)
    struct Pending { bool full = true; std::vector<std::pair<u64, u64>> rows; };
    Pending incoming_[kSceneArrayCount];  // from set_dirty, for the next set_scene
    Pending pending_[kSceneArrayCount];   // accumulated since the last upload
    u64 host_bytes_[kSceneArrayCount] = {}, row_bytes_[kSceneArrayCount] = {}, device_bytes_[kSceneArrayCount] = {};
    bool device_valid_[kSceneArrayCount] = {};
    UploadPlan uploaded_, geometry_uploaded_;  // the last upload; the geometry sent before a GPU build/refit
    u64 last_upload_bytes_ = 0, geometry_bytes_ = 0;

    void note_scene_arrays() {
        const SceneSizes& z = sizes_;
        const u64 rows[kSceneArrayCount] = {z.vertices, z.has_normals ? z.vertices : 0, z.has_uvs ? z.vertices : 0, z.tris,
                                            z.tris, z.tris, z.materials, z.components, z.textures, z.texels, z.lights,
                                            z.light_tris, z.light_cdf, z.lights + 1, z.bvh_nodes, z.bvh_blocks,
                                            z.shapes, z.shape_prims, z.shape_data};
        const u64 size[kSceneArrayCount] = {sizeof(Vec3f), sizeof(Vec3f), sizeof(Vec2f), 3 * sizeof(u32), sizeof(u32),
                                            sizeof(i32), sizeof(MaterialRecord), sizeof(ComponentRecord),
                                            sizeof(TextureRecord), sizeof(float), sizeof(LightRecord), sizeof(u32),
                                            sizeof(float), sizeof(float), sizeof(BvhWideNode), sizeof(TriBlock),
                                            sizeof(ShapeRecord), sizeof(ShapePrim), sizeof(float)};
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

    UploadPlan make_upload_plan() const {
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

    void upload_done() {
        for (int a = 0; a < kSceneArrayCount; ++a) {
            device_bytes_[a] = host_bytes_[a];
            pending_[a].full = false;
            pending_[a].rows.clear();
            device_valid_[a] = true;
        }
    }

    mutable SceneView view_{};  // (bvh pointers set by ensure_host_bvh for a device-kept BVH)
    SceneSizes sizes_{};
    CameraRecord cam_{};
    // binary SAH tree (builder output; tests check its invariants) and the collapsed
    // tree with its leaf blocks; with a device-kept BVH, host copies made on demand
    mutable std::vector<BvhNode> nodes_;
    mutable BvhWide bvh_wide_;
    mutable bool host_tree_stale_ = false, host_wide_stale_ = false;
    size_t bvh_node_count_ = 0, bvh_prim_count_ = 0, bvh_wide_count_ = 0, bvh_block_count_ = 0;
    DeviceBvh<cpu::Backend> cpu_bvh_;  // bvh device "cpu-device": the GPU's path on the CPU (tests)
    std::vector<ShapeRecord> shapes_;   // shape records with core-filled fields (flags, prim ranges)
    std::vector<ShapePrim> shape_prims_;
    mutable std::vector<u32> prim_index_;
    std::vector<LightRecord> lights_;
    std::vector<float> light_cdf_, sel_cdf_;
    std::vector<double> sum_, sumsq_;
    std::vector<u32> rays_;
    std::vector<double> aov_;  // raycast AOV sums (kAovChannels per pixel)
    std::vector<i32> prim_;
    u32 aov_spp_ = 0;
    u32 spp_ = 0;
    double build_ms_total_ = 0;
    BvhOptions bvh_opts_;
    std::string bvh_update_ = "auto", bvh_device_ = "cpu", last_builder_;
    float refit_limit_ = 1.3f;
    PlocWorkspace<cpu::Backend> ploc_ws_;
    std::vector<u32> topo_ids_, topo_indices_, refit_parents_, refit_counters_;  // what the last build covered
    size_t topo_vertices_ = 0;
    size_t topo_shapes_ = 0;
    double built_sah_ = 0;
    int last_depth_ = 0;
    nb::object keep_;  // keeps the NumPy arrays the view points into alive
    CudaContext* cuda_ = nullptr;
    bool cuda_dirty_ = true;
    CpuArena arena_;  // BDPT pipeline buffers on the CPU
    std::string traversal_ = "wide", traversal_device_ = "cpu", cw_note_;
    bool cw_deferred_ = false;  // attach_traversal waits for the host copy of a device-kept tree
    CwbvhBuffers<cpu::Backend> cw_, test_cw_;  // the host view's compressed tree; the trace_test hook's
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

// Parallel-primitive hooks for exact tests against NumPy's stable sort / cumsum.
template <class K>
nb::tuple radix_sort_hook(nb::ndarray<const K, nb::c_contig, nb::device::cpu> keys, In<uint32_t> values, int bits,
                          const std::string& device) {
    size_t n = keys.size();
    require(values.size() == n, "radix_sort_pairs: keys and values need the same length");
    require(bits >= 1 && bits <= (int)(8 * sizeof(K)), "radix_sort_pairs: bits out of range");
    require(device == "cpu" || device == "cuda", "device must be 'cpu' or 'cuda'");
    std::vector<K> k(keys.data(), keys.data() + n), kt(n);
    std::vector<u32> v(values.data(), values.data() + n), vt(n);
    char err[512] = {0};
    bool ok = true;
    {
        nb::gil_scoped_release nogil;
        if (device == "cpu") cpu::radix_sort_pairs(k.data(), v.data(), kt.data(), vt.data(), n, bits);
        else ok = cuda_radix_sort_pairs(k.data(), v.data(), n, bits, err, sizeof err);
    }
    if (!ok) throw std::runtime_error(std::string("CUDA: ") + err);
    return nb::make_tuple(make_array(std::move(k), {n}), make_array(std::move(v), {n}));
}

// A builder on raw boxes (N, 6: lo, hi) and centroids (N, 3), for tests and benchmarks.
nb::dict build_bvh_hook(In<float> boxes, In<float> centers, const std::string& builder, const std::string& device,
                        int radius, int morton_bits, int max_leaf, int block, int passes, int threads) {
    require(boxes.ndim() == 2 && boxes.shape(1) == 6, "boxes: expected an (N, 6) float32 array (lo, hi)");
    const size_t n = boxes.shape(0);
    const Vec3f* C = rows_of<Vec3f>(centers, 3, "centers");
    require(centers.shape(0) == n, "centers: one per box");
    require(is_bvh_builder(builder), "builder must be 'binned' or 'ploc'");
    require(device == "cpu" || device == "cuda", "device must be 'cpu' or 'cuda'");
    require(morton_bits == 30 || morton_bits == 60, "morton_bits must be 30 or 60");
    require(radius >= 1 && max_leaf >= 1, "radius and max_leaf must be >= 1");
    std::vector<BBox> b(n);
    for (size_t i = 0; i < n; ++i) {
        const float* r = boxes.data() + 6 * i;
        b[i] = BBox{{r[0], r[1], r[2]}, {r[3], r[4], r[5]}};
    }
    std::vector<u32> ids(n);
    for (size_t i = 0; i < n; ++i) ids[i] = (u32)i;
    BvhOptions o;
    o.builder = builder; o.ploc.radius = radius; o.ploc.morton_bits = morton_bits; o.cfg.max_leaf = max_leaf;
    require(block >= 1 && block <= 64, "block must be in 1..64");
    o.cfg.block = block;
    require(passes >= 0 && passes <= 64, "passes must be in 0..64");
    o.ploc.treelet_passes = passes;
    BuildResult r;
    std::string err;
    {
        nb::gil_scoped_release nogil;
        cpu::set_num_threads(threads);
        if (device == "cuda") {
            require(builder == "ploc", "the GPU builder is 'ploc'");
            CudaContext* c = cuda_create();
            char e[512] = {0};
            bool ok = c && cuda_build_bvh(c, b.data(), C, n, ids, o.cfg, o.ploc, &r, e, sizeof e);
            if (!ok) err = c ? e : "hybridgi was built without CUDA";
            cuda_destroy(c);
        } else {
            r = build_bvh(b.data(), C, n, std::move(ids), o);
        }
    }
    if (!err.empty()) throw std::runtime_error("CUDA: " + err);
    std::vector<float> raw(r.nodes.size() * 8);
    std::memcpy(raw.data(), r.nodes.data(), r.nodes.size() * sizeof(BvhNode));
    nb::dict d;
    size_t nn = r.nodes.size(), np = r.prim_index.size();
    d["nodes"] = make_array(std::move(raw), {nn, 8});
    d["prim_index"] = make_array(std::move(r.prim_index), {np});
    d["sah_cost"] = r.sah_cost;
    d["depth"] = r.depth;
    d["build_ms"] = r.build_ms;
    d["device_ms"] = r.device_ms;
    d["iterations"] = r.iterations;
    d["builder"] = r.builder;
    d["note"] = r.note;
    return d;
}

// The wide tree of a binary tree (nodes (M, 8) as bvh_arrays/build_bvh give
// them): "host" (collapse.h's FIFO walk), "cpu" (collapse_device.h on
// cpu::Backend) or "cuda" (the same kernels on the GPU). Arrays as uint32 bit
// patterns, for exact comparison: nodes (W, 64), blocks (B, 40), src (8 W).
nb::dict collapse_hook(In<float> nodes, In<uint32_t> prim_index, In<float> positions, In<uint32_t> indices, int64_t num_tris,
                       const std::string& mode, int threads) {
    require(nodes.ndim() == 2 && nodes.shape(1) == 8, "nodes: expected an (M, 8) float32 array (BvhNode rows)");
    require(indices.ndim() == 2 && indices.shape(1) == 3, "indices: expected an (T, 3) uint32 array");
    require(mode == "host" || mode == "cpu" || mode == "cuda", "mode must be 'host', 'cpu' or 'cuda'");
    const Vec3f* P = rows_of<Vec3f>(positions, 3, "positions");
    const size_t V = positions.shape(0), T = indices.shape(0), M = nodes.shape(0);
    std::vector<BvhNode> b2(M);
    std::memcpy(b2.data(), nodes.data(), M * sizeof(BvhNode));
    std::vector<u32> pi(prim_index.data(), prim_index.data() + prim_index.size());
    const u32 nt = num_tris < 0 ? (u32)T : (u32)num_tris;
    // The tree must be one the collapse can walk: children after their parent, in range; leaves in prim_index.
    for (size_t i = 0; i < M; ++i) {
        if (b2[i].is_leaf()) require((u64)b2[i].first + b2[i].count <= pi.size(), "node " + std::to_string(i) + ": leaf range out of prim_index");
        else require(b2[i].first > i && (u64)b2[i].first + 1 < M, "node " + std::to_string(i) + ": children out of range");
    }
    for (u32 id : pi) require(id >= nt || id < T, "prim_index: a triangle id out of range");
    for (size_t k = 0; k < 3 * T; ++k) require(indices.data()[k] < V, "indices: vertex index out of range");
    BvhWide w;
    double ms = 0, cpu_ms = 0;
    std::string err;
    {
        nb::gil_scoped_release nogil;
        cpu::set_num_threads(threads);
        const std::clock_t c0 = std::clock();  // process CPU time (all threads)
        auto t0 = std::chrono::steady_clock::now();
        if (mode == "host") {
            w = collapse_to_wide(b2, pi, P, indices.data(), nt);
            ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        } else if (mode == "cpu") {
            DeviceBvh<cpu::Backend> d;
            d.nodes = b2.data(); d.prim_index = pi.data(); d.num_nodes = (u32)M; d.num_prims = (u32)pi.size();
            DeviceBvhReport rep;
            const char* what = "";
            device_bvh_collapse<cpu::Backend>(d, DeviceBvhInputs{P, indices.data(), nullptr, nt, nullptr, nullptr, 0}, &rep, &what);
            ms = rep.collapse_ms;
            device_bvh_download_wide<cpu::Backend>(d, &w, &what);
        } else {
            char e[512] = {0};
            if (!cuda_collapse(b2, pi, P, V, indices.data(), T, nt, &w, &ms, e, sizeof e)) err = e;
        }
        cpu_ms = 1e3 * (double)(std::clock() - c0) / CLOCKS_PER_SEC;  // (includes the download for "cpu")
    }
    if (!err.empty()) throw std::runtime_error("CUDA: " + err);
    const size_t W = w.nodes.size(), B = w.blocks.size();
    std::vector<u32> n(W * 64), b(B * 40);
    std::memcpy(n.data(), w.nodes.data(), W * sizeof(BvhWideNode));
    std::memcpy(b.data(), w.blocks.data(), B * sizeof(TriBlock));
    nb::dict d;
    d["nodes"] = make_array(std::move(n), {W, 64});
    d["blocks"] = make_array(std::move(b), {B, 40});
    d["src"] = make_array(std::move(w.src), {8 * W});
    d["ms"] = ms;
    d["cpu_ms"] = cpu_ms;
    return d;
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
// The record may be followed by its side data records (rough_plastic).
const ComponentRecord& component_of(const In<uint8_t>& rec) {
    require(rec.size() >= sizeof(ComponentRecord) && rec.size() % sizeof(ComponentRecord) == 0,
            "component record: expected a ComponentRecord (and its side data records)");
    const auto& c = *reinterpret_cast<const ComponentRecord*>(rec.data());
    require(c.type < kComponentTypeCount, "component record: unknown type");
    require(c.type != kRoughPlastic || (c.data >= 1 && (c.data + kRoughPlasticDataRecords) * sizeof(ComponentRecord) <= rec.size()),
            "component record: rough_plastic needs its side data records after it");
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

// The BDPT vertex hooks' shading point: components as given, frame = the
// standard basis, no normal or bump map.
ShadingPoint standard_shading_point(In<uint8_t> recs) {
    static const MaterialRecord plain = [] { MaterialRecord m{}; m.normal_map = m.bump_map = m.alpha_map = -1; return m; }();
    ShadingPoint sp;
    sp.m = material_of(recs);
    sp.fr.s = {1.f, 0.f, 0.f}; sp.fr.t = {0.f, 1.f, 0.f}; sp.fr.n = {0.f, 0.f, 1.f};
    sp.ns0 = sp.fr.n;
    sp.mr = &plain;
    return sp;
}

nb::tuple bdpt_vertex_sample(In<uint8_t> recs, In<float> given_, In<float> u, bool light_mode, bool absorb) {
    ShadingPoint sp = standard_shading_point(recs);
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
        struct Fixed {
            const float* v; int k;
            float next_float() { return v[k++]; }
            Vec2f next_2d() { float a = v[k++]; return {a, v[k++]}; }
        };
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
    ShadingPoint sp = standard_shading_point(recs);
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
             "tri_material"_a, "tri_light"_a, "materials"_a, "components"_a, "textures"_a, "texels"_a, "lights"_a, "light_tris"_a,
             "shapes"_a.none() = nb::none(), "shape_data"_a.none() = nb::none(), "light_selection"_a = "uniform",
             "threads"_a = 0)
        .def("set_bvh_max_depth", &Renderer::set_bvh_max_depth, "depth"_a)
        .def("set_bvh_options", &Renderer::set_bvh_options, "builder"_a = "binned", "update"_a = "auto",
             "refit_limit"_a = 1.3f, "device"_a = "cpu", "ploc_radius"_a = 8, "morton_bits"_a = 60)
        .def("set_dirty", &Renderer::set_dirty)
        .def("upload_plan", &Renderer::upload_plan)
        .def("mark_uploaded", &Renderer::mark_uploaded,
             "Test hook: act as if the device copy were now current (what a successful CUDA upload does)")
        .def("set_camera", &Renderer::set_camera, "to_world"_a, "tan_half_x"_a, "tan_half_y"_a, "width"_a, "height"_a,
             "filter"_a = "box", "radius"_a = 0.5f, "stddev"_a = 0.5f)
        .def("reset", &Renderer::reset)
        .def("render_pass", &Renderer::render_pass, "spp"_a, "seed"_a, "max_depth"_a, "rr_depth"_a, "threads"_a = 0,
             "device"_a = "cpu", "path_flags"_a = 0u, "integrator"_a = "path", "light_length"_a = -1,
             "eye_length"_a = -1, "mis"_a = "power", "strategy"_a.none() = nb::none(), "aovs"_a = false,
             "sampler"_a = "independent")
        .def("aovs", &Renderer::aovs)
        .def("sample_light_emission", &Renderer::sample_light_emission)
        .def("light_emission_pdf", &Renderer::light_emission_pdf)
        .def("light_emission_pdf_pos", &Renderer::light_emission_pdf_pos_at, "k"_a, "p"_a, "n"_a)
        .def("bdpt_mis_check", &Renderer::bdpt_mis_check, "n"_a, "k"_a, "seed"_a = 0, "light_length"_a = -1,
             "eye_length"_a = -1, "mis"_a = "power")
        .def("image", &Renderer::image)
        .def("variance", &Renderer::variance)
        .def_prop_ro("spp", &Renderer::spp)
        .def("intersect", &Renderer::intersect)
        .def("set_traversal", &Renderer::set_traversal, "traversal"_a, "device"_a = "cpu")
        .def("trace_test", &Renderer::trace_test, "o"_a, "d"_a, "tmax"_a, "traversal"_a, "stack"_a)
        .def("cwbvh_arrays", &Renderer::cwbvh_arrays, "threads"_a = 0)
        .def("occluded", &Renderer::occluded)
        .def("surfaces", &Renderer::surfaces)
        .def("tangents", &Renderer::tangents)
        .def("bvh_arrays", &Renderer::bvh_arrays)
        .def("wide_arrays", &Renderer::wide_arrays,
             "The wide tree traversal uses as uint32 bits: nodes (W, 64), blocks (B, 40), src (8 W) (downloaded if kept on a device)")
        .def("sample_lights", &Renderer::sample_lights)
        .def("light_pdfs_along", &Renderer::light_pdfs_along)
        .def("light_samples", &Renderer::light_samples, "x"_a, "u"_a, "k"_a = -1)
        .def("light_pdfs", &Renderer::light_pdfs, "k"_a, "x"_a, "p"_a, "n"_a, "w"_a, "all_lights"_a = false)
        .def("environment", &Renderer::environment);

    m.def("brute_force_intersect", &brute_force_intersect);
    m.def("radix_sort_pairs", &radix_sort_hook<uint32_t>, "keys"_a, "values"_a, "bits"_a = 32, "device"_a = "cpu",
          "Stable radix sort of (u32 key, u32 value) pairs by the low `bits` bits on a backend (test hook)");
    m.def("radix_sort_pairs", &radix_sort_hook<uint64_t>, "keys"_a, "values"_a, "bits"_a = 64, "device"_a = "cpu",
          "Stable radix sort of (u64 key, u32 value) pairs by the low `bits` bits on a backend (test hook)");
    m.def("exclusive_scan", [](In<uint32_t> x, const std::string& device) {
        require(device == "cpu" || device == "cuda", "device must be 'cpu' or 'cuda'");
        std::vector<u32> v(x.data(), x.data() + x.size());
        u32 total = 0;
        char err[512] = {0};
        if (device == "cpu") total = cpu::exclusive_scan(v.data(), v.size());
        else if (!cuda_exclusive_scan(v.data(), v.size(), &total, err, sizeof err)) throw std::runtime_error(std::string("CUDA: ") + err);
        size_t n = v.size();
        return nb::make_tuple(make_array(std::move(v), {n}), total);
    }, "x"_a, "device"_a = "cpu", "Exclusive prefix sum of u32 on a backend (test hook): (scanned, total)");
    m.def("build_bvh", &build_bvh_hook, "boxes"_a, "centers"_a, "builder"_a = "binned", "device"_a = "cpu",
          "radius"_a = 8, "morton_bits"_a = 60, "max_leaf"_a = 8, "block"_a = 4, "passes"_a = 3, "threads"_a = 0,
          "Build a BVH over boxes (N, 6) with centroids (N, 3): dict of nodes (M, 8), prim_index, sah_cost, "
          "depth, build_ms, device_ms, iterations, builder, note (test and benchmark hook)");
    m.def("collapse_bvh", &collapse_hook, "nodes"_a, "prim_index"_a, "positions"_a, "indices"_a, "num_tris"_a = -1,
          "mode"_a = "host", "threads"_a = 0,
          "Collapse a binary tree into the wide tree: dict of nodes (W, 64), blocks (B, 40) and src (8 W) as uint32 "
          "bits, ms (test and benchmark hook; mode 'host', 'cpu' (the device code on the CPU) or 'cuda')");
    m.def("bvh_sah_cost", [](In<float> nodes) {
        require(nodes.ndim() == 2 && nodes.shape(1) == 8, "nodes: expected (M, 8)");
        std::vector<BvhNode> v(nodes.shape(0));
        std::memcpy(v.data(), nodes.data(), v.size() * sizeof(BvhNode));
        return bvh_sah_cost(v);
    }, "SAH cost of a BvhNode array (test hook)");
    m.def("sampler_points", [](const std::string& type, u64 seed, u64 pixel, u64 first, u64 count,
                               const std::string& pattern) {
        require(type == "independent" || type == "sobol", "sampler must be 'independent' or 'sobol'");
        size_t dims = 0;
        for (char c : pattern) {
            require(c == '1' || c == '2', "pattern: '1' (next_float) or '2' (next_2d) per draw");
            dims += c - '0';
        }
        std::vector<float> out(count * dims);
        for (u64 i = 0; i < count; ++i) {
            Sampler smp = make_sampler(type == "sobol" ? kSamplerSobol : kSamplerIndependent, seed, pixel, first + i);
            float* o = out.data() + i * dims;
            for (char c : pattern) {
                if (c == '1') *o++ = smp.next_float();
                else { Vec2f v = smp.next_2d(); *o++ = v.x; *o++ = v.y; }
            }
        }
        return make_array(std::move(out), {(size_t)count, dims});
    }, "type, seed, pixel, first, count, pattern: samples first..first+count-1 of one pixel, each drawing "
       "`pattern` ('1' = next_float, '2' = next_2d), as (count, dims) (test hook)");
    m.def("texture_lookup", [](In<uint8_t> rec, In<float> texels, In<float> uv) {
        require(rec.size() == sizeof(TextureRecord), "expected one TextureRecord");
        TextureView tv{reinterpret_cast<const TextureRecord*>(rec.data()), texels.data(), 1};
        require(tv.records->offset + 4ull * tv.records->width * tv.records->height <= texels.size(), "texel range");
        return map_rows(uv, 2, 4, [&](const float* a, float* o) {
            Rgba r = texture_lookup(tv, 0, {a[0], a[1]}); o[0] = r.r; o[1] = r.g; o[2] = r.b; o[3] = r.a;
        });
    }, "RGBA lookups of one texture at uv (N, 2), for tests");
    m.def("texture_gradient", [](In<uint8_t> rec, In<float> texels, In<float> uv) {
        require(rec.size() == sizeof(TextureRecord), "expected one TextureRecord");
        TextureView tv{reinterpret_cast<const TextureRecord*>(rec.data()), texels.data(), 1};
        require(tv.records->offset + 4ull * tv.records->width * tv.records->height <= texels.size(), "texel range");
        return map_rows(uv, 2, 2, [&](const float* a, float* o) {
            Vec2f g = texture_gradient_r(tv, 0, {a[0], a[1]}); o[0] = g.x; o[1] = g.y;
        });
    }, "d/d(u, v) of the first channel of one texture at uv (N, 2) (bump maps), for tests");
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
