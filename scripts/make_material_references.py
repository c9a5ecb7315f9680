#!/usr/bin/env python3
"""Render Mitsuba 3 references of mi.cornell_box() with the two boxes made of
specular / glossy BSDFs that hybridgi also implements, for
tests/test_materials_mitsuba.py.

Variants (the walls, light and camera are the stock scene's):

  materials_smooth.npz            small box `dielectric` (int_ior 1.5, ext_ior 1),
                                  large box `conductor` (RGB eta/k, specular_reflectance 1)
  materials_rough_conductor.npz   large box `roughconductor` ggx alpha 0.2,
                                  small box `roughconductor` ggx alpha_u 0.3 / alpha_v 0.08
  materials_rough_dielectric.npz  small box `roughdielectric` ggx alpha 0.25, int_ior 1.5,
                                  large box the stock white `diffuse`

The small box is lifted by LIFT = 0.001 (the room is 2 units wide) in every
variant. In the stock scene its bottom face lies exactly in the floor's plane
(y = -1): harmless while the box is opaque, but a ray leaving a glass box downwards then meets two surfaces at
the same distance, and which one wins (and what the ray offset does next) is
up to each renderer. With the stock placement Mitsuba's glass-box images are
0.5-0.8% brighter than hybridgi's, mostly in the box's lower half and the floor
in front of it; with a 0.001 gap the two agree.

Anisotropy needs the same tangent frame in both renderers. Mitsuba takes the
shading tangent from the uv parametrisation (dp/du); hybridgi builds it from
the normal alone (Duff et al.'s orthonormal basis, Frame::from_normal). With the
stock cube uvs the two differ by +-90 degrees on the side faces and by 163 / 162
degrees on the top faces of the rotated boxes, so the anisotropic small box is
given the stock cube's exact vertices, normals and triangles but uvs
u = p . s, v = p . t with (s, t) hybridgi's frame of each face: then Mitsuba's
dp/du is hybridgi's s and both see the same alpha_u / alpha_v directions.

Each reference is the mean of K independently seeded renders; the spread of
the K chunk images gives a per-pixel standard error (as scripts/make_references.py).

Run from a directory other than the repository root (Mitsuba 3.9.1 crashes when
started in it), e.g.

    cd /tmp && DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 /work/main/scripts/make_material_references.py [--chunks K] [--only NAME]
"""
import argparse
import time
from pathlib import Path

import numpy as np

from reference_io import save_reference, summary  # scripts/ is on sys.path when run as a script
import mitsuba as mi

RES = 128
MAX_DEPTH = 8
LIFT = 1e-3  # small box raised off the floor (see above)
ETA = [0.2, 0.92, 1.1]
K = [3.9, 2.45, 2.14]

# name -> spp per chunk (chunks: --chunks, default 32). The glass variants
# are the noisiest (caustics on the floor), so they get the most samples.
SPP = {"materials_smooth": 512, "materials_rough_conductor": 256, "materials_rough_dielectric": 384,
       "materials_textured": 256}
SEED_BASE = {"materials_smooth": 20000, "materials_rough_conductor": 21000, "materials_rough_dielectric": 22000,
             "materials_textured": 23000}


def rgb(v):
    return {"type": "rgb", "value": list(v)}


def conductor():
    return {"type": "conductor", "eta": rgb(ETA), "k": rgb(K), "specular_reflectance": 1.0}


def rough_conductor(**alpha):
    return {"type": "roughconductor", "distribution": "ggx", "eta": rgb(ETA), "k": rgb(K), **alpha}


def base_scene():
    d = mi.cornell_box()
    d["sensor"]["film"]["rfilter"] = {"type": "box"}
    d["sensor"]["film"]["width"] = d["sensor"]["film"]["height"] = RES
    d["integrator"] = {"type": "path", "max_depth": MAX_DEPTH}
    return d


def hybridgi_frame(n):
    """hybridgi's Frame::from_normal (cpp/include/hybridgi/core/math.h), Duff et al. 2017."""
    sign = np.copysign(1.0, n[2])
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    s = np.array([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]])
    t = np.array([b, sign + n[1] * n[1] * a, -n[1]])
    return s, t


def cube_with_hybridgi_tangents(to_world, bsdf):
    """The stock `cube` at to_world (same world-space vertices, normals, faces), with
    uvs chosen per face so that Mitsuba's dp/du is hybridgi's tangent s."""
    stock = mi.load_dict({"type": "cube", "to_world": to_world})
    pos = np.array(stock.vertex_positions_buffer(), np.float32).reshape(-1, 3)
    nrm = np.array(stock.vertex_normals_buffer(), np.float32).reshape(-1, 3)
    faces = np.array(stock.faces_buffer(), np.uint32).reshape(-1, 3)
    uv = np.zeros((len(pos), 2), np.float32)
    for f in range(len(pos) // 4):  # 4 vertices per face, flat normals
        n = nrm[4 * f].astype(np.float64)
        s, t = hybridgi_frame(n / np.linalg.norm(n))
        q = pos[4 * f:4 * f + 4].astype(np.float64)
        uv[4 * f:4 * f + 4] = np.stack([q @ s, q @ t], axis=1)
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf)
    mesh = mi.Mesh("small-box", len(pos), len(faces), props, True, True)
    p = mi.traverse(mesh)
    p["vertex_positions"] = mi.Float(pos.ravel())
    p["vertex_normals"] = mi.Float(nrm.ravel())
    p["vertex_texcoords"] = mi.Float(uv.ravel())
    p["faces"] = mi.UInt32(faces.ravel())
    p.update()
    return mesh


