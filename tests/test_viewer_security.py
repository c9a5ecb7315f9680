"""The viewer under attack (issue #20, docs/reliability.md "The viewer under attack"): each finding of
the loopback probe as a regression test, and a test for every access check and cap of the server
(docs/viewer.md, "Security model"). Renders are the Cornell box at 64x48 on one thread.
"""
from __future__ import annotations

import asyncio
import base64
import json
import os
import socket
import struct
import time

import numpy as np
import pytest

aiohttp = pytest.importorskip("aiohttp", reason="aiohttp (a hybridgi dependency) is not installed")

from test_viewer import Conn, _client, _start_view, _stop_view, run_async, small_box  # noqa: E402

from hybridgi.viewer import ProtocolError, RenderEngine, parse_message  # noqa: E402
from hybridgi.viewer import engine as engine_mod  # noqa: E402
from hybridgi.viewer import server as server_mod  # noqa: E402
from hybridgi.viewer.protocol import MAX_COORD, MESSAGES  # noqa: E402
from hybridgi.viewer.server import DOWNLOADS, STATIC, parse_authority, parse_origin  # noqa: E402


# =========================================================================== raw WebSocket client
class RawWS:
    """A WebSocket client on a bare socket with a tiny receive buffer that reads nothing after the
    handshake, as a slow or hostile reader: it can send frames (masked, RFC 6455 5.3) and pongs
    that keep the server's heartbeat happy, but never takes what the server sends."""

    def __init__(self, port, path="/ws"):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)  # before connect: the window stays small
        self.sock.settimeout(30)
        self.sock.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)  # byte by byte: nothing past the handshake is read
        assert head.startswith(b"HTTP/1.1 101"), head

    def send(self, opcode: int, payload: bytes = b"") -> None:
        mask = os.urandom(4)
        n = len(payload)
        head = bytes([0x80 | opcode])
        head += bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack("!H", n)
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def text(self, s: str) -> None:
        self.send(0x1, s.encode())

    def pong(self) -> None:
        self.send(0xA)

    def close(self) -> None:
        self.sock.close()


def _server_side(srv, known):
    """The server's _Client objects not in `known` (the ones a test just connected)."""
    return [c for c in srv._clients if c not in known]


def _shrink_send_buffer(client):
    """Make the server's socket to one client small, so that a client that does not read stalls
    the sender after a few kB instead of after the kernel's several MB (a slow network)."""
    client.transport.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)

async def _slow_client(srv, client):
    """A raw client that never reads (its socket blocks: not on the server's loop), and the server's side of it
    with a small send buffer, so that the server's sender stalls soon."""
    known = set(srv._clients)
    slow = await asyncio.to_thread(RawWS, client.server.port)
    t0 = time.monotonic()
    while not _server_side(srv, known):
        assert time.monotonic() - t0 < 30, "the slow client never registered"
        await asyncio.sleep(0.01)
    (sc,) = _server_side(srv, known)
    _shrink_send_buffer(sc)
    return slow, sc



async def _server(engine, **kw):
    from aiohttp.test_utils import TestClient, TestServer
    srv = server_mod.ViewerServer(engine, **kw)
    client = TestClient(TestServer(srv.make_app(), host="127.0.0.1"))
    await client.start_server()
    return srv, client


async def _orbit_steps(ws: Conn, n: int, dx: float = 0.05):
    """n camera moves, each waiting for the state that reports it (so each makes one broadcast)."""
    for _ in range(n):
        k = len(ws.states)
        await ws.send({"type": "orbit", "dx": dx, "dy": 0.0})
        await ws.pump(lambda c: len(c.states) > k)


