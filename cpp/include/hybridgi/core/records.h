// Flat records that the host storages write and the kernels read. Python gets
// their layouts from the core (record_layouts() in the bindings), so the two
// sides cannot drift apart.
#pragma once
#include "device.h"

namespace hg {

// ---- materials (closed set; one file per type in bsdfs/)
enum BsdfType : u32 { kBsdfDiffuse = 0, kBsdfTypeCount };
enum MaterialFlags : u32 { kMaterialTwoSided = 1u };

struct MaterialRecord {
    u32 type;
    u32 flags;
    float reflectance[3];
    float params[11];  // reserved for the later BxDF set (issue #4)
};
static_assert(sizeof(MaterialRecord) == 64, "MaterialRecord layout");

// ---- lights (closed set; one file per type in lights/)
enum LightType : u32 { kLightArea = 0, kLightPoint = 1, kLightTypeCount };
enum LightFlags : u32 { kLightTwoSided = 1u };

struct LightRecord {
    u32 type;
    u32 flags;
    u32 tri_offset;   // area: first entry in light_tris
    u32 tri_count;    // area: number of triangles
    float value[3];   // area: radiance W/(m^2 sr); point: intensity W/sr
    float position[3];  // point: world position
    float area;       // area: total surface area (filled by the core)
    u32 cdf_offset;   // area: first of tri_count+1 CDF entries (filled by the core)
    float reserved[4];
};
static_assert(sizeof(LightRecord) == 64, "LightRecord layout");

// ---- camera
struct CameraRecord {
    float to_world[16];  // row-major 4x4, camera space: x left, y up, z forward
    float tan_half_x, tan_half_y;  // half-extent of the image plane at z = 1
    u32 width, height;
};

}  // namespace hg
