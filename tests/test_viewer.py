"""The interactive viewer (hybridgi.viewer, `hybridgi view`): message validator, camera rig, tone
mapping, the aiohttp server without a browser, and the page end to end in headless Chromium
(Debian's chromium driven by Playwright; skipped with a reason where either is missing, a failure
with HYBRIDGI_REQUIRE_BROWSER=1 as scripts/test.sh sets it).

All renders are the Cornell box at 64x48 on one thread, so every test takes about a second.
"""
from __future__ import annotations

import asyncio
import io
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

aiohttp = pytest.importorskip("aiohttp", reason="aiohttp (a hybridgi dependency) is not installed")

import hybridgi as hg  # noqa: E402
from hybridgi.codecs.image import read_image, srgb_oetf  # noqa: E402
from hybridgi.scene import graph  # noqa: E402
from hybridgi.viewer import (ProtocolError, RenderEngine, ViewerServer, advance_animation,  # noqa: E402
                             available_integrators, parse_message)
from hybridgi.viewer.camera import CameraRig  # noqa: E402
from hybridgi.viewer.protocol import MAX_MESSAGE_BYTES  # noqa: E402
from hybridgi.viewer.tonemap import tonemap  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
SRC = str(Path(hg.__file__).resolve().parent.parent)
W, H = 64, 48


def small_box():
    sc = hg.cornell_box()
    sc.camera.width, sc.camera.height = W, H
    return sc


def wait_until(pred, timeout=10.0, what="condition"):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = pred()
        if v:
            return v
        time.sleep(0.01)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


# =========================================================================== message validator
VALID = [
    ('{"type":"orbit","dx":0.1,"dy":-0.2}', {"type": "orbit", "dx": 0.1, "dy": -0.2}),
    ('{"type":"pan","dx":1,"dy":0,"id":7}', {"type": "pan", "dx": 1.0, "dy": 0.0, "id": 7}),
    ('{"type":"zoom","amount":-0.5}', {"type": "zoom", "amount": -0.5}),
    ('{"type":"fly","forward":1,"dt":0.03}', {"type": "fly", "forward": 1.0, "dt": 0.03}),
    ('{"type":"camera","to_world":[1,0,0,0, 0,1,0,0, 0,0,1,5, 0,0,0,1],"fov":45}',
     {"type": "camera", "to_world": [1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 5, 0, 0, 0, 1], "fov": 45.0}),
    ('{"type":"settings","max_depth":-1,"direct":"all","scale":0.5,"max_spp":0}',
     {"type": "settings", "max_depth": -1, "direct": "all", "scale": 0.5, "max_spp": 0}),
    ('{"type":"settings","integrator":"path"}', {"type": "settings", "integrator": "path"}),
    ('{"type":"display","exposure":1.5,"tonemap":"aces","format":"png"}',
     {"type": "display", "exposure": 1.5, "tonemap": "aces", "format": "png"}),
    ('{"type":"display","denoise":true,"denoise_below":64}', {"type": "display", "denoise": True, "denoise_below": 64}),
    ('{"type":"animate","play":true,"speed":2}', {"type": "animate", "play": True, "speed": 2.0}),
    ('{"type":"pause"}', {"type": "pause"}),
    ('{"type":"resume"}', {"type": "resume"}),
    ('{"type":"reset"}', {"type": "reset"}),
    ('{"type":"home"}', {"type": "home"}),
    ('{"type":"state"}', {"type": "state"}),
]


@pytest.mark.parametrize("raw,expected", VALID)
def test_parse_message_accepts_and_normalises(raw, expected):
    got = parse_message(raw)
    assert got == expected
    assert all(type(got[k]) is type(v) for k, v in expected.items())  # 1 -> 1.0 where a float is meant


BAD = [
    ("not json", "not valid JSON"),
    ("", "not valid JSON"),
    ('{"type":"orbit","dx":NaN,"dy":0}', "NaN"),
    ('{"type":"orbit","dx":Infinity,"dy":0}', "Infinity"),
    ('{"type":"orbit","dx":1e400,"dy":0}', "finite"),
    ('{"type":"orbit","dx":"1","dy":0}', "orbit.dx must be a number"),
    ('{"type":"orbit","dx":true,"dy":0}', "orbit.dx must be a number"),
    ('{"type":"orbit","dx":11,"dy":0}', "orbit.dx must be a finite number in [-10, 10]"),
    ('{"type":"orbit","dx":0}', "missing field 'dy'"),
    ('{"type":"orbit","dx":0,"dy":0,"evil":1}', "unknown field(s) 'evil'"),
    ('[1,2,3]', "must be a JSON object"),
    ('"hello"', "must be a JSON object"),
    ('{"dx":1}', "'type' must be one of"),
    ('{"type":"rm -rf"}', "'type' must be one of"),
    ('{"type":["orbit"]}', "'type' must be one of"),
    ('{"type":"settings"}', "give at least one of"),
    ('{"type":"settings","integrator":"bdpt_not_here"}', "settings.integrator must be one of path"),
    ('{"type":"settings","integrator":7}', "settings.integrator must be one of"),
    ('{"type":"settings","max_depth":0}', "settings.max_depth"),
    ('{"type":"settings","max_depth":2.5}', "settings.max_depth"),
    ('{"type":"settings","direct":"some"}', "settings.direct must be one of one, all"),
    ('{"type":"settings","sampler":"halton"}', "settings.sampler must be one of independent, sobol"),
    ('{"type":"settings","scale":0}', "settings.scale"),
    ('{"type":"settings","max_spp":-1}', "settings.max_spp"),
    ('{"type":"display","tonemap":"hdr10"}', "display.tonemap must be one of srgb, reinhard, aces, agx"),
    ('{"type":"display","denoise":1}', "display.denoise must be true or false, got 1"),
    ('{"type":"display","denoise_below":-1}', "display.denoise_below must be an integer in 0..16777216"),
    ('{"type":"animate","play":1}', "animate.play must be true or false"),
    ('{"type":"camera","to_world":[1,2,3]}', "list of 16 numbers"),
    ('{"type":"camera","to_world":"eye"}', "list of 16 numbers"),
    ('{"type":"camera","to_world":[0,0,0,0, 0,0,0,0, 0,0,0,0, 0,0,0,1]}', "singular"),
    ('{"type":"camera","to_world":[1,0,0,0, 0,1,0,0, 0,0,1,0, 1,0,0,1]}', "last row"),
    ('{"type":"camera","to_world":[1,0,0,0, 0,1,0,0, 0,0,1,1e9, 0,0,0,1]}', "to_world[11]"),
    ('{"type":"pause","id":-1}', "id must be an integer"),
    ('{"type":"pause","id":"x"}', "id must be an integer"),
    ("[" * 2000 + "]" * 2000, "nested too deeply"),
    ('{"type":"pause","pad":"' + "x" * MAX_MESSAGE_BYTES + '"}', "message too long"),
]


