"""The light registry and what every light kernel declares (see the package docstring)."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ..kernel import Kernel
from ...math.transform import rotation_part as rotation  # noqa: F401  (envmap, sunsky)

LIGHT_TYPES: dict = {}  # scene-format type name -> LightKernel subclass


def register(cls):
    LIGHT_TYPES[cls.type_name] = cls
    return cls


class LightKernel(Kernel):
    """Base of the light kernels. A subclass sets `type_name` (the scene format's and the core's
    name), `core_type` (its LIGHT_* constant), `schema` (the JSON Schema of its kernel object),
    `environment` (at most one per scene), and implements `fill(record, m, consts)`, `spec()` and
    `from_spec(spec, ctx)`."""

    kind = "light"
    type_name = "abstract"
    core_type = ""         # key of the core's constant, e.g. "LIGHT_POINT"
    environment = False    # an infinite light seen by escaping rays (constant, envmap, sunsky)
    schema: dict = {}      # properties / required of the kernel object (the "type" key is added)

    def fill(self, r: np.ndarray, m: np.ndarray, c: dict) -> None:
        """Write this light's fields of its LightRecord r (lights/<type>.h); m is the node's world
        transform; position and direction (the node's origin and local +z) are already set."""
        raise NotImplementedError(type(self).__name__)

    def spec(self) -> dict | None:
        """The scene-format kernel object (for `hybridgi convert`); None if it cannot be written."""
        return None

    @classmethod
    def from_spec(cls, spec: dict, ctx) -> "LightKernel":
        """Build from a schema-checked kernel object. ctx.guard(path, fn, *a, **kw) runs a
        constructor with file/path context on errors; ctx.path is the kernel's JSON path and
        ctx.base the scene file's folder."""
        return ctx.guard(ctx.path, cls, **{k: v for k, v in spec.items() if k != "type"})


def light_record(node, dtype, consts) -> np.ndarray:
    """The LightRecord of a light kernel's node: position from the node's origin, axis from its
    local +z (Mitsuba's convention), the rest from the type."""
    k, m = node.kernel, node.world_transform()
    r = np.zeros((), dtype)
    axis = m[:3, :3] @ np.array([0.0, 0.0, 1.0])
    if np.linalg.norm(axis) == 0:
        raise SceneError(f"node '{node.name}': a light's transform maps its axis to zero")
    r["position"] = m[:3, 3]
    r["direction"] = axis / np.linalg.norm(axis)
    r["type"] = consts[k.core_type]
    k.fill(r, m, consts)
    return r


RGB = {"$ref": "#/$defs/rgb"}
