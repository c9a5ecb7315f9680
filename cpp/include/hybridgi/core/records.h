// Flat records that the host storages write and the kernels read. Python gets
// their layouts from the core (record_layouts() in the bindings), so the two
// sides cannot drift apart.
#pragma once
#include "device.h"
// The shape, light and integrator enums: generated from the HG_REGISTER lines of their files.
#include "hybridgi/generated/integrator_types.h"
#include "hybridgi/generated/light_types.h"
#include "hybridgi/generated/shape_types.h"
#include "record_fields.h"

namespace hg {

// ---- materials: a weighted sum of BxDF components (paper eqs. 11-16); the
// components (bsdfs/component.h, one file per type) live in their own array.
enum MaterialFlags : u32 {
    kMaterialTwoSided = 1u,
    kMaterialSelectByWeight = 2u,  // choose components by weight alone instead of eq. 16
    kMaterialAnisotropic = 4u,     // some component is anisotropic: orient the frame by dp/du
    kMaterialFlipInvalidNormals = 8u,  // normal/bump maps: mirror perturbed normals facing away (shapes/mesh.h)
    kMaterialShadowTerminator = 16u,   // normal/bump maps: Conty Estevez et al.'s terminator term (shapes/mesh.h)
    kMaterialMediumInterface = 32u,    // a medium boundary: crossing it enters medium_interior / medium_exterior
    kMaterialNull = 64u,               // only `null` components: index-matched, rays pass unchanged (volpath skips it)
};
constexpr u32 kMaxComponents = 8;

#define HG_MATERIAL_RECORD_FIELDS(F, H)                                      \
    F(u32, first_component, 1) /* into SceneView::components */             \
    F(u32, num_components, 1)  /* 1..kMaxComponents */                      \
    F(u32, flags, 1)                                                         \
    F(i32, normal_map, 1)      /* texture index or -1 (textures: issue #4) */ \
    F(i32, bump_map, 1)                                                      \
    F(i32, alpha_map, 1)                                                     \
    F(float, bump_scale, 1)                                                  \
    F(i32, medium_interior, 1) /* with kMaterialMediumInterface: MediaView index, -1 vacuum */ \
    F(i32, medium_exterior, 1) /* (interior: the side opposite the geometric normal) */ \
    H(float, reserved, 7)
struct MaterialRecord { HG_MATERIAL_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(MaterialRecord) == 64, "MaterialRecord layout");

// ---- non-triangle shapes (paper §3.1.3; closed set, one file per kind in shapes/).
// Each is a canonical object (unit sphere, unit disk, ...) placed by an affine
// to_world; the node transform and the kernel's own parameters (center,
// radius, ...) are folded into it on the host. Rays are intersected in object
// space, so ellipsoids and other affine images come for free.
enum ShapeFlags : u32 {
    kShapeFlipNormals = 1u,  // the outward normal points into the object (Mitsuba's flip_normals)
    kShapeSimilarity = 2u,   // to_world is a rotation, uniform scale and translation (set by the core)
};

#define HG_SHAPE_RECORD_FIELDS(F, H)                                                  \
    F(u32, type, 1)                                                                   \
    F(u32, material, 1)                                                               \
    F(i32, light, 1)        /* light index or -1 */                                   \
    F(u32, flags, 1)                                                                  \
    F(float, to_world, 12)  /* object -> world, 3x4 row-major */                      \
    F(float, to_object, 12) /* world -> object (the inverse) */                       \
    F(float, p, 8)          /* per-kind parameters (see the kind's file) */           \
    F(u32, data_offset, 1)  /* per-kind float data in SceneView::shape_data */        \
    F(u32, data_count, 1)                                                             \
    H(u32, prim_offset, 1)  /* this shape's BVH primitives in shape_prims (the core) */ \
    H(u32, prim_count, 1)
struct ShapeRecord { HG_SHAPE_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(ShapeRecord) == 160, "ShapeRecord layout");

// One BVH primitive of a shape: a kind may split itself into several (patches
// of a Bezier surface, bricks of a volume); `sub` is the kind's own index.
struct ShapePrim {
    u32 shape;
    u32 sub;
};

// ---- lights (closed set; one file per type in lights/)
enum LightFlags : u32 { kLightTwoSided = 1u /* area, shape */, kLightSunUniform = 2u /* sky: uniform sun disk */ };

// A light record is a common header (type, flags) and the type's payload: the
// fields its own file declares once (HG_LIGHT_PAYLOAD in lights/<name>.h), with
// names that say what they are; no field is shared between types. Python writes
// the payload by those names (record_layouts()["light_payloads"][name]).
constexpr u32 kLightPayloadWords = 30;
#define HG_LIGHT_RECORD_FIELDS(F, H)                                                          \
    F(u32, type, 1)                                                                           \
    F(u32, flags, 1)                                                                          \
    F(u32, payload, kLightPayloadWords) /* the type's payload struct (lights/<name>.h) */
struct LightRecord { HG_LIGHT_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(LightRecord) == 128, "LightRecord layout");

// A light type's payload struct from its field list, checked to fit the record.
#define HG_LIGHT_PAYLOAD(Name, FIELDS)                                                           \
    HG_RECORD_STRUCT(Name, FIELDS);                                                              \
    static_assert(sizeof(Name) <= sizeof(LightRecord::payload) && alignof(Name) <= alignof(u32), \
                  #Name ": the payload does not fit LightRecord::payload (grow kLightPayloadWords)")

// The payload of type P out of a record (and, on the host, back into it). A copy, not a
// cast, so no aliasing rule is broken; compilers fold it into loads of the fields used.
template <class P> HG_HD HG_INLINE P light_payload(const LightRecord& l) {
    P p;
    __builtin_memcpy(&p, l.payload, sizeof(P));
    return p;
}
template <class P> HG_HD HG_INLINE void set_light_payload(LightRecord& l, const P& p) {
    __builtin_memcpy(l.payload, &p, sizeof(P));
}

// ---- integrators (closed set; one file per type in integrators/): the
// configurations of the paper's pipeline (§3, Fig. 1)

// ---- camera
enum FilterType : u32 { kFilterBox = 0, kFilterTent = 1, kFilterGaussian = 2 };

struct CameraRecord {
    float to_world[16];  // row-major 4x4, camera space: x left, y up, z forward
    float tan_half_x, tan_half_y;  // half-extent of the image plane at z = 1
    u32 width, height;
    u32 filter;           // FilterType (camera/filter.h)
    float filter_radius;  // pixels
    float filter_stddev;  // gaussian
    float filter_norm;    // gaussian: Z_g / Z_f per axis (set by the core)
};

}  // namespace hg