@pytest.mark.parametrize("raw,fragment", BAD)
def test_parse_message_rejects_with_a_named_reason(raw, fragment):
    with pytest.raises(ProtocolError) as e:
        parse_message(raw)
    assert fragment in str(e.value)
    assert len(str(e.value)) < 300  # a hostile field name or value is not echoed at length


def test_parse_message_rejects_binary_and_offers_what_the_renderer_has():
    with pytest.raises(ProtocolError, match="binary"):
        parse_message(b'{"type":"pause"}')
    assert parse_message('{"type":"settings","integrator":"bdpt"}', integrators=("path", "bdpt"))["integrator"] == "bdpt"


def test_available_integrators_are_the_scene_graphs():
    assert available_integrators() == list(graph.INTEGRATORS) == ["raycast", "whitted", "path", "bdpt", "volpath", "dvr"]


def test_advance_animation_calls_the_scene_only_when_it_is_animated():
    sc = small_box()
    assert advance_animation(sc, 0.5) is False  # a static scene: the viewer falls back to the turntable
    calls = []

    class Animated(hg.Scene):
        animated = True

        def update(self, t):
            calls.append(t)

    a = Animated(sc.root, sc.camera, sc.integrator, name="anim")
    assert advance_animation(a, 0.25) is True and calls == [0.25]


# =========================================================================== camera rig and tone mapping
def _rig():
    cam = small_box().camera
    return CameraRig(cam.to_world, 3.9, 5.0), cam.to_world.copy()


def test_camera_rig_moves():
    rig, m0 = _rig()
    np.testing.assert_allclose(rig.matrix(), m0, atol=1e-12)  # an unmoved rig is the scene's camera
    left0, target0 = m0[:3, 0].copy(), rig.target.copy()
    rig.orbit(0.2, 0.0)
    np.testing.assert_allclose(rig.target, target0, atol=1e-9)  # orbiting keeps the pivot
    assert np.linalg.norm(rig.matrix()[:3, 3] - target0) == pytest.approx(3.9)
    assert np.dot(rig.matrix()[:3, 3] - m0[:3, 3], left0) > 0  # dx > 0: the camera goes to its left
    rig.orbit(0.0, 0.3)
    assert rig.matrix()[1, 3] > m0[1, 3]  # dy > 0: up
    for _ in range(20):  # pitching past the pole stops short of it, no NaN
        rig.orbit(0.0, 1.0)
    assert np.all(np.isfinite(rig.matrix())) and abs(np.dot(rig.forward, rig.up)) < 1.0
    rig.home()
    rig.zoom(math.log(2.0))
    assert rig.distance == pytest.approx(1.95)
    np.testing.assert_allclose(rig.target, target0, atol=1e-9)
    rig.home()
    rig.pan(0.1, 0.0, tan_half_y=0.5)
    np.testing.assert_allclose(rig.matrix()[:3, 3] - m0[:3, 3], left0 * 0.1 * 2 * 0.5 * 3.9, atol=1e-9)
    rig.home()
    rig.fly(1.0, 0.0, 0.0, dt=0.5)
    np.testing.assert_allclose(rig.matrix()[:3, 3] - m0[:3, 3], m0[:3, 2] * 5.0 * 0.5 * 0.5, atol=1e-9)


def test_camera_rig_keeps_a_mirrored_camera_mirrored():
    m = hg.look_at([0, 0, 5], [0, 0, 0], [0, 1, 0]) @ np.diag([-1.0, 1.0, 1.0, 1.0])
    rig = CameraRig(m, 5.0)
    np.testing.assert_allclose(rig.matrix(), m, atol=1e-12)
    rig.orbit(0.3, 0.1)
    assert np.linalg.det(rig.matrix()[:3, :3]) == pytest.approx(np.linalg.det(m[:3, :3]))


def test_tonemap_operators():
    x = np.array([[[0.0, 0.5, 1.0], [2.0, 100.0, np.nan], [np.inf, -np.inf, -1.0]]], np.float32)
    lin = tonemap(x, 0.0, "srgb")
    ref = np.round(srgb_oetf(np.nan_to_num(np.clip(x, 0, 1), nan=0.0)) * 255)
    assert np.abs(lin.astype(int) - ref).max() <= 1  # the 4096-entry table is within 1 LSB of the curve
    assert lin[0, 1, 2] == 0 and list(lin[0, 2]) == [255, 0, 0]  # NaN and negatives black, +inf white
    for op in ("reinhard", "aces"):
        assert list(tonemap(x, 3.0, op)[0, 2]) == [255, 0, 0] and tonemap(x, 3.0, op)[0, 1, 2] == 0
    fine = np.linspace(0, 1, 10001, dtype=np.float32).reshape(1, -1, 1).repeat(3, 2)
    assert np.abs(tonemap(fine).astype(int) - np.round(srgb_oetf(fine) * 255)).max() <= 1
    assert np.array_equal(tonemap(x * 0.5, 1.0, "srgb"), lin)  # +1 stop doubles
    rh = tonemap(x, 0.0, "reinhard")
    assert rh[0, 1, 1] < 255 and rh[0, 1, 0] < rh[0, 1, 1]  # no clipping, monotone
    ac = tonemap(x, 0.0, "aces")
    assert ac[0, 0, 0] == 0 and ac[0, 1, 1] == 255 and 0 < ac[0, 0, 1] < ac[0, 0, 2]
    with pytest.raises(ValueError):
        tonemap(x, 0.0, "nope")


def test_wheel_ships_the_page():
    """scikit-build-core copies every file of wheel.packages; the page's assets must be among them."""
    sk = pytest.importorskip("scikit_build_core.build._pathutil", reason="scikit-build-core (the build backend) is missing")
    tomllib = pytest.importorskip("tomllib", reason="Python < 3.11 has no tomllib")
    from hybridgi.viewer.server import STATIC
    root = Path(__file__).resolve().parent.parent
    if not (root / "pyproject.toml").exists():
        pytest.skip("not a source checkout")
    conf = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["scikit-build"]
    packages = {Path(p).name: str(root / p) for p in conf["wheel"]["packages"]}
    shipped = {str(t) for _, t in sk.iter_package_files(packages=packages, include=[], src_exclude=[],
                                                         target_exclude=[], build_dir="build/none", mode="default")}
    for name, _ in STATIC.values():
        assert f"hybridgi/viewer/static/{name}" in shipped, name


# =========================================================================== server without a browser
def run_async(coro, timeout=60):
    return asyncio.run(asyncio.wait_for(coro, timeout))


