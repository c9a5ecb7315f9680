// Triangle-mesh shape: the surface record at a BVH hit.
#pragma once
#include "../scene/scene_view.h"
#include "../bvh/traverse.h"

namespace hg {

struct SurfaceHit {
    Vec3f p;
    Vec3f ng;  // geometric normal, from the winding (v1 - v0) x (v2 - v0)
    Vec3f ns;  // shading normal (interpolated vertex normal, or ng)
    Vec2f uv;
    u32 prim;
    u32 material;
    i32 light;
};

HG_HD HG_INLINE SurfaceHit mesh_surface(const SceneView& s, const Hit& h) {
    SurfaceHit sh;
    const u32* idx = s.indices + 3 * (u64)h.prim;
    Vec3f v0 = s.positions[idx[0]], v1 = s.positions[idx[1]], v2 = s.positions[idx[2]];
    float b0 = 1.f - h.b1 - h.b2;
    sh.p = v0 * b0 + v1 * h.b1 + v2 * h.b2;  // on the surface, not o + t d: less drift
    sh.ng = normalize(cross(v1 - v0, v2 - v0));
    sh.ns = sh.ng;
    if (s.normals) {
        Vec3f n = s.normals[idx[0]] * b0 + s.normals[idx[1]] * h.b1 + s.normals[idx[2]] * h.b2;
        float l = length(n);
        if (l > 0.f) sh.ns = n / l;
    }
    sh.uv = {h.b1, h.b2};
    if (s.uvs) {
        Vec2f a = s.uvs[idx[0]], b = s.uvs[idx[1]], c = s.uvs[idx[2]];
        sh.uv = {a.x * b0 + b.x * h.b1 + c.x * h.b2, a.y * b0 + b.y * h.b1 + c.y * h.b2};
    }
    sh.prim = h.prim;
    sh.material = s.tri_material[h.prim];
    sh.light = s.tri_light[h.prim];
    return sh;
}

// Offset a ray origin off the surface along the geometric normal, towards the
// side the ray leaves by; the offset scales with |p| so float spacing is
// covered (same rule as Mitsuba 3's offset_p).
constexpr float kRayEpsilon = 8.940697e-05f;  // 2^-24 * 1500
constexpr float kShadowEpsilon = kRayEpsilon * 10.f;

HG_HD HG_INLINE Vec3f offset_origin(Vec3f p, Vec3f ng, Vec3f d) {
    float mag = (1.f + max_component(vabs(p))) * kRayEpsilon;
    return p + ng * (dot(ng, d) >= 0.f ? mag : -mag);
}

}  // namespace hg
