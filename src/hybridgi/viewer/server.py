"""The viewer's web server (aiohttp): three fixed static assets, one WebSocket, two downloads.

Security model (docs/viewer.md):
- Only the files named in STATIC are served, from bytes read at start; no route takes a path
  from the client, so every other URL (../ and %2e%2e tricks included) is a 404.
- Bound to 127.0.0.1 by default, and then the Host header must name the loopback (a web page
  on another site that rebinds its DNS name to 127.0.0.1 gets 403). Host and Origin are parsed
  strictly (host[:port], IPv6 in brackets, no userinfo, no path).
- With a token (`hybridgi view` always makes one, loopback included, unless --no-token; required
  with --host H) every request needs the access token printed at start: ?token=... on the URL (the
  page passes it on) or the HttpOnly cookie `hybridgi_token_<port>` set when the page loaded with
  it; compared in constant time.
- The WebSocket accepts only same-origin browsers (the Origin header, when sent, must match Host),
  so other sites cannot drive the renderer through the user's browser.
- Client messages are rate limited (token bucket) and checked by protocol.parse_message; a bad one
  gets an error reply and the connection and the render session go on.
- What waits for a client is bounded on delivery: only the newest frame and the newest state are
  kept, and a client that falls behind (too many or too large unread replies, or one send stuck
  for STALL_S) is disconnected, so a client that does not read cannot grow the server.
"""
from __future__ import annotations

import asyncio
import hmac
import importlib.resources
import ipaddress
import json
import math
import re
import secrets
import tempfile
import threading
import time
from collections import deque
from pathlib import Path

from aiohttp import WSCloseCode, WSMsgType, web

from ..errors import HybridGIError
from .protocol import ProtocolError, message_id, parse_message
from .tonemap import encode, tonemap

# URL path -> (file in hybridgi/viewer/static, content type). The whole list of what is served.
STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/viewer.js": ("viewer.js", "text/javascript; charset=utf-8"),
    "/viewer.css": ("viewer.css", "text/css; charset=utf-8"),
}
DOWNLOADS = {"/download/image.exr": "exr", "/download/image.png": "png"}
COOKIE = "hybridgi_token"  # + "_<port>": browsers send a host's cookies to all its ports (RFC 6265 8.5)
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
MAX_OUTBOX = 512          # unread replies queued for one client before it is disconnected
MAX_OUTBOX_BYTES = 1 << 20  # ... or this many bytes of them (a state is ~1 KiB; frames are not counted: one at most)
STALL_S = 60.0            # a client whose socket took nothing for this long while data waited is disconnected
RATE = 500.0              # client messages per second, sustained (the page sends at most ~4 per animation frame)
BURST = 1000              # ... and in a burst; messages past the bucket are dropped with one error a second
WS_MAX_MSG = 1 << 20      # aiohttp closes (1009) above this; below it the validator's limit answers
CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
       "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")


def _load_static() -> dict:
    root = importlib.resources.files("hybridgi.viewer") / "static"
    return {path: (root.joinpath(name).read_bytes(), ctype) for path, (name, ctype) in STATIC.items()}


def _finite(o):
    """JSON-safe copy: non-finite floats become null (JSON has no NaN; JS JSON.parse rejects it)."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o


def _dumps(msg) -> str:
    return json.dumps(_finite(msg), allow_nan=False, separators=(",", ":"))


_REG_NAME = re.compile(r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?(?:\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*\.?")
_AUTHORITY = re.compile(r"(?:\[(?P<v6>[0-9A-Fa-f:.]+)\]|(?P<name>[^:\[\]]+))(?::(?P<port>[0-9]{1,5}))?")
DEFAULT_PORTS = {"http": 80, "https": 443}


def parse_authority(value, scheme: str = "http"):
    """(host, port) of a Host header or an origin's authority, parsed strictly (RFC 9110 7.2:
    uri-host [":" port]; RFC 3986 3.2.2: a DNS name, an IPv4 address or an IPv6 address in brackets);
    None for anything else: userinfo (`a@b`), a path, spaces, an empty or out-of-range port. The host
    is lower-cased, a trailing dot dropped; a missing port is the scheme's default."""
    if not isinstance(value, str) or not value.isascii() or len(value) > 300:
        return None
    m = _AUTHORITY.fullmatch(value)
    if m is None:
        return None
    if m.group("v6") is not None:
        try:
            host = str(ipaddress.IPv6Address(m.group("v6")))
        except ValueError:
            return None
    else:
        host = m.group("name")
        if not _REG_NAME.fullmatch(host):
            return None
        host = host.lower().rstrip(".")
    port = m.group("port")
    if port is None:
        return host, DEFAULT_PORTS.get(scheme)
    if not 0 < int(port) <= 65535:
        return None
    return host, int(port)