# =========================================================================== 1. a slow reader
def test_a_client_that_never_reads_has_a_bounded_outbox():
    """Finding: a client that never reads but keeps its heartbeat alive grew the server without bound
    while another client orbited (_deliver_event appended every broadcast to every outbox). Now what
    waits for it is the newest state and the newest frame, whatever the other client does."""
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _server(engine, stall_s=1e9)  # bounded by the policy alone, not by dropping it
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            await ws.send({"type": "display", "format": "png"})  # larger frames: the stall comes sooner
            slow, sc = await _slow_client(srv, client)
            peak_len, peak_bytes = 0, 0
            for i in range(40):
                await _orbit_steps(ws, 10)
                slow.pong()  # the heartbeat stays alive: the server sees a live peer
                peak_len, peak_bytes = max(peak_len, len(sc.outbox)), max(peak_bytes, sc.outbox_bytes)
            # 400 broadcasts went out; at most the newest state (and per-client replies) wait for it
            assert peak_len <= 2 and peak_bytes <= 4096, (peak_len, peak_bytes)
            assert sc in srv._clients and sc.closed_reason is None  # bounded, so not dropped either
            assert sc._sending_since is not None, "the test did not stall the sender (the scenario was not made)"
            assert sc.frame is None or sc.frame[0]["type"] == "frame"  # one frame at most, the newest
            slow.close()
        finally:
            await client.close()

    run_async(main(), timeout=240)


def test_a_stalled_client_is_dropped_and_the_others_go_on():
    """A client whose socket takes nothing for stall_s while data waits for it is disconnected
    (on the next delivery); the other client keeps getting frames."""
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _server(engine, stall_s=0.5)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            await ws.send({"type": "display", "format": "png"})
            slow, sc = await _slow_client(srv, client)
            t0 = time.monotonic()
            while sc in srv._clients:  # orbiting makes frames and states to deliver (and so the check)
                assert time.monotonic() - t0 < 60, "the stalled client was never dropped"
                await _orbit_steps(ws, 2)
                try:
                    slow.pong()
                except (BrokenPipeError, ConnectionResetError):
                    pass  # dropped during those steps: what is tested (the loop condition sees it)
            assert sc.closed_reason.startswith("not reading"), sc.closed_reason
            n = len(ws.frames)
            await ws.pump(lambda c: len(c.frames) > n + 2)
            assert not ws.ws.closed
            slow.close()
        finally:
            await client.close()

    run_async(main(), timeout=240)


def test_a_client_behind_by_too_many_replies_is_dropped(monkeypatch):
    """Replies to its own messages count too: past MAX_OUTBOX unread ones it is disconnected."""
    monkeypatch.setattr(server_mod, "MAX_OUTBOX", 16)
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            slow, sc = await _slow_client(srv, client)
            bad = json.dumps({"type": "pause", **{c * 40: 1 for c in "abcde"}})  # ~300-byte error replies
            t0 = time.monotonic()
            def burst():
                try:
                    for _ in range(50):
                        slow.text(bad)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the server dropped it within this burst: what is tested (the loop below checks)

            while sc in srv._clients:
                assert time.monotonic() - t0 < 60, "never dropped"
                await asyncio.to_thread(burst)
                await asyncio.sleep(0.05)
            assert sc.closed_reason.startswith("too many unread replies"), sc.closed_reason
            assert len(sc.outbox) == 0 and sc.frame is None  # what it held is freed
            slow.close()
            await ws.pump(lambda c: len(c.frames) > 2)
        finally:
            await client.close()

    run_async(main(), timeout=240)


def test_outbox_keeps_only_the_newest_state_and_frame():
    """The delivery policy itself, without a socket: the sender never runs, so everything waits."""
    async def main():
        c = server_mod._Client(ws=None)
        for e in range(100):
            c.push({"type": "state", "epoch": e})
            c.push_frame({"type": "frame", "epoch": e}, b"x" * 1000)
        assert [json.loads(t)["epoch"] for _, t in c.outbox] == [99] and c.frame[0]["epoch"] == 99
        c.push({"type": "error", "message": "e"})
        c.push({"type": "state", "epoch": 100})  # a newer state drops the older one, keeps the error
        assert [k for k, _ in c.outbox] == ["error", "state"]
        assert c.frame is None  # rendered before the change the state reports: never shown after it
        assert c.outbox_bytes == sum(len(t) for _, t in c.outbox)

    asyncio.run(main())


