"""A glTF asset rendered by hybridgi and by Mitsuba 3 through a scripted conversion (issue #21, item 2), with a
side-by-side figure (written outside the repository: the helmet is CC BY-NC) and the numbers that
docs/scene-format.md records: the check of glTF "as it is authored" on a real asset (the Khronos Damaged Helmet).

    python scripts/gltf_mitsuba_compare.py ../shared/scenes/gltf-damaged-helmet/glTF/DamagedHelmet.gltf \\
        [--size 256] [--spp 256] [--out build/gltf_helmet_mitsuba.png]

The conversion reads the glTF materials from the file itself (not hybridgi's mapping of them): each one becomes
Mitsuba's `principled` BSDF (base_color = baseColorFactor x the sRGB-decoded baseColorTexture, metallic and
roughness = factor x the B and G channels of metallicRoughnessTexture, specular 0.5 = F0 0.04), wrapped in a
`normalmap` when it has a normalTexture; emissiveFactor x emissiveTexture becomes an `area` emitter with that
texture as radiance. Geometry, uvs, normals and the camera come from hybridgi's importer (its geometry and camera
mapping are tested on their own, tests/test_gltf.py), the environment is the same studio map as an `envmap`.
Both use the same decoded texels (8-bit / 255, the exact sRGB curve), bilinear lookups, repeat addressing.

The two material models are not the same, so the images differ where they differ: Mitsuba's principled is
Disney's (a retro-reflective diffuse lobe, Schlick Fresnel rising to white at grazing angles on both the
dielectric and the metal), hybridgi's glTF mapping takes every Fresnel term at normal incidence
(docs/scene-format.md, "What is approximated"). It prints the image means per channel and their ratio, over
the pixels that see the asset, and writes the figure: hybridgi | Mitsuba 3 | |difference| x 4 (sRGB, exposure 1).
"""
from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np


def _image(base: Path, doc, info, srgb: bool) -> np.ndarray:
    from PIL import Image
    from hybridgi.codecs.image import srgb_to_linear
    tex = doc["textures"][info["index"]]
    im = doc["images"][tex["source"]]
    a = np.asarray(Image.open(base / im["uri"]).convert("RGB"), np.float32) / 255.0
    return srgb_to_linear(a).astype(np.float32) if srgb else a


def _bitmap(mi, a: np.ndarray):
    return {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(a, np.float32)), "raw": True,
            "filter_type": "bilinear", "wrap_mode": "repeat"}


def _principled(mi, base: Path, doc, m: dict):
    pbr = m.get("pbrMetallicRoughness", {})
    bc = np.asarray(pbr.get("baseColorFactor", [1, 1, 1, 1])[:3], np.float32)
    bsdf = {"type": "principled", "specular": 0.5, "spec_tint": 0.0}
    if "baseColorTexture" in pbr:
        bsdf["base_color"] = _bitmap(mi, _image(base, doc, pbr["baseColorTexture"], True) * bc)
    else:
        bsdf["base_color"] = {"type": "rgb", "value": bc.tolist()}
    mf, rf = float(pbr.get("metallicFactor", 1.0)), float(pbr.get("roughnessFactor", 1.0))
    if "metallicRoughnessTexture" in pbr:
        mr = _image(base, doc, pbr["metallicRoughnessTexture"], False)
        bsdf["metallic"] = _bitmap(mi, mr[..., 2:3] * mf)
        bsdf["roughness"] = _bitmap(mi, np.maximum(mr[..., 1:2] * rf, np.sqrt(1e-3)))  # hybridgi's alpha clamp
    else:
        bsdf["metallic"], bsdf["roughness"] = mf, max(rf, np.sqrt(1e-3))
    if "normalTexture" in m:
        bsdf = {"type": "normalmap", "normalmap": _bitmap(mi, _image(base, doc, m["normalTexture"], False)),
                "bsdf": bsdf}
    if m.get("doubleSided", False):
        bsdf = {"type": "twosided", "bsdf": bsdf}
    emitter = None
    e = np.asarray(m.get("emissiveFactor", [0, 0, 0]), np.float32)
    if e.max() > 0:
        rad = _image(base, doc, m["emissiveTexture"], True) * e if "emissiveTexture" in m else None
        emitter = {"type": "area", "radiance": _bitmap(mi, rad) if rad is not None else
                   {"type": "rgb", "value": e.tolist()}}
    return bsdf, emitter


