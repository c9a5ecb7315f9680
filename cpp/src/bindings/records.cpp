// Record layouts for Python: sizes and field offsets of the flat records
// (core/records.h and friends), from which the storages build their NumPy
// dtypes, plus the type-name tables and flag constants.
#include <cctype>
#include "bindings/common.h"
#include "bindings/options.h"
#include "hybridgi/bsdfs/components.h"
#include "hybridgi/bvh/traverse.h"
#include "hybridgi/integrators/bdpt.h"
#include "hybridgi/integrators/common.h"
#include "hybridgi/media/media.h"
#include "hybridgi/lights/light.h"

namespace hg::bind {

namespace {

// NumPy's format code of a field type.
template <class T> constexpr const char* numpy_format();
template <> constexpr const char* numpy_format<u32>() { return "u4"; }
template <> constexpr const char* numpy_format<i32>() { return "i4"; }
template <> constexpr const char* numpy_format<u64>() { return "u8"; }
template <> constexpr const char* numpy_format<float>() { return "f4"; }

// (size, [(name, offset, format, count), ...]) of record R from its field list
// (core/record_fields.h): the F fields, in declaration order.
#define HG_LAYOUT_FIELD(T, name, n) fields.append(nb::make_tuple(#name, offsetof(R, name), numpy_format<T>(), (size_t)(n)));
#define HG_LAYOUT_SKIP(T, name, n)
#define HG_LAYOUT(d, Record, FIELDS)                \
    {                                               \
        using R = Record;                           \
        nb::list fields;                            \
        FIELDS(HG_LAYOUT_FIELD, HG_LAYOUT_SKIP)     \
        d[#Record] = nb::make_tuple(sizeof(R), fields); \
    }

// Each type's payload (lights/<name>.h, media/<name>.h) by its registered name: offsets within
// the record's payload words. Of<tag>::type is the type (LightOf, MediumOf), names its name table.
template <template <u32> class Of, class Names, u32... T>
nb::dict payload_layouts(const Names& names, std::integer_sequence<u32, T...>) {
    nb::dict d;
    auto one = [&](auto tag) {
        using P = typename Of<decltype(tag)::value>::type::Payload;
        nb::list fields;
        P::visit_fields([&](const char* name, size_t offset, auto* type, size_t n) {
            fields.append(nb::make_tuple(name, offset, numpy_format<std::remove_pointer_t<decltype(type)>>(), n));
        });
        d[names[decltype(tag)::value].name] = nb::make_tuple(sizeof(P), fields);
    };
    (one(std::integral_constant<u32, T>{}), ...);
    return d;
}

nb::dict record_layouts() {
    nb::dict d;
    HG_LAYOUT(d, MaterialRecord, HG_MATERIAL_RECORD_FIELDS)
    HG_LAYOUT(d, LightRecord, HG_LIGHT_RECORD_FIELDS)
    HG_LAYOUT(d, ComponentRecord, HG_COMPONENT_RECORD_FIELDS)
    HG_LAYOUT(d, TextureRecord, HG_TEXTURE_RECORD_FIELDS)
    HG_LAYOUT(d, ShapeRecord, HG_SHAPE_RECORD_FIELDS)
    HG_LAYOUT(d, MediumRecord, HG_MEDIUM_RECORD_FIELDS)
    HG_LAYOUT(d, PhaseRecord, HG_PHASE_RECORD_FIELDS)
    d["light_payloads"] = payload_layouts<LightOf>(kLightNames, std::make_integer_sequence<u32, kLightTypeCount>{});
    d["medium_payloads"] = payload_layouts<MediumOf>(kMediumNames, std::make_integer_sequence<u32, kMediumTypeCount>{});
    // name -> tag of each closed set, from the generated tables (core/type_registry.h)
    auto names = [](const auto& table) {
        nb::dict t;
        for (const TypeName& e : table) t[e.name] = e.tag;
        return t;
    };
    d["shapes"] = names(kShapeNames);
    d["components"] = names(kComponentNames);
    {   // the component types that declare kReflectionOnly (bsdfs/components.h): NEE culls below their plane
        nb::list r;
        for (const TypeName& e : kComponentNames)
            if ((kReflectionOnlyComponents >> e.tag) & 1u) r.append(e.name);
        d["reflection_only_components"] = r;
    }
    d["lights"] = names(kLightNames);
    d["integrators"] = names(kIntegratorNames);
    // the renderer's named options (bindings/options.h): what Python checks user input against
    auto options = [](const auto& table) {
        nb::list t;
        for (const OptionName& e : table) t.append(e.name);
        return t;
    };
    nb::dict opts;
    opts["filter"] = options(kFilterOptions);
    opts["mis"] = options(kMisOptions);
    opts["sampler"] = options(kSamplerOptions);
    opts["light_selection"] = options(kLightSelectionOptions);
    opts["bvh_builder"] = options(kBvhBuilderOptions);
    opts["bvh_update"] = options(kBvhUpdateOptions);
    opts["bvh_traversal"] = options(kTraversalOptions);
    d["options"] = opts;
    d["phases"] = names(kPhaseNames);
    d["media"] = names(kMediumNames);
    nb::dict consts;
    consts["MAX_COMPONENTS"] = kMaxComponents;
    consts["BDPT_MAX_DEPTH"] = kBdptMaxDepth;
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
    consts["MATERIAL_MEDIUM_INTERFACE"] = (u32)kMaterialMediumInterface;
    consts["MATERIAL_NULL"] = (u32)kMaterialNull;
    consts["COMPONENT_BECKMANN"] = (u32)kComponentBeckmann;
    consts["COMPONENT_NONLINEAR"] = (u32)kComponentNonlinear;
    consts["COMPONENT_SIDE_DATA"] = (u32)kComponentSideData;
    consts["COMPONENT_TEXTURED_PARAMS"] = (u32)kComponentTexturedParams;
    consts["COMPONENT_RESOLVED"] = (u32)kComponentResolved;
    consts["COMPONENT_WEIGHT_FACTOR"] = (u32)kComponentWeightFactor;
    consts["BINDING_WEIGHT"] = kBindingWeight;
    consts["MAX_TEXTURED_COMPONENTS"] = kMaxTexturedComponents;
    consts["BINDINGS_PER_RECORD"] = kBindingsPerRecord;
    consts["ROUGH_PLASTIC_DATA_RECORDS"] = kRoughPlasticDataRecords;
    consts["SHAPE_FLIP_NORMALS"] = (u32)kShapeFlipNormals;
    consts["SHAPE_PRIM_BIT"] = kShapePrimBit;
    consts["LIGHT_SUN_UNIFORM"] = (u32)kLightSunUniform;
    consts["MATERIAL_TWO_SIDED"] = (u32)kMaterialTwoSided;
    consts["LIGHT_TWO_SIDED"] = (u32)kLightTwoSided;
    consts["FREED_TRIANGLE"] = 0xffffffffu;
    consts["MEDIUM_EMISSIVE"] = (u32)kMediumEmissive;
    consts["MEDIUM_ALBEDO_GRID"] = (u32)kMediumAlbedoGrid;
    consts["MEDIUM_EMISSION_GRID"] = (u32)kMediumEmissionGrid;
    for (const TypeName& e : kLightNames) {  // LIGHT_AREA, LIGHT_POINT, ...: what the light storage writes
        std::string k = "LIGHT_";
        for (const char* c = e.name; *c; ++c) k += (char)std::toupper((unsigned char)*c);
        consts[k.c_str()] = e.tag;
    }
    d["constants"] = consts;
    return d;
}

}  // namespace

void bind_records(nb::module_& m) { m.def("record_layouts", &record_layouts); }

}  // namespace hg::bind