# =========================================================================== 2. huge numbers
def _numeric_fields():
    for t, (spec, _) in MESSAGES.items():
        for name, kind in spec.items():
            if kind[0] in ("number", "int", "depth", "matrix") or (kind[0] == "enum"):
                yield t, name, kind[0]


HOSTILE_NUMBERS = [str(10**400), "-" + str(10**400), str(2**1024), "1e400", "-1e400", "NaN", "Infinity",
                   "-Infinity", "[[1]]", "[" + ",".join(["0"] * 1900) + "]", "{}", "null", '"1"', "true",
                   "1" + "0" * 4000]


@pytest.mark.parametrize("t,name,kind", list(_numeric_fields()))
def test_every_field_refuses_hostile_numbers_with_a_protocol_error(t, name, kind):
    """Finding: a 400-digit integer raised OverflowError in float(v), which the server did not catch
    (the socket died with 1006). Every field, every hostile number: one ProtocolError, short."""
    spec, _ = MESSAGES[t]
    for v in HOSTILE_NUMBERS:
        fields = {k: (0.5 if k != "play" else True) for k, kind2 in spec.items() if kind2[-1] and k != name}
        fields = {k: (list(np.eye(4).reshape(-1)) if spec[k][0] == "matrix" else val) for k, val in fields.items()}
        body = ",".join(f'"{k}":{json.dumps(val)}' for k, val in fields.items())
        raw = '{"type":"%s",%s"%s":%s}' % (t, body + "," if body else "", name, v)
        try:
            parse_message(raw, ("path", "bdpt"))
        except ProtocolError as e:
            assert len(str(e)) < 300 and (f"{t}.{name}" in str(e) or "too long" in str(e) or "JSON" in str(e)), str(e)
        else:
            raise AssertionError(f"{raw[:80]} was accepted")


def test_a_huge_integer_over_the_socket_gets_the_error_reply():
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            for raw in ['{"type":"zoom","amount":%s,"id":5}' % (10**400),
                        '{"type":"camera","to_world":[%s,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1]}' % (10**400),
                        '{"type":"settings","max_spp":%s}' % (-10**400)]:
                await ws.send(raw)
            await ws.pump(lambda c: len(c.errors) >= 3)
            assert ws.errors[0]["id"] == 5 and "zoom.amount" in ws.errors[0]["message"]
            assert "401 digits" in ws.errors[0]["message"]  # 10**400
            n = len(ws.frames)
            await ws.send({"type": "reset"})
            await ws.pump(lambda c: len(c.frames) > n)
            assert not ws.ws.closed
        finally:
            await client.close()

    run_async(main())


# =========================================================================== 3. BDPT and a scaled camera
SCALED = [2.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 3.9, 0, 0, 0, 1]   # x scaled by 2
SHEARED = [-1, 0.5, 0, 0, 0, 1, 0, 0, 0, 0, -1, 3.9, 0, 0, 0, 1]  # y sheared into x