class Conn:
    """A WebSocket client that separates the server's messages into states, errors and frames."""

    def __init__(self, ws):
        self.ws, self.states, self.errors, self.frames = ws, [], [], []

    async def pump(self, until, timeout=30.0):  # generous: the suite runs beside Chromium tests on 2 cores
        t0 = time.monotonic()
        while not until(self):
            left = timeout - (time.monotonic() - t0)
            if left <= 0:
                raise AssertionError("timed out waiting on the WebSocket")
            m = await self.ws.receive(timeout=left)
            if m.type == aiohttp.WSMsgType.TEXT:
                d = json.loads(m.data)
                {"state": self.states, "error": self.errors, "frame": self.frames}[d["type"]].append(d)
                if d["type"] == "frame":
                    b = await self.ws.receive(timeout=left)
                    assert b.type == aiohttp.WSMsgType.BINARY and len(b.data) == d["bytes"]
                    d["data"] = b.data
            elif m.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.CLOSING):
                return m
        return None

    async def send(self, obj):
        await self.ws.send_str(obj if isinstance(obj, str) else json.dumps(obj))


async def _client(engine, token=None):
    from aiohttp.test_utils import TestClient, TestServer
    srv = ViewerServer(engine, token=token)
    client = TestClient(TestServer(srv.make_app(), host="127.0.0.1"))
    await client.start_server()
    return srv, client


def test_server_streams_frames_that_refine_and_survives_bad_messages():
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.states and len(c.frames) >= 3)
            st = ws.states[0]
            assert st["integrators"] == available_integrators() and st["width"] == W and st["settings"]["max_depth"] == 8
            f = ws.frames[-1]
            assert f["mime"] == "image/jpeg" and (f["width"], f["height"]) == (W, H)
            from PIL import Image
            assert Image.open(io.BytesIO(f["data"])).size == (W, H)
            # the relative noise the server reports falls as samples accumulate
            # (relative to where it is first reported: 8x the samples, so about 0.35x the noise)
            await ws.pump(lambda c: any(fr["stats"]["noise"] is not None for fr in c.frames))
            spp0 = next(fr["spp"] for fr in ws.frames if fr["stats"]["noise"] is not None)
            await ws.pump(lambda c: c.frames[-1]["spp"] >= 8 * spp0, timeout=60)
            noisy = [fr for fr in ws.frames if fr["stats"]["noise"] is not None]
            assert noisy[-1]["spp"] >= 8 * noisy[0]["spp"] and noisy[-1]["stats"]["noise"] < 0.6 * noisy[0]["stats"]["noise"]
            for key in ("samples_per_s", "mrays_per_s", "pass_ms", "frame_ms", "bvh_build_ms", "encode_ms"):
                assert f["stats"][key] is None or f["stats"][key] >= 0, key
            assert ws.frames[-1]["stats"]["samples_per_s"] > 0 and ws.frames[-1]["stats"]["mrays_per_s"] > 0
            # hostile messages: each answered by an error, the connection and the rendering go on
            bad = ["garbage", '{"type":"orbit","dx":NaN,"dy":0}', '{"type":"zoom","amount":"big"}',
                   '{"type":"settings","max_depth":1,"x":1,"id":42}', "[" * 5000, "x" * 100_000,
                   '{"type":"camera","to_world":[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,1]}']
            for b in bad:
                await ws.send(b)
            await ws.ws.send_bytes(b"\x00\x01binary")
            await ws.pump(lambda c: len(c.errors) >= len(bad) + 1)
            assert any(e.get("id") == 42 and "unknown field" in e["message"] for e in ws.errors)
            assert any("binary" in e["message"] for e in ws.errors)
            assert any("too long" in e["message"] for e in ws.errors)
            n = len(ws.frames)
            await ws.send({"type": "reset"})
            await ws.pump(lambda c: len(c.frames) > n + 2)
            assert not ws.ws.closed and engine.settings["max_depth"] == 8  # nothing bad was applied
            # over aiohttp's frame limit the socket closes (1009); the session lives on for the next one
            await ws.send("y" * (2 << 20))
            closed = await ws.pump(lambda c: False, timeout=30)
            assert closed is not None and ws.ws.close_code == 1009
            spp_before = engine.session.spp
            ws2 = Conn(await client.ws_connect("/ws"))
            await ws2.pump(lambda c: c.frames)
            assert ws2.frames[0]["spp"] >= spp_before > 0  # reconnecting resumes the same accumulation
            await ws2.ws.close()
        finally:
            await client.close()

    run_async(main())


