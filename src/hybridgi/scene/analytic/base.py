"""The base of the non-triangle shape kernels and their registry (the package docstring describes them).
Kinds import it, not the package, so that the package can import every kind without a cycle."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ..kernel import Kernel

SHAPE_TYPES: dict[str, type["ShapeKernel"]] = {}


def register(cls):
    SHAPE_TYPES[cls.type_name] = cls
    return cls


class ShapeKernel(Kernel):
    """Base of the non-triangle kernels."""

    kind = "shape"
    type_name = "abstract"  # scene-format name, and the core's shape type name
    area_sampling = True    # the kind has area sampling: its area lights are sampled (NEE); without, they emit only where hit
    fields: dict = {}       # scene-format field -> default (None: required)
    schema: dict = {}       # JSON Schema of the kernel object's fields (loaders/schema.py builds the block)

    def __init__(self, flip_normals: bool = False):
        if not isinstance(flip_normals, (bool, np.bool_)):
            raise SceneError(f"{self.type_name}: flip_normals must be true or false, got {flip_normals!r}")
        self.flip_normals = bool(flip_normals)

    @property
    def core_type(self) -> str:
        """The core's shape type (ShapeType in core/records.h) this kernel maps
        onto; several scene types may share one (the named quadrics)."""
        return self.type_name

    def object_matrix(self) -> np.ndarray:
        return np.eye(4)

    def params(self) -> np.ndarray:
        return np.zeros(8, np.float32)

    def data(self) -> np.ndarray:
        return np.zeros(0, np.float32)

    def spec(self) -> dict:
        """The scene-format description of this kernel (for `hybridgi convert`)."""
        d = {"type": self.type_name}
        for f in self.fields:
            v = getattr(self, f)
            d[f] = v.tolist() if isinstance(v, np.ndarray) else v
        if self.flip_normals:
            d["flip_normals"] = True
        return d

    @classmethod
    def from_spec(cls, spec: dict, where: str) -> "ShapeKernel":
        kw = {}
        for f, default in cls.fields.items():
            if f in spec:
                kw[f] = spec[f]
            elif default is None:
                raise SceneError(f"{where}: a '{cls.type_name}' kernel needs '{f}'")
        unknown = set(spec) - set(cls.fields) - {"type", "flip_normals"}
        if unknown:
            raise SceneError(f"{where}: unknown field(s) {', '.join(sorted(unknown))} for a '{cls.type_name}' kernel "
                             f"(expected: {', '.join(list(cls.fields) + ['flip_normals'])})")
        try:
            return cls(**kw, flip_normals=spec.get("flip_normals", False))
        except SceneError as e:
            raise SceneError(f"{where}: {e}") from None


def vec3(v, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1) if not isinstance(v, str) else np.zeros(0)
    if a.size != 3 or not np.all(np.isfinite(a)):
        raise SceneError(f"{what}: expected 3 finite numbers, got {v!r}")
    return a


def positive(v, what: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(v, bool) or not np.isfinite(x) or x <= 0:
        raise SceneError(f"{what}: expected a positive number, got {v!r}")
    return x
