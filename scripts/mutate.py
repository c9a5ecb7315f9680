"""Mutation audit of the image tests (issue #20, item 7): the smallest error each test catches.

Each run scales one part of every rendered scene by a factor (tests/mutation_plugin.py, loaded
with `-p mutation_plugin`: a BxDF type's weight, the area emitters' radiance, a light type's
strength, the material textures' texels; applied where the storages pack the records, so no
C++ rebuild) and runs the chosen tests. Factors go from large to small; a test that passes at
a factor is not run at the smaller ones (an image test's power grows with the error). The table:
test x part -> the smallest factor that still fails ("-": none of them; "BASE FAIL": the test
fails unmutated). CPU-heavy: run it under nice, on a subset.

  nice -n 15 python scripts/mutate.py                   # the representative subset below
  python scripts/mutate.py --factors 1.05,1.02 --test 'test_render.py::test_cornell_box_matches_mitsuba[cpu-2-64]=bxdf:lambert,emitter'
  python scripts/mutate.py --list                       # the subset

Run with PYTHONPATH pointing at the hybridgi to test (e.g. PYTHONPATH=src)."""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS_DIR = ROOT / "tests"

# A representative subset: each Mitsuba comparison with the parts its scene uses.
SUBSET = {
    "test_render.py::test_cornell_box_matches_mitsuba[cpu-2-64]": ["bxdf:lambert", "emitter"],
    "test_render.py::test_cornell_box_matches_mitsuba[cpu-8-256]": ["bxdf:lambert", "emitter"],
    "test_materials_mitsuba.py::test_materials_match_mitsuba[cpu-materials_rough_conductor]":
        ["bxdf:rough_conductor", "bxdf:lambert"],
    "test_materials_mitsuba.py::test_materials_match_mitsuba[cpu-materials_textured]": ["texture"],
    "test_xml_materials_mitsuba.py::test_xml_materials_match_mitsuba[cpu-plastic]":
        ["bxdf:plastic", "bxdf:rough_plastic"],
    "test_scenes_mitsuba.py::test_veach_mis_matches_mitsuba[cpu]": ["bxdf:rough_plastic", "emitter"],
    "test_lights_mitsuba.py::test_light_matches_mitsuba[cpu-point]": ["light:point"],
    "test_lights_mitsuba.py::test_light_matches_mitsuba[cpu-spot]": ["light:spot"],
    "test_lights_mitsuba.py::test_light_matches_mitsuba[cpu-envmap]": ["light:envmap"],
}


def run_pytest(nodeids: list[str], mutation: str | None, timeout: float, tests_dir: Path = TESTS_DIR) -> dict[str, str]:
    """{nodeid: "passed" | "failed" | "error" | "skipped"} of one pytest run."""
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "r.xml"
        env = dict(os.environ)
        env.pop("HG_MUTATE", None)
        if mutation:
            env["HG_MUTATE"] = mutation
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "mutation_plugin",
               f"--junitxml={xml}", *nodeids]
        try:
            # the plugin, after the tests folder itself (python -m puts the cwd first) and the library
            env["PYTHONPATH"] = os.pathsep.join(p for p in (env.get("PYTHONPATH"), str(TESTS_DIR)) if p)
            subprocess.run(cmd, cwd=tests_dir, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           timeout=timeout)
        except subprocess.TimeoutExpired:
            return dict.fromkeys(nodeids, "timeout")
        if not xml.exists():
            return dict.fromkeys(nodeids, "error")
        out = {}
        for case in ET.parse(xml).getroot().iter("testcase"):
            # junit names: classname "tests.test_render" (dotted from the rootdir), name "test_x[cpu-2-64]"
            nodeid = f"{case.get('classname').split('.')[-1]}.py::{case.get('name')}"
            kinds = {c.tag for c in case}
            out[nodeid] = ("failed" if "failure" in kinds else "error" if "error" in kinds
                           else "skipped" if "skipped" in kinds else "passed")
        return {n: out.get(f"{Path(n.split('::')[0]).name}::{n.split('::', 1)[1]}", "error") for n in nodeids}


def audit(tests: dict[str, list[str]], factors: list[float], timeout: float, log=print,
          tests_dir: Path = TESTS_DIR) -> dict:
    """{(test, part): smallest failing factor, None, or "BASE FAIL"}."""
    t0 = time.monotonic()
    base = run_pytest(list(tests), None, timeout, tests_dir)
    log(f"baseline ({time.monotonic() - t0:.0f} s): " + ", ".join(f"{short(t)} {r}" for t, r in base.items()))
    result = {}
    parts = sorted({p for ps in tests.values() for p in ps})
    for part in parts:
        alive = [t for t, ps in tests.items() if part in ps and base[t] == "passed"]
        for t, ps in tests.items():
            if part in ps:
                result[(t, part)] = None if base[t] == "passed" else f"BASE {base[t].upper()}"
        for f in factors:
            if not alive:
                break
            t1 = time.monotonic()
            r = run_pytest(alive, f"{part}={f}", timeout, tests_dir)
            caught = [t for t in alive if r[t] in ("failed", "error")]
            for t in caught:
                result[(t, part)] = f
            log(f"{part} x {f}: caught by {len(caught)} of {len(alive)} ({time.monotonic() - t1:.0f} s)"
                + "".join(f"\n    {short(t)}: {r[t]}" for t in alive))
            alive = caught
    return result


def short(nodeid: str) -> str:
    return nodeid.split("::", 1)[1]


def table(tests: dict[str, list[str]], result: dict) -> str:
    parts = sorted({p for ps in tests.values() for p in ps})
    lines = ["| test | " + " | ".join(parts) + " |", "|---|" + "---|" * len(parts)]
    for t, ps in tests.items():
        cells = []
        for p in parts:
            v = result.get((t, p), "") if p in ps else ""
            cells.append("" if p not in ps else "-" if v is None else str(v))
        lines.append(f"| `{t.split('::')[0]}::{short(t)}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--factors", default="1.10,1.05,1.02,1.01", help="descending, comma-separated (default %(default)s)")
    ap.add_argument("--test", action="append", default=[], metavar="NODEID=PART,PART",
                    help="a test (relative to tests/) and the parts to mutate; repeatable; default: the subset")
    ap.add_argument("--only", default=None, help="a substring: run only the subset's tests whose id contains it")
    ap.add_argument("--tests-dir", type=Path, default=TESTS_DIR,
                    help="the tests folder to run (default: this checkout's; e.g. another checkout's, to compare)")
    ap.add_argument("--timeout", type=float, default=1800, help="seconds per pytest run")
    ap.add_argument("--out", type=Path, default=None, help="also write the table (markdown) here")
    ap.add_argument("--list", action="store_true", help="print the subset and exit")
    args = ap.parse_args(argv)
    tests = dict(SUBSET)
    if args.test:
        tests = {}
        for spec in args.test:
            nodeid, sep, parts = spec.rpartition("=")
            if not sep or not parts:
                ap.error(f"--test: expected NODEID=PART[,PART...], got {spec!r}")
            tests[nodeid] = parts.split(",")
    if args.only:
        tests = {t: p for t, p in tests.items() if args.only in t}
    if args.list:
        for t, p in tests.items():
            print(t, "=", ",".join(p))
        return 0
    factors = sorted((float(x) for x in args.factors.split(",")), reverse=True)
    if not tests or any(f <= 1 for f in factors):
        ap.error("need at least one test and factors > 1")
    result = audit(tests, factors, args.timeout, log=lambda s: print(s, flush=True), tests_dir=args.tests_dir)
    md = table(tests, result)
    print(md)
    if args.out:
        args.out.write_text(md + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
