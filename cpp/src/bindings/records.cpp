// Record layouts for Python: sizes and field offsets of the flat records
// (core/records.h and friends), from which the storages build their NumPy
// dtypes, plus the type-name tables and flag constants.
#include "bindings/common.h"
#include "hybridgi/bsdfs/components.h"
#include "hybridgi/bvh/traverse.h"
#include "hybridgi/integrators/common.h"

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

nb::dict record_layouts() {
    nb::dict d;
    HG_LAYOUT(d, MaterialRecord, HG_MATERIAL_RECORD_FIELDS)
    HG_LAYOUT(d, LightRecord, HG_LIGHT_RECORD_FIELDS)
    HG_LAYOUT(d, ComponentRecord, HG_COMPONENT_RECORD_FIELDS)
    HG_LAYOUT(d, TextureRecord, HG_TEXTURE_RECORD_FIELDS)
    HG_LAYOUT(d, ShapeRecord, HG_SHAPE_RECORD_FIELDS)
    // The type-name tables and flag constants (the name -> tag registries replace these).
    nb::dict shp;
    shp["sphere"] = (u32)kShapeSphere;
    shp["disk"] = (u32)kShapeDisk;
    shp["rectangle"] = (u32)kShapeRectangle;
    shp["cylinder"] = (u32)kShapeCylinder;
    shp["bezier"] = (u32)kShapeBezier;
    shp["quadric"] = (u32)kShapeQuadric;
    shp["isosurface"] = (u32)kShapeIsosurface;
    shp["sdf"] = (u32)kShapeSdf;
    shp["julia"] = (u32)kShapeJulia;
    shp["mandelbulb"] = (u32)kShapeMandelbulb;
    d["shapes"] = shp;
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
    comp["plastic"] = (u32)kPlastic;
    comp["rough_plastic"] = (u32)kRoughPlastic;
    comp["thin_dielectric"] = (u32)kThinDielectric;
    d["components"] = comp;
    nb::dict integ;  // name -> IntegratorType, in tag order
    for (u32 t = 0; t < kIntegratorTypeCount; ++t) integ[kIntegratorNames[t]] = t;
    d["integrators"] = integ;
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
    consts["LIGHT_AREA"] = (u32)kLightArea;
    consts["LIGHT_POINT"] = (u32)kLightPoint;
    consts["LIGHT_SPOT"] = (u32)kLightSpot;
    consts["LIGHT_DIRECTIONAL"] = (u32)kLightDirectional;
    consts["LIGHT_CONSTANT"] = (u32)kLightConstant;
    consts["LIGHT_ENVMAP"] = (u32)kLightEnvmap;
    consts["LIGHT_SHAPE"] = (u32)kLightShape;
    consts["SHAPE_FLIP_NORMALS"] = (u32)kShapeFlipNormals;
    consts["SHAPE_PRIM_BIT"] = kShapePrimBit;
    consts["LIGHT_SKY"] = (u32)kLightSky;
    consts["LIGHT_SUN_UNIFORM"] = (u32)kLightSunUniform;
    consts["MATERIAL_TWO_SIDED"] = (u32)kMaterialTwoSided;
    consts["LIGHT_TWO_SIDED"] = (u32)kLightTwoSided;
    consts["FREED_TRIANGLE"] = 0xffffffffu;
    d["constants"] = consts;
    return d;
}

}  // namespace

void bind_records(nb::module_& m) { m.def("record_layouts", &record_layouts); }

}  // namespace hg::bind
