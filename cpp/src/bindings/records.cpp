// Record layouts for Python: sizes and field offsets of the flat records
// (core/records.h and friends), from which the storages build their NumPy
// dtypes, plus the type-name tables and flag constants.
#include "bindings/common.h"
#include "hybridgi/bsdfs/components.h"
#include "hybridgi/bvh/traverse.h"
#include "hybridgi/integrators/common.h"

namespace hg::bind {

namespace {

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
