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

    def fill(self, r: "LightFields", m: np.ndarray, c: dict) -> None:
        """Write this light's fields of its record r by name: the header's flags and the payload
        its C++ file declares (HG_<NAME>_LIGHT_FIELDS in lights/<name>.h, exported by the core);
        m is the node's world transform (origin(m), axis(m) give its position and local +z)."""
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


class LightFields:
    """The fields of one light record that Python may write, by the names the core exports for the
    type (record_dtypes()["light_records"][name]: the header's type and flags, then the type's
    payload). Any other name is refused with the list of the type's fields, so a light module
    cannot write a field its C++ file does not declare."""

    def __init__(self, rec, name: str):
        self._rec, self._name = rec, name

    def _check(self, key):
        if key not in self._rec.dtype.names:
            have = ", ".join(n for n in self._rec.dtype.names if n != "type")
            raise SceneError(f"light type '{self._name}': its record has no field '{key}' (the fields the core "
                             f"declares for it, in cpp/include/hybridgi/lights/: {have})")

    def __setitem__(self, key, value):
        self._check(key)
        self._rec[key] = value

    def __getitem__(self, key):
        self._check(key)
        return self._rec[key]


def new_light_record(name: str, lay: dict):
    """A zeroed LightRecord of light type `name` (the core's name) and its LightFields."""
    rec = np.zeros(1, lay["LightRecord"])
    typed = rec.view(lay["light_records"][name])
    typed[0]["type"] = lay["lights"][name]
    return rec[0], LightFields(typed[0], name)


def origin(m: np.ndarray) -> np.ndarray:
    """A node's position: its world transform's origin."""
    return m[:3, 3]


def axis(m: np.ndarray) -> np.ndarray:
    """A node's local +z in world space, unit (Mitsuba's axis of spot and directional lights)."""
    a = m[:3, :3] @ np.array([0.0, 0.0, 1.0])
    return a / np.linalg.norm(a)


def core_name(kernel) -> str:
    """The core's name of a light kernel's type (its LIGHT_<NAME> constant, core_type)."""
    return kernel.core_type.removeprefix("LIGHT_").lower()


def light_record(node, lay: dict):
    """The LightRecord of a light kernel's node (lay: storage.record_dtypes()), written by its
    type's fill()."""
    k, m = node.kernel, node.world_transform()
    if np.linalg.norm(m[:3, :3] @ np.array([0.0, 0.0, 1.0])) == 0:
        raise SceneError(f"node '{node.name}': a light's transform maps its axis to zero")
    rec, r = new_light_record(core_name(k), lay)
    k.fill(r, m, lay["constants"])
    return rec


RGB = {"$ref": "#/$defs/rgb"}
