"""What a medium type declares (one module per type in this package, one C++ file in
cpp/include/hybridgi/media/): its name, its parameters and checks, and how it fills its
MediumRecord (and grids in the float pool); and `Medium`, a checked medium."""
from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ..phases import Phase
from ..values import rgb
from ..phases.base import number
from ..registry import lookup

MEDIUM_TYPES: dict = {}  # name -> MediumType instance, in C++ tag order


def register(cls):
    MEDIUM_TYPES[cls.name] = cls()
    return cls


def medium_type(name):
    return lookup(MEDIUM_TYPES, name, "medium")


def _dtype(size, fields, base=0) -> np.dtype:
    return np.dtype({"names": [f[0] for f in fields],
                     "formats": [f[2] if f[3] == 1 else (f[2], (f[3],)) for f in fields],
                     "offsets": [base + f[1] for f in fields], "itemsize": size})


def record_dtype(name: str) -> np.dtype:
    """The NumPy dtype of a core record ("MediumRecord", "PhaseRecord"), from the core's layout."""
    from ..registry import core_tables
    return _dtype(*core_tables()[name])


def medium_record_dtype(type_name: str) -> np.dtype:
    """MediumRecord seen through the payload of medium type `type_name` (media/<name>.h): the
    header fields (type, flags, phase) and the type's own fields by name."""
    from ..registry import core_tables
    t = core_tables()
    size, head = t["MediumRecord"]
    at = {f[0]: f[1] for f in head}["payload"]
    psize, fields = t["medium_payloads"][type_name]
    return _dtype(size, [f for f in head if f[0] != "payload"] + [(f[0], at + f[1], f[2], f[3]) for f in fields])


def positive(v, what: str) -> float:
    x = number(v, what)
    if not x > 0:
        raise SceneError(f"{what}: must be positive, got {v!r}")
    return x


def albedo_rgb(v, what: str) -> tuple:
    c = rgb(v, what)
    if any(x > 1.0 for x in c):
        raise SceneError(f"{what}: must be in [0, 1] per channel (a single-scattering albedo), got {v!r}")
    return c


class MediumType:
    """Base of the declarations: `name`, `doc`, `params` (name -> default; None: required) and
    `check(what, p)` returning the normalised parameters; `fill(record, p, data)` writes the
    type's payload fields by name (the record is seen through the type's dtype,
    `medium_record_dtype`), appending its grids to `data` (a FloatPool: `add` returns the offset);
    `emissive(p)` says whether it emits anywhere (the header's kMediumEmissive)."""

    name = "abstract"
    doc = ""
    params: dict = {}

    def validate(self, what: str, given: dict) -> dict:
        extra = set(given) - set(self.params)
        if extra:
            raise SceneError(f"{what}: unknown parameter(s) {sorted(extra)} (expected: {', '.join(self.params)})")
        return self.check(what, {k: given.get(k, d) for k, d in self.params.items()})

    def check(self, what: str, p: dict) -> dict:
        raise NotImplementedError(type(self).__name__)

    def fill(self, r: np.ndarray, p: dict, data) -> None:
        raise NotImplementedError(type(self).__name__)

    def emissive(self, p: dict) -> bool:
        e = p.get("emission_grid")
        return any(x > 0 for x in p.get("emission", (0.0,))) and (e is None or e.max() > 0)


def optical(p: dict, what: str, albedo_grid: bool = False) -> dict:
    """The coefficients every medium has: sigma_t (RGB), albedo (RGB) or sigma_s (RGB, <= sigma_t),
    scale (> 0, folded into sigma_t), emission (RGB radiance)."""
    p = dict(p)
    p["scale"] = positive(p["scale"], f"{what}: scale")
    p["sigma_t"] = rgb(p["sigma_t"], f"{what}: sigma_t")
    if p.get("sigma_s") is not None:
        if p.get("albedo") is not None:
            raise SceneError(f"{what}: give albedo or sigma_s, not both")
        ss = rgb(p["sigma_s"], f"{what}: sigma_s")
        if any(s > t for s, t in zip(ss, p["sigma_t"])):
            raise SceneError(f"{what}: sigma_s must not exceed sigma_t per channel, got sigma_s {ss}, "
                             f"sigma_t {p['sigma_t']}")
        p["albedo"] = tuple(s / t if t > 0 else 0.0 for s, t in zip(ss, p["sigma_t"]))
    elif p.get("albedo") is None:
        p["albedo"] = (0.75, 0.75, 0.75)  # Mitsuba 3's default
    elif not albedo_grid:
        p["albedo"] = albedo_rgb(p["albedo"], f"{what}: albedo")
    p.pop("sigma_s", None)
    return p


class Medium:
    """A participating medium: Medium("homogeneous", sigma_t=(1, 2, 3), albedo=0.8,
    phase=Phase("henyey_greenstein", g=0.5)) or Medium("heterogeneous", density=array_or_vol_path,
    ...). The type's module in scene/media/ checks the parameters (errors name the medium and field)."""

    def __init__(self, type: str, phase: Phase | None = None, name: str = "", **params):
        spec = medium_type(type)
        self.type, self.name = spec.name, name
        what = f"{type} medium" + (f" '{name}'" if name else "")
        if phase is None:
            phase = Phase()
        if not isinstance(phase, Phase):
            raise SceneError(f"{what}: phase must be a Phase (hybridgi.scene.phases), got {phase.__class__.__name__}")
        self.phase = phase
        self.params = spec.validate(what, params)

    def __repr__(self):
        return f"Medium({self.type!r}, name={self.name!r}, phase={self.phase!r})"
