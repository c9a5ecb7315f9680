#!/usr/bin/env python3
"""Reading the shared real volumes once through codecs/volume_files.py: shape, value range and wall time
(best of --repeats, in this process, after one warm-up read that also compiles Warp's kernel).
Data in ../shared/scenes (read by benchmarks only, never by tests): stent.nrrd (gzip NRRD CT), the CT
head (a zip holding raw uint8 256 x 256 x 109, x fastest: extracted to a temporary file and read as raw
samples with shape=/dtype=), the MNI152 T1 (.nii.gz), and Warp's rocks/torus NanoVDB level sets
(converted with level_set="density"). Numbers in docs/media.md ("Volume files"). Not a test.

    PYTHONPATH=src python3 bench/bench_volume_files.py [--repeats 3]
"""
import argparse
import glob
import os
import tempfile
import time
import zipfile

import numpy as np

from hybridgi.codecs.volume_files import read_volume

SHARED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "scenes")


def cases(tmp):
    three = os.path.join(SHARED, "volumes-threejs-examples")
    with zipfile.ZipFile(os.path.join(three, "head256x256x109.zip")) as z:
        z.extract("head256x256x109", tmp)
    yield "stent.nrrd", os.path.join(three, "stent.nrrd"), {}
    yield "head256x256x109 (raw)", os.path.join(tmp, "head256x256x109"), {"shape": (256, 256, 109), "dtype": "uint8"}
    for p in sorted(glob.glob(os.path.join(SHARED, "volume-mni152-t1-nilearn", "*.nii.gz"))):
        yield os.path.basename(p), p, {}
    for n in ("torus.nvdb", "rocks.nvdb"):
        yield n, os.path.join(SHARED, "nanovdb-warp", n), {"level_set": "density"}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    print("| file | values (z, y, x) | file dtype | range | voxel size (world) | read, s |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, path, kw in cases(tmp):
            vf = read_volume(path, **kw)  # warm-up (Warp compiles its kernel once per machine)
            best = float("inf")
            for _ in range(a.repeats):
                t = time.perf_counter()
                vf = read_volume(path, **kw)
                best = min(best, time.perf_counter() - t)
            h = np.linalg.norm(vf.to_world[:3, :3], axis=0) / np.array(vf.values.shape[:3][::-1])
            print(f"| {name} | {vf.values.shape} | {vf.dtype} | {vf.value_range[0]:g} .. {vf.value_range[1]:g} | "
                  f"{np.round(h, 4).tolist()} | {best:.3f} |")


if __name__ == "__main__":
    main()
