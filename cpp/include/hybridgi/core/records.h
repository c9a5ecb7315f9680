// Flat records that the host storages write and the kernels read. Python gets
// their layouts from the core (record_layouts() in the bindings), so the two
// sides cannot drift apart.
#pragma once
#include "device.h"

namespace hg {

// ---- materials: a weighted sum of BxDF components (paper eqs. 11-16); the
// components (bsdfs/component.h, one file per type) live in their own array.
enum MaterialFlags : u32 {
    kMaterialTwoSided = 1u,
    kMaterialSelectByWeight = 2u,  // choose components by weight alone instead of eq. 16
    kMaterialAnisotropic = 4u,     // some component is anisotropic: orient the frame by dp/du
};
constexpr u32 kMaxComponents = 8;

struct MaterialRecord {
    u32 first_component;  // into SceneView::components
    u32 num_components;   // 1..kMaxComponents
    u32 flags;
    i32 normal_map;   // texture index or -1 (textures: issue #4)
    i32 bump_map;
    i32 alpha_map;
    float bump_scale;
    float reserved[9];
};
static_assert(sizeof(MaterialRecord) == 64, "MaterialRecord layout");

// ---- lights (closed set; one file per type in lights/)
enum LightType : u32 {
    kLightArea = 0, kLightPoint = 1, kLightSpot = 2, kLightDirectional = 3, kLightConstant = 4, kLightEnvmap = 5,
    kLightTypeCount
};
enum LightFlags : u32 { kLightTwoSided = 1u };

struct LightRecord {
    u32 type;
    u32 flags;
    u32 tri_offset;   // area: first entry in light_tris
    u32 tri_count;    // area: number of triangles
    float value[3];   // area, constant: radiance W/(m^2 sr); point, spot: intensity W/sr; directional: irradiance W/m^2
    float position[3];  // point, spot: world position
    float area;       // area: total surface area (filled by the core)
    u32 cdf_offset;   // area: first of tri_count+1 CDF entries (filled by the core)
    float direction[3];  // spot: beam axis; directional: direction of travel (unit, world)
    float cos_cutoff;    // spot: cosine of the cutoff angle
    float cutoff, beam;  // spot: cutoff and full-intensity angles (radians)
    u32 shape;           // shape area light: index into SceneView::shapes
    float reserved;
    float frame[9];   // envmap: to_world rotation, row-major (local y is the map's pole)
    u32 texture;      // envmap: texture index (lat-long radiance)
    u32 width, height;  // envmap: texture size (filled by the core)
};
static_assert(sizeof(LightRecord) == 128, "LightRecord layout");

// ---- integrators (closed set; one file per type in integrators/): the
// configurations of the paper's pipeline (§3, Fig. 1)
enum IntegratorType : u32 {
    kIntegratorRaycast = 0,  // primary rays + direct lighting, no secondary rays (+ AOVs)
    kIntegratorWhitted = 1,  // direct lighting + ideal reflection/refraction only
    kIntegratorPath = 2,     // the light stage switched off: unidirectional path tracing
    kIntegratorBdpt = 3,     // light and view stages: bidirectional path tracing (§2.4)
    kIntegratorTypeCount
};

// ---- camera
struct CameraRecord {
    float to_world[16];  // row-major 4x4, camera space: x left, y up, z forward
    float tan_half_x, tan_half_y;  // half-extent of the image plane at z = 1
    u32 width, height;
};

}  // namespace hg
