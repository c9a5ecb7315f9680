"""Signed-distance-function kernel (issue #6 item 5; core: cpp/include/hybridgi/shapes/sdf.h).

An SDF is a tree of primitives (each an exact Euclidean distance in its own frame) combined by
CSG and modifiers, built with a small expression API::

    from hybridgi import sdf
    body = sdf.smooth_union(sdf.sphere(0.5), sdf.box([0.4, 0.4, 0.4]).translate([0.6, 0, 0]), k=0.2)
    shape = body - sdf.cylinder([0, 0, -1], [0, 0, 1], 0.2)        # difference
    kernel = sdf.SdfKernel(shape)

or from its JSON form (``Sdf.to_json`` / ``sdf.from_json``), a nested dict tree::

    {"op": "difference", "children": [{"op": "sphere", "radius": 0.5},
                                      {"op": "box", "half_size": [0.3, 0.3, 0.3], "transform": [...]}]}

The host compiles the tree into the core's postfix program: transforms are pushed down to the
primitives (each stores the inverse of its accumulated transform and the product c of the
smallest singular values above it, so c * f stays 1-Lipschitz), operands are ordered to need the
fewest stack slots (Sethi-Ullman), and the object-space bounds and the Lipschitz bound L are
derived by the CSG rules (``Sdf.bounds``).
"""
from __future__ import annotations

import math

import numpy as np

from ...errors import SceneError
from ...math.transform import compose, rodrigues, scale as scale_matrix, translate as translate_matrix
from .base import ShapeKernel, register

# Op codes: must match SdfOp in shapes/sdf.h.
_PRIM_OPS = {"sphere": 0, "box": 1, "round_box": 2, "torus": 3, "capsule": 4, "cylinder": 5}
_BINARY_OPS = {"union": 16, "intersection": 17, "difference": 18,
               "smooth_union": 19, "smooth_intersection": 20, "smooth_difference": 21}
_UNARY_OPS = {"round": 32, "shell": 33, "displace": 34}
STRIDE, HEADER, STACK = 18, 6, 16  # kSdfStride, kSdfHeader, kSdfStack
MAX_INSTRUCTIONS = 4096
# Minimum sphere-tracing step (the hit tolerance): TOLERANCE * (bounds half-diagonal + distance
# travelled), object units (shapes/implicit.h).
TOLERANCE = 2.0 ** -16

# JSON fields per op (besides "op", "transform", "children"/"child").
_FIELDS = {"sphere": ("radius",), "box": ("half_size",), "round_box": ("half_size", "radius"),
           "torus": ("major_radius", "minor_radius"), "capsule": ("a", "b", "radius"),
           "cylinder": ("a", "b", "radius"),
           "union": (), "intersection": (), "difference": (),
           "smooth_union": ("k",), "smooth_intersection": ("k",), "smooth_difference": ("k",),
           "round": ("radius",), "shell": ("thickness",), "displace": ("amplitude", "frequency")}
ALL_OPS = tuple(_FIELDS)


def _num(v, what: str, positive: bool = True, allow_zero: bool = False) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(v, (bool, np.bool_)) or not math.isfinite(x) or (positive and (x < 0 or (x == 0 and not allow_zero))):
        kind = "a finite number" if not positive else ("a non-negative number" if allow_zero else "a positive number")
        raise SceneError(f"{what}: expected {kind}, got {v!r}")
    return x


def _vec(v, what: str, positive: bool = False) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1) if not isinstance(v, (str, bytes, dict)) and v is not None else None
    try:
        ok = a is not None and a.size == 3 and np.all(np.isfinite(a)) and (not positive or np.all(a > 0))
    except TypeError:
        ok = False
    if not ok:
        raise SceneError(f"{what}: expected 3 finite{' positive' if positive else ''} numbers, got {v!r}")
    return a.astype(np.float64)


