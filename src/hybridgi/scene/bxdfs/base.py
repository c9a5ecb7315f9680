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
    doc, and its JSON Schema fragment. `check(type, name, v)` returns the normalised value.
    `textured`: the value may be a texture (a TexturedParam, or a Texture for its defaults),
    bound to the slots the type's `slots` table gives it (textured_params.h)."""

    schema: dict = {}

    def __init__(self, default, doc: str = "", textured: bool = False):
        self.default, self.doc, self.textured = default, doc, textured

    def check(self, t: str, name: str, v):
        return v

    def to_record(self, v):
        """The value as ComponentRecord::p holds it (linear in v: a binding's scale and offset go
        through it too)."""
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
    """An angle in degrees, >= 0 (radians in the record)."""

    def to_record(self, v):
        return np.radians(v)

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


# Textured parameters (cpp/include/hybridgi/bsdfs/textured_params.h): p[slot] = offset + scale *
# texel.channel at the hit (squared with `square`). The slots are the type's `slots` table, the
# one place where a parameter's record slots are named: the default `pack` writes it.
CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3, "luminance": 4}  # "rgb": r, g, b into a 3-slot parameter
LUMINANCE = np.array([0.212671, 0.715160, 0.072169])  # Rec. 709 weights, as Mitsuba 3 (channel_values too)
MAX_TEXTURED_COMPONENTS = 2  # per material (kMaxTexturedComponents: MaterialView's local copies)


class TexturedParam:
    """A parameter bound to a texture: value(x) = offset + scale * T(x).channel, squared when
    `square` (glTF: alpha = roughness^2 of the filtered roughness). channel: "r", "g", "b", "a",
    "luminance" (Rec. 709 of rgb, Mitsuba's float lookup of a colour bitmap) or, for an RGB
    parameter, "rgb" (the default there; "r" for a number)."""

    def __init__(self, texture, channel: str | None = None, scale: float = 1.0, offset: float = 0.0,
                 square: bool = False):
        self.texture, self.channel, self.scale, self.offset, self.square = texture, channel, scale, offset, square
        self.range = None  # (lo, hi, mean) per slot in parameter units, set by the type's validation

    def __eq__(self, o):
        return isinstance(o, TexturedParam) and o.texture is self.texture and \
            (o.channel, o.scale, o.offset, o.square) == (self.channel, self.scale, self.offset, self.square)

    __hash__ = None

    def __repr__(self):
        return (f"TexturedParam({getattr(self.texture, 'name', '?')!r}, channel={self.channel!r}, "
                f"scale={self.scale}, offset={self.offset}{', square=True' if self.square else ''})")

    def mitsuba_mean(self) -> float:
        """Mitsuba 3's Texture::mean() of the bound value in its RGB modes: a bitmap's mean
        luminance (Rec. 709 of the per-slot means; a one-channel binding is grey), where a
        constant colour's is its channel mean. Set once the type has bound it (`range`)."""
        m = np.asarray(self.range[2], np.float64)
        return float(m @ LUMINANCE) if len(m) == 3 else float(m[0])

    def channel_values(self, width: int) -> np.ndarray:
        """(width, H*W) of the looked-up values (texture scale included) before offset/scale."""
        t = np.asarray(self.texture.texels, np.float64).reshape(-1, 4) * np.array([*self.texture.scale, 1.0])
        if self.channel == "rgb":
            return t[:, :3].T
        if self.channel == "luminance":
            v = t[:, 0] * 0.212671 + t[:, 1] * 0.715160 + t[:, 2] * 0.072169
        else:
            v = t[:, CHANNELS[self.channel]]
        return np.repeat(v[None], width, axis=0)