@pytest.mark.parametrize("camera", [SCALED, SHEARED], ids=["scaled", "sheared"])
@pytest.mark.parametrize("bdpt_first", [True, False], ids=["bdpt-then-camera", "camera-then-bdpt"])
def test_bdpt_with_a_scaled_camera_is_refused_in_either_order(camera, bdpt_first):
    """Finding: bdpt plus a scaled or sheared camera was accepted in either order; every pass then
    failed, rendering stopped for every client and `resume` could not recover. The second change is
    now refused with the reason, the state is what it was, and rendering goes on."""
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            first = {"type": "settings", "integrator": "bdpt"} if bdpt_first else {"type": "camera", "to_world": camera}
            second = {"type": "camera", "to_world": camera, "id": 9} if bdpt_first else \
                {"type": "settings", "integrator": "bdpt", "id": 9}
            ws.states.clear()
            await ws.send(first)
            await ws.pump(lambda c: c.states)
            before = ws.states[-1]
            await ws.send(second)
            await ws.pump(lambda c: c.errors)
            err = ws.errors[-1]
            assert err["id"] == 9 and "bdpt needs a camera to_world without scale or shear" in err["message"], err
            await ws.send({"type": "state"})
            await ws.pump(lambda c: len(c.states) >= 2)
            after = ws.states[-1]
            assert after["settings"] == before["settings"] and after["camera"] == before["camera"]
            assert after["epoch"] == before["epoch"] and not after["paused"]
            n = len(ws.frames)
            await ws.pump(lambda c: len(c.frames) > n + 2 and c.frames[-1]["spp"] > c.frames[n]["spp"])
            assert not any("rendering stopped" in e["message"] for e in ws.errors)
            assert engine.scene.integrator.type == ("bdpt" if bdpt_first else "path")
        finally:
            await client.close()

    run_async(main())


def test_home_to_a_scaled_scene_camera_is_refused_under_bdpt():
    """The whole state is checked for every change: `home` to a scene camera that bdpt cannot render."""
    sc = small_box()
    sc.camera.to_world = sc.camera.to_world @ np.diag([1.5, 1.0, 1.0, 1.0])
    engine = RenderEngine(sc, threads=1)
    engine.apply({"type": "camera", "to_world": [-1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 3.9, 0, 0, 0, 1]})
    engine.apply({"type": "settings", "integrator": "bdpt"})
    saved = engine.state()
    with pytest.raises(ProtocolError, match="home: integrator bdpt needs a camera"):
        engine.apply({"type": "home"})
    assert engine.state() == saved


# =========================================================================== 4. camera bounds
def _sendable(state):
    """The state's camera as a `camera` message, through the validator (the round trip)."""
    cam = state["camera"]
    return parse_message(json.dumps({"type": "camera", "to_world": cam["to_world"], "fov": cam["fov"]}))


@pytest.mark.parametrize("move", [
    {"type": "pan", "dx": 10.0, "dy": -10.0},
    {"type": "fly", "forward": -1.0, "right": 1.0, "up": 1.0, "dt": 1.0},
    {"type": "zoom", "amount": -10.0},
    {"type": "orbit", "dx": 0.7, "dy": 0.3},
])
def test_camera_moves_stay_within_what_the_camera_message_accepts(move):
    """Finding: panning had no bound (|x| reached 2e10, past the 1e6 the `camera` message enforces), so
    the server's state could not be sent back. Every move now stops at that bound with an error."""
    engine = RenderEngine(small_box(), threads=1)
    edge = MAX_COORD - 100.0  # start near the bound, so that a slow move (fly) reaches it too
    engine.apply({"type": "camera", "to_world": [-1.0, 0, 0, edge, 0, 1, 0, edge, 0, 0, -1, -edge, 0, 0, 0, 1]})
    for _ in range(3):
        engine.apply({"type": "zoom", "amount": -10.0})  # the pivot as far out as it goes: long pans
    refused = 0
    for _ in range(2000):
        try:
            engine.apply(move)
        except ProtocolError as e:
            assert "would leave the region the viewer accepts" in str(e) and str(e).startswith(move["type"])
            refused += 1
        st = engine.state()
        _sendable(st)
        assert max(abs(x) for x in st["camera"]["to_world"]) <= MAX_COORD
        if refused >= 3:
            break
    assert refused >= 1 or move["type"] in ("orbit", "zoom")  # orbit and zoom stay bounded by themselves
    assert np.all(np.isfinite(engine.scene.camera.to_world))


