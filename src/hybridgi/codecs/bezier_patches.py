"""Readers for bicubic Bezier patch files (the Utah teapot family).

Three plain-text layouts are recognised from their first lines:

* the classic Newell/Crow ``teapot`` file: a line with the patch count N, N lines
  of 16 comma- or space-separated **1-based** vertex indices, a line with the
  vertex count M, M lines ``x, y, z``;
* the same with keywords and **0-based** indices: ``patches N`` ... ``vertices M`` ...;
* ``.bpt``: a line with N, then per patch a line ``3 3`` (the degrees in u and v;
  only bicubic patches are supported) followed by 16 lines ``x y z``.

Each patch is 4x4 control points, row-major. Blank lines and ``#`` comments are
skipped. Every error names the file and line.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from .files import read_bytes


def read_patches(path) -> np.ndarray:
    """Control points (N, 16, 3) float64 from a patch file."""
    path = Path(path)
    raw = read_bytes(path, "Bezier patch file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SceneError(f"{path}: not a text file (expected a Bezier patch file)") from None
    return parse_patches(text, str(path))


def parse_patches(text: str, source: str = "<string>") -> np.ndarray:
    lines = []  # (line number, tokens)
    for no, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].replace(",", " ").split()
        if line:
            lines.append((no, line))
    if not lines:
        raise SceneError(f"{source}: empty Bezier patch file")
    pos = 0

    def fail(no, msg):
        raise SceneError(f"{source}:{no}: {msg}")

    def count(keyword=None):
        nonlocal pos
        if pos >= len(lines):
            fail(lines[-1][0], f"file ends early: expected {'`' + keyword + ' N`' if keyword else 'a count'}")
        no, tok = lines[pos]
        pos += 1
        if keyword is not None:
            if len(tok) != 2 or tok[0] != keyword:
                fail(no, f"expected `{keyword} N`, got {' '.join(tok)!r}")
            tok = tok[1:]
        if len(tok) != 1:
            fail(no, f"expected one count, got {' '.join(tok)!r}")
        try:
            n = int(tok[0])
        except ValueError:
            fail(no, f"expected an integer count, got {tok[0]!r}")
        if n < 1:
            fail(no, f"expected a positive count, got {n}")
        return no, n

    def numbers(k, kind, what):
        nonlocal pos
        if pos >= len(lines):
            fail(lines[-1][0], f"file ends early: expected {what}")
        no, tok = lines[pos]
        pos += 1
        if len(tok) != k:
            fail(no, f"expected {what} ({k} numbers), got {len(tok)}")
        try:
            vals = [kind(t) for t in tok]
        except ValueError:
            fail(no, f"expected {what}, got {' '.join(tok)!r}")
        if kind is float and not all(np.isfinite(vals)):
            fail(no, f"{what} is not finite")
        return no, vals

    def indexed(base, keyword_v=None):
        idx = [numbers(16, int, "16 vertex indices") for _ in range(n_patches)]
        _, m = count(keyword_v)
        verts = np.array([numbers(3, float, "a vertex x y z")[1] for _ in range(m)], np.float64)
        if pos < len(lines):
            fail(lines[pos][0], f"unexpected data after the {m} vertices")
        out = np.empty((n_patches, 16, 3))
        for p, (no, ii) in enumerate(idx):
            ii = np.asarray(ii) - base
            if ii.min() < 0 or ii.max() >= m:
                bad = int((ii + base)[(ii < 0) | (ii >= m)][0])
                fail(no, f"vertex index {bad} out of range ({base}..{m - 1 + base})")
            out[p] = verts[ii]
        return out

    if lines[0][1][0] == "patches":
        _, n_patches = count("patches")
        return indexed(0, "vertices")
    _, n_patches = count()
    if pos < len(lines) and len(lines[pos][1]) == 2:  # .bpt: degrees, then 16 points per patch
        out = np.empty((n_patches, 16, 3))
        for p in range(n_patches):
            no, deg = numbers(2, int, "the patch degrees `3 3`")
            if deg != [3, 3]:
                fail(no, f"patch {p}: degrees {deg[0]} {deg[1]}; only bicubic patches (3 3) are supported")
            for k in range(16):
                out[p, k] = numbers(3, float, "a control point x y z")[1]
        if pos < len(lines):
            fail(lines[pos][0], f"unexpected data after the {n_patches} patches")
        return out
    return indexed(1)
