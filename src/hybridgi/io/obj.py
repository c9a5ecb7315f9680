"""Wavefront OBJ (+MTL) loading.

Library: none — a small strict parser here. trimesh was tried first (it is
already a dependency) and rejected for OBJ: with `maintain_order=True` it
silently drops `f v//vn` normals, regroups faces by material, leaves quads
untriangulated, resolves negative indices against the end of the file instead
of the current position, skips malformed lines and a missing MTL without a
word, and reports no line numbers. pywavefront and the PyPI `tinyobjloader`
wheel are unmaintained. The subset a renderer needs (v, vt, vn, f, usemtl,
mtllib; newmtl/Kd/Ke in the MTL) is small enough to parse strictly, with every
error naming the file and the line.

Mapping: polygons are fan-triangulated (v0 v1 v2, v0 v2 v3, ...) and faces
keep file order; each distinct v/vt/vn corner becomes one vertex (in order of
first use), since the kernel has a single index stream. Normals/uvs are kept
only when every face corner has them. Each `usemtl` name the MTL defines is a
slot: `Kd` -> Material(reflectance) (grey 0.5 when absent), `Ke` with a channel
> 0 -> `kernel.slot_emission[name] = rgb`. Faces before any `usemtl`, or naming
a material the MTL does not define, get slot -1 (the node's material). An
`mtllib` naming a file that does not exist is a SceneWarning, not an error
(Mitsuba ignores mtllib altogether, and real files such as the Stanford Happy
Buddha OBJ name MTLs that were never shipped): every face then gets slot -1.
Other statements (o, g, s, l, p, vp, map_*, ...) are ignored.

Normals: the file's `vn` only; a mesh without them keeps normals None here
(the scene loader then computes smooth ones, see MeshKernel.compute_vertex_normals).
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ..codecs.files import read_bytes
from ..errors import SceneError, SceneWarning
from ..scene.graph import Material, MeshKernel

_KINDS = ("v", "vt", "vn")


def load_obj(path) -> MeshKernel:
    path = Path(path)
    v, vt, vn, corners, face_len, face_mtl, mtllib, mtllib_line = _parse(path, _read_text(path))
    mats, emission = _read_mtl(path.parent / mtllib, path, mtllib_line) if mtllib else ({}, {})

    # one vertex per distinct (v, vt, vn) corner, numbered in order of first use
    uniq, first, inverse = np.unique(corners, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    uniq, corner_vertex = uniq[order], rank[inverse.reshape(-1)]

    # fan: the face with corners s..s+n-1 gives (s, s+k, s+k+1), k = 1..n-2
    t = face_len - 2
    start = np.repeat(np.cumsum(face_len) - face_len, t)
    k = np.arange(t.sum()) - np.repeat(np.cumsum(t) - t, t) + 1
    tris = corner_vertex[np.stack([start, start + k, start + k + 1], axis=1)]

    normals = vn[uniq[:, 2]] if np.all(uniq[:, 2] >= 0) else None
    uvs = vt[uniq[:, 1]] if np.all(uniq[:, 1] >= 0) else None
    if uvs is not None:  # OBJ's v points up; hybridgi (like Mitsuba 3 and glTF) has v = 0 at the image top
        uvs = uvs.copy()
        uvs[:, 1] = 1.0 - uvs[:, 1]
    names = [m for m in dict.fromkeys(face_mtl) if m in mats]  # used and defined, in first-use order
    slot_of = {m: i for i, m in enumerate(names)}
    slots = np.repeat(np.array([slot_of.get(m, -1) for m in face_mtl], np.int32), t)
    kern = MeshKernel(v[uniq[:, 0]], tris, normals=normals, uvs=uvs, face_slots=slots, slot_names=names,
                      slot_materials={m: mats[m] for m in names}, source=str(path))
    kern.slot_emission = {m: emission[m] for m in names if m in emission}
    return kern


def _parse(path: Path, text: str):
    """Parse and validate. Returns v (V,3), vt (T,2), vn (N,3), corners (C,3) 0-based
    (v, vt, vn; -1 = absent), face_len (F,), per-face material names, mtllib and its line."""
    lists = {"v": [], "vt": [], "vn": []}
    corners, face_len, face_mtl, face_line = [], [], [], []
    cur, mtllib, mtllib_line = None, None, 0
    lines = text.splitlines()
    for lineno, line in enumerate(lines, 1):
        toks = line.split()
        if not toks or toks[0].startswith("#"):
            continue
        key = toks[0]
        if key in ("v", "vn"):
            lists[key].append(_floats(path, lineno, toks, 3, f"{key} x y z"))
        elif key == "vt":  # v is optional in OBJ (1-D textures)
            uv = _floats(path, lineno, toks, 2 if len(toks) > 2 else 1, "vt u v")
            lists[key].append(uv + [0.0] * (2 - len(uv)))
        elif key == "f":
            if len(toks) < 4:
                raise SceneError(f"{path}: line {lineno}: a face needs at least 3 vertices, got {line.strip()!r}")
            for tok in toks[1:]:
                corners.append(_corner(path, lineno, tok, lists, max(len(lines), 2**31)))
            face_len.append(len(toks) - 1)
            face_mtl.append(cur)
            face_line.append(lineno)
        elif key == "usemtl":
            cur = " ".join(toks[1:])
        elif key == "mtllib" and mtllib is None and len(toks) > 1:
            mtllib, mtllib_line = " ".join(toks[1:]), lineno
    if not corners:
        raise SceneError(f"{path}: no faces found (expected 'f' lines with at least 3 vertex indices)")
    corners, face_len = np.asarray(corners, np.int64), np.asarray(face_len, np.int64)
    for j, kind in enumerate(_KINDS):  # positive indices may point forward: check once all are read
        bad = np.flatnonzero(corners[:, j] >= len(lists[kind]))
        if len(bad):
            f = np.searchsorted(np.cumsum(face_len), bad[0], side="right")
            raise SceneError(f"{path}: line {face_line[f]}: {kind} index {corners[bad[0], j] + 1} is out of range "
                             f"(the file defines {len(lists[kind])})")
    arr = [np.asarray(lists[kd], np.float64).reshape(-1, w) for kd, w in zip(_KINDS, (3, 2, 3))]
    return (*arr, corners, face_len, face_mtl, mtllib, mtllib_line)


def _corner(path, lineno, tok, lists, max_elements):
    parts = tok.split("/")
    try:
        ref = [int(x) if x else None for x in parts]
    except ValueError:
        ref = []
    if not 1 <= len(ref) <= 3 or ref[0] is None:
        raise SceneError(f"{path}: line {lineno}: expected vertex references like '3', '3/1', '3//2' or "
                         f"'3/1/2', got {tok!r}")
    out = [-1, -1, -1]
    for j, r in enumerate(ref):
        if r is None:
            continue
        n = len(lists[_KINDS[j]])
        i = n + r if r < 0 else r - 1  # negative: relative to the elements defined so far
        if r == 0 or i < 0:
            raise SceneError(f"{path}: line {lineno}: {_KINDS[j]} index {r} is out of range "
                             f"({n} defined before this face)")
        if i >= max_elements:  # a forward reference past anything the file can define (one element a line;
            # found by fuzzing: a 60-digit index overflowed int64)
            raise SceneError(f"{path}: line {lineno}: {_KINDS[j]} index {r} is out of range "
                             f"(the file cannot define more than {max_elements})")
        out[j] = i
    return out


def _read_text(path: Path) -> str:
    data = read_bytes(path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise SceneError(f"{path}: line {line}: not a text file (expected UTF-8 OBJ/MTL text)") from None


def _floats(path, lineno, toks, n, what):
    try:
        vals = [float(t) for t in toks[1:1 + n]]
    except ValueError:
        vals = []
    if len(vals) < n:
        raise SceneError(f"{path}: line {lineno}: expected '{what}' with {n} numbers, got {' '.join(toks)!r}")
    if not all(math.isfinite(x) for x in vals):
        raise SceneError(f"{path}: line {lineno}: {toks[0]} contains NaN or infinity")
    return vals


def _read_mtl(mtl: Path, obj: Path, lineno: int):
    """Return ({name: Material}, {name: emission rgb with a channel > 0}); ({}, {}) with a
    SceneWarning when the file does not exist. The mapping is documented in
    docs/scene-format.md ('OBJ and MTL'): Kd/map_Kd -> Lambert, Ks/Ns/map_Ks -> Blinn,
    illum 3/5 -> mirror, illum 4/6/7/9 -> dielectric (Ni), d/map_d -> alpha cut-out,
    Ke -> emission."""
    if not mtl.exists():
        warnings.warn(f"{obj}: line {lineno}: material library not found: {mtl} (named by 'mtllib'); "
                      f"all faces use the node's material", SceneWarning, stacklevel=3)
        return {}, {}
    if not mtl.is_file():
        raise SceneError(f"{obj}: line {lineno}: material library {mtl} is not a file (named by 'mtllib')")
    props: dict[str, dict] = {}
    emission, name = {}, None
    for lineno, line in enumerate(_read_text(mtl).splitlines(), 1):
        toks = line.split()
        if not toks or toks[0].startswith("#"):
            continue
        key = toks[0].lower()
        if key == "newmtl":
            if len(toks) < 2:
                raise SceneError(f"{mtl}: line {lineno}: expected 'newmtl <name>'")
            name = " ".join(toks[1:])
            props[name] = {"line": lineno}
            continue
        if key not in ("kd", "ke", "ks", "ns", "ni", "d", "tr", "illum", "map_kd", "map_ks", "map_d", "map_bump",
                       "bump", "norm"):
            continue
        if name is None:
            raise SceneError(f"{mtl}: line {lineno}: {toks[0]} before any 'newmtl'")
        if key in ("kd", "ke", "ks"):
            if len(toks) == 2:  # a single value means grey
                toks = toks + toks[1:] * 2
            rgb = _floats(mtl, lineno, toks, 3, f"{toks[0]} r g b")
            if min(rgb) < 0:
                raise SceneError(f"{mtl}: line {lineno}: {toks[0]} must be non-negative, got {rgb}")
            if key == "ke":
                if max(rgb) > 0:
                    emission[name] = tuple(rgb)
            else:
                props[name][key] = tuple(rgb)
        elif key in ("ns", "ni", "d", "tr", "illum"):
            v = _floats(mtl, lineno, toks, 1, f"{toks[0]} value")[0]
            props[name][key] = v
        else:  # texture maps: the file name is the last token (options before it are ignored)
            if len(toks) < 2:
                raise SceneError(f"{mtl}: line {lineno}: expected '{toks[0]} <file>'")
            props[name][key] = (mtl.parent / toks[-1], lineno)
    mats = {n: _mtl_material(n, p, mtl) for n, p in props.items()}
    return mats, emission


def _mtl_texture(spec, mtl, srgb=True):
    from ..scene.graph import Texture
    path, lineno = spec
    try:
        return Texture(file=path, srgb=srgb, name=path.name)
    except SceneError as e:
        raise SceneError(f"{mtl}: line {lineno}: {e}") from None


def _mtl_material(name: str, p: dict, mtl: Path) -> Material:
    """One MTL material as hybridgi components. MTL does not promise Kd + Ks <= 1,
    so the weights are normalised when they exceed 1 (eq. 12)."""
    from ..scene.graph import Component
    illum = int(p.get("illum", 2))
    alpha = None
    if "map_d" in p:
        alpha = _mtl_texture(p["map_d"], mtl, srgb=False)
        alpha.texels[..., 3] = alpha.texels[..., 0]  # map_d is a grey opacity map
    else:
        d = p.get("d", 1.0 - p["tr"] if "tr" in p else 1.0)
        if d < 1.0:
            from ..scene.graph import Texture
            alpha = Texture(np.array([[[1.0, 1.0, 1.0, max(0.0, d)]]], np.float32), name=f"{name} d")
    bump = _mtl_texture(p.get("map_bump") or p.get("bump"), mtl, srgb=False) if ("map_bump" in p or "bump" in p) else None
    normal = _mtl_texture(p["norm"], mtl, srgb=False) if "norm" in p else None
    if normal is not None:
        bump = None
    if illum in (4, 6, 7, 9):  # glass: refraction with Fresnel
        comps = [Component("dielectric", (1.0, 1.0, 1.0), {"eta": p.get("ni", 1.5) if p.get("ni", 1.5) > 0 else 1.5})]
    else:
        kd = p.get("kd", (0.5, 0.5, 0.5) if "map_kd" not in p else (1.0, 1.0, 1.0))
        kd_tex = _mtl_texture(p["map_kd"], mtl) if "map_kd" in p else None
        comps = [Component("lambert", kd, {}, kd_tex)] if max(kd) > 0 or kd_tex is not None else []
        ks = p.get("ks", (0.0, 0.0, 0.0))
        if max(ks) > 0 and illum >= 2:
            if illum in (3, 5):  # ray-traced reflection
                comps.append(Component("mirror", ks))
            else:
                ks_tex = _mtl_texture(p["map_ks"], mtl) if "map_ks" in p else None
                comps.append(Component("blinn", ks, {"exponent": max(p.get("ns", 10.0), 1e-3)}, ks_tex))
        if not comps:
            comps = [Component("lambert", (0.0, 0.0, 0.0))]
    try:
        return Material(name, type="bsdf", components=comps, normalize=True, alpha=alpha,
                        normal_map=normal, bump_map=bump)
    except SceneError as e:
        raise SceneError(f"{mtl}: line {p['line']}: material '{name}': {e}") from None