def test_camera_bounds_over_the_socket():
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            for _ in range(3):
                await ws.send({"type": "zoom", "amount": -10})
            for _ in range(200):  # the pan reached 2e10 with about this many before the fix
                await ws.send({"type": "pan", "dx": 10, "dy": 10})
                await asyncio.sleep(0)
            await ws.pump(lambda c: any("would leave" in e["message"] for e in c.errors), timeout=60)
            await ws.send({"type": "state"})
            k = len(ws.states)
            await ws.pump(lambda c: len(c.states) > k)
            _sendable(ws.states[-1])
            n = len(ws.frames)
            await ws.pump(lambda c: len(c.frames) > n)
        finally:
            await client.close()

    run_async(main())


# =========================================================================== 5. Host and Origin parsing
@pytest.mark.parametrize("value,expected", [
    ("127.0.0.1", ("127.0.0.1", 80)), ("127.0.0.1:8765", ("127.0.0.1", 8765)), ("LocalHost:1", ("localhost", 1)),
    ("[::1]:8765", ("::1", 8765)), ("[0:0:0:0:0:0:0:1]", ("::1", 80)), ("example.com.", ("example.com", 80)),
    ("evil.example@127.0.0.1", None), ("evil.example@127.0.0.1:8765", None), ("127.0.0.1:8765@evil", None),
    ("user:pass@localhost", None), ("::1", None), ("[::1", None), ("[not:v6]", None), ("127.0.0.1:", None),
    ("127.0.0.1:0", None), ("127.0.0.1:65536", None), ("127.0.0.1:80:80", None), ("127.0.0.1/x", None),
    ("127.0.0.1 evil", None), ("", None), (" 127.0.0.1", None), ("127.0.0.1\t", None), ("local\u0127host", None),
    ("a..b", None), ("-a.example", None), ("x" * 400, None), (None, None), ("127.0.0.1%00", None),
])
def test_host_header_parsed_strictly(value, expected):
    assert parse_authority(value) == expected


def test_origin_parsed_strictly():
    assert parse_origin("http://127.0.0.1:8765") == ("http", "127.0.0.1", 8765)
    assert parse_origin("HTTPS://[::1]") == ("https", "::1", 443)
    for bad in ("null", "http://evil@127.0.0.1:8765", "http://127.0.0.1:8765/", "file://", "ws://127.0.0.1",
                "http:/127.0.0.1", "127.0.0.1:8765", "http://127.0.0.1:8765?x", ""):
        assert parse_origin(bad) is None, bad


def _raw_request(port, head: str) -> int:
    async def go():
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        writer.write(head.encode("latin-1"))
        await writer.drain()
        data = await reader.read()
        writer.close()
        return data
    return go()


def test_server_checks_host_on_loopback():
    """Finding: the Host check accepted `evil.example@127.0.0.1` (yarl read it as userinfo@host)."""
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            port = client.server.port
            for host, ok in [(f"127.0.0.1:{port}", True), (f"localhost:{port}", True), (f"[::1]:{port}", True),
                             (f"127.0.0.2:{port}", True), (f"evil.example@127.0.0.1:{port}", False),
                             ("evil.example@127.0.0.1", False), (f"127.0.0.1.evil.example:{port}", False),
                             (f"127.evil.example:{port}", False), (f"::1:{port}", False), ("", False),
                             (f"127.0.0.1:{port}, evil.example", False), ("evil.example", False)]:
                data = await _raw_request(port, f"GET / HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n")
                status = int(data.split(b" ", 2)[1])
                assert (status == 200) == ok, (host, status)
            # no Host header at all (HTTP/1.0), and two of them
            data = await _raw_request(port, "GET / HTTP/1.0\r\n\r\n")
            assert int(data.split(b" ", 2)[1]) in (400, 403)
            data = await _raw_request(port, f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nHost: evil.example\r\n"
                                            "Connection: close\r\n\r\n")
            assert int(data.split(b" ", 2)[1]) in (400, 403)
        finally:
            await client.close()

    run_async(main())