def check_tangents(mesh):
    """Mitsuba's shading frame on the custom cube is hybridgi's, face by face."""
    scene = mi.load_dict({"type": "scene", "box": mesh})
    pos = np.array(mesh.vertex_positions_buffer()).reshape(-1, 3)
    nrm = np.array(mesh.vertex_normals_buffer()).reshape(-1, 3)
    worst = 0.0
    for f in range(6):
        q = pos[4 * f:4 * f + 4]
        c = 0.6 * q.mean(0) + 0.3 * q[0] + 0.1 * q[1]  # inside the face, off the diagonal
        o = c + 0.2 * nrm[4 * f]
        si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*map(float, o)), mi.Vector3f(*map(float, -nrm[4 * f]))))
        s_mi = np.array(si.sh_frame.s).ravel()
        s_hg, _ = hybridgi_frame(np.array(si.sh_frame.n).ravel())
        worst = max(worst, 1.0 - abs(float(s_mi @ s_hg)))
    assert worst < 1e-5, f"tangent frames differ: 1 - |s.s'| = {worst}"


def variant(name):
    d = base_scene()
    d["small-box"]["to_world"] = mi.ScalarTransform4f().translate([0.0, LIFT, 0.0]) @ d["small-box"]["to_world"]
    if name == "materials_smooth":
        d["small-box"]["bsdf"] = {"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.0}
        d["large-box"]["bsdf"] = conductor()
    elif name == "materials_rough_conductor":
        d["large-box"]["bsdf"] = rough_conductor(alpha=0.2)
        mesh = cube_with_hybridgi_tangents(d["small-box"]["to_world"], rough_conductor(alpha_u=0.3, alpha_v=0.08))
        check_tangents(mesh)
        d["small-box"] = mesh
    elif name == "materials_textured":
        # A textured diffuse back wall: Mitsuba's bitmap (sRGB PNG, bilinear, repeat) on the rectangle's uvs.
        tex = Path(__file__).resolve().parents[1] / "tests/data/textures/patches.png"
        d["back"]["bsdf"] = {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": str(tex)}}
    elif name == "materials_rough_dielectric":
        d["small-box"]["bsdf"] = {"type": "roughdielectric", "distribution": "ggx", "alpha": 0.25,
                                  "int_ior": 1.5, "ext_ior": 1.0}
    else:
        raise KeyError(name)
    return d


DESCRIPTION = {
    "materials_smooth": "small-box dielectric(int_ior 1.5, ext_ior 1.0); large-box conductor(eta rgb %s, k rgb %s, "
                        "specular_reflectance 1)" % (ETA, K),
    "materials_rough_conductor": "large-box roughconductor(ggx, alpha 0.2, eta/k as smooth); small-box "
                                 "roughconductor(ggx, alpha_u 0.3, alpha_v 0.08), uvs = hybridgi's tangent frame",
    "materials_rough_dielectric": "small-box roughdielectric(ggx, alpha 0.25, int_ior 1.5, ext_ior 1.0); "
                                  "large-box stock white diffuse",
    "materials_textured": "back wall diffuse with bitmap tests/data/textures/patches.png (bilinear, repeat, sRGB)",
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=32)
    ap.add_argument("--only", action="append", choices=sorted(SPP))
    ap.add_argument("--spp", type=int, help="override spp per chunk (for trials)")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "tests/data/references"))
    args = ap.parse_args()
    mi.set_variant("llvm_ad_rgb")  # needs DRJIT_LIBLLVM_PATH
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    for name in args.only or list(SPP):
        spp = args.spp or SPP[name]
        scene = mi.load_dict(variant(name))
        seeds = [SEED_BASE[name] + k for k in range(args.chunks)]
        t0 = time.time()
        chunks = np.stack([np.array(mi.render(scene, spp=spp, seed=s), dtype=np.float64) for s in seeds])
        dt = time.time() - t0
        spp_total = spp * args.chunks
        meta = dict(mitsuba_version=mi.__version__, variant="llvm_ad_rgb", scene="mitsuba.cornell_box()",
                    materials=DESCRIPTION[name], small_box_lift=LIFT, rfilter="box", width=RES, height=RES,
                    integrator="path", max_depth=MAX_DEPTH, chunks=args.chunks, spp_per_chunk=spp, spp_total=spp_total,
                    seeds=seeds, render_seconds=round(dt, 1))
        path = out / f"{name}.npz"
        info = save_reference(path, chunks, meta)
        print(summary(path, args.chunks, spp, dt, info), flush=True)


if __name__ == "__main__":
    main()
