"""The fuzz smoke run (issue #20): every target of tests/fuzz/targets.py on 2500 inputs mutated from its committed
seed corpus, seed 1, in a subprocess (a segfault fails this test, not the suite); about 30-45 s of CPU. The long
coverage-guided runs are scripts/fuzz.sh (docs/reliability.md, "Fuzzing")."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import hybridgi

FUZZ = Path(__file__).resolve().parent / "fuzz"
sys.path.insert(0, str(FUZZ))
import targets  # noqa: E402

RUNS = 2500


def _env(tmp_path):
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(hybridgi.__file__).parent.parent), str(FUZZ)]),
                FUZZ_SMOKE_OUT=str(tmp_path), OMP_NUM_THREADS="1")


def test_every_target_has_a_seed_corpus_that_loads():
    for name in targets.ALL:
        files = [f for f in (FUZZ / "corpus" / name).iterdir() if f.is_file()]
        assert files, name
        assert sum(f.stat().st_size for f in files) < 64 * 1024, name  # small files only
        if name != "core_arrays":  # its seeds are steering bytes; some of them pick hostile arrays
            ok = [f.name for f in files if targets.run(name, f.read_bytes()) == "ok"]
            assert ok, f"{name}: no seed file loads and renders, so the fuzzer would only see errors"


def test_fuzz_smoke_run(tmp_path):
    r = subprocess.run([sys.executable, "-W", "ignore", str(FUZZ / "smoke.py"), str(RUNS), "1"], env=_env(tmp_path),
                       capture_output=True, text=True, timeout=1800)
    done = re.findall(r"^(\w+): (\d+) runs, (\d+) rendered/read", r.stdout, re.M)
    last = re.findall(r"^RUNNING (\w+)", r.stdout, re.M)
    assert r.returncode == 0, (f"rc {r.returncode} in target {last[-1] if last else '?'}: "
                               f"{[l for l in r.stdout.splitlines() if l.startswith('FINDING')]}")
    assert [d[0] for d in done] == targets.ALL
    assert all(int(n) == RUNS for _, n, _ in done)
    # the mutations reach past the first check: some inputs of every target still load (and render)
    assert all(int(ok) > 0 for _, _, ok in done), done


VDB_RUNS = 1000


def test_vdb_fuzz_smoke_run(tmp_path):
    """volume_vdb (targets.OPENVDB_TARGETS) under the interpreter that imports OpenVDB (Debian's python3): its seeds
    load, then 1000 mutated inputs with 0 findings; the reader runs in a fork per input (an abort inside OpenVDB is
    that input's one-line error), capped at 256 MiB over the process and 0.25 s of CPU as scripts/fuzz.sh runs it."""
    from hybridgi.codecs.volume_files import OPENVDB_PYTHON, openvdb_available
    if not openvdb_available():
        pytest.skip("OpenVDB's Python module (Debian python3-openvdb) is not installed")
    files = [f for f in (FUZZ / "corpus" / "volume_vdb").iterdir() if f.is_file()]
    assert files and sum(f.stat().st_size for f in files) < 64 * 1024
    # Debian's python3 sees the hybridgi package alone (a link to it), not the folder it is installed in: an
    # installed hybridgi sits in a venv's site-packages beside a NumPy built for that venv, which Debian's
    # OpenVDB (built against Debian's NumPy) must not import.
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "hybridgi").symlink_to(Path(hybridgi.__file__).parent, target_is_directory=True)
    env = dict(_env(tmp_path), HG_FUZZ_VDB_HEADROOM_MB="256", HG_FUZZ_VDB_CPU_S="0.25",
               PYTHONPATH=os.pathsep.join([str(pkg), str(FUZZ)]))
    r = subprocess.run([OPENVDB_PYTHON, "-W", "ignore", str(FUZZ / "smoke.py"), str(VDB_RUNS), "1", "volume_vdb"],
                       env=env, capture_output=True, text=True, timeout=1200)
    done = re.findall(r"volume_vdb: (\d+) runs, (\d+) rendered/read", r.stdout)  # (OpenVDB logs to stdout too)
    assert r.returncode == 0 and done, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert int(done[0][0]) == VDB_RUNS and int(done[0][1]) >= len(files), done  # every seed reads, and more


def test_atheris_harness_runs(tmp_path):
    pytest.importorskip("atheris")
    (tmp_path / "corpus").mkdir()
    r = subprocess.run([sys.executable, str(FUZZ / "run.py"), "mitsuba_xml", "-runs=300", "-seed=1", "-timeout=10",
                        f"-artifact_prefix={tmp_path}/", str(tmp_path / "corpus"), str(FUZZ / "corpus" / "mitsuba_xml")],
                       env=_env(tmp_path), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert re.search(r"Done 300 runs", r.stderr) and re.search(r"cov: \d{3,}", r.stderr), r.stderr[-2000:]
