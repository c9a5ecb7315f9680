"""The viewer's WebSocket protocol: validation of client messages.

Every client message is one JSON object (a text frame) with a "type" and the fields that type
allows; "id" (an integer) is allowed everywhere and echoed in an error reply. Anything else is
rejected with a `ProtocolError` whose text names the field and what was expected, and the
session goes on. The table `MESSAGES` is the schema; docs/viewer.md lists it for people.
"""
from __future__ import annotations

import json
import math

from ..scene.graph import SAMPLERS  # the integrator's own list, so the two cannot drift
from ..scene.transfer_functions import PRESETS  # the transfer functions' presets (dvr media)
from ..codecs.display import TONEMAPS  # the tone curves, the same as 8-bit files get

MAX_MESSAGE_BYTES = 4096      # the longest valid message (a full camera) is ~600 bytes
MAX_ID = 2**31 - 1
MAX_COORD = 1e6               # |x| of every camera matrix entry (the `camera` message and every camera move)
FORMATS = ("jpeg", "png")     # frame encodings
DIRECT_MODES = ("one", "all")


class ProtocolError(ValueError):
    """A client message the server does not accept (the text goes back to the client)."""


# Field kinds: ("number", lo, hi) finite float in [lo, hi]; ("int", lo, hi); ("bool",);
# ("enum", values) (values=None: the integrators the renderer offers, passed in);
# ("depth",) -1 or 1..1024; ("matrix",) 16 finite numbers (row-major 4x4), |x| <= MAX_COORD.
MESSAGES: dict[str, tuple[dict, int]] = {
    # type: ({field: (kind..., required)}, minimum number of fields present)
    "orbit": ({"dx": ("number", -10.0, 10.0, True), "dy": ("number", -10.0, 10.0, True)}, 0),
    "pan": ({"dx": ("number", -10.0, 10.0, True), "dy": ("number", -10.0, 10.0, True)}, 0),
    "zoom": ({"amount": ("number", -10.0, 10.0, True)}, 0),
    "fly": ({"forward": ("number", -1.0, 1.0, False), "right": ("number", -1.0, 1.0, False),
             "up": ("number", -1.0, 1.0, False), "dt": ("number", 0.0, 1.0, True)}, 0),
    "camera": ({"to_world": ("matrix", True), "fov": ("number", 1e-3, 179.0, False)}, 0),
    "home": ({}, 0),
    "settings": ({"integrator": ("enum", None, False), "max_depth": ("depth", False),
                  "direct": ("enum", DIRECT_MODES, False), "sampler": ("enum", SAMPLERS, False),
                  "scale": ("number", 0.05, 1.0, False),
                  "max_spp": ("int", 0, 1 << 24, False)}, 1),
    # denoise: frames through Open Image Denoise (docs/denoise.md) while the film has fewer than
    # denoise_below spp (0: at every spp); above it the converging raw image shows
    "display": ({"exposure": ("number", -20.0, 20.0, False), "tonemap": ("enum", TONEMAPS, False),
                 "format": ("enum", FORMATS, False), "denoise": ("bool", False),
                 "denoise_below": ("int", 0, 1 << 24, False)}, 1),
    "pause": ({}, 0),
    "resume": ({}, 0),
    "reset": ({}, 0),
    "animate": ({"play": ("bool", True), "speed": ("number", -10.0, 10.0, False)}, 0),
    "state": ({}, 0),
    # dvr media (docs/media.md, "Direct volume rendering"): transfer-function preset, opacity scale,
    # window/level in data units, and the volume shown or hidden
    "volume": ({"preset": ("enum", tuple(PRESETS), False), "opacity_scale": ("number", 0.0, 1e3, False),
                "window_centre": ("number", -1e9, 1e9, False), "window_width": ("number", 1e-9, 1e9, False),
                "visible": ("bool", False)}, 1),
}


def _reject_constant(name):
    raise ProtocolError(f"message is not valid JSON ({name} is not a JSON number; numbers must be finite)")


