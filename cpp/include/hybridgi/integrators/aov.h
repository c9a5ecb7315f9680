// The auxiliary buffers (AOVs) of every integrator, as Open Image Denoise wants them for its RT
// filter (OIDN 2.x documentation, RenderKit/oidn doc/api.md, "RT" filter, "Albedo" and "Normal"):
// features of the first diffuse or glossy (non-delta) surface, found by following perfect specular
// (delta) paths through mirrors and glass from the camera ray; for a delta dielectric the Fresnel
// blend of the reflected and transmitted albedos (here by sampling the Fresnel choice, averaged
// over the pixel's samples like the image); albedo in [0, 1] (the reflectance, not the radiance);
// normals the world-space shading normals with normal maps applied, values in [-1, 1].
// OIDN does not say what a pixel with no surface gets: a ray that escapes (directly or after delta
// bounces) records albedo 0 and normal 0 (no surface, no reflectance; OIDN takes normals of any
// length in [-1, 1]). An emitter is a surface like any other: its material's albedo (emission is
// illumination, which the albedo leaves out). Null (index-matched) boundaries are crossed without a
// vertex and alpha cut-outs filtered as every integrator does; media are passed through (the walk
// sees surfaces only: no attenuation, no medium vertex). docs/integrators.md, "AOVs".
//
// The walk runs after the integrator's radiance() on the same camera ray, with its own random stream
// (kAuxSeedSalt), so the image is bit-identical with AOVs on or off.
#pragma once
#include "common.h"
#include "volpath.h"  // kMaxNullCrossings

namespace hg {

constexpr u32 kAuxMaxDeltaBounces = 16;        // delta vertices followed before giving up (see aux_walk)
constexpr u64 kAuxSeedSalt = 0x6175782d616f76ull;  // "aux-aov": the walk's random stream, apart from the image's

// The seed of the aux walk's sampler for a pass seed (streams keyed by (seed, pixel, sample) as the image's).
HG_HD HG_INLINE u64 aux_seed(u64 seed) { return mix64(seed ^ kAuxSeedSalt); }

// One camera sample's auxiliary features: what the walk below records.
//   depth: distance along the unit primary ray to its first (non-null) surface, 0 where it escapes;
//   normal: shading normal (world, normal/bump maps applied) of the first non-delta vertex, turned to
//           face the ray that reached it; 0 where the walk escapes;
//   albedo: throughput of the delta chain times one BSDF sample's weight f cos / pdf at that vertex.
// The weight is the sampled component's alpha_i f_i cos / (q_i p_i) (bsdf.h, eq. 15 without the
// absorption event): an unbiased estimate of the material's directional albedo at that point, exact
// for a Lambertian component sampled by the cosine (weight = alpha), so the pixel mean converges to
// the albedo as the image converges. Refraction's 1/eta^2 radiance scaling (dielectric.h; Veach 1997,
// 5.2) is undone on every lobe: an albedo is a reflectance or transmittance, not a radiance ratio.
struct AovSample {
    float depth;
    Vec3f normal;
    Vec3f albedo;
};

// The features of camera ray `ray`, by the walk described above, drawing from `rng` (the aux stream).
// `primary`, if given, is the camera ray's closest hit as the integrator traced it (kInvalidPrim: it
// escaped), so the walk need not trace that ray again (raycast hands it over: RaycastIntegrator).
// A material sample that is not delta ends the walk there (one sample per vertex, so a material mixing
// a diffuse and a mirror component gives their weighted sum on average, OIDN's rule for layers). A
// chain longer than kAuxMaxDeltaBounces records its last delta vertex with albedo 1 (OIDN's fallback
// for later dielectric hits) times the throughput so far.
HG_HD HG_INLINE AovSample aux_walk(const SceneView& s, Ray ray, Sampler& rng, const Hit* primary = nullptr) {
    AovSample a{0.f, vec3(0.f), vec3(0.f)};
    Vec3f beta = vec3(1.f);
    const Vec3f o0 = ray.o, d0 = ray.d;
    bool first = true;  // no non-null surface met yet (the depth is the first one's)
    u32 nulls = 0;
    for (u32 bounce = 0;;) {
        Hit h{};
        const bool found = primary ? primary->prim != kInvalidPrim : trace_closest(s, ray, &h);
        if (primary) h = *primary, primary = nullptr;
        if (!found) return AovSample{a.depth, vec3(0.f), vec3(0.f)};  // escaped: no surface
        const SurfaceHit sh = surface_at(s, ray, h);
        const MaterialRecord& mr = s.materials[sh.material];
        if (mr.flags & kMaterialNull) {  // index-matched boundary: crossed, not a vertex (as the integrators)
            if (++nulls > kMaxNullCrossings) return AovSample{a.depth, vec3(0.f), vec3(0.f)};
            ray = spawn_ray(sh, ray.d);
            continue;
        }
        if (first) {
            a.depth = dot(ray.o - o0, d0) + h.t;  // along the primary ray, past the null boundaries crossed
            first = false;
        }
        const Vec3f wo_world = -ray.d;
        const ShadingPoint sp = shading_point(s, sh, wo_world);
        // the perturbed shading normal (two-sided materials: on the side seen), turned towards the ray
        a.normal = dot(sp.ns0, wo_world) < 0.f ? -sp.fr.n : sp.fr.n;
        const Vec3f wo = sp.fr.to_local(wo_world);
        const float usel = rng.next_float();
        const Vec2f ub = rng.next_2d();
        MaterialSample bs = material_sample(sp.m, wo, beta, usel, ub, rng.next_float(), false);
        if (bs.absorbed) { a.albedo = vec3(0.f); return a; }  // no lobe scatters from this side: black
        const Vec3f wi_world = sp.fr.to_world(bs.wi);
        const Vec3f w = bs.weight * sp.normal_factor(wi_world) * (bs.eta * bs.eta);
        if (!bs.delta) { a.albedo = beta * w; return a; }
        if (++bounce > kAuxMaxDeltaBounces) { a.albedo = beta; return a; }
        beta *= w;
        if (is_black(beta)) { a.albedo = vec3(0.f); return a; }
        ray = spawn_ray(sh, wi_world);
    }
}

}  // namespace hg
