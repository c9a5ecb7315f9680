// The surface at any BVH hit: triangles (shapes/mesh.h) or another shape kind
// (shapes/shape.h), as one SurfaceHit for the integrators.
#pragma once
#include "mesh.h"
#include "shape.h"

namespace hg {

HG_HD HG_INLINE SurfaceHit surface_at(const SceneView& s, const Ray& ray, const Hit& h) {
    if (!is_shape_prim(h.prim)) return mesh_surface(s, h);
    ShapeSurface ss = shape_surface(s.bvh, h.prim & ~kShapePrimBit, ray, ShapeHit{h.t, h.b1, h.b2});
    SurfaceHit sh;
    sh.p = ss.p;
    sh.ng = ss.n;
    sh.ns = ss.n;
    sh.uv = ss.uv;
    sh.prim = h.prim;
    sh.material = ss.material;
    sh.light = ss.light;
    sh.dpdu = ss.dpdu;
    sh.dpdv = ss.dpdv;
    sh.has_tangents = true;
    sh.eps = ss.eps;
    return sh;
}

}  // namespace hg
