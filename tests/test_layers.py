"""The Python layering (docs/ARCHITECTURE.md): the import-linter contracts in pyproject.toml hold for
the hybridgi these tests import (installed or from src/), and no module import cycle exists.

Each check also runs on a copy of the package with one deliberate violation, which it must reject,
so a contract that cannot fail (a typo in a module name, an ignore that matches everything) shows.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import hybridgi

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"
PACKAGE = Path(hybridgi.__file__).resolve().parent

# Every cycle of the module graph (strongly connected components of more than one module), found
# with grimp, the graph import-linter builds. acyclic_siblings sees cycles between siblings only,
# not between a package's __init__ and its own modules.
_CYCLES = textwrap.dedent("""
    import grimp
    g = grimp.build_graph("hybridgi")
    index, low, stack, on, cycles = {}, {}, [], set(), []
    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g.find_modules_directly_imported_by(v)):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while not comp or comp[-1] != v:
                comp.append(stack.pop())
                on.discard(comp[-1])
            if len(comp) > 1:
                cycles.append(sorted(comp))
    for m in sorted(g.modules):
        if m not in index:
            visit(m)
    print("\\n".join(" <-> ".join(c) for c in cycles) or "no cycles")
""")


def _run(args: list[str], root: Path, cwd: Path) -> subprocess.CompletedProcess:
    """Run Python with `root` (the folder holding a hybridgi package) first on the path."""
    return subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(root)})


def _lint(root: Path, cwd: Path) -> subprocess.CompletedProcess:
    assert PYPROJECT.is_file(), f"the contracts live in {PYPROJECT}"
    return _run(["-c", "from importlinter.cli import lint_imports_command as c; c()",
                 "--no-cache", "--no-logo", str(PYPROJECT)], root, cwd)


def _cycles(root: Path, cwd: Path) -> str:
    r = _run(["-c", _CYCLES], root, cwd)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout.strip()


def _copy(tmp_path: Path) -> Path:
    """The Python sources of the tested package under tmp_path/src/hybridgi (all import-linter reads)."""
    root = tmp_path / "src"
    shutil.copytree(PACKAGE, root / "hybridgi", ignore=lambda d, names: [
        n for n in names if not (n.endswith(".py") or (Path(d) / n).is_dir()) or n == "__pycache__"])
    return root


def test_contracts_hold(tmp_path):
    r = _lint(PACKAGE.parent, tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 0 and "0 broken" in out, out
    assert out.count(" KEPT") == 3, out  # all three contracts of pyproject.toml ran


def test_no_import_cycle(tmp_path):
    assert _cycles(PACKAGE.parent, tmp_path) == "no cycles"


@pytest.mark.parametrize("path, line, expected", [
    # an upward import: the scene graph using the renderer
    ("scene/graph.py", "from ..render import Session", "hybridgi.scene is not allowed to import hybridgi.render"),
    # upward through the facade: `import hybridgi` reaches every layer
    ("codecs/files.py", "import hybridgi", "hybridgi.codecs is not allowed to import hybridgi.loaders"),
    # a cycle inside one layer (json_writer already imports json_scene)
    ("loaders/json_scene.py", "from . import json_writer", "No cycles are allowed in hybridgi.loaders"),
    # one shape kind using another
    ("scene/analytic/sphere.py", "from . import disk",
     "hybridgi.scene.analytic.sphere is not allowed to import hybridgi.scene.analytic.disk"),
    # the denoiser is below the renderer it serves (Session.denoised imports it)
    ("denoising.py", "from .render import Session", "hybridgi.denoising is not allowed to import hybridgi.render"),
    # a top-level module the layers do not place
    ("extra.py", "", "The following modules are not listed as layers: - hybridgi.extra"),
])
def test_contracts_reject_a_violation(tmp_path, path, line, expected):
    root = _copy(tmp_path)
    assert _lint(root, tmp_path).returncode == 0  # the copy itself is clean
    f = root / "hybridgi" / path
    f.write_text((f.read_text() if f.exists() else "") + f"\n{line}\n")
    r = _lint(root, tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode != 0 and expected in " ".join(out.split()), out  # the report wraps long lines


def test_cycle_check_finds_a_package_cycle(tmp_path):
    root = _copy(tmp_path)
    # The package finds its kinds by listing itself (no static import); plant one that imports
    # sphere, and sphere importing the package back.
    pkg = root / "hybridgi" / "scene" / "analytic"
    (pkg / "__init__.py").write_text((pkg / "__init__.py").read_text() + "\nfrom . import sphere  # noqa\n")
    f = pkg / "sphere.py"
    f.write_text(f.read_text() + "\nfrom . import SHAPE_TYPES\n")
    assert _cycles(root, tmp_path) == "hybridgi.scene.analytic <-> hybridgi.scene.analytic.sphere"
