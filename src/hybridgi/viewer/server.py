"""The viewer's web server (aiohttp): three fixed static assets, one WebSocket, two downloads.

Security model (docs/viewer.md):
- Only the files named in STATIC are served, from bytes read at start; no route takes a path
  from the client, so every other URL (../ and %2e%2e tricks included) is a 404.
- Bound to 127.0.0.1 by default, and then the Host header must name the loopback (a web page
  on another site that rebinds its DNS name to 127.0.0.1 gets 403).
- With an explicit host (`hybridgi view --host H`) every request needs the access token printed
  at start: ?token=... on the URL (the page passes it on) or the HttpOnly cookie set when the page
  loaded with it; compared in constant time.
- The WebSocket accepts only same-origin browsers (the Origin header, when sent, must match Host),
  so other sites cannot drive the renderer through the user's browser.
- Client messages are checked by protocol.parse_message; a bad one gets an error reply and the
  connection and the render session go on.
"""
from __future__ import annotations

import asyncio
import hmac
import importlib.resources
import json
import math
import re
import secrets
import tempfile
import threading
from collections import deque
from pathlib import Path

from aiohttp import WSCloseCode, WSMsgType, web
from yarl import URL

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
COOKIE = "hybridgi_token"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
MAX_OUTBOX = 512          # unread replies queued for one client before it is disconnected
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


def _host_port(authority: str, scheme: str = "http"):
    try:
        u = URL(f"{scheme}://{authority}")
        return (u.host or "").lower().strip("[]"), u.port
    except (ValueError, TypeError):
        return None, None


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
    """One WebSocket: a single sender task writes everything (replies first, then the newest
    frame; older frames a slow client has not taken are dropped)."""

    def __init__(self, ws: web.WebSocketResponse):
        self.ws = ws
        self.outbox: deque = deque()
        self.frame = None
        self.wake = asyncio.Event()

    def push(self, msg: dict) -> None:
        if msg.get("type") == "state" and self.frame is not None and self.frame[0]["epoch"] < msg["epoch"]:
            self.frame = None  # rendered before the change this state reports: never show it after the state
        self.outbox.append(msg)
        self.wake.set()

    def push_frame(self, header: dict, data: bytes) -> None:
        self.frame = (header, data)
        self.wake.set()

    async def sender(self) -> None:
        ws = self.ws
        try:
            while not ws.closed:
                await self.wake.wait()
                self.wake.clear()
                while self.outbox and not ws.closed:
                    await ws.send_str(_dumps(self.outbox.popleft()))
                if self.frame is not None and not ws.closed:
                    (header, data), self.frame = self.frame, None
                    await ws.send_str(_dumps(header))
                    await ws.send_bytes(data)
        except (ConnectionError, RuntimeError):  # the peer went away mid-send
            pass


class ViewerServer:
    """Serves one RenderEngine. `await start()` (in a running loop) or `start_in_thread()`."""

    def __init__(self, engine, host: str = "127.0.0.1", port: int = 0, token: str | None = None):
        self.engine, self.host, self.port, self.token = engine, host, port, token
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

    @web.middleware
    async def _guard(self, request: web.Request, handler):
        if self.token is None:
            host, _ = _host_port(request.host)
            if host not in LOOPBACK_NAMES:
                return web.Response(status=403, text="hybridgi viewer: unexpected Host header\n")
        else:
            given = request.query.get("token") or request.cookies.get(COOKIE) or ""
            if not hmac.compare_digest(given.encode("utf-8", "replace"), self.token.encode()):
                return web.Response(status=403, text="hybridgi viewer: access token required "
                                                     "(open the URL printed when the viewer started)\n")
        if request.path == "/ws":
            origin = request.headers.get("Origin")
            if origin is not None:
                try:
                    u = URL(origin)
                    o = ((u.host or "").lower().strip("[]"), u.port) if u.scheme in ("http", "https") else None
                except (ValueError, TypeError):
                    o = None
                if o is None or not o[0] or o != _host_port(request.host, request.scheme):
                    return web.Response(status=403, text="hybridgi viewer: cross-origin WebSocket refused\n")
        resp = await handler(request)
        if isinstance(resp, web.Response):  # (a prepared WebSocketResponse has sent its headers already)
            resp.headers.setdefault("Content-Security-Policy", CSP)
            resp.headers["X-Content-Type-Options"] = "nosniff"
            resp.headers["Referrer-Policy"] = "no-referrer"
            resp.headers["Cache-Control"] = "no-store"
            if self.token is not None and request.query.get("token"):
                resp.set_cookie(COOKIE, self.token, httponly=True, samesite="Strict", path="/")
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
        client = _Client(ws)
        self._clients.add(client)
        client.push(self.engine.state())
        self.engine.attach()
        task = asyncio.create_task(client.sender())
        try:
            async for m in ws:
                if m.type == WSMsgType.TEXT:
                    self._handle(client, m.data)
                elif m.type == WSMsgType.BINARY:
                    client.push({"type": "error", "message": "binary messages are not accepted (send JSON text)"})
                elif m.type == WSMsgType.ERROR:
                    break
                if len(client.outbox) > MAX_OUTBOX:  # it sends but does not read: stop serving it
                    await ws.close(code=WSCloseCode.POLICY_VIOLATION, message=b"too many unread replies")
                    break
        finally:
            self._clients.discard(client)
            self.engine.detach()
            task.cancel()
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
            for c in self._clients:
                c.push(msg)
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
          open_browser: bool = True, echo=print, farm=None, max_memory=None) -> None:
    """Blocking: start the viewer for `scene` and serve until Ctrl-C. With `host` given, an access
    token is required and printed in the URL. `farm`: cluster workers (hybridgi.cluster.view.PassFarm)
    that render passes of the view too."""
    from .engine import RenderEngine
    token = new_token() if host is not None else None
    engine = RenderEngine(scene, device=device, threads=threads, farm=farm, max_memory=max_memory)
    server = ViewerServer(engine, host or "127.0.0.1", port, token)

    async def main():
        url = await server.start()
        try:
            cam = scene.camera
            echo(f"hybridgi: viewer for {scene.name} ({cam.width}x{cam.height}, {engine.device}) at {url}")
            if token is not None:
                echo(f"hybridgi: access token {token} (the URL carries it; anyone with it can use the viewer)")
            echo("hybridgi: press Ctrl-C to stop")
            if open_browser:
                import webbrowser
                await asyncio.get_running_loop().run_in_executor(None, webbrowser.open, url)
            await asyncio.Event().wait()
        finally:
            await server.close()

    asyncio.run(main())