def _weighted(mi, base: Path, doc, m: dict):
    """hybridgi's mapping of the metallic-roughness model (docs/scene-format.md's table) written with Mitsuba's
    own plugins, to check hybridgi's renderer on the asset with the model held fixed: (1 - m) [0.96 diffuse(c)
    + 0.04 mirror-Fresnel GGX] + m GGX(reflectance c), as blendbsdf(m, blendbsdf(0.04, diffuse, GGX), GGX),
    the GGX lobes `roughconductor` with material "none" (Fresnel 1). The only difference left: Mitsuba's
    textured alpha is the filtered r^2, hybridgi's the square of the filtered r."""
    pbr = m.get("pbrMetallicRoughness", {})
    bc = np.asarray(pbr.get("baseColorFactor", [1, 1, 1, 1])[:3], np.float32)
    c = _bitmap(mi, _image(base, doc, pbr["baseColorTexture"], True) * bc) if "baseColorTexture" in pbr else \
        {"type": "rgb", "value": bc.tolist()}
    mf, rf = float(pbr.get("metallicFactor", 1.0)), float(pbr.get("roughnessFactor", 1.0))
    if "metallicRoughnessTexture" in pbr:
        mr = _image(base, doc, pbr["metallicRoughnessTexture"], False)
        metal = _bitmap(mi, mr[..., 2:3] * mf)
        alpha = _bitmap(mi, np.maximum((mr[..., 1:2] * rf) ** 2, 1e-3))
    else:
        metal, alpha = mf, max(rf * rf, 1e-3)
    ggx = lambda refl: {"type": "roughconductor", "material": "none", "distribution": "ggx", "alpha": alpha,
                        "specular_reflectance": refl}
    dielectric = {"type": "blendbsdf", "weight": 0.04, "bsdf_0": {"type": "diffuse", "reflectance": c},
                  "bsdf_1": ggx({"type": "rgb", "value": [1.0, 1.0, 1.0]})}
    bsdf = {"type": "blendbsdf", "weight": metal, "bsdf_0": dielectric, "bsdf_1": ggx(c)}
    _, emitter = _principled(mi, base, doc, m)
    if "normalTexture" in m:
        bsdf = {"type": "normalmap", "normalmap": _bitmap(mi, _image(base, doc, m["normalTexture"], False)),
                "bsdf": bsdf}
    if m.get("doubleSided", False):
        bsdf = {"type": "twosided", "bsdf": bsdf}
    return bsdf, emitter


