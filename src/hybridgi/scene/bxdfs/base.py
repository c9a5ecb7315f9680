"""What a BxDF component type declares (one module per type in this package, one C++ file in
cpp/include/hybridgi/bsdfs/): its name, its parameters (defaults, checks, JSON Schema), how they
pack into ComponentRecord::p[8] and flags, and any side data. The scene graph's Component, the
storages, the schema and the importers all read these declarations."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ..values import is_bool, rgb


COMPONENT_TYPES: dict = {}  # name -> ComponentType instance, in registration (= C++ tag) order


def register(cls):
    COMPONENT_TYPES[cls.name] = cls()
    return cls


def component_type(name: str):
    t = COMPONENT_TYPES.get(name)
    if t is None:
        raise SceneError(f"component type '{name}' is unknown (expected one of: {', '.join(COMPONENT_TYPES)})")
    return t


class Param:
    """One parameter: its default (None: required, or filled by the type's `defaults`), a short
    doc, and its JSON Schema fragment. `check(type, name, v)` returns the normalised value."""

    schema: dict = {}

    def __init__(self, default, doc: str = ""):
        self.default, self.doc = default, doc

    def check(self, t: str, name: str, v):
        return v


class Positive(Param):
    """A finite number > 0 (kept as given, as the record packs it to float32)."""

    schema = {"type": "number", "exclusiveMinimum": 0, "x-expected": "a positive number"}

    def check(self, t, name, v):
        a = np.asarray(v, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise SceneError(f"{t} component: {name} must be positive and finite, got {v!r}")
        return v


class Angle(Param):
    """An angle in degrees, >= 0."""

    schema = {"type": "number", "minimum": 0, "maximum": 90, "x-expected": "an angle in degrees in [0, 90]"}

    def check(self, t, name, v):
        a = np.asarray(v, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise SceneError(f"{t} component: {name} must be non-negative and finite, got {v!r}")
        return v


class PositiveRgb(Positive):
    """An RGB triple (or one number) of positive values: conductors' complex IOR."""

    schema = {"$ref": "#/$defs/rgb"}

    def check(self, t, name, v):
        super().check(t, name, v)
        return rgb(v, f"conductor {name}")


class Reflectance(Param):
    """An RGB reflectance in [0, 1] per channel."""

    schema = {"$ref": "#/$defs/rgb"}

    def check(self, t, name, v):
        c = rgb(v, f"{t} component {name}")
        if not all(0.0 <= x <= 1.0 for x in c):
            raise SceneError(f"{t} component: {name} must be in [0, 1] per channel, got {v!r}")
        return c


class Flag(Param):
    schema = {"type": "boolean", "x-expected": "true or false"}

    def check(self, t, name, v):
        if not is_bool(v):
            raise SceneError(f"{t} component: {name} must be true or false, got {v!r}")
        return bool(v)


class Choice(Param):
    """One of a fixed set of strings (checked before the other parameters)."""

    def __init__(self, default, choices: tuple, doc: str = "", expected: str | None = None):
        super().__init__(default, doc)
        self.choices = tuple(choices)
        self.schema = {"enum": list(choices), "x-expected": expected or " or ".join(choices)}

    def check(self, t, name, v):
        if v not in self.choices:
            raise SceneError(f"{t} component: {name} must be one of {', '.join(self.choices)}, got {v!r}")
        return v


DISTRIBUTIONS = ("ggx", "beckmann")  # microfacet normal distributions (bsdfs/microfacet.h)


def distribution() -> Choice:
    return Choice("ggx", DISTRIBUTIONS, "microfacet distribution", "the microfacet distribution: ggx or beckmann")


def check_alpha(t: str, p: dict) -> None:
    """Microfacet roughness range (bsdfs/microfacet.h is accurate there)."""
    if "alpha_x" in p and not (1e-4 <= p["alpha_x"] <= 4 and 1e-4 <= p["alpha_y"] <= 4):
        raise SceneError(f"{t} component: alpha must be in [1e-4, 4], got {p['alpha_x']}, {p['alpha_y']}")
    if "alpha" in p and not 1e-4 <= p["alpha"] <= 4:
        raise SceneError(f"{t} component: alpha must be in [1e-4, 4], got {p['alpha']}")


class ComponentType:
    """Base of the component declarations. Subclasses set `name`, `params` (ordered: the
    order of validation and of the JSON output), `delta`, and override `pack` (the p[8]
    slots), `flags`, `side_data` and `check` (rules over several parameters) as needed."""

    name = "abstract"
    params: dict[str, Param] = {}
    delta = False  # only delta lobes (no density): Whitted follows it, NEE skips it

    def validate(self, given: dict) -> dict:
        extra = set(given) - set(self.params)
        if extra:
            raise SceneError(f"{self.name} component: unknown parameter(s) {sorted(extra)} "
                             f"(expected: {', '.join(self.params) or 'none'})")
        p = {k: given.get(k, spec.default) for k, spec in self.params.items()}
        self.defaults(p)
        # choices first: their message is the clearest when several values are off
        for k, spec in self.params.items():
            if isinstance(spec, Choice):
                p[k] = spec.check(self.name, k, p[k])
        for k, spec in self.params.items():
            if not isinstance(spec, Choice):
                p[k] = spec.check(self.name, k, p[k])
        self.check(p)
        return p

    def defaults(self, p: dict) -> None:
        """Defaults that depend on other parameters (e.g. alpha_y = alpha_x)."""
        if "alpha_y" in p and p["alpha_y"] is None:
            p["alpha_y"] = p["alpha_x"]

    def check(self, p: dict) -> None:
        check_alpha(self.name, p)

    def pack(self, p: dict) -> np.ndarray:
        """ComponentRecord::p (bsdfs/component.h), float32[8]."""
        return np.zeros(8, np.float32)

    def flags(self, p: dict, consts: dict) -> int:
        """ComponentRecord::flags bits (ComponentFlags)."""
        f = consts["COMPONENT_BECKMANN"] if p.get("distribution") == "beckmann" else 0
        return f | (consts["COMPONENT_NONLINEAR"] if p.get("nonlinear") else 0)

    def side_data(self, p: dict, consts: dict) -> np.ndarray:
        """(n, 8) float32 records of side data after the component (none by default)."""
        return np.zeros((0, 8), np.float32)

    def anisotropic(self, p: dict) -> bool:
        return p.get("alpha_x") != p.get("alpha_y")