def is_loopback(host: str) -> bool:
    """Whether a parsed host names this machine's loopback: `localhost` or an address in
    127.0.0.0/8 or ::1 (a DNS name such as 127.evil.example is not one)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def parse_origin(value):
    """(scheme, host, port) of an Origin header (RFC 6454 7: scheme "://" host [":" port], nothing
    more), or None ("null", another scheme, a path, userinfo, ...)."""
    if not isinstance(value, str):
        return None
    scheme, sep, rest = value.partition("://")
    if not sep or scheme.lower() not in DEFAULT_PORTS:
        return None
    hp = parse_authority(rest, scheme.lower())
    return None if hp is None else (scheme.lower(), *hp)


def download_bytes(image, fmt: str, display: dict) -> bytes:
    """The current image as an EXR (linear float, as rendered) or a PNG (as displayed)."""
    if fmt == "png":
        return encode(tonemap(image, display["exposure"], display["tonemap"]), "png")
    from ..codecs.image import write_image
    with tempfile.TemporaryDirectory(prefix="hybridgi-view-") as d:
        p = Path(d) / "image.exr"
        write_image(p, image)
        return p.read_bytes()


class _Client:
    """One WebSocket: a single sender task writes everything (replies first, then the newest frame).

    What waits for it is bounded when it is delivered (push), not when the client next sends: the
    newest frame replaces an unsent one, the newest state replaces an unsent state, and past
    MAX_OUTBOX replies, MAX_OUTBOX_BYTES or a send stuck for STALL_S the connection is dropped."""

    def __init__(self, ws: web.WebSocketResponse, transport=None, stall_s: float = STALL_S):
        self.ws = ws
        self.transport = transport
        self.stall_s = stall_s
        self.outbox: deque = deque()  # (type, JSON text), oldest first
        self.outbox_bytes = 0
        self.frame = None
        self.wake = asyncio.Event()
        self.closed_reason: str | None = None  # why the server dropped it (None: it has not)
        self._sending_since: float | None = None
        self._tokens, self._refill = float(BURST), time.monotonic()
        self._last_limited = -1e9
        self.dropped = 0  # messages the rate limit dropped

    def push(self, msg: dict, text: str | None = None) -> None:
        if self.closed_reason is not None:
            return
        kind = msg.get("type")
        if kind == "state":
            if self.frame is not None and self.frame[0]["epoch"] < msg["epoch"]:
                self.frame = None  # rendered before the change this state reports: never show it after the state
            if self.outbox:  # an unsent state is stale: the newest has everything it had
                kept = [m for m in self.outbox if m[0] != "state"]
                if len(kept) != len(self.outbox):
                    self.outbox = deque(kept)
                    self.outbox_bytes = sum(len(t) for _, t in kept)
        text = _dumps(msg) if text is None else text
        self.outbox.append((kind, text))
        self.outbox_bytes += len(text)
        self.wake.set()
        self._check_behind()

    def push_frame(self, header: dict, data: bytes) -> None:
        if self.closed_reason is not None:
            return
        self.frame = (header, data)
        self.wake.set()
        self._check_behind()

    def _check_behind(self) -> None:
        if len(self.outbox) > MAX_OUTBOX or self.outbox_bytes > MAX_OUTBOX_BYTES:
            self.drop(f"too many unread replies ({len(self.outbox)}, {self.outbox_bytes} bytes)")
        elif self._sending_since is not None and time.monotonic() - self._sending_since > self.stall_s:
            self.drop(f"not reading (one send waited {time.monotonic() - self._sending_since:.0f} s)")

    def drop(self, reason: str) -> None:
        """Disconnect a client that stays behind. The socket may not take even a close frame,
        so the connection is aborted; the handler's receive loop then ends and cleans up."""
        if self.closed_reason is not None:
            return
        self.closed_reason = reason
        self.outbox.clear()
        self.outbox_bytes = 0
        self.frame = None
        if self.transport is not None and not self.transport.is_closing():
            self.transport.abort()
        self.wake.set()

    def allow(self) -> bool:
        """Token bucket (RATE per second, BURST deep): whether the next client message is taken."""
        now = time.monotonic()
        self._tokens = min(float(BURST), self._tokens + (now - self._refill) * RATE)
        self._refill = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        self.dropped += 1
        if now - self._last_limited >= 1.0:  # one error a second, not one per dropped message
            self._last_limited = now
            self.push({"type": "error", "message": f"too many messages (at most {RATE:g} a second, "
                                                   f"bursts of {BURST}); {self.dropped} dropped so far"})
        return False

    async def sender(self) -> None:
        ws = self.ws
        try:
            while not ws.closed and self.closed_reason is None:
                await self.wake.wait()
                self.wake.clear()
                while self.outbox and not ws.closed and self.closed_reason is None:
                    _, text = self.outbox.popleft()
                    self.outbox_bytes -= len(text)
                    await self._send(ws.send_str(text))
                if self.frame is not None and not ws.closed and self.closed_reason is None:
                    (header, data), self.frame = self.frame, None
                    await self._send(ws.send_str(_dumps(header)))
                    await self._send(ws.send_bytes(data))
        except (ConnectionError, RuntimeError):  # the peer went away mid-send
            pass

    async def _send(self, coro) -> None:
        self._sending_since = time.monotonic()
        try:
            await coro
        finally:
            self._sending_since = None