def test_server_changes_restart_within_one_frame_and_closing_stops_the_loop():
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames and c.frames[-1]["spp"] >= 32)
            for change, check in [
                ({"type": "settings", "max_depth": 2}, lambda s: s["settings"]["max_depth"] == 2),
                ({"type": "settings", "direct": "all"}, lambda s: s["settings"]["direct"] == "all"),
                ({"type": "settings", "sampler": "independent"}, lambda s: s["settings"]["sampler"] == "independent"),
                ({"type": "settings", "scale": 0.5}, lambda s: (s["width"], s["height"]) == (W // 2, H // 2)),
                ({"type": "orbit", "dx": 0.2, "dy": 0.0}, lambda s: True),
                ({"type": "pan", "dx": 0.1, "dy": 0.1}, lambda s: True),
                ({"type": "zoom", "amount": 0.3}, lambda s: True),
                ({"type": "fly", "forward": 1, "right": -1, "up": 0.5, "dt": 0.1}, lambda s: True),
                ({"type": "home"}, lambda s: s["camera"]["to_world"] == [float(x) for x in
                                                                          small_box().camera.to_world.reshape(-1)]),
                ({"type": "reset"}, lambda s: True),
            ]:
                ws.states.clear()
                await ws.send(change)
                await ws.pump(lambda c: c.states)
                state = ws.states[-1]
                assert check(state), change
                n = len(ws.frames)
                await ws.pump(lambda c: len(c.frames) > n)
                # the first frame after the state that reports a change is already of the new accumulation
                assert ws.frames[n]["epoch"] == state["epoch"], change
                assert ws.frames[n]["spp"] <= 2 and (ws.frames[n]["width"], ws.frames[n]["height"]) == \
                    (state["width"], state["height"])
            # display changes re-encode the same image without restarting it
            await ws.pump(lambda c: c.frames[-1]["spp"] >= 8)
            ws.states.clear()
            epoch = ws.frames[-1]["epoch"]
            await ws.send({"type": "display", "format": "png", "exposure": 1.0, "tonemap": "reinhard"})
            await ws.pump(lambda c: c.states and c.frames[-1]["mime"] == "image/png")
            assert ws.frames[-1]["epoch"] == epoch and ws.frames[-1]["data"][:8] == b"\x89PNG\r\n\x1a\n"
            # max_spp stops refining; pause stops, resume goes on
            await ws.send({"type": "settings", "max_spp": 64})
            await ws.send({"type": "reset"})
            await ws.pump(lambda c: c.frames[-1]["spp"] == 64 and c.frames[-1]["stats"]["done"])
            p = engine.passes
            time.sleep(0.3)
            assert engine.passes == p
            await ws.send({"type": "settings", "max_spp": 0})
            await ws.send({"type": "pause"})
            await ws.pump(lambda c: c.states and c.states[-1]["paused"])
            await asyncio.sleep(0.2)
            p = engine.passes
            await asyncio.sleep(0.3)
            assert engine.passes == p
            await ws.send({"type": "resume"})
            await ws.pump(lambda c: c.frames[-1]["spp"] > 70)
            # closing the last connection stops the render loop
            await ws.ws.close()
            wait_until(lambda: engine.clients == 0, what="the server to see the close")
            time.sleep(0.2)
            p, spp = engine.passes, engine.session.spp
            time.sleep(0.4)
            assert engine.passes == p and engine.session.spp == spp
        finally:
            await client.close()

    run_async(main())


needs_oidn = pytest.mark.skipif(not __import__("hybridgi.denoising").denoising.available(),
                                reason="pyoidn (the denoise extra) is not installed")


@needs_oidn
def test_server_denoise_toggle_threshold_and_refusal():
    # display.denoise shows frames through OIDN (no restart where the session has its AOVs already);
    # denoise_below shows the raw film from that spp on; a server without the denoiser refuses the toggle
    from hybridgi.denoising import denoise
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.states and c.frames)
            assert ws.states[0]["denoise_available"] is True and ws.states[0]["display"]["denoise"] is False
            await ws.send({"type": "display", "format": "png"})
            await ws.send({"type": "settings", "max_spp": 8})
            await ws.send({"type": "reset"})
            await ws.pump(lambda c: c.frames[-1]["spp"] == 8 and c.frames[-1]["stats"]["done"])
            raw = ws.frames[-1]
            assert raw["denoised"] is False and raw["stats"]["denoise_ms"] is None
            await ws.send({"type": "display", "denoise": True})
            await ws.pump(lambda c: c.frames[-1]["denoised"] and c.frames[-1]["spp"] == 8)
            f = ws.frames[-1]
            assert f["stats"]["denoise_ms"] > 0 and f["stats"]["denoise"] in ("colour only", "albedo + normal")
            img, spp, _ = engine.snapshot()  # the film stays raw: downloads and the next passes use it
            aux = engine._take_aux()
            want = tonemap(denoise(img, *(aux or ()), device="cpu", prefilter=False, quality="balanced"))
            got = np.asarray(__import__("PIL.Image").Image.open(io.BytesIO(f["data"])).convert("RGB"))
            assert spp == 8 and np.abs(got.astype(int) - want).max() <= 1
            assert np.abs(got.astype(int) - tonemap(img)).mean() > 1  # and it is not the raw frame
            n = len(ws.frames)
            await ws.send({"type": "display", "denoise_below": 8})  # 8 spp: the raw image again
            await ws.pump(lambda c: len(c.frames) > n and not c.frames[-1]["denoised"])
            assert ws.frames[-1]["spp"] == 8
            engine.denoise_available = False
            await ws.send({"type": "display", "denoise": False, "id": 3})
            await ws.send({"type": "display", "denoise": True, "id": 4})
            await ws.pump(lambda c: c.errors)
            assert ws.errors[-1]["id"] == 4 and "denoiser is not installed on the server (pip install hybridgi" \
                in ws.errors[-1]["message"] and engine.display["denoise"] is False
            await ws.ws.close()
        finally:
            await client.close()

    run_async(main())


def test_server_turntable_and_scene_animation():
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            m0 = list(ws.states[0]["camera"]["to_world"])
            await ws.send({"type": "animate", "play": True, "speed": 2.0})
            await ws.pump(lambda c: c.states and c.states[-1]["animating"])
            e0 = ws.frames[-1]["epoch"]
            await ws.pump(lambda c: c.frames[-1]["epoch"] >= e0 + 5)  # every frame is a new camera
            await ws.send({"type": "animate", "play": False})
            await ws.pump(lambda c: not c.states[-1]["animating"])
            assert ws.states[-1]["camera"]["to_world"] != m0 and not ws.states[-1]["scene_animation"]
        finally:
            await client.close()

    run_async(main())

    # a scene with its own animation: the hook poses it each frame and the BVH is rebuilt
    sc = small_box()
    calls = []
    node = sc.find("small-box")
    base = node.transform.copy()

    class Animated(hg.Scene):
        animated = True

        def update(self, t):
            calls.append(t)
            m = base.copy()
            m[1, 3] += 0.1 * math.sin(t)
            self.set_transform(node, m)

    a = Animated(sc.root, sc.camera, sc.integrator, name="anim")
    engine = RenderEngine(a, threads=1)

    async def animated():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            assert ws.states[0]["scene_animation"]
            cam = list(ws.states[0]["camera"]["to_world"])
            await ws.send({"type": "animate", "play": True})
            await ws.pump(lambda c: len(calls) >= 5 and c.frames[-1]["epoch"] >= 5)
            await ws.send({"type": "animate", "play": False})
            await ws.pump(lambda c: not c.states[-1]["animating"])
            assert ws.states[-1]["camera"]["to_world"] == cam  # the scene moved, not the camera
            assert calls == sorted(calls) and calls[-1] > calls[0]
        finally:
            await client.close()

    run_async(animated())


@pytest.mark.parametrize("exc,words", [(hg.HybridGIError("device lost"), "rendering stopped: device lost"),
                                       (RuntimeError("a bug"), "internal error in the render loop, paused")])
def test_engine_reports_a_failing_pass_pauses_and_resumes(exc, words):
    events, frames = [], []
    engine = RenderEngine(small_box(), threads=1, on_event=lambda m, c: events.append(m),
                          on_frame=lambda h, d: frames.append(h))
    real, fail = engine.session.render_pass, [True]

    def flaky(spp, **kw):
        if fail:
            fail.clear()
            raise exc
        return real(spp, **kw)

    engine.session.render_pass = flaky
    engine.start()
    try:
        engine.attach()
        wait_until(lambda: any(e["type"] == "error" for e in events), what="the error report")
        err = next(e for e in events if e["type"] == "error")
        assert words in err["message"]
        wait_until(lambda: any(e["type"] == "state" and e["paused"] for e in events), what="the paused state")
        assert frames == []
        engine.submit({"type": "resume"})
        wait_until(lambda: frames and frames[-1]["spp"] >= 4, what="rendering to go on")
    finally:
        engine.stop()


async def _raw_get(host, port, target, headers=""):
    """An HTTP/1.1 request with the target sent exactly as given (no client-side normalisation)."""
    reader, writer = await asyncio.open_connection(host, port)
    writer.write(f"GET {target} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n{headers}Connection: close\r\n\r\n".encode())
    await writer.drain()
    data = await reader.read()
    writer.close()
    return int(data.split(b" ", 2)[1]), data


TRAVERSAL = ["/../../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/..%2f..%2fetc%2fpasswd",
             "/viewer.js/../../../pyproject.toml", "/static/../server.py", "//etc/passwd", "/index.html",
             "/server.py", "/viewer.js%00.css", "/download/../../etc/passwd", "/download/image.exr/../x",
             "/%5c..%5c..%5cetc%5cpasswd", "/static/viewer.js", "/favicon.ico"]


def test_server_serves_only_its_assets():
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            for path, ctype in [("/", "text/html"), ("/viewer.js", "text/javascript"), ("/viewer.css", "text/css")]:
                r = await client.get(path)
                assert r.status == 200 and r.headers["Content-Type"].startswith(ctype)
                assert "default-src 'none'" in r.headers["Content-Security-Policy"]
                assert r.headers["X-Content-Type-Options"] == "nosniff"
            host, port = client.server.host, client.server.port
            for target in TRAVERSAL:
                status, body = await _raw_get(host, port, target)
                assert status == 404, (target, status)
                assert b"root:" not in body and b"[project]" not in body
            # DNS rebinding: a foreign Host name is refused on a loopback-only server
            reader, writer = await asyncio.open_connection(host, port)
            writer.write(b"GET / HTTP/1.1\r\nHost: evil.example:80\r\nConnection: close\r\n\r\n")
            await writer.drain()
            assert b" 403 " in (await reader.read()).split(b"\r\n")[0] + b" "
            writer.close()
            # cross-site pages cannot open the WebSocket
            with pytest.raises(aiohttp.WSServerHandshakeError) as e:
                await client.ws_connect("/ws", headers={"Origin": "http://evil.example"})
            assert e.value.status == 403
            ws = await client.ws_connect("/ws", headers={"Origin": f"http://127.0.0.1:{port}"})
            await ws.close()
        finally:
            await client.close()

    run_async(main())


def test_server_downloads_exr_and_png(tmp_path):
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.send({"type": "settings", "max_spp": 16})
            await ws.pump(lambda c: c.frames and c.frames[-1]["stats"]["done"])
            r = await client.get("/download/image.exr")
            assert r.status == 200 and 'filename="cornell_box-16spp.exr"' in r.headers["Content-Disposition"]
            (tmp_path / "a.exr").write_bytes(await r.read())
            r = await client.get("/download/image.png")
            assert r.status == 200 and r.headers["Content-Type"] == "image/png"
            (tmp_path / "a.png").write_bytes(await r.read())
        finally:
            await client.close()

    run_async(main())
    img = read_image(tmp_path / "a.exr")
    np.testing.assert_array_equal(img, engine._image)  # linear float, exactly what was rendered
    png = read_image(tmp_path / "a.png")
    assert png.shape == (H, W, 3) and abs(png.mean() - np.clip(img, 0, 1).mean()) < 0.02


def test_server_token():
    engine = RenderEngine(small_box(), threads=1)
    token = "s3cret-token_value"

    async def main():
        srv, client = await _client(engine, token=token)
        try:
            for path in ("/", "/viewer.js", "/download/image.png", "/?token=wrong", "/nothing"):
                assert (await client.get(path)).status == 403, path
            with pytest.raises(aiohttp.WSServerHandshakeError) as e:
                await client.ws_connect("/ws")
            assert e.value.status == 403
            r = await client.get(f"/?token={token}")
            assert r.status == 200
            cookie = r.cookies[f"hybridgi_token_{client.server.port}"]  # per port: cookies ignore ports
            assert cookie.value == token and cookie["httponly"] and cookie["samesite"] == "Strict"
            assert (await client.get("/viewer.js")).status == 200  # the cookie carries it for the assets
            ws = Conn(await client.ws_connect(f"/ws?token={token}"))
            await ws.pump(lambda c: c.frames)
            await ws.ws.close()
            assert (await client.get(f"/%2e%2e/etc/passwd?token={token}")).status == 404
        finally:
            await client.close()

    run_async(main())


# =========================================================================== hybridgi view (the CLI)
def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _start_view(*args):
    p = subprocess.Popen([sys.executable, "-m", "hybridgi", "view", "--no-browser", "--port", "0",
                          "--width", str(W), "--height", str(H), "--threads", "1", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    lines = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        line = p.stdout.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r"at (http://\S+)", line)
        if m:
            return p, m.group(1), lines
    p.kill()
    raise AssertionError(f"hybridgi view printed no URL: {lines} {p.stderr.read()}")


def _stop_view(p):
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)  # generous: CI machines may be loaded
    return p.returncode, out, err


def test_cli_view_with_host_requires_the_printed_token():
    p, url, lines = _start_view("--host", "127.0.0.1")
    try:
        token = re.search(r"\?token=([A-Za-z0-9_-]+)", url).group(1)
        lines.append(p.stdout.readline())  # the line after the URL names the token
        assert len(token) >= 24 and any(token in ln and "access token" in ln for ln in lines)
        base = url.split("?")[0]

        async def main():
            async with aiohttp.ClientSession() as s:
                assert (await s.get(base)).status == 403
                # one character changed (to one the token does not end with, so it differs)
                wrong = token[:-1] + ("y" if token.endswith("x") else "x")
                assert (await s.get(base + "?token=" + wrong)).status == 403
                with pytest.raises(aiohttp.WSServerHandshakeError):
                    await s.ws_connect(base + "ws")
            async with aiohttp.ClientSession() as s:
                assert (await s.get(url)).status == 200
                ws = Conn(await s.ws_connect(base + "ws?token=" + token))
                await ws.pump(lambda c: c.frames)
                assert ws.frames[0]["width"] == W
                await ws.ws.close()

        run_async(main())
    finally:
        rc, out, err = _stop_view(p)
    assert rc == 0 and "viewer stopped" in err and "Traceback" not in err


def test_cli_view_errors():
    r = subprocess.run([sys.executable, "-m", "hybridgi", "view", "--port", "70000"], capture_output=True,
                       text=True, env=_env(), timeout=60)
    assert r.returncode == 2 and "70000" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "hybridgi", "view", "missing.json", "--no-browser"],
                       capture_output=True, text=True, env=_env(), timeout=60)
    assert r.returncode == 2 and "missing.json" in r.stderr
    r = subprocess.run([sys.executable, "-m", "hybridgi", "view", "--no-browser", "--host", "0.0.0.0", "--no-token"],
                       capture_output=True, text=True, env=_env(), timeout=60)
    assert r.returncode == 2 and "--no-token is for the loopback only" in r.stderr and "Traceback" not in r.stderr
    p, url, _ = _start_view("--no-token")  # loopback, no token asked for: none
    try:
        assert "token" not in url
        port = int(re.search(r":(\d+)/", url).group(1))
        r = subprocess.run([sys.executable, "-m", "hybridgi", "view", "--no-browser", "--port", str(port),
                            "--width", "8", "--height", "8"], capture_output=True, text=True, env=_env(), timeout=60)
        assert r.returncode == 2 and f"cannot listen on 127.0.0.1:{port}" in r.stderr, r.stderr
    finally:
        rc, _, err = _stop_view(p)
    assert rc == 0, err