def is_textured(v) -> bool:
    return isinstance(v, TexturedParam)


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
    # name -> first slot (a number) or (first, end) (an RGB parameter) of ComponentRecord::p: the
    # record layout (bsdfs/component.h) that the default `pack` writes and textures bind to
    slots: dict = {}
    # parameter -> why it cannot be textured (e.g. a precomputed table depends on it), for the error
    untexturable: dict[str, str] = {}
    delta = False  # only delta lobes (no density): Whitted follows it, NEE skips it

    def validate(self, given: dict) -> dict:
        extra = set(given) - set(self.params)
        if extra:
            raise SceneError(f"{self.name} component: unknown parameter(s) {sorted(extra)} "
                             f"(expected: {', '.join(self.params) or 'none'})")
        p = {k: given.get(k, spec.default) for k, spec in self.params.items()}
        for k in p:
            p[k] = self._bind(k, p[k])
        self.defaults(p)
        # choices first: their message is the clearest when several values are off
        for k, spec in self.params.items():
            if isinstance(spec, Choice):
                p[k] = spec.check(self.name, k, p[k])
        textured = {k: v for k, v in p.items() if is_textured(v)}
        for k, spec in self.params.items():
            if not isinstance(spec, Choice) and k not in textured:
                p[k] = spec.check(self.name, k, p[k])
        if not textured:
            self.check(p)
            return p
        # textured: every check holds at both ends of each texture's value range
        for end in (0, 1):
            q = dict(p)
            for k, b in textured.items():
                q[k] = b.range[end] if self.width(k) == 3 else float(b.range[end][0])
            k = None
            try:
                for k in textured:
                    q[k] = self.params[k].check(self.name, k, q[k])
                k = None
                self.check(q)
            except SceneError as e:
                what = [k] if k is not None else list(textured)
                spans = "; ".join(f"{n} from texture '{getattr(textured[n].texture, 'name', '?')}' channel "
                                  f"{textured[n].channel}: offset + scale * texel spans [{_fmt(textured[n].range[0])}, "
                                  f"{_fmt(textured[n].range[1])}]" for n in what)
                raise SceneError(f"{e} ({spans})") from None
        return p

    def _bind(self, k: str, v):
        """A Texture or TexturedParam value: checked, with its channel and value range filled in."""
        if not (is_textured(v) or hasattr(v, "texels")):
            return v
        b = v if is_textured(v) else TexturedParam(v)
        if not self.texturable(k):
            ok = [n for n in self.params if self.texturable(n)]
            why = f" ({self.untexturable[k]})" if k in self.untexturable else ""
            raise SceneError(f"{self.name} component: parameter {k} cannot be textured{why} "
                             f"(texturable: {', '.join(ok) or 'none'})")
        if not hasattr(b.texture, "texels"):
            raise SceneError(f"{self.name} component: {k}: expected a Texture, got {type(b.texture).__name__}")
        w = self.width(k)
        b = TexturedParam(b.texture, b.channel if b.channel is not None else ("rgb" if w == 3 else "r"),
                          b.scale, b.offset, b.square)
        allowed = [*CHANNELS, *(["rgb"] if w == 3 else [])]
        if b.channel not in allowed:
            raise SceneError(f"{self.name} component: {k}: channel must be one of {', '.join(allowed)}, "
                             f"got {b.channel!r}")
        for what in ("scale", "offset"):
            x = getattr(b, what)
            if is_bool(x) or not isinstance(x, (int, float, np.floating, np.integer)) or not np.isfinite(x):
                raise SceneError(f"{self.name} component: {k}: texture {what} must be a finite number, got {x!r}")
        if not is_bool(b.square):
            raise SceneError(f"{self.name} component: {k}: square must be true or false, got {b.square!r}")
        b.scale, b.offset, b.square = float(b.scale), float(b.offset), bool(b.square)
        vals = b.offset + b.scale * b.channel_values(w)
        if b.square:
            vals = vals * vals
        b.range = (tuple(vals.min(axis=1)), tuple(vals.max(axis=1)), tuple(vals.mean(axis=1)))
        return b

    def texturable(self, k: str) -> bool:
        return k in self.slots and getattr(self.params.get(k), "textured", False) and k not in self.untexturable

    def width(self, k: str) -> int:
        s = self.slots[k]
        return 1 if isinstance(s, int) else s[1] - s[0]

    def constants(self, p: dict) -> dict:
        """p with each textured parameter replaced by its mean over the texture: what `pack`,
        `flags` and `side_data` see (a derived slot, e.g. plastic's sampling weight, from the mean
        as Mitsuba's texture mean())."""
        q = dict(p)
        for k, v in p.items():
            if is_textured(v):
                q[k] = tuple(v.range[2]) if self.width(k) == 3 else float(v.range[2][0])
        return q

    def bindings(self, p: dict) -> list:
        """(slot, channel code, square, texture, scale, offset) per bound record slot, the scale
        and offset in record units (Param.to_record is linear)."""
        out = []
        for k, v in p.items():
            if not is_textured(v):
                continue
            spec, s = self.params[k], self.slots[k]
            first = s if isinstance(s, int) else s[0]
            for j in range(self.width(k)):
                ch = CHANNELS[v.channel] if v.channel != "rgb" else j
                out.append((first + j, ch, v.square, v.texture,
                            float(spec.to_record(v.scale)), float(spec.to_record(v.offset))))
        return out

    def defaults(self, p: dict) -> None:
        """Defaults that depend on other parameters (e.g. alpha_y = alpha_x)."""
        if "alpha_y" in p and p["alpha_y"] is None:
            p["alpha_y"] = p["alpha_x"]

    def check(self, p: dict) -> None:
        check_alpha(self.name, p)

    def pack(self, p: dict) -> np.ndarray:
        """ComponentRecord::p (bsdfs/component.h), float32[8]: each parameter of `slots` (through
        its Param.to_record). Override to add derived slots."""
        r = np.zeros(8, np.float32)
        for k, s in self.slots.items():
            if isinstance(s, int):
                r[s] = self.params[k].to_record(p[k])
            else:
                r[s[0]:s[1]] = self.params[k].to_record(p[k])
        return r

    def flags(self, p: dict, consts: dict) -> int:
        """ComponentRecord::flags bits (ComponentFlags)."""
        f = consts["COMPONENT_BECKMANN"] if p.get("distribution") == "beckmann" else 0
        return f | (consts["COMPONENT_NONLINEAR"] if p.get("nonlinear") else 0)

    def side_data(self, p: dict, consts: dict) -> np.ndarray:
        """(n, 8) float32 records of side data after the component (none by default)."""
        return np.zeros((0, 8), np.float32)

    def anisotropic(self, p: dict) -> bool:
        return p.get("alpha_x") != p.get("alpha_y")


def _fmt(v) -> str:
    v = tuple(v)
    return f"{v[0]:.6g}" if len(set(v)) == 1 else "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
