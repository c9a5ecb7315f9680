// The surface record at a BVH hit (SurfaceHit), for triangle meshes here and
// for the other shape kinds via shapes/surface.h; tangents, normal/bump
// perturbation, alpha cut-outs and ray offsets shared by all of them.
#pragma once
#include "../scene/scene_view.h"
#include "trace.h"
#include "../core/rng.h"

namespace hg {

struct SurfaceHit {
    Vec3f p;
    Vec3f ng;  // geometric normal, from the winding (v1 - v0) x (v2 - v0)
    Vec3f ns;  // shading normal (interpolated vertex normal, or ng)
    Vec2f uv;
    u32 prim;
    u32 material;
    i32 light;
    Vec3f dpdu, dpdv;   // shapes: from their parametrisation; meshes: on demand (mesh_uv_tangents)
    bool has_tangents;
    float eps;          // extra ray-offset distance (implicit surfaces), 0 for the default rule
};

HG_HD HG_INLINE SurfaceHit mesh_surface(const SceneView& s, const Hit& h) {
    SurfaceHit sh;
    const u32* idx = s.indices + 3 * (u64)h.prim;
    Vec3f v0, v1, v2;
    int lane;
    const TriBlock* blk = hit_block(h, &lane);
    if (blk && blk->prim[lane] == h.prim) {  // the block's copy: the same floats as positions[idx[k]]
        v0 = block_vertex(*blk, 0, lane); v1 = block_vertex(*blk, 1, lane); v2 = block_vertex(*blk, 2, lane);
    } else {
        v0 = s.positions[idx[0]]; v1 = s.positions[idx[1]]; v2 = s.positions[idx[2]];
    }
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
    sh.has_tangents = false;
    sh.eps = 0.f;
    return sh;
}

// Surface tangents of triangle prim from its uv parametrisation: dp/du and
// dp/dv (pbrt-v4 Triangle::InteractionFromIntersection). False when the uvs
// are degenerate; the caller then picks any frame.
HG_HD HG_INLINE bool mesh_uv_tangents(const SceneView& s, u32 prim, Vec3f* dpdu, Vec3f* dpdv) {
    if (!s.uvs) return false;
    const u32* idx = s.indices + 3 * (u64)prim;
    Vec3f p0 = s.positions[idx[0]], p1 = s.positions[idx[1]], p2 = s.positions[idx[2]];
    Vec2f a = s.uvs[idx[0]], b = s.uvs[idx[1]], c = s.uvs[idx[2]];
    float du1 = b.x - a.x, dv1 = b.y - a.y, du2 = c.x - a.x, dv2 = c.y - a.y;
    float det = du1 * dv2 - dv1 * du2;
    if (fabsf(det) < 1e-12f) return false;
    float inv = 1.f / det;
    Vec3f e1 = p1 - p0, e2 = p2 - p0;
    *dpdu = (e1 * dv2 - e2 * dv1) * inv;
    *dpdv = (e2 * du1 - e1 * du2) * inv;
    return true;
}

// dp/du and dp/dv at a surface hit, whatever its kind.
HG_HD HG_INLINE bool surface_tangents(const SceneView& s, const SurfaceHit& sh, Vec3f* dpdu, Vec3f* dpdv) {
    if (sh.has_tangents) { *dpdu = sh.dpdu; *dpdv = sh.dpdv; return true; }
    if (is_shape_prim(sh.prim)) return false;
    return mesh_uv_tangents(s, sh.prim, dpdu, dpdv);
}

// Shading normal perturbed by a material's normal map (tangent-space RGB in
// [0, 1] -> 2 rgb - 1 in the frame (dp/du, n x dp/du, n), as Mitsuba 3's
// `normalmap`) or bump map (height h in the first channel: n' = dp/du' x dp/dv'
// with the tangents' normal parts replaced by the height gradient,
// dp/du' = dp/du + n (h_u - n.dp/du), h_u the exact derivative of the filtered
// texture, scaled by bump_scale; as Mitsuba 3's `bumpmap`). With
// kMaterialFlipInvalidNormals a perturbed normal that faces away from wo (the
// direction to the viewer) is mirrored about n, as Mitsuba 3 does by default
// (Schüssler et al. 2017, "Microfacet-based normal mapping for robust Monte
// Carlo path tracing").
HG_HD HG_INLINE Vec3f perturbed_normal(const SceneView& s, const MaterialRecord& m, const SurfaceHit& sh, Vec3f ns,
                                       Vec3f wo) {
    const Vec2f uv = sh.uv;
    if (m.normal_map < 0 && m.bump_map < 0) return ns;
    Vec3f dpdu, dpdv;
    if (!surface_tangents(s, sh, &dpdu, &dpdv)) return ns;
    Vec3f t = dpdu - ns * dot(ns, dpdu);
    float tl = length(t);
    if (!(tl > 0.f)) return ns;
    t = t / tl;
    Vec3f b = cross(ns, t);
    Vec3f n = ns;
    if (m.normal_map >= 0) {
        Rgba c = texture_lookup(s.textures, (u32)m.normal_map, uv);
        n = t * (2.f * c.r - 1.f) + b * (2.f * c.g - 1.f) + ns * (2.f * c.b - 1.f);
    } else {
        Vec2f g = texture_gradient_r(s.textures, (u32)m.bump_map, uv);
        Vec3f pu = dpdu + ns * (g.x * m.bump_scale - dot(ns, dpdu));
        Vec3f pv = dpdv + ns * (g.y * m.bump_scale - dot(ns, dpdv));
        n = cross(pu, pv);
        if (dot(n, ns) < 0.f) n = -n;
    }
    float l = length(n);
    if (!(l > 0.f)) return ns;
    n = n / l;
    if ((m.flags & kMaterialFlipInvalidNormals) && dot(wo, ns) * dot(wo, n) <= 0.f)
        n = ns * (2.f * dot(n, ns)) - n;  // (-x, -y, z) in the frame of ns
    return n;
}

// Factor on the BSDF towards wi at a point with a perturbed shading normal ns
// (ns0: the unperturbed one): 0 unless wi lies on the same side of both (as
// Mitsuba 3's bump/normal maps), times, with kMaterialShadowTerminator, the
// microfacet shadowing term of Conty Estevez et al. 2019 ("A Microfacet-Based
// Shadowing Function to Solve the Bump Terminator Problem", Ray Tracing Gems
// ch. 12) that Mitsuba 3 applies by default.
HG_HD HG_INLINE float perturbed_normal_factor(const MaterialRecord& m, Vec3f ns0, Vec3f ns, Vec3f wi) {
    if (m.normal_map < 0 && m.bump_map < 0) return 1.f;
    float c0 = dot(wi, ns0);
    if (c0 * dot(wi, ns) <= 0.f) return 0.f;
    if (!(m.flags & kMaterialShadowTerminator)) return 1.f;
    float cn2 = sqr(dot(ns, ns0));
    float a2 = minf(0.125f * maxf(0.f, 1.f - cn2) / maxf(cn2, 1e-12f), 1.f);  // 0.125 tan^2 of the tilt
    float tw2 = maxf(0.f, 1.f - c0 * c0) / maxf(c0 * c0, 1e-12f);
    return 2.f / (1.f + sqrtf(1.f + a2 * tw2));
}

// uv at barycentrics (b1, b2) of triangle prim (barycentrics when the mesh has no uvs).
HG_HD HG_INLINE Vec2f mesh_uv(const SceneView& s, u32 prim, float b1, float b2) {
    if (!s.uvs) return {b1, b2};
    const u32* idx = s.indices + 3 * (u64)prim;
    Vec2f a = s.uvs[idx[0]], b = s.uvs[idx[1]], c = s.uvs[idx[2]];
    float b0 = 1.f - b1 - b2;
    return {a.x * b0 + b.x * b1 + c.x * b2, a.y * b0 + b.y * b1 + c.y * b2};
}

// Alpha cut-outs (a material's alpha_map): a hit is kept with probability
// alpha, decided by a hash of the ray and the triangle so that the decision is
// the same whenever the same ray meets the same point (stochastic alpha test,
// as in pbrt-v4); alpha 0 and 1 are exact.
struct AlphaFilter {
    const SceneView* s;
    u32 ray_hash;
    HG_HD HG_INLINE bool operator()(u32 prim, float b1, float b2) const {
        if (!s->any_alpha) return true;
        const bool shape = is_shape_prim(prim);
        const u32 mi = shape ? s->bvh.shapes[s->bvh.shape_prims[prim & ~kShapePrimBit].shape].material : s->tri_material[prim];
        const MaterialRecord& m = s->materials[mi];
        if (m.alpha_map < 0) return true;
        Vec2f uv = shape ? Vec2f{b1, b2} : mesh_uv(*s, prim, b1, b2);  // shapes report their uv in (b1, b2)
        float a = texture_lookup(s->textures, (u32)m.alpha_map, uv).a;
        if (a >= 1.f) return true;
        if (a <= 0.f) return false;
        u32 h = (u32)mix64(((u64)ray_hash << 32) | prim);
        return (float)(h >> 8) * 0x1p-24f < a;
    }
};

HG_HD HG_INLINE u32 hash_ray(const Ray& r) {
    u32 bits[6];
    __builtin_memcpy(bits, &r.o, 12);
    __builtin_memcpy(bits + 3, &r.d, 12);
    u64 h = 0x9E3779B97F4A7C15ull;
    for (int i = 0; i < 6; ++i) h = mix64(h ^ bits[i]);
    return (u32)h;
}

// Offset a ray origin off the surface along the geometric normal, towards the
// side the ray leaves by; the offset scales with |p| so float spacing is
// covered (same rule as Mitsuba 3's offset_p).
constexpr float kRayEpsilon = 8.940697e-05f;  // 2^-24 * 1500
constexpr float kShadowEpsilon = kRayEpsilon * 10.f;

HG_HD HG_INLINE Vec3f offset_origin(Vec3f p, Vec3f ng, Vec3f d, float extra = 0.f) {
    float mag = (1.f + max_component(vabs(p))) * kRayEpsilon + extra;
    return p + ng * (dot(ng, d) >= 0.f ? mag : -mag);
}
HG_HD HG_INLINE Vec3f offset_origin(const SurfaceHit& sh, Vec3f d) { return offset_origin(sh.p, sh.ng, d, sh.eps); }
// The unbounded ray leaving surface point sh along d.
HG_HD HG_INLINE Ray spawn_ray(const SurfaceHit& sh, Vec3f d) {
    Ray r;
    r.o = offset_origin(sh, d);
    r.d = d;
    r.tmax = kInf;
    return r;
}

}  // namespace hg
