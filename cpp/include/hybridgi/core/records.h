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
enum LightFlags : u32 { kLightTwoSided = 1u, kLightSunUniform = 2u /* sky: uniform sun disk */ };

// value: area, shape, constant: radiance W/(m^2 sr); point, spot: intensity W/sr;
// directional: irradiance W/m^2. sky (lights/sky.h): value = ground albedo,
// position = (turbidity, sky_scale, sun_scale), direction = unit sun direction in
// the light's frame (+z the zenith), cutoff = the sun's half aperture (radians),
// frame = to_world; cdf_offset = its data block (filled by the core).
#define HG_LIGHT_RECORD_FIELDS(F, H)                                                             \
    F(u32, type, 1)                                                                              \
    F(u32, flags, 1)                                                                             \
    F(u32, tri_offset, 1)   /* area (triangle meshes): first entry in light_tris */              \
    F(u32, tri_count, 1)    /* area: number of triangles */                                      \
    F(float, value, 3)                                                                           \
    F(float, position, 3)   /* point, spot: world position */                                    \
    F(float, area, 1)       /* area, shape: total surface area (filled by the core) */           \
    F(u32, cdf_offset, 1)   /* area: first of tri_count+1 CDF entries (filled by the core) */    \
    F(float, direction, 3)  /* spot: beam axis; directional: direction of travel (unit, world) */ \
    F(float, cos_cutoff, 1) /* spot: cosine of the cutoff angle */                               \
    F(float, cutoff, 1)     /* spot: cutoff and full-intensity angles (radians) */               \
    F(float, beam, 1)                                                                            \
    F(u32, shape, 1)        /* shape area light: index into SceneView::shapes */                 \
    H(float, reserved, 1)                                                                        \
    F(float, frame, 9)      /* envmap: to_world rotation, row-major (local y is the map's pole) */ \
    F(u32, texture, 1)      /* envmap: texture index (lat-long radiance) */                      \
    H(u32, width, 1)        /* envmap: texture size; sky: sampling table size (the core) */       \
    H(u32, height, 1)
struct LightRecord { HG_LIGHT_RECORD_FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER) };
static_assert(sizeof(LightRecord) == 128, "LightRecord layout");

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
