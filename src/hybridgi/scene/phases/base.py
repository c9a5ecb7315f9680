"""What a phase function type declares (one module per type in this package, one C++ file in
cpp/include/hybridgi/phase/): its name, its parameters (defaults and checks) and how they pack into
PhaseRecord::p[3]; and `Phase`, a checked phase function of a medium."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ..values import is_bool
from ..registry import lookup

PHASE_TYPES: dict = {}  # name -> PhaseType instance, in C++ tag order


def register(cls):
    PHASE_TYPES[cls.name] = cls()
    return cls


def phase_type(name):
    return lookup(PHASE_TYPES, name, "phase function")


def number(v, what: str) -> float:
    """A finite real number (not a bool)."""
    if is_bool(v) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
        raise SceneError(f"{what}: expected a finite number, got {v!r}")
    return float(v)


class Asymmetry:
    """Henyey-Greenstein's g, in the open interval (-1, 1) (at +-1 the lobe is a delta)."""

    def __init__(self, default: float, doc: str):
        self.default, self.doc = default, doc

    def check(self, what: str, v) -> float:
        g = number(v, what)
        if not -1.0 < g < 1.0:
            raise SceneError(f"{what}: must be in (-1, 1) (open: +-1 is a delta lobe), got {v!r}")
        return g


class Fraction:
    """A number in [0, 1]."""

    def __init__(self, default: float, doc: str):
        self.default, self.doc = default, doc

    def check(self, what: str, v) -> float:
        x = number(v, what)
        if not 0.0 <= x <= 1.0:
            raise SceneError(f"{what}: must be in [0, 1], got {v!r}")
        return x


class PhaseType:
    """Base of the declarations: `name`, `params` (name -> Asymmetry/Fraction, in the order of
    PhaseRecord::p) and `doc`."""

    name = "abstract"
    doc = ""
    params: dict = {}

    def validate(self, given: dict) -> dict:
        extra = set(given) - set(self.params)
        if extra:
            raise SceneError(f"{self.name} phase function: unknown parameter(s) {sorted(extra)} "
                             f"(expected: {', '.join(self.params) or 'none'})")
        return {k: spec.check(f"{self.name} phase function: {k}", given.get(k, spec.default))
                for k, spec in self.params.items()}

    def pack(self, p: dict) -> np.ndarray:
        """PhaseRecord::p, float32[3]: the parameters in declaration order."""
        r = np.zeros(3, np.float32)
        r[:len(p)] = [p[k] for k in self.params]
        return r


class Phase:
    """A medium's phase function: Phase("henyey_greenstein", g=0.7). The type's module in
    scene/phases/ checks the parameters."""

    def __init__(self, type: str = "isotropic", **params):
        self.type = phase_type(type).name
        self.params = phase_type(type).validate(params)

    def __eq__(self, o):
        return isinstance(o, Phase) and (o.type, o.params) == (self.type, self.params)

    __hash__ = None

    def __repr__(self):
        return f"Phase({self.type!r}{''.join(f', {k}={v!r}' for k, v in self.params.items())})"

    def record(self, dtype) -> np.ndarray:
        """The PhaseRecord (dtype: the core's layout, media.record_dtype("PhaseRecord"))."""
        from ..registry import core_tables
        r = np.zeros((), dtype)
        r["type"] = core_tables()["phases"][self.type]
        r["p"] = phase_type(self.type).pack(self.params)
        return r
