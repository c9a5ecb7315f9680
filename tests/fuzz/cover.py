"""Line coverage (coverage.py) of a fuzz target's own modules, replaying a corpus: the figure of
docs/reliability.md's "Fuzzing" table next to libFuzzer's edge count.

    PYTHONPATH=src python tests/fuzz/cover.py TARGET CORPUS_DIR...     # prints "TARGET covered/statements pct"
"""
from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

# the modules that parse each target's format (what its coverage is about); paths under src/hybridgi
MODULES = {
    "json": ["loaders/json_scene.py"],
    "obj": ["io/obj.py"],
    "ply": ["io/ply.py"],
    "gltf": ["loaders/gltf.py", "loaders/gltf_container.py", "loaders/gltf_materials.py"],
    "glb": ["loaders/gltf.py", "loaders/gltf_container.py", "loaders/gltf_materials.py"],
    "mitsuba_xml": ["loaders/mitsuba/xml.py", "loaders/mitsuba/reader.py", "loaders/mitsuba/builder.py"],
    "serialized": ["io/serialized.py"],
    "bezier": ["codecs/bezier_patches.py"],
    "image_png": ["codecs/image.py"], "image_jpeg": ["codecs/image.py"], "image_exr": ["codecs/image.py"],
    "image_hdr": ["codecs/image.py"], "image_pfm": ["codecs/image.py"],
    "volume_vol": ["codecs/volume_files.py", "codecs/mitsuba_vol.py"], "volume_nrrd": ["codecs/volume_files.py"],
    "volume_nifti": ["codecs/volume_files.py"], "volume_npy": ["codecs/volume_files.py"],
    "volume_npz": ["codecs/volume_files.py"], "volume_raw": ["codecs/volume_files.py"],
    "volume_vdb": ["codecs/volume_files.py"],  # (_openvdb_read.py runs in the reader's fork: not traced)
    "scene_npz": ["render.py"], "checkpoint": ["film.py", "job.py"], "core_arrays": ["render.py"],
}


def main():
    import coverage
    name, dirs = sys.argv[1], sys.argv[2:]
    import hybridgi
    root = Path(hybridgi.__file__).parent
    files = [str(root / m) for m in MODULES[name]]
    cov = coverage.Coverage(include=files, data_file=None)
    import targets
    inputs = sorted({p for d in dirs for p in Path(d).iterdir() if p.is_file()})
    cov.start()
    for p in inputs:
        try:
            targets.run(name, p.read_bytes())
        except Exception:  # noqa: BLE001 - open findings still count for coverage
            pass
    cov.stop()
    run = tot = 0
    for f in files:
        _, statements, _, missing, _ = cov.analysis2(f)
        run += len(statements) - len(missing)
        tot += len(statements)
    print(f"{name} {run}/{tot} {100.0 * run / max(tot, 1):.0f}% ({len(inputs)} inputs; {', '.join(MODULES[name])})")


if __name__ == "__main__":
    main()
