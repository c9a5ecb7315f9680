#!/usr/bin/env python3
"""Render Mitsuba 3 references of the XML material scenes in tests/data/mitsuba/materials/
for tests/test_xml_materials_mitsuba.py: the very files hybridgi imports with
hybridgi.load_file, rendered here with mi.load_file.

  xml_materials_smooth.npz                smooth.xml: small box dielectric (int_ior 1.5,
                                          ext_ior 1), large box conductor (RGB eta/k)
  xml_materials_rough_blend.npz           rough_blend.xml: large box roughconductor ggx
                                          alpha 0.2, small box blendbsdf (weight 0.3) of
                                          diffuse 0.8 and roughconductor ggx alpha 0.1
  xml_materials_textured_rough_glass.npz  textured_rough_glass.xml: back wall diffuse with a
                                          bitmap reflectance (../../textures/patches.png),
                                          small box roughdielectric ggx alpha 0.25, int_ior 1.5
  xml_materials_plastic.npz               plastic.xml (96x96): large box plastic (int_ior 1.9),
                                          small box roughplastic ggx alpha 0.2, nonlinear
  xml_materials_beckmann.npz              beckmann.xml (96x96): large box roughconductor beckmann
                                          alpha 0.2, small box roughplastic beckmann alpha 0.3
  xml_materials_maps.npz                  maps.xml (96x96, max_depth -1): small box
                                          thindielectric, bump-mapped back wall, normal-mapped
                                          roughplastic floor, a checkerboard-masked screen
  xml_materials_textured_plastic.npz      textured_plastic.xml (96x96): roughplastics with bitmap
                                          reflectances (back wall diffuse, large box specular,
                                          small box diffuse; ../../textures/patches.png)

Each scene is mi.cornell_box() (same to_world transforms) at 128x128 (the first three) or 96x96
with a box rfilter, path max_depth 8 (maps.xml: -1, see its comment), the small box lifted by
0.001 (see scripts/make_material_references.py).
The bitmap's relative filename is resolved by Mitsuba relative to the scene file's folder,
and by hybridgi relative to the main scene file's folder: the same file.

Each reference is the mean of K independently seeded renders; the spread of the K chunk
images gives a per-pixel standard error. Storage rule and metadata as
scripts/make_material_references.py.

Run from a directory other than the repository root (Mitsuba 3.9.1 crashes when started
in it), e.g.

    cd /tmp && DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 /work/main/scripts/make_xml_material_references.py [--chunks K] [--only NAME]
"""
import argparse
import time
from pathlib import Path

import numpy as np

from reference_io import save_reference, summary  # scripts/ is on sys.path when run as a script
import mitsuba as mi

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "tests/data/mitsuba/materials"
LIFT = 1e-3

# name -> spp per chunk (chunks: --chunks, default 32); glass is the noisiest.
SPP = {"smooth": 512, "rough_blend": 256, "textured_rough_glass": 384, "plastic": 512, "beckmann": 384,
       "maps": 512, "textured_plastic": 512}
SEED_BASE = {"smooth": 30000, "rough_blend": 31000, "textured_rough_glass": 32000, "plastic": 33000,
             "beckmann": 34000, "maps": 35000, "textured_plastic": 36000}
RES = {"plastic": 96, "beckmann": 96, "maps": 96, "textured_plastic": 96}  # else 128
MAX_DEPTH = {"maps": -1}  # else 8
DESCRIPTION = {
    "smooth": "small-box dielectric(int_ior 1.5, ext_ior 1.0); large-box conductor(eta rgb [0.2, 0.92, 1.1], "
              "k rgb [3.9, 2.45, 2.14])",
    "rough_blend": "large-box roughconductor(ggx, alpha 0.2, eta/k as smooth); small-box blendbsdf(weight 0.3; "
                   "diffuse 0.8, roughconductor(ggx, alpha 0.1, eta/k as smooth))",
    "textured_rough_glass": "back wall diffuse with bitmap ../../textures/patches.png (bilinear, repeat, sRGB); "
                            "small-box roughdielectric(ggx, alpha 0.25, int_ior 1.5, ext_ior 1.0)",
    "plastic": "large-box plastic(diffuse_reflectance [0.940, 0.271, 0.361], int_ior 1.9); small-box "
               "roughplastic(ggx, alpha 0.2, nonlinear, diffuse_reflectance [0.2, 0.6, 0.3], specular_reflectance 0.8)",
    "beckmann": "large-box roughconductor(beckmann, alpha 0.2, eta/k as smooth); small-box roughplastic(beckmann, "
                "alpha 0.3, int_ior 1.5, diffuse_reflectance [0.2, 0.3, 0.8])",
    "maps": "small-box thindielectric(int_ior 1.5); back wall bumpmap(height.png raw, scale 0.12) over diffuse; floor "
            "normalmap(normal.png raw, use_shadowing_function false) over roughplastic(ggx, alpha 0.1); screen "
            "mask(checkerboard opacity 1/0, to_uv scale 3) over diffuse red",
    "textured_plastic": "back wall roughplastic(ggx, alpha 0.25, diffuse_reflectance bitmap ../../textures/patches.png "
                        "sRGB); large-box roughplastic(beckmann, alpha 0.15, int_ior 1.6, nonlinear, diffuse_reflectance "
                        "[0.3, 0.5, 0.7], specular_reflectance bitmap patches.png raw); small-box roughplastic(ggx, alpha "
                        "0.3, diffuse_reflectance bitmap patches.png sRGB, specular_reflectance 0.7)",
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=32)
    ap.add_argument("--only", action="append", choices=sorted(SPP))
    ap.add_argument("--spp", type=int, help="override spp per chunk (for trials)")
    ap.add_argument("--out", default=str(ROOT / "tests/data/references"))
    args = ap.parse_args()
    mi.set_variant("llvm_ad_rgb")  # needs DRJIT_LIBLLVM_PATH
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    for name in args.only or list(SPP):
        spp = args.spp or SPP[name]
        xml = SCENES / f"{name}.xml"
        scene = mi.load_file(str(xml))
        size = scene.sensors()[0].film().size()
        res = RES.get(name, 128)
        assert (size[0], size[1]) == (res, res)
        seeds = [SEED_BASE[name] + k for k in range(args.chunks)]
        t0 = time.time()
        chunks = np.stack([np.array(mi.render(scene, spp=spp, seed=s), dtype=np.float64) for s in seeds])
        dt = time.time() - t0
        spp_total = spp * args.chunks
        meta = dict(mitsuba_version=mi.__version__, variant="llvm_ad_rgb",
                    scene=str(xml.relative_to(ROOT)), materials=DESCRIPTION[name], small_box_lift=LIFT,
                    rfilter="box", width=res, height=res, integrator="path", max_depth=MAX_DEPTH.get(name, 8),
                    chunks=args.chunks, spp_per_chunk=spp, spp_total=spp_total, seeds=seeds,
                    render_seconds=round(dt, 1))
        path = out / f"xml_materials_{name}.npz"
        info = save_reference(path, chunks, meta)
        print(summary(path, args.chunks, spp, dt, info), flush=True)


if __name__ == "__main__":
    main()