class ViewerServer:
    """Serves one RenderEngine. `await start()` (in a running loop) or `start_in_thread()`."""

    def __init__(self, engine, host: str = "127.0.0.1", port: int = 0, token: str | None = None,
                 stall_s: float = STALL_S):
        self.engine, self.host, self.port, self.token = engine, host, port, token
        self.stall_s = stall_s
        self._static = _load_static()
        self._clients: set[_Client] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._thread: threading.Thread | None = None
        self.url: str | None = None
        engine.on_frame = self._from_thread(self._deliver_frame)
        engine.on_event = self._from_thread(self._deliver_event)

    # ------------------------------------------------------------------ app
    def make_app(self) -> web.Application:
        app = web.Application(middlewares=[self._guard], client_max_size=1024)
        for path in STATIC:
            app.router.add_get(path, self._static_handler)
        for path in DOWNLOADS:
            app.router.add_get(path, self._download)
        app.router.add_get("/ws", self._ws)
        app.on_startup.append(self._on_startup)
        app.on_shutdown.append(self._on_shutdown)
        app.on_cleanup.append(self._on_cleanup)
        return app

    def cookie_name(self, request: web.Request | None = None) -> str:
        """The token cookie's name, per port: cookies do not isolate ports (RFC 6265 8.5), so two
        viewers on one machine would otherwise overwrite each other's."""
        port = self.port
        if not port and request is not None:
            sock = request.transport.get_extra_info("sockname") if request.transport else None
            port = sock[1] if sock else 0
        return f"{COOKIE}_{port}"

    @web.middleware
    async def _guard(self, request: web.Request, handler):
        # request.host falls back to the server's own name when there is no Host header: read the header
        hosts = request.headers.getall("Host", [])
        host = parse_authority(hosts[0], request.scheme) if len(hosts) == 1 else None  # RFC 9112 3.2: exactly one
        if host is None:
            return web.Response(status=400, text="hybridgi viewer: missing or malformed Host header\n")
        if is_loopback(self.host):
            if not is_loopback(host[0]):
                return web.Response(status=403, text="hybridgi viewer: unexpected Host header\n")
        cookie = self.cookie_name(request)
        if self.token is not None:
            given = request.query.get("token") or request.cookies.get(cookie) or ""
            if not hmac.compare_digest(given.encode("utf-8", "replace"), self.token.encode()):
                return web.Response(status=403, text="hybridgi viewer: access token required "
                                                     "(open the URL printed when the viewer started)\n")
        if request.path == "/ws":
            origin = request.headers.get("Origin")
            if origin is not None:
                o = parse_origin(origin)
                if o is None or o[1:] != parse_authority(request.headers.get("Host"), o[0]):
                    return web.Response(status=403, text="hybridgi viewer: cross-origin WebSocket refused\n")
        resp = await handler(request)
        if isinstance(resp, web.Response):  # (a prepared WebSocketResponse has sent its headers already)
            resp.headers.setdefault("Content-Security-Policy", CSP)
            resp.headers["X-Content-Type-Options"] = "nosniff"
            resp.headers["Referrer-Policy"] = "no-referrer"
            resp.headers["Cache-Control"] = "no-store"
            if self.token is not None and request.query.get("token"):
                resp.set_cookie(cookie, self.token, httponly=True, samesite="Strict", path="/")
        return resp

    async def _static_handler(self, request: web.Request):
        body, ctype = self._static[request.path]  # the router matched one of STATIC's exact paths
        return web.Response(body=body, headers={"Content-Type": ctype})

    async def _download(self, request: web.Request):
        fmt = DOWNLOADS[request.path]
        snap = self.engine.snapshot()
        if snap is None:
            return web.Response(status=503, text="hybridgi viewer: no image rendered yet\n")
        img, spp, display = snap
        try:
            data = await asyncio.get_running_loop().run_in_executor(None, download_bytes, img, fmt, display)
        except HybridGIError as e:
            return web.Response(status=500, text=f"hybridgi viewer: cannot write the image ({e})\n")
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", str(self.engine.scene.name))[:64].strip("._") or "image"
        ctype = "image/png" if fmt == "png" else "image/x-exr"
        return web.Response(body=data, headers={
            "Content-Type": ctype, "Content-Disposition": f'attachment; filename="{stem}-{spp}spp.{fmt}"'})

    async def _ws(self, request: web.Request):
        ws = web.WebSocketResponse(max_msg_size=WS_MAX_MSG, heartbeat=30.0)
        await ws.prepare(request)
        client = _Client(ws, request.transport, self.stall_s)
        self._clients.add(client)
        client.push(self.engine.state())
        self.engine.attach()
        task = asyncio.create_task(client.sender())
        try:
            async for m in ws:
                if client.closed_reason is not None:
                    break
                if m.type in (WSMsgType.TEXT, WSMsgType.BINARY) and not client.allow():
                    continue
                if m.type == WSMsgType.TEXT:
                    self._handle(client, m.data)
                elif m.type == WSMsgType.BINARY:
                    client.push({"type": "error", "message": "binary messages are not accepted (send JSON text)"})
                elif m.type == WSMsgType.ERROR:
                    break
        finally:
            self._clients.discard(client)
            self.engine.detach()
            task.cancel()
            if client.closed_reason is not None and not ws.closed:
                await ws.close(code=WSCloseCode.POLICY_VIOLATION, message=b"too far behind")
        return ws

    def _handle(self, client: _Client, raw: str) -> None:
        try:
            msg = parse_message(raw, self.engine.integrators)
            if msg["type"] == "state":
                client.push(self.engine.state())
            else:
                self.engine.submit(msg, client)
        except ProtocolError as e:
            client.push({"type": "error", "message": str(e), "id": message_id(raw)})

    # ------------------------------------------------------------------ from the render thread
    def _from_thread(self, fn):
        def call(*args):
            loop = self._loop
            if loop is not None and not loop.is_closed():
                try:
                    loop.call_soon_threadsafe(fn, *args)
                except RuntimeError:  # the loop closed in between (shutdown)
                    pass
        return call

    def _deliver_frame(self, header, data) -> None:
        for c in self._clients:
            c.push_frame(header, data)

    def _deliver_event(self, msg, client) -> None:
        if client is None:
            text = _dumps(msg)  # once for everyone
            for c in list(self._clients):
                c.push(msg, text)
        elif client in self._clients:
            client.push(msg)

    # ------------------------------------------------------------------ life cycle
    async def _on_startup(self, app) -> None:
        self._loop = asyncio.get_running_loop()
        self.engine.start()

    async def _on_shutdown(self, app) -> None:
        for c in list(self._clients):
            await c.ws.close(code=WSCloseCode.GOING_AWAY, message=b"viewer stopped")

    async def _on_cleanup(self, app) -> None:
        await asyncio.get_running_loop().run_in_executor(None, self.engine.stop)

    async def start(self) -> str:
        self._loop = asyncio.get_running_loop()
        self._runner = web.AppRunner(self.make_app(), access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        try:
            await site.start()
        except OSError as e:
            await self._runner.cleanup()
            raise HybridGIError(f"cannot listen on {self.host}:{self.port} ({e.strerror or e}); "
                                f"choose another port with --port (0 = any free port)") from None
        self.port = self._runner.addresses[0][1]
        self.url = self.make_url(self.host, self.port, self.token)
        return self.url

    @staticmethod
    def make_url(host: str, port: int, token: str | None) -> str:
        if host in ("0.0.0.0", "::", ""):
            import socket
            host = socket.gethostname()
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{port}/" + (f"?token={token}" if token else "")

    async def close(self) -> None:
        if self._runner is not None:
            await self._runner.cleanup()  # closes the sockets, then stops the render thread
            self._runner = None

    def start_in_thread(self, timeout: float = 30.0) -> str:
        """Run the server on its own event loop in a daemon thread (tests, scripts); returns the URL."""
        ready = threading.Event()
        failure = []

        def main():
            loop = asyncio.new_event_loop()
            asyncio.set_event_loop(loop)
            try:
                loop.run_until_complete(self.start())
            except BaseException as e:  # noqa: BLE001 - handed to the caller
                failure.append(e)
                ready.set()
                loop.close()
                return
            ready.set()
            loop.run_forever()
            loop.run_until_complete(self.close())
            loop.close()

        self._thread = threading.Thread(target=main, name="hybridgi-viewer-server", daemon=True)
        self._thread.start()
        if not ready.wait(timeout):
            raise HybridGIError("viewer server did not start")
        if failure:
            raise failure[0]
        return self.url

    def stop_thread(self) -> None:
        if self._thread is not None and self._loop is not None:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(30)
            self._thread = None


def new_token() -> str:
    return secrets.token_urlsafe(24)


def serve(scene, host: str | None = None, port: int = 8765, device: str = "cpu", threads: int | None = None,
          open_browser: bool = True, echo=print, farm=None, display: dict | None = None,
          token: bool = True, max_memory=None, denoise: bool = False) -> None:
    """Blocking: start the viewer for `scene` and serve until Ctrl-C. An access token is made and
    printed in the URL (`token=False`, loopback only: none, for a machine with one user); with
    `host` given it is always required. `farm`: cluster workers (hybridgi.cluster.view.PassFarm)
    that render passes of the view too. `display`: the page's starting tonemap/exposure. `max_memory`:
    the Session's memory budget in bytes (None: the machine's free memory). `denoise`: the page starts with
    Denoise on (and the session accumulates the AOVs that guide it)."""
    from .engine import RenderEngine
    if host is not None and not token and not is_loopback(host):
        raise HybridGIError(f"a viewer listening on {host} needs its access token (--no-token is for the loopback only)")
    secret = new_token() if token or host is not None else None
    engine = RenderEngine(scene, device=device, threads=threads, farm=farm, max_memory=max_memory, denoise=denoise)
    engine.display.update(display or {})
    server = ViewerServer(engine, host or "127.0.0.1", port, secret)

    async def main():
        url = await server.start()
        try:
            cam = scene.camera
            echo(f"hybridgi: viewer for {scene.name} ({cam.width}x{cam.height}, {engine.device}) at {url}")
            if secret is not None:
                echo(f"hybridgi: access token {secret} (the URL carries it; anyone with it can use the viewer)")
            echo("hybridgi: press Ctrl-C to stop")
            if open_browser:
                import webbrowser
                await asyncio.get_running_loop().run_in_executor(None, webbrowser.open, url)
            await asyncio.Event().wait()
        finally:
            await server.close()

    asyncio.run(main())
