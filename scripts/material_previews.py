"""Preview renders of every BxDF component for docs/materials.md:

- the Spot mesh (tests/data/meshes/spot.obj, CC0) on a grey floor under an area light, one image per
  material (docs/images/materials/<name>.png);
- Mitsuba's material-preview scene, the real one (../shared/scenes/mitsuba-data/scenes/matpreview/,
  which is not in the repository: it is skipped when absent), with each material on the preview
  object (docs/images/materials/matpreview_<name>.png).

Run: PYTHONPATH=src python3 scripts/material_previews.py [spot|matpreview]   (SPP=... to change 128)"""
import os
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from pathlib import Path

import numpy as np

import hybridgi as hg
from hybridgi.errors import SceneWarning
from hybridgi.io.obj import load_obj
from hybridgi.scene import shapes

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "images" / "materials"
ETA, K = (0.2, 0.92, 1.1), (3.9, 2.45, 2.14)
PREVIEWS = {
    "lambert": [{"type": "lambert", "weight": (0.8, 0.5, 0.3)}],
    "oren_nayar": [{"type": "oren_nayar", "weight": (0.8, 0.5, 0.3), "sigma": 40}],
    "ward": [{"type": "lambert", "weight": 0.3}, {"type": "ward", "weight": 0.6, "alpha_x": 0.25, "alpha_y": 0.05}],
    "blinn": [{"type": "lambert", "weight": (0.5, 0.1, 0.1)}, {"type": "blinn", "weight": 0.4, "exponent": 60}],
    "rough_conductor": [{"type": "rough_conductor", "eta": ETA, "k": K, "alpha_x": 0.15}],
    "rough_dielectric": [{"type": "rough_dielectric", "eta": 1.5, "alpha_x": 0.15}],
    "mirror": [{"type": "mirror", "weight": 0.9}],
    "dielectric": [{"type": "dielectric", "eta": 1.5}],
    "conductor": [{"type": "conductor", "eta": ETA, "k": K}],
    "plastic": [{"type": "plastic", "diffuse_reflectance": (0.94, 0.271, 0.361), "eta": 1.9}],
    "rough_plastic": [{"type": "rough_plastic", "diffuse_reflectance": (0.2, 0.5, 0.8), "alpha": 0.15}],
    "thin_dielectric": [{"type": "thin_dielectric", "eta": 1.5}],
}
# The matpreview set: every component type (and both microfacet distributions) on the preview object.
MATPREVIEW = {
    **PREVIEWS,
    "rough_conductor_beckmann": [{"type": "rough_conductor", "eta": ETA, "k": K, "alpha_x": 0.15,
                                  "distribution": "beckmann"}],
    "rough_dielectric_beckmann": [{"type": "rough_dielectric", "eta": 1.5, "alpha_x": 0.15,
                                   "distribution": "beckmann"}],
    "rough_plastic_beckmann": [{"type": "rough_plastic", "diffuse_reflectance": (0.2, 0.5, 0.8), "alpha": 0.15,
                                "distribution": "beckmann"}],
}


def shared_matpreview():
    """The real matpreview.xml in ../shared (relative to the main checkout; worktrees look one level up)."""
    for base in (ROOT.parent, ROOT.parents[1], Path(os.environ.get("HYBRIDGI_SHARED", "/nonexistent")).parent):
        p = base / "shared" / "scenes" / "mitsuba-data" / "scenes" / "matpreview" / "matpreview.xml"
        if p.is_file():
            return p
    return None


def scene(components):
    spot = load_obj(ROOT / "tests" / "data" / "meshes" / "spot.obj")
    spot.normals = spot.compute_vertex_normals() if hasattr(spot, "compute_vertex_normals") else spot.normals
    root = hg.Node("root")
    rot = np.eye(4)
    c, s = np.cos(np.radians(-150)), np.sin(np.radians(-150))
    rot[[0, 0, 2, 2], [0, 2, 0, 2]] = c, s, -s, c
    rot[1, 3] = 0.0
    root.add_child(hg.Node("spot", kernel=spot, transform=rot,
                           material=hg.Material("m", type="bsdf", components=components)))
    floor = np.eye(4)
    floor[:3, :3] = np.array([[4, 0, 0], [0, 0, 4], [0, -4, 0]], float)  # rectangle facing +y
    floor[1, 3] = -0.74
    root.add_child(hg.Node("floor", kernel=shapes.rectangle(), transform=floor,
                           material=hg.Material("floor", reflectance=0.35)))
    light = np.eye(4)
    light[:3, :3] = np.array([[1.2, 0, 0], [0, 0, 1.2], [0, -1.2, 0]], float) @ np.diag([1, -1, 1])  # faces down
    light[:3, 3] = (1.0, 2.5, 1.5)
    root.add_child(hg.Node("light", kernel=shapes.rectangle(), transform=light,
                           emitter=hg.AreaEmitter(radiance=6.0), material=hg.Material("l", reflectance=0.0)))
    cam = hg.Camera.look_at([0.0, 0.45, 3.6], [0.0, 0.02, 0.0], [0, 1, 0], fov=35, width=160, height=128)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=12))


def matpreview_images(spp):
    import warnings
    xml = shared_matpreview()
    if xml is None:
        print("matpreview: ../shared/scenes/mitsuba-data/scenes/matpreview not found; skipped")
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)  # the gaussian rfilter
        sc = hg.load_file(xml, params={"width": 200, "height": 150, "max_depth": 12})
    for name, comps in MATPREVIEW.items():
        sc.set_material("shape-matpreview-exterior", hg.Material(name, type="bsdf", components=comps))
        img = hg.render(sc, spp=spp, seed=1)
        hg.write_image(OUT / f"matpreview_{name}.png", img)
        print("wrote", OUT / f"matpreview_{name}.png")


if __name__ == "__main__":
    import sys
    OUT.mkdir(parents=True, exist_ok=True)
    spp = int(os.environ.get("SPP", "128"))
    which = sys.argv[1:] or ["spot", "matpreview"]
    if "spot" in which:
        for name, comps in PREVIEWS.items():
            img = hg.render(scene(comps), spp=spp, seed=1)
            hg.write_image(OUT / f"{name}.png", img)
            print("wrote", OUT / f"{name}.png")
    if "matpreview" in which:
        matpreview_images(spp)
