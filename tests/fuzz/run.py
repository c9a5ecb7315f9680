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
import targets  # noqa: E402  (it imports hybridgi only inside the targets, after the instrumentation below)

if len(sys.argv) > 1 and sys.argv[1] in targets.OPENVDB_TARGETS:
    # Debian's python3 with python3-openvdb (scripts/fuzz.sh's VDB_PYTHON): only the volume reader is importable
    # there (the scene loaders' libraries are the project environment's). OpenVDB's C++ extension is not
    # instrumented (atheris sees Python bytecode; the module is Debian's build, not compiled for libFuzzer): `cov`
    # counts edges in hybridgi's Python, and a crash inside the extension still ends the run as a finding.
    with atheris.instrument_imports(include=["hybridgi"]):
        import hybridgi.codecs.volume_files  # noqa: F401
        try:
            import hybridgi.codecs._openvdb_read  # noqa: F401
        except ImportError:  # main() says which interpreter to use
            pass
else:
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


def main():
    name = sys.argv[1]
    if name not in targets.ALL and name not in targets.OPENVDB_TARGETS:
        sys.exit(f"unknown target {name!r} (targets: {', '.join(targets.ALL + list(targets.OPENVDB_TARGETS))})")
    if name in targets.OPENVDB_TARGETS and targets.openvdb_reader() is None:
        sys.exit(f"{name}: this interpreter ({sys.executable}) cannot import OpenVDB's Python module, so .vdb "
                 f"files would be read in a subprocess per file; run it with Debian's python3 (scripts/fuzz.sh)")
    if name == "core_arrays":
        targets.base_arrays()  # built once, outside the measured inputs

    def one(data: bytes) -> None:
        targets.run(name, data, atheris.FuzzedDataProvider)

    atheris.Setup([sys.argv[0]] + sys.argv[2:], one)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
