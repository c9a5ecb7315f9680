"""Property test of the viewer's WebSocket messages (issue #20): random and hostile messages through
parse_message and RenderEngine.apply give a documented protocol error or a valid state that can be
sent back, never another exception. The strategies and the property are scripts/fuzz_viewer.py's
(its long run, >= 10^5 examples, is in docs/reliability.md); here a derandomized run of 2000 examples,
the findings of the loopback probe as explicit examples, and negative controls that reintroduce two
of those bugs and see the property fail.
"""
from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis", reason="hypothesis (the test extra) is not installed")
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from hybridgi.viewer import ProtocolError, engine as engine_mod, protocol  # noqa: E402

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "fuzz_viewer.py"
if not SCRIPT.exists():
    pytest.skip("not a source checkout (scripts/fuzz_viewer.py holds the strategies)", allow_module_level=True)
_spec = importlib.util.spec_from_file_location("fuzz_viewer", SCRIPT)
fz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fz)

HUGE = str(10**400)
FINDINGS = [  # the loopback probe's findings, as messages
    ['{"type":"zoom","amount":%s}' % HUGE],
    ['{"type":"settings","integrator":"bdpt"}', '{"type":"camera","to_world":[2,0,0,0,0,1,0,0,0,0,1,3.9,0,0,0,1]}'],
    ['{"type":"camera","to_world":[-1,0.5,0,0,0,1,0,0,0,0,-1,3.9,0,0,0,1]}', '{"type":"settings","integrator":"bdpt"}'],
    ['{"type":"camera","to_world":[-1,0,0,999999,0,1,0,999999,0,0,-1,-999999,0,0,0,1]}',
     '{"type":"zoom","amount":-10}', '{"type":"pan","dx":10,"dy":10}', '{"type":"pan","dx":10,"dy":10}'],
]


@pytest.fixture(scope="module")
def checker():
    c = fz.Checker(fz.make_engine())
    yield c
    c.engine = None  # hypothesis keeps the last arguments: let the engine (and its core Renderer) go now


@settings(max_examples=2000, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
@given(batch=st.lists(fz.raw_messages, min_size=1, max_size=4))
@example(batch=FINDINGS[0])
@example(batch=FINDINGS[1])
@example(batch=FINDINGS[2])
@example(batch=FINDINGS[3])
@example(batch=["[" * 3000, '{"type":"orbit","dx":NaN,"dy":Infinity}', '{"type":"pause","id":%s}' % HUGE])
def test_viewer_messages_give_an_error_or_a_state_that_can_be_sent_back(checker, batch):
    checker.reset()
    for raw in batch:
        checker.feed(raw)


def test_the_findings_are_refused_not_applied(checker):
    checker.reset()
    assert [checker.feed(r) for r in FINDINGS[0]] == ["refused"]
    checker.reset()
    assert [checker.feed(r) for r in FINDINGS[1]] == ["applied", "refused by the engine"]
    checker.reset()
    outcomes = [checker.feed(r) for r in FINDINGS[3]]
    assert outcomes[:2] == ["applied", "applied"] and "refused by the engine" in outcomes[2:]


# ------------------------------------------------------------------ negative controls: the property catches the bugs
def _old_number(v, where, lo, hi):  # protocol._number before the fix: float() first
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ProtocolError(f"{where} must be a number, got {type(v).__name__}")
    x = float(v)
    if not math.isfinite(x) or not (lo <= x <= hi):
        raise ProtocolError(f"{where} must be a finite number in [{lo:g}, {hi:g}]")
    return x


def test_negative_control_float_overflow(checker, monkeypatch):
    monkeypatch.setattr(protocol, "_number", _old_number)
    checker.reset()
    with pytest.raises(OverflowError):
        checker.feed(FINDINGS[0][0])


def test_negative_control_unbounded_moves(checker, monkeypatch):
    """With the camera bound taken out of the engine, the pan reaches past 1e6 and the state check fails."""
    real = engine_mod.check_matrix
    monkeypatch.setattr(engine_mod, "check_matrix", lambda m, where="": list(m))
    monkeypatch.setattr(checker.engine, "_check_render_state", lambda: None)
    checker.reset()
    with pytest.raises((AssertionError, ProtocolError), match=r"to_world|1e\+06|1000000"):
        for raw in FINDINGS[3]:
            checker.feed(raw)
    monkeypatch.setattr(engine_mod, "check_matrix", real)


def test_negative_control_bdpt_and_a_scaled_camera(checker, monkeypatch):
    """With the whole-state check taken out, bdpt + a scaled camera is accepted and the state check fails."""
    monkeypatch.setattr(checker.engine, "_check_render_state", lambda: None)
    checker.reset()
    checker.feed(FINDINGS[1][0])
    assert checker.feed(FINDINGS[1][1]) == "applied"  # the bug: accepted
    monkeypatch.undo()
    with pytest.raises(Exception, match="bdpt needs a camera"):
        checker.check_state()
    checker.reset()


def test_a_state_reply_serialises_without_nan(checker):
    checker.reset()
    wire = json.loads(fz._dumps(checker.engine.state()))
    assert wire["type"] == "state" and len(wire["camera"]["to_world"]) == 16
