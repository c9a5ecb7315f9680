"""Run one fuzz target under atheris (libFuzzer, coverage-guided over Python bytecode edges).

    python tests/fuzz/run.py TARGET [libFuzzer options...] [CORPUS_DIR...]

The first corpus folder receives new inputs; give a scratch folder first and the committed seed corpus
(tests/fuzz/corpus/TARGET) after it, so the committed files are only read. hybridgi and the parsers it
delegates to (plyfile, pynrrd, nibabel, jsonschema's checks are not fuzzed) are instrumented, so
libFuzzer's `cov:` counts edges in them. scripts/fuzz.sh and tests/test_fuzz_smoke.py call this.
A finding: atheris prints "Uncaught Python exception" (or libFuzzer "deadly signal" / "timeout") and
writes the input to the -artifact_prefix.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import atheris  # noqa: E402

os.environ.setdefault("OMP_NUM_THREADS", "1")
with atheris.instrument_imports(include=["hybridgi", "plyfile", "nrrd"]):
    import hybridgi  # noqa: F401
    import hybridgi.codecs.image  # noqa: F401
    import hybridgi.codecs.volume_files  # noqa: F401
    import hybridgi.film  # noqa: F401
    import hybridgi.io.obj  # noqa: F401
    import hybridgi.io.ply  # noqa: F401
    import hybridgi.io.serialized  # noqa: F401
    import hybridgi.job  # noqa: F401
    import hybridgi.loaders.gltf  # noqa: F401
    import hybridgi.loaders.json_scene  # noqa: F401
    import hybridgi.loaders.mitsuba  # noqa: F401
    import hybridgi.scenes.volume  # noqa: F401
    import plyfile  # noqa: F401
    import nrrd  # noqa: F401

import targets  # noqa: E402


def main():
    name = sys.argv[1]
    if name not in targets.ALL:
        sys.exit(f"unknown target {name!r} (targets: {', '.join(targets.ALL)})")
    if name == "core_arrays":
        targets.base_arrays()  # built once, outside the measured inputs

    def one(data: bytes) -> None:
        targets.run(name, data, atheris.FuzzedDataProvider)

    atheris.Setup([sys.argv[0]] + sys.argv[2:], one)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