def _shown(v) -> str:
    """A client's value in an error message, never at length (a 400-digit integer, a long string)."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**15:
        return f"an integer of {len(str(abs(v)))} digits"
    r = repr(v)
    return r if len(r) <= 40 else type(v).__name__


def _number(v, where, lo, hi) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ProtocolError(f"{where} must be a number, got {type(v).__name__}")
    # compared before float(): Python compares int and float exactly, and float() of an integer
    # past 1.8e308 raises OverflowError (JSON integers have any number of digits)
    if not (lo <= v <= hi) or not math.isfinite(v):
        raise ProtocolError(f"{where} must be a finite number in [{lo:g}, {hi:g}], got {_shown(v)}")
    return float(v)


def _int(v, where, lo, hi) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not (lo <= v <= hi):
        raise ProtocolError(f"{where} must be an integer in {lo}..{hi}, got {_shown(v)}")
    return v


def _field(kind, v, where, integrators):
    k = kind[0]
    if k == "number":
        return _number(v, where, kind[1], kind[2])
    if k == "int":
        return _int(v, where, kind[1], kind[2])
    if k == "bool":
        if not isinstance(v, bool):
            raise ProtocolError(f"{where} must be true or false, got {_shown(v)}")
        return v
    if k == "depth":
        if isinstance(v, int) and not isinstance(v, bool) and v == -1:
            return v
        return _int(v, where + " (or -1 = unbounded)", 1, 1024)
    if k == "enum":
        values = integrators if kind[1] is None else kind[1]
        if not isinstance(v, str) or v not in values:
            shown = v if isinstance(v, str) and len(v) <= 40 else type(v).__name__
            raise ProtocolError(f"{where} must be one of {', '.join(values)}; got {shown!r}")
        return v
    if k == "matrix":
        return check_matrix(v, where)
    raise AssertionError(k)


def check_matrix(v, where="camera.to_world") -> list:
    """A camera matrix as the `camera` message takes it: 16 finite numbers (row-major 4x4), each
    |x| <= MAX_COORD, affine, non-singular. The engine holds every camera it reaches to this too,
    so the state it sends can always be sent back."""
    if not isinstance(v, (list, tuple)) or len(v) != 16:
        raise ProtocolError(f"{where} must be a list of 16 numbers (row-major 4x4)")
    m = [_number(x, f"{where}[{i}]", -MAX_COORD, MAX_COORD) for i, x in enumerate(v)]
    if m[12:] != [0.0, 0.0, 0.0, 1.0]:
        raise ProtocolError(f"{where}: the last row must be 0 0 0 1 (an affine transform)")
    a, b, c, d, e, f, g, h, i = m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if not abs(det) > 1e-12:
        raise ProtocolError(f"{where}: the 3x3 part is singular (determinant {det:.3g})")
    return m


def parse_message(raw, integrators=("path",)) -> dict:
    """Check one client message (str or bytes, as received) and return it as a dict holding
    only the known fields with their checked values. Raises ProtocolError."""
    if isinstance(raw, (bytes, bytearray)):
        raise ProtocolError("binary messages are not accepted (send JSON text)")
    if not isinstance(raw, str):
        raise ProtocolError(f"expected a JSON text message, got {type(raw).__name__}")
    if len(raw) > MAX_MESSAGE_BYTES or len(raw.encode("utf-8", "surrogatepass")) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message too long ({len(raw)} characters; at most {MAX_MESSAGE_BYTES} bytes)")
    try:
        msg = json.loads(raw, parse_constant=_reject_constant)
    except ProtocolError:
        raise
    except RecursionError:
        raise ProtocolError("message is not valid JSON (nested too deeply)") from None
    except ValueError as e:  # json.JSONDecodeError, bad unicode
        raise ProtocolError(f"message is not valid JSON ({e})") from None
    if not isinstance(msg, dict):
        raise ProtocolError(f"message must be a JSON object, got {type(msg).__name__}")
    t = msg.get("type")
    if not isinstance(t, str) or t not in MESSAGES:
        shown = repr(t) if isinstance(t, str) and len(t) <= 40 else ("missing" if t is None else type(t).__name__)
        raise ProtocolError(f"'type' must be one of {', '.join(MESSAGES)}; got {shown}")
    spec, min_fields = MESSAGES[t]
    unknown = [k for k in msg if k not in spec and k not in ("type", "id")]
    if unknown:
        names = ", ".join(repr(k[:40]) for k in sorted(unknown)[:5])
        allowed = ", ".join(spec) or "no fields"
        raise ProtocolError(f"{t}: unknown field(s) {names} (allowed: {allowed})")
    out = {"type": t}
    if "id" in msg:
        out["id"] = _int(msg["id"], "id", 0, MAX_ID)
    for name, kind in spec.items():
        required = kind[-1]
        if name not in msg:
            if required:
                raise ProtocolError(f"{t}: missing field '{name}'")
            continue
        out[name] = _field(kind[:-1], msg[name], f"{t}.{name}", integrators)
    if sum(1 for k in out if k not in ("type", "id")) < min_fields:
        raise ProtocolError(f"{t}: give at least one of {', '.join(spec)}")
    return out


def message_id(raw):
    """The 'id' of a (possibly invalid) message if it has a usable one, for the error reply."""
    if not isinstance(raw, str) or len(raw) > MAX_MESSAGE_BYTES:
        return None
    try:
        m = json.loads(raw, parse_constant=_reject_constant)
    except (ValueError, RecursionError):
        return None
    v = m.get("id") if isinstance(m, dict) else None
    return v if isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= MAX_ID else None
