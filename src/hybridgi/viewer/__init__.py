"""hybridgi's interactive viewer: a web page served by the renderer (`hybridgi view`, docs/viewer.md).

engine.py   the render thread: progressive Session, control messages, frame budget, animation
server.py   aiohttp app: fixed static assets, the WebSocket, downloads, access checks
protocol.py the client message schema and its validator
camera.py   orbit / pan / zoom / fly camera rig
tonemap.py  exposure, tone mapping, sRGB, JPEG/PNG encoding
static/     the page (plain HTML, JS, CSS; no build step)
"""
from .engine import RenderEngine, advance_animation, available_integrators
from .protocol import ProtocolError, parse_message
from .server import ViewerServer, serve

__all__ = ["ProtocolError", "RenderEngine", "ViewerServer", "advance_animation", "available_integrators",
           "parse_message", "serve"]