# =========================================================================== end to end in Chromium
REQUIRE_BROWSER = "HYBRIDGI_REQUIRE_BROWSER"  # =1 (scripts/test.sh): a missing browser fails, not skips


def require_browser(chromium=CHROMIUM):
    """Skip (a developer without the browser) or, with HYBRIDGI_REQUIRE_BROWSER=1 (CI, scripts/test.sh,
    which installs both), fail when Playwright or Debian's chromium is missing."""
    missing = None
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing = "Playwright for Python is not installed (pip install playwright; no browser download needed)"
    if missing is None and not os.path.exists(chromium):
        missing = f"Debian's chromium is not installed at {chromium} (apt-get install chromium)"
    if missing is not None:
        if os.environ.get(REQUIRE_BROWSER) == "1":
            pytest.fail(f"{missing}; {REQUIRE_BROWSER}=1 requires the browser tests to run", pytrace=False)
        pytest.skip(missing)


def test_a_missing_browser_skips_or_fails_as_asked(monkeypatch):
    monkeypatch.delenv(REQUIRE_BROWSER, raising=False)
    with pytest.raises(pytest.skip.Exception, match="not installed at /nonexistent/chromium"):
        require_browser("/nonexistent/chromium")
    monkeypatch.setenv(REQUIRE_BROWSER, "1")
    with pytest.raises(pytest.fail.Exception, match="HYBRIDGI_REQUIRE_BROWSER=1 requires"):
        require_browser("/nonexistent/chromium")


