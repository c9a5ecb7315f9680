// Everything a kernel sees of the scene: non-owning pointers into the flat
// arrays written by the host storages (plus the BVH and the light CDFs the
// core derives from them). Plain data, valid on the backend it was made for.
#pragma once
#include "../bsdfs/component.h"
#include "../bvh/node.h"
#include "../core/distribution.h"
#include "../core/records.h"
#include "../media/medium.h"
#include "../textures/texture.h"

namespace hg {

struct SceneView {
    const Vec3f* positions;  // world space, flattened per node (paper §3.1.1)
    const Vec3f* normals;    // nullable; a zero normal means "use the face normal"
    const Vec2f* uvs;        // nullable
    const u32* indices;      // 3 per triangle
    const u32* tri_material;
    const i32* tri_light;    // light index or -1
    u32 num_tris;
    const MaterialRecord* materials;
    u32 num_materials;
    const ComponentRecord* components;
    u32 num_components;
    TextureView textures;
    u32 any_alpha;  // some material has an alpha_map: traversal must test cut-outs
    u32 any_null;   // some material is null (kMaterialNull): volpath's shadow rays must pass it
    i32 env_light;  // the constant environment light, or -1: what escaping rays see
    const LightRecord* lights;
    u32 num_lights;
    const u32* light_tris;       // triangles of each area light (LightRecord::tri_offset)
    const float* light_tri_cdf;  // per area light, tri_count + 1 entries
    DiscreteView light_select;   // p_L(k), eq. 7
    Vec3f scene_center;  // bounding sphere of the geometry: where light paths from
    float scene_radius;  // infinite and directional lights start (a disk facing the scene)
    BvhView bvh;
    // Participating media (media/medium.h; docs/media.md): records and grids, and the medium
    // the camera sits in (-1: vacuum). Boundaries are per material (kMaterialMediumInterface).
    MediaView media;
    i32 camera_medium;
};

}  // namespace hg
