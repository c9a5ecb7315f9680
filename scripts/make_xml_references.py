#!/usr/bin/env python3
"""Render Mitsuba 3 references of Mitsuba XML scenes for hybridgi's importer tests.

The scene is rendered from the same XML files that the test loads with hybridgi
(tests/data/mitsuba/cbox/cbox-rgb.xml with its fragments/ and meshes/), so the
comparison checks the importer and the renderer together. Like
scripts/make_references.py, each reference is the mean of K independently seeded
renders, and their spread gives a per-pixel standard error.

Scenes: the Cornell box, tests/data/mitsuba/emitters/area_no_bsdf.xml (a rectangle light without
a BSDF, which Mitsuba gives a black diffuse BSDF) and tests/data/mitsuba/emitters/textured_area.xml
(area emitters with a bitmap radiance on a mesh, a rectangle and a sphere).

Changes to the files: every <rfilter> becomes <rfilter type="box"/> (hybridgi's
film is a box filter: each pixel averages its own samples); the scene is
rendered at the film's own size and max_depth, both from the XML.
The rewrite happens on a copy in a temporary folder; Mitsuba runs with that
folder as its working directory (it crashes when started in /work/main).

Usage: DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
       python3 scripts/make_xml_references.py [--chunks K] [--spp N] [--only NAME] [--out DIR]
(--variant scalar_rgb needs no libLLVM: the area_no_bsdf scene then takes about 2 minutes)
"""
import argparse
import os
import re
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from reference_io import save_reference  # scripts/ is on sys.path when run as a script

REPO = Path(__file__).resolve().parents[1]
# (name of the reference, scene folder under tests/data/mitsuba, main file, spp per chunk, first seed)
SCENES = [("mitsuba_cbox_rgb", "cbox", "cbox-rgb.xml", 192, 0),
          ("mitsuba_area_no_bsdf", "emitters", "area_no_bsdf.xml", 512, 50000),
          ("mitsuba_textured_emitters", "emitters", "textured_area.xml", 512, 51000)]
LLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"


def box_filter_copy(src: Path, dst: Path) -> list[str]:
    """Copy the scene folder, replacing every <rfilter> by a box filter. Returns the files changed."""
    shutil.copytree(src, dst)
    n = []
    for f in dst.rglob("*.xml"):
        tree = ET.parse(f)
        changed = False
        for parent in tree.iter():
            for i, child in enumerate(list(parent)):
                if child.tag == "rfilter" and (child.get("type") != "box" or len(child)):
                    parent.remove(child)
                    parent.insert(i, ET.Element("rfilter", {"type": "box"}))
                    changed = True
        if changed:
            tree.write(f, encoding="utf-8")
            n.append(f.relative_to(dst).as_posix())
    return sorted(n)


def pick_variant(mi, only=None):
    for v in [only] if only else ("llvm_ad_rgb", "scalar_rgb"):  # llvm is ~10x faster but needs libLLVM
        try:
            mi.set_variant(v)
            return v
        except Exception as e:  # noqa: BLE001 - any failure means "try the next one"
            print(f"variant {v} unavailable: {e}")
    raise SystemExit("no usable Mitsuba variant")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=32)
    ap.add_argument("--spp", type=int, help="samples per pixel per chunk (default: the scene's)")
    ap.add_argument("--only", action="append", choices=[s[0] for s in SCENES])
    ap.add_argument("--variant", choices=["llvm_ad_rgb", "scalar_rgb"],
                    help="default: llvm_ad_rgb if it starts, else scalar_rgb (a broken libLLVM can crash it)")
    ap.add_argument("--out", default=str(REPO / "tests/data/references"))
    args = ap.parse_args()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if os.path.exists(LLVM):
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", LLVM)

    with tempfile.TemporaryDirectory(prefix="hybridgi-xmlref-") as tmp:
        os.chdir(tmp)  # before Mitsuba is imported: it must not run in the repository
        import mitsuba as mi
        variant = pick_variant(mi, args.variant)
        for name, folder, main_file, spp, seed0 in SCENES:
            if args.only and name not in args.only:
                continue
            spp = args.spp or spp
            scene_dir = Path(tmp) / folder
            replaced = box_filter_copy(REPO / "tests/data/mitsuba" / folder, scene_dir)
            scene = mi.load_file(str(scene_dir / main_file))
            film = scene.sensors()[0].film()
            assert "BoxFilter" in str(film.rfilter()), film.rfilter()
            width, height = (int(v) for v in film.size())
            integ = str(scene.integrator())  # e.g. "PathIntegrator[max_depth = 6, rr_depth = 5]"
            assert integ.startswith("PathIntegrator"), integ
            max_depth = int(re.search(r"max_depth = (-?\d+)", integ).group(1))
            t0 = time.time()
            seeds = [seed0 + k for k in range(args.chunks)]
            chunks = np.stack([np.array(mi.render(scene, spp=spp, seed=s), dtype=np.float64) for s in seeds])
            dt = time.time() - t0
            spp_total = spp * args.chunks
            meta = dict(mitsuba_version=mi.__version__, variant=variant,
                        scene=f"tests/data/mitsuba/{folder}/{main_file}", rfilter="box",
                        rfilter_rewritten_in=replaced, width=width, height=height, integrator="path",
                        max_depth=max_depth, chunks=args.chunks, spp_per_chunk=spp,
                        spp_total=spp_total, seeds=seeds, render_seconds=round(dt, 1))
            path = out / f"{name}.npz"
            info = save_reference(path, chunks, meta)
            print(f"{path.name}: {width}x{height}, {spp_total} spp in {dt:.1f}s, dtype {info['dtype']}, "
                  f"{info['mb']:.2f} MB, p99 f16-quant/stderr {info['ratio']:.3f}, "
                  f"median rel. stderr {info['median_rel_stderr']:.4f}")


if __name__ == "__main__":
    main()