def mitsuba_scene(path: Path, sc, spp: int, max_depth: int, model: str = "principled"):
    import mitsuba as mi
    import hybridgi as hg
    doc = json.loads(path.read_text())
    mats = {m.get("name", f"materials[{i}]"): m for i, m in enumerate(doc.get("materials", []))}
    cam = sc.camera
    d = {"type": "scene", "integrator": {"type": "path", "max_depth": max_depth, "rr_depth": 5},
         "sensor": {"type": "perspective", "fov": float(cam.fov), "fov_axis": cam.fov_axis,
                    "to_world": mi.ScalarTransform4f(np.asarray(cam.to_world, np.float64).tolist()),
                    "film": {"type": "hdrfilm", "width": cam.width, "height": cam.height, "rfilter": {"type": "box"}},
                    "sampler": {"type": "independent", "sample_count": spp}}}
    for k, n in enumerate(sc.nodes()):
        if isinstance(n.kernel, hg.MeshKernel):
            kr, w = n.kernel, n.world_transform()
            pos = kr.positions.astype(np.float64) @ w[:3, :3].T + w[:3, 3]
            nrm = kr.normals.astype(np.float64) @ np.linalg.inv(w[:3, :3])
            nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
            bsdf, emitter = (_principled if model == "principled" else _weighted)(mi, path.parent, doc,
                                                                                   mats[n.material.name])
            props = mi.Properties()
            props["bsdf"] = mi.load_dict(bsdf)
            if emitter is not None:
                props["emitter"] = mi.load_dict(emitter)
            mesh = mi.Mesh(n.name, len(pos), len(kr.indices), props, True, True)
            p = mi.traverse(mesh)
            p["vertex_positions"] = mi.Float(pos.astype(np.float32).ravel())
            p["vertex_normals"] = mi.Float(nrm.astype(np.float32).ravel())
            p["vertex_texcoords"] = mi.Float(kr.uvs.astype(np.float32).ravel())
            p["faces"] = mi.UInt32(kr.indices.astype(np.uint32).ravel())
            p.update()
            d[f"mesh{k}"] = mesh
        elif getattr(n.kernel, "environment", False):  # the studio map: lat-long with +y the pole, as Mitsuba's
            d["env"] = {"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(n.kernel.texture.texels[..., :3])),
                        "scale": float(n.kernel.scale)}
    return mi.load_dict(d)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("gltf", type=Path)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--model", choices=("principled", "weighted"), default="principled",
                    help="Mitsuba's principled BSDF (the glTF model as Mitsuba has it), or hybridgi's weighted-sum "
                         "mapping written with Mitsuba's plugins (the renderers compared with the model fixed)")
    # (not into docs/: the helmet is CC BY-NC, and renders of it stay out of the repository, as the asset does)
    ap.add_argument("--out", type=Path, default=Path("build/gltf_helmet_mitsuba.png"))
    a = ap.parse_args()
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    import hybridgi as hg
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hg.SceneWarning)  # the default-environment notice
        sc = hg.load_file(a.gltf, width=a.size, height=a.size, envmap="auto")
    sc.camera.filter, sc.camera.filter_radius = "box", 0.5
    t = time.perf_counter()
    s = hg.Session(sc, seed=1, max_depth=a.max_depth)
    s.render_pass(a.spp)
    ours, t_ours = s.image().astype(np.float64), time.perf_counter() - t
    t = time.perf_counter()
    ref = np.array(mi.render(mitsuba_scene(a.gltf, sc, a.spp, a.max_depth, a.model), seed=1), np.float64)[..., :3]
    t_ref = time.perf_counter() - t
    cam_hits = _asset_pixels(sc)
    mo, mr = ours[cam_hits].mean(axis=0), ref[cam_hits].mean(axis=0)
    print(f"{a.gltf.name}: {a.size}x{a.size}, {a.spp} spp, max_depth {a.max_depth}, Mitsuba model {a.model}; "
          f"hybridgi {t_ours:.1f} s, "
          f"Mitsuba 3 {mi.__version__} llvm_ad_rgb {t_ref:.1f} s (wall, this machine)")
    print(f"asset pixels {cam_hits.mean() * 100:.1f}%: mean RGB hybridgi {np.round(mo, 4)}, Mitsuba {np.round(mr, 4)}, "
          f"ratio {np.round(mo / mr, 4)}")
    rel = np.abs(ours - ref).sum(-1)[cam_hits] / np.maximum(ref.sum(-1)[cam_hits], 1e-3)
    print(f"per-pixel |difference| / Mitsuba over the asset: median {np.median(rel):.3f}, 90th percentile "
          f"{np.percentile(rel, 90):.3f}")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    from PIL import Image

    def tile(x):  # linear -> 8-bit sRGB (the exact curve)
        x = np.clip(x, 0, 1)
        return (np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055) * 255 + 0.5).astype(np.uint8)
    fig = np.concatenate([tile(ours), tile(ref), tile(4 * np.abs(ours - ref))], axis=1)
    Image.fromarray(fig).save(a.out)
    print(f"wrote {a.out} (hybridgi | Mitsuba 3 | |difference| x 4)")
    return 0


def _asset_pixels(sc) -> np.ndarray:
    """(H, W) bool: the pixel centres whose camera ray hits a mesh."""
    import hybridgi as hg
    cam = sc.camera
    s = hg.Session(sc, seed=1)
    h, w = cam.height, cam.width
    ys, xs = np.mgrid[0:h, 0:w]
    ndc = np.stack([(xs + 0.5) / w, (ys + 0.5) / h], -1).reshape(-1, 2)
    aspect = w / h
    t = np.tan(np.radians(cam.fov) / 2)
    tx, ty = (t, t / aspect) if (cam.fov_axis == "x" or (cam.fov_axis == "smaller" and w <= h)) else (t * aspect, t)
    d = np.stack([(1 - 2 * ndc[:, 0]) * tx, (1 - 2 * ndc[:, 1]) * ty, np.ones(len(ndc))], -1)  # x left, y up
    m = np.asarray(cam.to_world, np.float64)
    dw = d @ m[:3, :3].T
    dw /= np.linalg.norm(dw, axis=1, keepdims=True)
    o = np.broadcast_to(m[:3, 3], dw.shape)
    hit = s.ray_intersect(o.astype(np.float32), dw.astype(np.float32))
    return (np.isfinite(hit["t"]) & (hit["t"] < 1e30)).reshape(h, w)


if __name__ == "__main__":
    raise SystemExit(main())