def test_server_checks_origin_on_the_websocket():
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            port = client.server.port
            for origin in ("null", f"http://evil.example@127.0.0.1:{port}", f"http://127.0.0.1:{port + 1}",
                           f"http://localhost:{port}", f"http://127.0.0.1:{port}/x", f"ftp://127.0.0.1:{port}",
                           "http://127.0.0.1", f"http://127.0.0.1:{port}.evil.example"):
                with pytest.raises(aiohttp.WSServerHandshakeError) as e:
                    await client.ws_connect("/ws", headers={"Origin": origin})
                assert e.value.status == 403, origin
            ws = await client.ws_connect("/ws", headers={"Origin": f"http://127.0.0.1:{port}"})
            await ws.close()
            ws = await client.ws_connect("/ws")  # no Origin (not a browser): allowed
            await ws.close()
        finally:
            await client.close()

    run_async(main())


# =========================================================================== 6 and 7. the token
def test_token_is_checked_on_every_route_and_socket():
    engine = RenderEngine(small_box(), threads=1)
    token = "tok-" + "x" * 28

    async def main():
        srv, client = await _client(engine, token=token)
        try:
            port = client.server.port
            name = f"hybridgi_token_{port}"
            routes = list(STATIC) + list(DOWNLOADS)
            for path in routes + ["/nothing", "/%2e%2e/etc/passwd"]:
                for q, cookies in [("", {}), ("?token=", {}), ("?token=" + token[:-1], {}),
                                   ("?token=" + token + "x", {}), ("", {name: token + "x"}),
                                   ("", {"hybridgi_token": token}), ("", {f"hybridgi_token_{port + 1}": token}),
                                   ("?token=wrong", {name: token})]:
                    client.session.cookie_jar.clear()
                    r = await client.get(path + q, cookies=cookies)
                    assert r.status == 403, (path, q, cookies, r.status)
                    with pytest.raises(aiohttp.WSServerHandshakeError) as e:
                        await client.ws_connect("/ws" + q, headers={"Cookie": "; ".join(f"{k}={v}" for k, v in cookies.items())})
                    assert e.value.status == 403
            client.session.cookie_jar.clear()
            r = await client.get("/?token=" + token)
            assert r.status == 200 and r.cookies[name].value == token
            for path in list(STATIC):
                assert (await client.get(path)).status == 200, path  # the cookie carries it
            ws = Conn(await client.ws_connect("/ws"))  # the cookie alone opens the socket
            await ws.pump(lambda c: c.frames)
            await ws.ws.close()
        finally:
            await client.close()

    run_async(main())


def test_cli_view_on_loopback_has_a_token_too():
    """Finding: on a shared machine every local user could drive a loopback viewer. `hybridgi view`
    now makes a token on the loopback too (--no-token: none), with a cookie named per port."""
    import re
    p, url, lines = _start_view()
    try:
        m = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=([A-Za-z0-9_-]{24,})", url)
        assert m, url
        port, token = m.group(1), m.group(2)
        base = url.split("?")[0]

        async def main():
            # unsafe: keep cookies of an IP host, as browsers do (aiohttp's default jar drops them)
            async with aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True)) as s:
                assert (await s.get(base)).status == 403
                with pytest.raises(aiohttp.WSServerHandshakeError):
                    await s.ws_connect(base + "ws")
                r = await s.get(url)
                assert r.status == 200 and f"hybridgi_token_{port}" in r.cookies
                ws = Conn(await s.ws_connect(base + "ws"))  # the cookie
                await ws.pump(lambda c: c.frames)
                await ws.ws.close()

        run_async(main())
    finally:
        rc, out, err = _stop_view(p)
    assert rc == 0 and "Traceback" not in err