@pytest.fixture(scope="module")
def browser():
    require_browser()
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True)
        yield b
        b.close()


@pytest.fixture
def viewer():
    engine = RenderEngine(small_box(), threads=1)
    server = ViewerServer(engine)
    url = server.start_in_thread()
    yield engine, url
    server.stop_thread()


def open_page(browser, url):
    # bypass_csp: Playwright's waits evaluate strings, which the page's CSP (rightly) forbids
    ctx = browser.new_context(viewport={"width": 900, "height": 560}, bypass_csp=True, accept_downloads=True)
    page = ctx.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("window.hgViewer && hgViewer.frames > 0", timeout=15000)
    page.js_errors = errors
    return page


def canvas_pixels(page) -> np.ndarray:
    data = page.evaluate("""() => { const c = document.getElementById('image');
        return Array.from(c.getContext('2d').getImageData(0, 0, c.width, c.height).data); }""")
    w, h = page.evaluate("[document.getElementById('image').width, document.getElementById('image').height]")
    return np.array(data, np.float64).reshape(h, w, 4)[..., :3]


def set_number(page, sel, value):
    page.locator(sel).fill(str(value))
    page.locator(sel).dispatch_event("change")


def wait_frame(page, cond, timeout=15000):
    page.wait_for_function(f"(() => {{ const f = hgViewer.lastFrame; return f && ({cond}); }})()", timeout=timeout)
    return page.evaluate("hgViewer.lastFrame")


def restart_at(page, max_spp):
    """Render the current view afresh up to max_spp and return the canvas."""
    epoch = page.evaluate("hgViewer.state.epoch")
    set_number(page, "#max_spp", max_spp)
    page.click("#reset")
    wait_frame(page, f"f.epoch > {epoch} && f.spp === {max_spp}")
    return canvas_pixels(page)


def test_page_loads_and_refines(browser, viewer):
    engine, url = viewer
    page = open_page(browser, url)
    assert page.title() == "hybridgi viewer"
    assert page.locator("#hud").inner_text().startswith("spp")
    a = restart_at(page, 2)
    f2 = page.evaluate("hgViewer.lastFrame")
    set_number(page, "#max_spp", 16)
    wait_frame(page, "f.spp === 16")
    b = canvas_pixels(page)
    set_number(page, "#max_spp", 512)
    f512 = wait_frame(page, "f.spp === 512")
    c = canvas_pixels(page)
    assert a.shape == (H, W, 3) and a.mean() > 20  # an image, not a black canvas
    assert np.abs(a - b).mean() > 1.0  # the pixels change as samples accumulate
    # and the noise drops: the distance to the 512-spp image shrinks (roughly as 1/sqrt(spp))
    assert np.abs(a - c).mean() > 1.6 * np.abs(b - c).mean()
    assert f512["stats"]["noise"] < 0.3 * f2["stats"]["noise"]
    hud = page.locator("#hud").inner_text()
    for word in ("spp         512", "samples/s", "MRays/s", "frame", "BVH build", f"resolution  {W}x{H}"):
        assert word in hud, hud
    assert page.js_errors == []


def test_camera_mouse_and_keyboard_change_the_image(browser, viewer):
    engine, url = viewer
    page = open_page(browser, url)
    before = restart_at(page, 32)
    again = restart_at(page, 32)
    assert np.array_equal(before, again)  # same view, same samples: any difference below is the camera
    m0 = page.evaluate("hgViewer.state.camera.to_world")
    box = page.locator("#image").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    epoch = page.evaluate("hgViewer.lastFrame.epoch")
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + box["width"] / 4, cy + 10, steps=6)
    page.mouse.up()
    wait_frame(page, f"f.epoch > {epoch} && f.spp === 32")
    page.wait_for_timeout(200)  # let the last drag message land
    dragged = restart_at(page, 32)
    assert np.abs(dragged - before).mean() > 8.0
    m1 = page.evaluate("hgViewer.state.camera.to_world")
    assert m1 != m0
    # wheel zoom dollies towards the pivot; W flies forward
    d0 = page.evaluate("hgViewer.state.camera.pivot_distance")
    page.mouse.move(cx, cy)
    page.mouse.wheel(0, -200)
    page.wait_for_function(f"hgViewer.state.camera.pivot_distance < {d0 * 0.9}")
    o1 = np.array(page.evaluate("hgViewer.state.camera.to_world")).reshape(4, 4)[:3, 3]
    page.locator("#image").focus()
    page.keyboard.down("w")
    page.wait_for_timeout(300)
    page.keyboard.up("w")
    page.wait_for_timeout(300)  # the last fly message and the state it brings back
    m = np.array(page.evaluate("hgViewer.state.camera.to_world")).reshape(4, 4)
    assert np.dot(m[:3, 3] - o1, m[:3, 2]) > 0.05  # moved along its view direction
    page.click("#home")
    page.wait_for_function(f"JSON.stringify(hgViewer.state.camera.to_world) === '{json.dumps(m0, separators=(',', ':'))}'")
    assert page.js_errors == []