def _axis_frame(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Rigid map taking the z axis segment (0,0,-h)..(0,0,h) onto a..b; returns (4x4, h)."""
    d = b - a
    h = 0.5 * float(np.linalg.norm(d))
    m = np.eye(4)
    m[:3, 3] = 0.5 * (a + b)
    if h > 0:
        z = d / (2 * h)
        t = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(t, z)
        x /= np.linalg.norm(x)
        m[:3, 0], m[:3, 1], m[:3, 2] = x, np.cross(z, x), z
    return m, h


class Sdf:
    """A node of an SDF expression: a primitive, a CSG op or a modifier, with its own transform.
    Nodes are immutable; operators and methods return new nodes.

    ``a | b`` union, ``a & b`` intersection, ``a - b`` difference; ``.translate``, ``.rotate``,
    ``.scale``, ``.transform`` place it; ``.round(r)``, ``.shell(t)``, ``.displace(amp, freq)``
    modify it."""

    def __init__(self, op: str, params: dict, children: tuple = (), matrix=None):
        self.op = op
        self.params = params
        self.children = tuple(children)
        for c in self.children:
            if not isinstance(c, Sdf):
                raise SceneError(f"sdf {op}: operands must be SDF expressions (hybridgi.sdf.sphere(...), ...), "
                                 f"got {type(c).__name__}")
        m = np.eye(4) if matrix is None else np.asarray(matrix, np.float64)
        self.matrix = m

    # ---- placement
    def transform(self, matrix) -> "Sdf":
        """Apply a 4x4 affine matrix (column vectors) after this node's own transform."""
        m = np.asarray(matrix, np.float64) if not isinstance(matrix, (str, bytes)) else np.zeros(0)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise SceneError(f"sdf transform: expected a finite 4x4 matrix, got {matrix!r}")
        if not np.allclose(m[3], [0, 0, 0, 1]):
            raise SceneError("sdf transform: the last row must be [0, 0, 0, 1] (affine transforms only)")
        if abs(np.linalg.det(m[:3, :3])) < 1e-12:
            raise SceneError("sdf transform: the matrix is singular (a zero scale?)")
        return Sdf(self.op, self.params, self.children, m @ self.matrix)

    def translate(self, v) -> "Sdf":
        return self.transform(translate_matrix(_vec(v, "sdf translate")))

    def rotate(self, axis, angle: float) -> "Sdf":
        """Right-handed rotation by `angle` degrees about `axis` (as the scene format's rotate)."""
        a = _vec(axis, "sdf rotate axis")
        if not np.linalg.norm(a) > 0:
            raise SceneError("sdf rotate axis: must not be zero")
        return self.transform(rodrigues(a / np.linalg.norm(a), _num(angle, "sdf rotate angle", positive=False)))

    def scale(self, s) -> "Sdf":
        a = np.broadcast_to(np.asarray(s, np.float64), (3,)) if np.ndim(s) == 0 else _vec(s, "sdf scale")
        if not (np.all(np.isfinite(a)) and np.all(a != 0)):
            raise SceneError(f"sdf scale: expected non-zero finite factors, got {s!r}")
        return self.transform(scale_matrix(a))

    # ---- modifiers
    def round(self, radius: float) -> "Sdf":
        """Offset the surface outwards by `radius` (rounds edges): f - radius."""
        return Sdf("round", {"radius": _num(radius, "sdf round radius")}, (self,))

    def shell(self, thickness: float) -> "Sdf":
        """A hollow shell of the given half-thickness around the surface: |f| - thickness."""
        return Sdf("shell", {"thickness": _num(thickness, "sdf shell thickness")}, (self,))

    def displace(self, amplitude: float, frequency: float) -> "Sdf":
        """f + amplitude * sin(w x) sin(w y) sin(w z), w = frequency (radians per unit) in this
        node's frame; adds amplitude * frequency to the Lipschitz bound (slower tracing)."""
        return Sdf("displace", {"amplitude": _num(amplitude, "sdf displace amplitude"),
                                "frequency": _num(frequency, "sdf displace frequency")}, (self,))

    # ---- CSG operators
    def __or__(self, other):
        return union(self, other)

    def __and__(self, other):
        return intersection(self, other)

    def __sub__(self, other):
        return difference(self, other)

    def __repr__(self):
        return f"Sdf({self.op!r}, {self.params}, {len(self.children)} children)"

    # ---- JSON form
    def to_json(self) -> dict:
        d = {"op": self.op}
        for k, v in self.params.items():
            d[k] = v.tolist() if isinstance(v, np.ndarray) else v
        if self.op in _UNARY_OPS:
            d["child"] = self.children[0].to_json()
        elif self.op in _BINARY_OPS:
            d["children"] = [c.to_json() for c in self.children]
        if not np.array_equal(self.matrix, np.eye(4)):
            d["transform"] = self.matrix.tolist()
        return d

    # ---- host-side analysis
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Object-space box that contains the surface, from primitive bounds and the CSG rules
        (the kernel pads it by 1e-4 of its diagonal for the core)."""
        prog = compile_program(self)
        return prog.box_lo, prog.box_hi


# ---------------------------------------------------------------- constructors
def sphere(radius: float = 1.0) -> Sdf:
    return Sdf("sphere", {"radius": _num(radius, "sdf sphere radius")})


def box(half_size=(1.0, 1.0, 1.0)) -> Sdf:
    """Axis-aligned box [-half_size, half_size]."""
    return Sdf("box", {"half_size": _vec(half_size, "sdf box half_size", positive=True)})


def round_box(half_size=(1.0, 1.0, 1.0), radius: float = 0.1) -> Sdf:
    """Box [-half_size, half_size] with edges and corners rounded by `radius` (<= the smallest half size)."""
    b = _vec(half_size, "sdf round_box half_size", positive=True)
    r = _num(radius, "sdf round_box radius", allow_zero=True)
    if r > b.min():
        raise SceneError(f"sdf round_box radius: must not exceed the smallest half size {b.min():g}, got {r:g}")
    return Sdf("round_box", {"half_size": b, "radius": r})


def torus(major_radius: float = 1.0, minor_radius: float = 0.25) -> Sdf:
    """Torus about the z axis: tube of radius `minor_radius` around the circle of radius `major_radius`."""
    return Sdf("torus", {"major_radius": _num(major_radius, "sdf torus major_radius"),
                         "minor_radius": _num(minor_radius, "sdf torus minor_radius")})


def capsule(a=(0.0, 0.0, -0.5), b=(0.0, 0.0, 0.5), radius: float = 0.25) -> Sdf:
    """Points within `radius` of the segment a..b."""
    return Sdf("capsule", {"a": _vec(a, "sdf capsule a"), "b": _vec(b, "sdf capsule b"),
                           "radius": _num(radius, "sdf capsule radius")})


def cylinder(a=(0.0, 0.0, -0.5), b=(0.0, 0.0, 0.5), radius: float = 0.5) -> Sdf:
    """Solid capped cylinder with axis a..b."""
    av, bv = _vec(a, "sdf cylinder a"), _vec(b, "sdf cylinder b")
    if not np.linalg.norm(bv - av) > 0:
        raise SceneError("sdf cylinder: a and b must differ")
    return Sdf("cylinder", {"a": av, "b": bv, "radius": _num(radius, "sdf cylinder radius")})


def _nary(op: str, items, params=None, minimum=2) -> Sdf:
    items = tuple(items)
    if len(items) < minimum:
        raise SceneError(f"sdf {op}: needs at least {minimum} operands, got {len(items)}")
    return Sdf(op, params or {}, items)


def union(*items: Sdf) -> Sdf:
    return _nary("union", items)


def intersection(*items: Sdf) -> Sdf:
    return _nary("intersection", items)


def difference(a: Sdf, *subtract: Sdf) -> Sdf:
    """a minus every other operand."""
    return _nary("difference", (a,) + subtract)


def smooth_union(*items: Sdf, k: float) -> Sdf:
    """Union blended over a radius k (polynomial smooth minimum; 1-Lipschitz)."""
    return _nary("smooth_union", items, {"k": _num(k, "sdf smooth_union k")})


def smooth_intersection(*items: Sdf, k: float) -> Sdf:
    return _nary("smooth_intersection", items, {"k": _num(k, "sdf smooth_intersection k")})


def smooth_difference(a: Sdf, *subtract: Sdf, k: float) -> Sdf:
    return _nary("smooth_difference", (a,) + subtract, {"k": _num(k, "sdf smooth_difference k")})


_BUILD = {"sphere": sphere, "box": box, "round_box": round_box, "torus": torus, "capsule": capsule,
          "cylinder": cylinder}


def from_json(d, where: str = "sdf") -> Sdf:
    """Build an expression from its JSON form; errors name the path in the tree."""
    if isinstance(d, Sdf):
        return d
    if not isinstance(d, dict):
        raise SceneError(f"{where}: expected an SDF node (an object with 'op'), got {type(d).__name__}")
    op = d.get("op")
    if op not in _FIELDS:
        raise SceneError(f"{where}.op: unknown SDF op {op!r} (expected one of: {', '.join(ALL_OPS)})")
    structural = {"child"} if op in _UNARY_OPS else ({"children"} if op in _BINARY_OPS else set())
    allowed = {"op", "transform"} | set(_FIELDS[op]) | structural
    unknown = set(d) - allowed
    if unknown:
        raise SceneError(f"{where}: unknown field(s) {', '.join(sorted(unknown))} for SDF op '{op}' "
                         f"(expected: {', '.join(sorted(allowed - {'op'}))})")
    try:
        missing = [k for k in _FIELDS[op] if k not in d]
        if missing:
            raise SceneError(f"SDF op '{op}' needs {', '.join(repr(m) for m in missing)}")
        if op in _PRIM_OPS:
            node = _BUILD[op](**{k: d[k] for k in _FIELDS[op]})
        elif op in _BINARY_OPS:
            ch = d.get("children")
            if not isinstance(ch, list):
                raise SceneError(f"'{op}' needs 'children': a list of SDF nodes")
            kids = [from_json(c, f"{where}.children[{i}]") for i, c in enumerate(ch)]
            if op.startswith("smooth_"):
                node = globals()[op](*kids, k=d["k"])
            else:
                node = globals()[op](*kids)
        else:
            if "child" not in d:
                raise SceneError(f"'{op}' needs 'child': an SDF node")
            child = from_json(d["child"], f"{where}.child")
            node = getattr(child, op)(*(d[k] for k in _FIELDS[op]))
        if "transform" in d:
            try:
                m = compose(d["transform"])
            except (ValueError, TypeError, KeyError, AttributeError) as e:
                raise SceneError(f"transform: not a valid transform ({e})") from None
            node = node.transform(m)
    except SceneError as e:
        msg = str(e)
        if msg.startswith(where):
            raise
        raise SceneError(f"{where}: {msg}") from None
    return node


# ---------------------------------------------------------------- compilation
class Program:
    """The compiled postfix program (float32 rows of STRIDE), bounds, Lipschitz bound, stack depth."""

    def __init__(self, rows, lo, hi, lipschitz, depth):
        self.rows, self.lo, self.hi, self.lipschitz, self.depth = rows, lo, hi, lipschitz, depth


def _sigma(m3: np.ndarray) -> tuple[float, float]:
    s = np.linalg.svd(m3, compute_uv=False)
    return float(s.min()), float(s.max())


def _local_box(node: Sdf) -> tuple[np.ndarray, np.ndarray, list, np.ndarray]:
    """(local lo, local hi, core parameters a0..a3, extra frame) of a primitive."""
    p, op = node.params, node.op
    if op == "sphere":
        r = p["radius"]
        return -np.full(3, r), np.full(3, r), [r, 0, 0, 0], np.eye(4)
    if op in ("box", "round_box"):
        b = p["half_size"]
        return -b, b, [*b, p.get("radius", 0.0)], np.eye(4)
    if op == "torus":
        R, r = p["major_radius"], p["minor_radius"]
        e = np.array([R + r, R + r, r])
        return -e, e, [R, r, 0, 0], np.eye(4)
    frame, h = _axis_frame(p["a"], p["b"])  # capsule, cylinder: canonical along z
    r = p["radius"]
    e = np.array([r, r, h + r if op == "capsule" else h])
    return -e, e, [h, r, 0, 0] if op == "capsule" else [r, h, 0, 0], frame


def _xform_box(m: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, e = 0.5 * (lo + hi), 0.5 * (hi - lo)
    wc = m[:3, :3] @ c + m[:3, 3]
    we = np.abs(m[:3, :3]) @ e
    return wc - we, wc + we


class _Compiled:
    """A node after pushing transforms down: a callable bound B(r) and its emitter."""

    def __init__(self, need, emit, bound, lipschitz):
        self.need, self.emit, self.bound, self.L = need, emit, bound, lipschitz


def _compile(node: Sdf, M: np.ndarray, c: float) -> _Compiled:
    M = M @ node.matrix
    smin, _ = _sigma(node.matrix[:3, :3])
    c = c * smin
    op = node.op
    if op in _PRIM_OPS:
        lo, hi, a, frame = _local_box(node)
        Mp = M @ frame
        inv = np.linalg.inv(Mp)
        row = np.zeros(STRIDE)
        row[0], row[1:5], row[5], row[6:18] = _PRIM_OPS[op], a, c, inv[:3, :4].ravel()
        L = c * _sigma(inv[:3, :3])[1]

        def bound(r, lo=lo, hi=hi, Mp=Mp, c=c):
            return _xform_box(Mp, lo - r / c, hi + r / c)
        return _Compiled(1, lambda out, row=row: out.append(row), bound, L)
    if op in _UNARY_OPS:
        child = _compile(node.children[0], M, c)
        row = np.zeros(STRIDE)
        row[0], row[5] = _UNARY_OPS[op], c
        if op == "round":
            row[1] = c * node.params["radius"]
            pad, L = row[1], child.L
        elif op == "shell":
            row[1] = c * node.params["thickness"]
            pad, L = row[1], child.L
        else:  # displace: c * A * sin(w q) with q = M^-1 p
            A, w = node.params["amplitude"], node.params["frequency"]
            inv = np.linalg.inv(M)
            row[1], row[2], row[6:18] = A, w, inv[:3, :4].ravel()
            pad = c * A
            L = child.L + c * A * w * _sigma(inv[:3, :3])[1]

        def emit(out, child=child, row=row):
            child.emit(out)
            out.append(row)
        return _Compiled(child.need, emit, lambda r, child=child, pad=pad: child.bound(r + pad), L)
    # n-ary CSG: fold left into binary ops
    kids = [_compile(ch, M, c) for ch in node.children]
    k = c * node.params.get("k", 0.0)
    acc = kids[0]
    for b in kids[1:]:
        acc = _binary(op, k, acc, b)
    return acc


def _binary(op: str, k: float, a: _Compiled, b: _Compiled) -> _Compiled:
    # Sethi-Ullman: evaluate the operand that needs more stack first; the core swaps back.
    first, second, swapped = (b, a, 1.0) if b.need > a.need else (a, b, 0.0)
    need = max(first.need, second.need + 1)
    row = np.zeros(STRIDE)
    row[0], row[1], row[2] = _BINARY_OPS[op], k, swapped

    def emit(out):
        first.emit(out)
        second.emit(out)
        out.append(row)

    def bound(r):
        if op in ("union", "smooth_union"):
            pad = 0.25 * k if op == "smooth_union" else 0.0  # smin >= min - k/4
            la, ha = a.bound(r + pad)
            lb, hb = b.bound(r + pad)
            return np.minimum(la, lb), np.maximum(ha, hb)
        if op in ("intersection", "smooth_intersection"):  # smooth max >= max
            la, ha = a.bound(r)
            lb, hb = b.bound(r)
            return np.maximum(la, lb), np.minimum(ha, hb)
        return a.bound(r)  # differences: max(a, -b) >= a (smooth: smooth max >= max)
    return _Compiled(need, emit, bound, max(a.L, b.L))


def compile_program(root: Sdf) -> Program:
    if not isinstance(root, Sdf):
        raise SceneError(f"sdf: expected an SDF expression, got {type(root).__name__}")
    comp = _compile(root, np.eye(4), 1.0)
    if comp.need > STACK:
        raise SceneError(f"sdf: the expression needs {comp.need} stack slots (at most {STACK}); "
                         f"balance deep chains of CSG operations")
    rows = []
    comp.emit(rows)
    if len(rows) > MAX_INSTRUCTIONS:
        raise SceneError(f"sdf: {len(rows)} instructions (at most {MAX_INSTRUCTIONS})")
    lo, hi = comp.bound(0.0)
    if not np.all(lo <= hi):
        raise SceneError("sdf: the shape is empty (its bounds are empty: an intersection of disjoint parts?)")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise SceneError("sdf: the bounds are not finite")
    pad = 1e-4 * float(np.linalg.norm(hi - lo)) + 1e-7
    prog = Program(np.array(rows, np.float64), lo - pad, hi + pad, comp.L, comp.need)
    prog.box_lo, prog.box_hi = lo, hi
    return prog


@register
class SdfKernel(ShapeKernel):
    """An implicit surface given by an SDF expression (`program`: an Sdf or its JSON form),
    sphere traced with at most `max_steps` evaluations per ray."""

    type_name = "sdf"
    # its kernel object in the JSON Schema (loaders/schema.py adds type and flip_normals)
    schema = {"properties": {
        "program": {"$ref": "#/$defs/sdf_node"},
        "max_steps": {"type": "integer", "minimum": 1, "maximum": 100000, "x-expected": "an integer in 1..100000"}}, "required": ["program"]}
    area_sampling = False
    fields = {"program": None, "max_steps": 512}

    def __init__(self, program, max_steps: int = 512, flip_normals: bool = False):
        super().__init__(flip_normals)
        self.program = from_json(program, "program") if not isinstance(program, Sdf) else program
        if isinstance(max_steps, (bool, np.bool_)) or not isinstance(max_steps, (int, np.integer)) \
                or not 1 <= max_steps <= 100000:
            raise SceneError(f"sdf max_steps: expected an integer in 1..100000, got {max_steps!r}")
        self.max_steps = int(max_steps)
        self._prog = compile_program(self.program)

    @property
    def lipschitz(self) -> float:
        return self._prog.lipschitz

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self._prog.lo.copy(), self._prog.hi.copy()

    def params(self) -> np.ndarray:
        pr = self._prog
        R = 0.5 * float(np.linalg.norm(pr.hi - pr.lo))
        delta0 = TOLERANCE * R
        return np.array([len(pr.rows), 1.0 / max(pr.lipschitz, 1e-30), self.max_steps, delta0, TOLERANCE,
                         2.0 * delta0, pr.depth, 0.0], np.float32)

    def data(self) -> np.ndarray:
        pr = self._prog
        return np.concatenate([pr.lo, pr.hi, pr.rows.ravel()]).astype(np.float32)

    def spec(self) -> dict:
        d = {"type": "sdf", "program": self.program.to_json()}
        if self.max_steps != 512:
            d["max_steps"] = self.max_steps
        if self.flip_normals:
            d["flip_normals"] = True
        return d
