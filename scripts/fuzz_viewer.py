"""Property-based fuzzing of the viewer's WebSocket messages (issue #20; docs/reliability.md, "The viewer
under attack").

    PYTHONPATH=src python scripts/fuzz_viewer.py [--examples 100000] [--seed 0]
    PYTHONPATH=src python -m coverage run --include='src/hybridgi/viewer/*' scripts/fuzz_viewer.py ...
                                          (then `python -m coverage report`: line coverage)

Random and hostile messages (any JSON, huge integers, NaN/Infinity literals, deep nesting, long arrays,
wrong types, unknown fields, broken text, and well-formed messages with values at and past every bound)
go through what the server does with a text frame: protocol.parse_message, then RenderEngine.apply on a
live engine (the Cornell box; no render passes, so each example is cheap). The property, for every
message: either a documented protocol error (a ProtocolError with a short message, which the server
sends back as {"type": "error"}) or an accepted change, never another exception; and afterwards the
engine's state serialises as JSON (no NaN) and can be sent back: its camera as a `camera` message, its
settings as a `settings` message and its display as a `display` message all pass the validator.

hypothesis (not atheris) because the interesting inputs are structured: it generates valid-looking messages
whose fields are one step out of range as easily as random bytes, and shrinks a failure to its smallest
message. tests/test_viewer_fuzz.py runs the same property for a few thousand examples; this script is the
long run (>= 10^5). Prints the executions, the outcome counts and each finding; exit status 1 on a finding.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter

from hypothesis import strategies as st

import hybridgi as hg
from hybridgi.viewer import ProtocolError, RenderEngine, parse_message
from hybridgi.viewer.protocol import MAX_COORD, MESSAGES, message_id
from hybridgi.viewer.server import _dumps

# ----------------------------------------------------------------------------------------------- strategies
BOUNDARY = [0, 1, -1, 0.5, 10, -10, 10.000001, -10.000001, 1e6, -1e6, 1e6 + 1, 1e-3, 1e-9, 179, 179.5, 180,
            1024, 1025, 2**24, 2**24 + 1, 2**31 - 1, 2**31, 2**53 + 1, 1e308, -1e308, 5e-324, -0.0,
            10**400, -10**400, 2**1024]
HUGE_INT = st.integers(min_value=-10**450, max_value=10**450)

scalars = st.one_of(
    st.sampled_from(BOUNDARY), st.integers(), HUGE_INT,
    st.floats(allow_nan=True, allow_infinity=True), st.booleans(), st.none(),
    st.text(max_size=30), st.sampled_from(["path", "bdpt", "raycast", "whitted", "volpath", "dvr", "sobol",
                                           "independent", "one", "all", "jpeg", "png", "aces", "linear",
                                           "reinhard", "bone", "skin", "__proto__", "constructor", ""]),
)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=20) |
                      st.dictionaries(st.text(max_size=12), inner, max_size=5), max_leaves=40)


def _affine(entries):
    m = list(entries[:12]) + [0, 0, 0, 1]
    return m


matrix_entries = st.one_of(st.floats(-2e6, 2e6, allow_nan=False), st.integers(-3, 3), st.sampled_from(BOUNDARY))
matrices = st.one_of(
    st.lists(matrix_entries, min_size=16, max_size=16).map(_affine),  # affine, anything in the 3x3 and the origin
    st.lists(matrix_entries, min_size=16, max_size=16),              # anything at all
    st.lists(st.integers(-2, 2) | st.floats(-1, 1), min_size=16, max_size=16),  # in range, any last row
    st.lists(values, max_size=20),                                   # wrong lengths, wrong types
    st.sampled_from([[-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 3.9, 0, 0, 0, 1],     # the box's own camera
                     [2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 3.9, 0, 0, 0, 1],       # scaled (bdpt refuses it)
                     [-1, 0.5, 0, 0, 0, 1, 0, 0, 0, 0, -1, 3.9, 0, 0, 0, 1],   # sheared
                     [-1, 0, 0, 999999, 0, 1, 0, -999999, 0, 0, -1, 999999, 0, 0, 0, 1]]),  # at the bound
)


def _field_values(kind):
    k = kind[0]
    if k == "number":
        lo, hi = kind[1], kind[2]
        return st.one_of(st.floats(lo, hi), st.floats(lo - 1, hi + 1), st.sampled_from([lo, hi]), values)
    if k in ("int", "depth"):
        lo, hi = (kind[1], kind[2]) if k == "int" else (-1, 1024)
        return st.one_of(st.integers(lo - 2, hi + 2), values)
    if k == "bool":
        return st.one_of(st.booleans(), values)
    if k == "enum":
        choices = list(kind[1]) if kind[1] is not None else ["raycast", "whitted", "path", "bdpt", "volpath", "dvr"]
        return st.one_of(st.sampled_from(choices), values)
    if k == "matrix":
        return matrices
    raise AssertionError(k)


@st.composite
def structured(draw):
    """A message of a known (or unknown) type with some of its fields, each a plausible or hostile value."""
    t = draw(st.sampled_from(list(MESSAGES) + ["nope", "State", ""]))
    spec = MESSAGES.get(t, ({}, 0))[0]
    msg = {"type": t}
    for name, kind in spec.items():
        if draw(st.integers(0, 3)):  # most fields present
            msg[name] = draw(_field_values(kind[:-1]))
    if draw(st.integers(0, 9)) == 0:
        msg[draw(st.text(max_size=12))] = draw(values)  # an unknown field (or the type/id again)
    if draw(st.integers(0, 4)) == 0:
        msg["id"] = draw(st.one_of(st.integers(-2, 2**31 + 1), HUGE_INT, values))
    if draw(st.integers(0, 19)) == 0:
        del msg["type"]
    return json.dumps(msg, allow_nan=True)  # NaN/Infinity literals where a float is not finite


def _valid_values(kind):
    k = kind[0]
    if k == "number":
        return st.floats(kind[1], kind[2]) | st.sampled_from([kind[1], kind[2]])
    if k == "int":
        return st.integers(kind[1], min(kind[2], 4096)) | st.sampled_from([kind[1], kind[2]])
    if k == "depth":
        return st.sampled_from([-1, 1, 2, 3, 8, 1024]) | st.integers(1, 64)
    if k == "bool":
        return st.booleans()
    if k == "enum":
        return st.sampled_from(list(kind[1]) if kind[1] is not None else
                               ["raycast", "whitted", "path", "bdpt", "volpath", "dvr"])
    if k == "matrix":
        return matrices
    raise AssertionError(k)


@st.composite
def valid_looking(draw):
    """A message whose every field is in its range (what a page sends; camera matrices as above), so
    that sequences of accepted changes reach the engine: moves to the bounds, bdpt with any camera."""
    t = draw(st.sampled_from([t for t in MESSAGES if t != "state"]))
    spec, _ = MESSAGES[t]
    msg = {"type": t}
    for name, kind in spec.items():
        if kind[-1] or draw(st.booleans()):
            msg[name] = draw(_valid_values(kind[:-1]))
    return json.dumps(msg)


@st.composite
def mangled(draw):
    """A structured message with text cut, inserted or replaced at random (broken JSON, near-misses)."""
    s = draw(structured())
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(s)))
        op = draw(st.integers(0, 2))
        piece = draw(st.sampled_from(["NaN", "-Infinity", "1e999", "[", "]", "{", "}", ",", ":", '"', "\\", "\\ud800",
                                      "9" * 400, "\x00", "\u2028", " ", "true", "null"]) | st.text(max_size=8))
        s = s[:i] + piece + s[i:] if op == 0 else s[:i] + s[i + len(piece):] if op == 1 else s[:i] + piece
    return s


nested = st.integers(1, 3000).flatmap(lambda n: st.sampled_from(["[" * n + "]" * n, '{"a":' * n + "1" + "}" * n,
                                                                  "[" * n, '{"type":"orbit","dx":' + "[" * n]))
raw_messages = st.one_of(valid_looking(), valid_looking(), valid_looking(), structured(), structured(), mangled(), st.text(max_size=200), nested,
                         st.lists(st.floats(allow_nan=True), max_size=600).map(lambda v: json.dumps(
                             {"type": "camera", "to_world": v}, allow_nan=True)))


# ----------------------------------------------------------------------------------------------- the property
def make_engine() -> RenderEngine:
    sc = hg.cornell_box()
    sc.camera.width, sc.camera.height = 16, 12
    return RenderEngine(sc, threads=1)


class Checker:
    """Feeds messages to one engine (reset to its start between examples) and checks the property."""

    def __init__(self, engine: RenderEngine):
        self.engine = engine
        self.start = engine._save()
        self.start_display = dict(engine.display)
        self.outcomes: Counter = Counter()
        self.executions = 0

    def reset(self) -> None:
        e = self.engine
        e._restore(self.start)
        e.display = dict(self.start_display)
        e.paused = e.animating = False
        e._pending.clear()

    def feed(self, raw: str) -> str:
        """One message as the server handles a text frame; returns the outcome, raises on a violation."""
        self.executions += 1
        try:
            msg = parse_message(raw, self.engine.integrators)
        except ProtocolError as e:
            self._error_reply(e, raw)
            self.outcomes["refused by the validator"] += 1
            return "refused"
        if msg["type"] == "state":
            outcome = "state"
        else:
            try:
                self.engine.apply(msg)
                outcome = "applied"
            except ProtocolError as e:
                self._error_reply(e, raw)
                outcome = "refused by the engine"
        self.outcomes[outcome] += 1
        self.check_state()
        return outcome

    @staticmethod
    def _error_reply(e: ProtocolError, raw: str) -> None:
        text = str(e)
        assert text and len(text) < 300, f"error message of {len(text)} characters: {text[:200]!r}"
        _dumps({"type": "error", "message": text, "id": message_id(raw)})  # the reply serialises

    def check_state(self) -> None:
        """The state serialises (no NaN: _dumps refuses it) and each part of it can be sent back."""
        st_ = self.engine.state()
        wire = json.loads(_dumps(st_))
        cam = wire["camera"]
        assert all(isinstance(x, float) and math.isfinite(x) and abs(x) <= MAX_COORD for x in cam["to_world"]), cam
        assert isinstance(cam["pivot_distance"], float) and math.isfinite(cam["pivot_distance"]) \
            and cam["pivot_distance"] > 0, cam
        ints = self.engine.integrators
        parse_message(json.dumps({"type": "camera", "to_world": cam["to_world"], "fov": cam["fov"]}), ints)
        s = wire["settings"]
        parse_message(json.dumps({"type": "settings", **s}), ints)
        parse_message(json.dumps({"type": "display", **wire["display"]}), ints)
        # and the whole state is one the renderer accepts (the engine's own check of a render pass)
        self.engine._check_render_state()


def run(n: int, seed: int, report_every: float = 30.0) -> int:
    from hypothesis import HealthCheck, given, seed as hseed, settings
    checker = Checker(make_engine())
    t0, last = time.monotonic(), [time.monotonic()]
    findings = []

    @hseed(seed)
    @settings(max_examples=n, deadline=None, database=None, suppress_health_check=list(HealthCheck),
              report_multiple_bugs=False)
    @given(st.lists(raw_messages, min_size=1, max_size=4))
    def prop(batch):
        checker.reset()
        for raw in batch:
            checker.feed(raw)
        if time.monotonic() - last[0] > report_every:
            last[0] = time.monotonic()
            print(f"  {checker.executions} messages, {time.monotonic() - t0:.0f} s", flush=True)

    try:
        prop()
    except Exception as e:  # noqa: BLE001 - a finding: reported, and the exit status says so
        findings.append(f"{type(e).__name__}: {e}")
    dt = time.monotonic() - t0
    print(f"viewer messages: {checker.executions} executions in {dt:.0f} s "
          f"({checker.executions / dt:.0f}/s), seed {seed}")
    for k, v in sorted(checker.outcomes.items()):
        print(f"  {k}: {v}")
    print(f"findings: {len(findings)}")
    for f in findings:
        print("  " + f[:2000])
    return 1 if findings else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--examples", type=int, default=100_000, help="hypothesis examples (1 to 4 messages each)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    return run(a.examples, a.seed)


if __name__ == "__main__":
    sys.exit(main())