def test_integrator_depth_and_light_mode_controls(browser, viewer):
    engine, url = viewer
    page = open_page(browser, url)
    options = page.eval_on_selector_all("#integrator option", "os => os.map(o => o.value)")
    assert options == available_integrators() == ["raycast", "whitted", "path", "bdpt", "volpath", "dvr"]
    means = {}
    for name in options:
        epoch = page.evaluate("hgViewer.state.epoch")
        page.select_option("#integrator", name)
        page.wait_for_function(f"hgViewer.state.settings.integrator === '{name}'")
        wait_frame(page, f"f.epoch >= {epoch}")
        assert engine.scene.integrator.type == name
        means[name] = restart_at(page, 64).mean()
    # ray casting and Whitted miss the box's diffuse interreflection; BDPT estimates the path tracer's image
    assert means["raycast"] < 0.9 * means["path"] and means["whitted"] < 0.9 * means["path"]
    assert abs(means["bdpt"] - means["path"]) < 0.1 * means["path"]
    assert abs(means["volpath"] - means["path"]) < 0.1 * means["path"]  # no media: the same image
    page.select_option("#integrator", "path")
    page.wait_for_function("hgViewer.state.settings.integrator === 'path'")
    full = restart_at(page, 64)
    set_number(page, "#max_depth", 1)  # emitters only: the walls go black
    page.wait_for_function("hgViewer.state.settings.max_depth === 1")
    emit = restart_at(page, 64)
    assert engine.scene.integrator.max_depth == 1
    assert emit.mean() < 0.25 * full.mean()
    set_number(page, "#max_depth", 8)
    page.select_option("#direct", "all")
    page.wait_for_function("hgViewer.state.settings.direct === 'all'")
    assert engine.scene.integrator.direct == "all"
    every = restart_at(page, 64)
    # one light in the box: both modes estimate the same image
    assert abs(every.mean() - full.mean()) < 0.05 * full.mean()
    assert engine.scene.integrator.sampler == "sobol"  # the default; the page switches to the other one
    page.select_option("#sampler", "independent")
    page.wait_for_function("hgViewer.state.settings.sampler === 'independent'")
    assert engine.scene.integrator.sampler == "independent"
    ind = restart_at(page, 64)
    assert abs(ind.mean() - full.mean()) < 0.05 * full.mean()  # same image, other samples
    page.select_option("#scale", "0.5")
    wait_frame(page, f"f.width === {W // 2} && f.height === {H // 2}")
    # exposure +2 stops brightens the displayed image without restarting the accumulation
    page.select_option("#scale", "1")
    # the scale change restarts too: wait for its frames before the next restart, so that a
    # late frame of it cannot land after restart_at's (a race on a loaded machine)
    wait_frame(page, f"f.width === {W} && f.height === {H}")
    dim = restart_at(page, 16)
    epoch = page.evaluate("hgViewer.lastFrame.epoch")
    page.locator("#exposure").fill("2")
    page.wait_for_function("hgViewer.state.display.exposure === 2")
    page.wait_for_timeout(300)
    assert page.evaluate("hgViewer.lastFrame.epoch") == epoch
    assert canvas_pixels(page).mean() > 1.3 * dim.mean()
    page.select_option("#tonemap", "aces")
    page.wait_for_function("hgViewer.state.display.tonemap === 'aces'")
    page.click("#pause")
    page.wait_for_function("hgViewer.state.paused === true")
    assert page.locator("#pause").inner_text() == "Resume"
    assert page.js_errors == []


def test_save_downloads_valid_files(browser, viewer, tmp_path):
    engine, url = viewer
    page = open_page(browser, url)
    restart_at(page, 32)
    with page.expect_download() as d:
        page.click("#save_exr")
    path = tmp_path / "saved.exr"
    d.value.save_as(path)
    assert d.value.suggested_filename == "cornell_box-32spp.exr"
    img = read_image(path)
    assert img.shape == (H, W, 3) and np.all(np.isfinite(img)) and img.mean() > 0.05
    with page.expect_download() as d:
        page.click("#save_png")
    d.value.save_as(tmp_path / "saved.png")
    from PIL import Image
    with Image.open(tmp_path / "saved.png") as im:
        assert im.format == "PNG" and im.size == (W, H)


def test_bad_messages_are_rejected_and_the_session_survives(browser, viewer):
    engine, url = viewer
    page = open_page(browser, url)
    restart_at(page, 16)
    bad = ["garbage", '{"type":"orbit","dx":NaN,"dy":0}', '{"type":"settings","max_depth":"deep"}',
           '{"type":"camera","to_world":[1,2]}', '{"type":"pause","__proto__":{"x":1}}',
           '{"type":"zoom","amount":1e999}', "{" * 4000, "z" * 50_000]
    for b in bad:
        page.evaluate("m => hgViewer.sendRaw(m)", b)
    page.wait_for_function(f"hgViewer.errors.length >= {len(bad)}")
    assert page.evaluate("hgViewer.connected") and page.locator("#status").inner_text().startswith("rejected:")
    assert engine.settings["max_depth"] == 8 and not engine.paused
    after = restart_at(page, 16)  # still rendering, same as before
    assert after.mean() > 20
    # a message over the transport limit closes the socket; the page reconnects and resumes
    spp = page.evaluate("hgViewer.lastFrame.spp")
    page.evaluate("hgViewer.sendRaw('q'.repeat(2 << 20))")
    page.wait_for_function("hgViewer.connects >= 2 && hgViewer.connected", timeout=15000)
    f = wait_frame(page, "true")
    assert f["spp"] >= spp
    assert page.js_errors == []


