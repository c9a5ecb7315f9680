#!/usr/bin/env python3
"""Mitsuba 3 references of whole test scenes that the importer loads unchanged, rendered at a
reduced film size (the only change, made on a temporary copy next to the original so that
relative mesh paths resolve the same way), for tests/test_scenes_mitsuba.py:

  scene_veach_mis.npz   tests/data/mitsuba/veach_mis/veach_mis.xml at 192x128: Veach's MIS
                        scene (four roughplastic plates, five spherical lights of equal power)

Each reference is the mean of K independently seeded renders; the spread of the K chunk
images gives a per-pixel standard error (scripts/reference_io.py).

    cd /tmp && DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        python3 /work/main/scripts/make_scene_references.py [--chunks K] [--only NAME]
"""
import argparse
import re
import time
from pathlib import Path

import numpy as np

from reference_io import save_reference, summary  # scripts/ is on sys.path when run as a script
import mitsuba as mi

ROOT = Path(__file__).resolve().parents[1]
SCENES = {  # name -> (file, width, height, spp per chunk, seed base)
    "veach_mis": ("tests/data/mitsuba/veach_mis/veach_mis.xml", 192, 128, 256, 60000),
}


def resized_copy(path: Path, w: int, h: int) -> Path:
    text = path.read_text()
    text, nw = re.subn(r'(<integer name="width" value=")\d+(")', rf"\g<1>{w}\g<2>", text)
    text, nh = re.subn(r'(<integer name="height" value=")\d+(")', rf"\g<1>{h}\g<2>", text)
    assert nw == 1 and nh == 1, "expected one film width and height"
    out = path.with_name(f".{path.stem}.{w}x{h}.xml")
    out.write_text(text)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=32)
    ap.add_argument("--only", action="append", choices=sorted(SCENES))
    ap.add_argument("--out", default=str(ROOT / "tests/data/references"))
    args = ap.parse_args()
    mi.set_variant("llvm_ad_rgb")  # needs DRJIT_LIBLLVM_PATH
    for name in args.only or list(SCENES):
        rel, w, h, spp, seed0 = SCENES[name]
        tmp = resized_copy(ROOT / rel, w, h)
        try:
            scene = mi.load_file(str(tmp))
        finally:
            tmp.unlink()
        seeds = [seed0 + k for k in range(args.chunks)]
        # A file without an integrator gets Mitsuba's default (path, max_depth -1), as hybridgi's importer does.
        integ = scene.integrator() or mi.load_dict({"type": "path"})
        t0 = time.time()
        chunks = np.stack([np.array(mi.render(scene, integrator=integ, spp=spp, seed=s), dtype=np.float64)
                           for s in seeds])
        meta = dict(mitsuba_version=mi.__version__, variant="llvm_ad_rgb", scene=rel, width=w, height=h,
                    spp_total=spp * args.chunks, chunks=args.chunks, seeds=seeds)
        info = save_reference(Path(args.out) / f"scene_{name}.npz", chunks, meta)
        print(summary(Path(args.out) / f"scene_{name}.npz", args.chunks, spp, time.time() - t0, info), flush=True)


if __name__ == "__main__":
    main()