# =========================================================================== 7. traversal, caps
TRAVERSAL_MORE = [
    "/%252e%252e/%252e%252e/etc/passwd", "/%c0%ae%c0%ae/%c0%ae%c0%ae/etc/passwd", "/%u002e%u002e/etc/passwd",
    "/\\..\\..\\etc\\passwd", "/..\\..\\pyproject.toml", "/\uff0e\uff0e/etc/passwd", "/viewer.js;/../server.py",
    "/viewer.js%2f..%2f..%2fserver.py", "/./server.py", "/.%2fserver.py", "/%2e/server.py", "/viewer.js/",
    "/index.html%00", "/%00", "/viewer.css/../../../../etc/passwd", "/%2F%2Fetc%2Fpasswd", "/ws/../server.py",
    "/download/image.exr%2f..%2f..%2fpyproject.toml", "/download/..%5c..%5cpyproject.toml", "/static/index.html",
    "/viewer/static/index.html", "/hybridgi/viewer/server.py", "/" + "../" * 50 + "etc/passwd",
    "http://127.0.0.1/etc/passwd", "/?file=../../etc/passwd", "/viewer.js?../../server.py",
]


def test_nothing_but_the_assets_is_served_whatever_the_encoding():
    engine = RenderEngine(small_box(), threads=1)
    assets = {body for body, _ in server_mod._load_static().values()}

    async def main():
        srv, client = await _client(engine)
        try:
            port = client.server.port
            for target in TRAVERSAL_MORE:
                data = await _raw_request(port, f"GET {target} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                                                "Connection: close\r\n\r\n".encode("utf-8").decode("latin-1"))
                head, _, body = data.partition(b"\r\n\r\n")
                status = int(head.split(b" ", 2)[1])
                # either refused, or exactly one of the three assets (a query string does not name files)
                assert status in (400, 403, 404) or (status == 200 and body in assets), (target, status)
                assert b"root:" not in body and b"[project]" not in body and b"import " not in body
        finally:
            await client.close()

    run_async(main())


def test_message_rate_is_capped(monkeypatch):
    """Past the token bucket messages are dropped (not parsed, not queued) with one error a second."""
    monkeypatch.setattr(server_mod, "RATE", 1.0)
    monkeypatch.setattr(server_mod, "BURST", 20)
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws"))
            await ws.pump(lambda c: c.frames)
            t0 = time.monotonic()
            for i in range(100):
                await ws.send({"type": "nope", "id": i})
            await ws.pump(lambda c: any("too many messages" in e["message"] for e in c.errors))
            await asyncio.sleep(1.5)  # the bucket takes one more message after a second
            k = len(ws.states)
            await ws.send({"type": "state"})  # replies come in order: once its state is here, all are
            await ws.pump(lambda c: len(c.states) > k)
            parsed = [e for e in ws.errors if "'type' must be one of" in e["message"]]
            limited = [e for e in ws.errors if "too many messages" in e["message"]]
            assert len(parsed) <= 20 + (time.monotonic() - t0) * 1.0 + 1 < 100
            assert 1 <= len(limited) <= 2 + (time.monotonic() - t0)
            assert not ws.ws.closed
        finally:
            await client.close()

    run_async(main())


def test_queued_messages_are_capped():
    """The render thread's queue: past MAX_PENDING a message is refused (the server answers it)."""
    engine = RenderEngine(small_box(), threads=1)  # not started: nothing drains the queue
    for _ in range(engine_mod.MAX_PENDING):
        engine.submit({"type": "reset"})
    with pytest.raises(ProtocolError, match="too many messages waiting"):
        engine.submit({"type": "reset"})


def test_a_compressed_bomb_closes_only_its_socket():
    """permessage-deflate: 2 MiB that compresses to a few kB is still over the 1 MiB message limit."""
    engine = RenderEngine(small_box(), threads=1)

    async def main():
        srv, client = await _client(engine)
        try:
            ws = Conn(await client.ws_connect("/ws", compress=15))
            await ws.pump(lambda c: c.frames)
            await ws.send("{" + '"a":' * 10 + "a" * (4 << 20))
            closed = await ws.pump(lambda c: False, timeout=60)
            assert closed is not None and ws.ws.close_code == 1009
            ws2 = Conn(await client.ws_connect("/ws"))
            await ws2.pump(lambda c: c.frames)
            await ws2.ws.close()
        finally:
            await client.close()

    run_async(main())