def test_closing_the_tab_stops_rendering_and_reopening_resumes(browser, viewer):
    engine, url = viewer
    page = open_page(browser, url)
    set_number(page, "#max_spp", 0)
    wait_frame(page, "f.spp >= 64")
    page.context.close()
    wait_until(lambda: engine.clients == 0, what="the render loop to notice the closed tab")
    time.sleep(0.2)
    p, spp = engine.passes, engine.session.spp
    time.sleep(0.5)
    assert (engine.passes, engine.session.spp) == (p, spp)
    page = open_page(browser, url)
    f = page.evaluate("hgViewer.lastFrame")
    assert f["spp"] >= spp  # the accumulation went on from where it stopped
    wait_frame(page, f"f.spp > {spp}")
    page.context.close()


def test_page_path_traversal_and_token(browser):
    engine = RenderEngine(small_box(), threads=1)
    server = ViewerServer(engine, token="tok_for_test")
    url = server.start_in_thread()
    try:
        base = url.split("?")[0]
        ctx = browser.new_context(bypass_csp=True)
        page = ctx.new_page()
        assert page.goto(base).status == 403  # no token: nothing, not even the page
        page.goto(url)
        page.wait_for_function("window.hgViewer && hgViewer.frames > 0", timeout=15000)
        for target in ("%2e%2e/%2e%2e/etc/passwd", "..%2f..%2fetc/passwd", "viewer.js/..%2f..%2fserver.py"):
            r = page.request.get(base + target + "?token=tok_for_test")
            assert r.status == 404, target
        ctx.close()
    finally:
        server.stop_thread()


def test_cli_view_stops_on_sigint_even_if_started_with_it_ignored():
    # SIGINT's "ignored" disposition and a blocked mask are inherited through exec (a parent
    # that ignores Ctrl-C, a test runner): the server resets both so that Ctrl-C still stops it.
    def ignore_sigint():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    p = subprocess.Popen([sys.executable, "-m", "hybridgi", "view", "--no-browser", "--port", "0",
                          "--width", str(W), "--height", str(H), "--threads", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
                         preexec_fn=ignore_sigint)
    try:
        assert "http://" in p.stdout.readline()
        rc, out, err = _stop_view(p)
        assert rc == 0 and "viewer stopped" in err, err
    finally:
        if p.poll() is None:
            p.kill()


def test_tone_curve_control_changes_the_displayed_frame(browser, viewer):
    # the page's tone-mapping menu re-encodes the frame through the chosen curve (codecs.display), no restart
    engine, url = viewer
    page = open_page(browser, url)
    assert page.evaluate("Array.from(document.querySelectorAll('#tonemap option')).map(o => o.value)") == \
        ["srgb", "reinhard", "aces", "agx"]
    page.select_option("#format", "png")  # lossless frames: the canvas holds the display transform's codes
    page.wait_for_function("hgViewer.state.display.format === 'png'")
    plain = restart_at(page, 16)
    img, spp, display = engine.snapshot()
    assert spp == 16 and display["tonemap"] == "srgb"
    epoch, seq = page.evaluate("[hgViewer.lastFrame.epoch, hgViewer.lastFrame.seq]")
    page.select_option("#tonemap", "agx")
    page.wait_for_function("hgViewer.state.display.tonemap === 'agx'")
    wait_frame(page, f"f.seq > {seq}")
    agx = canvas_pixels(page)
    assert page.evaluate("hgViewer.lastFrame.epoch") == epoch  # the same film, shown otherwise
    assert np.abs(plain - tonemap(img, 0.0, "srgb")).max() <= 1
    assert np.abs(agx - tonemap(img, 0.0, "agx")).max() <= 1
    assert np.abs(agx - plain).mean() > 5  # the curve visibly changes the image
    assert page.js_errors == []


@needs_oidn
def test_denoise_toggle_changes_the_displayed_frame(browser, viewer):
    # the page's Denoise checkbox: the shown frame goes through OIDN (the film stays raw), and the raw image
    # comes back with the checkbox off or from the "Raw from spp" threshold on
    engine, url = viewer
    page = open_page(browser, url)
    page.select_option("#format", "png")
    page.wait_for_function("hgViewer.state.display.format === 'png'")
    plain = restart_at(page, 4)
    img, spp, _ = engine.snapshot()
    assert spp == 4 and np.abs(plain - tonemap(img)).max() <= 1
    seq = page.evaluate("hgViewer.lastFrame.seq")
    page.check("#denoise")
    page.wait_for_function("hgViewer.state.display.denoise === true")
    f = wait_frame(page, f"f.seq > {seq} && f.denoised && f.spp === 4")
    den = canvas_pixels(page)
    assert np.abs(den - tonemap(engine._denoised[1])).max() <= 1  # what the engine denoised
    assert np.abs(den - plain).mean() > 1.0  # the toggle visibly changes the image
    assert "denoise     " in page.locator("#hud").inner_text() and f["stats"]["denoise_ms"] > 0
    seq = page.evaluate("hgViewer.lastFrame.seq")
    set_number(page, "#denoise_below", 2)  # 4 spp >= 2: the converging raw image
    page.wait_for_function("hgViewer.state.display.denoise_below === 2")
    wait_frame(page, f"f.seq > {seq} && !f.denoised")
    img, _, _ = engine.snapshot()
    assert np.abs(canvas_pixels(page) - tonemap(img)).max() <= 1
    page.uncheck("#denoise")
    page.wait_for_function("hgViewer.state.display.denoise === false")
    assert page.js_errors == []


def test_cli_view_tonemap_and_exposure_are_the_page_defaults():
    r = subprocess.run([sys.executable, "-m", "hybridgi", "view", "--no-browser", "--tonemap", "filmic"],
                       capture_output=True, text=True, env=_env(), timeout=60)
    assert r.returncode == 2 and "'filmic' is not one of 'srgb', 'reinhard', 'aces', 'agx'" in r.stderr
    from hybridgi.denoising import available
    dn = available()  # --denoise: the page starts with Denoise on (where the extra is installed)
    p, url, _ = _start_view("--tonemap", "agx", "--exposure", "1.5", *(["--denoise"] if dn else []))
    try:
        base, _, query = url.partition("?")  # the query carries the token where one is required

        async def main():
            async with aiohttp.ClientSession() as s:
                ws = Conn(await s.ws_connect(base + "ws" + ("?" + query if query else "")))
                await ws.pump(lambda c: c.states)
                assert ws.states[0]["display"]["tonemap"] == "agx" and ws.states[0]["display"]["exposure"] == 1.5
                assert ws.states[0]["display"]["denoise"] is dn
                if dn:
                    await ws.pump(lambda c: c.frames and c.frames[-1]["denoised"])
                await ws.ws.close()

        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(1) as ex:  # a thread of its own: the module's Playwright loop may be running here
            ex.submit(run_async, main()).result()
    finally:
        rc, _, err = _stop_view(p)
    assert rc == 0, err
