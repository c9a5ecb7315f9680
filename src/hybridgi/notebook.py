"""Jupyter: a progressive render as a widget that updates in place, with a stop button (docs/notebooks.md).

    from hybridgi.notebook import ProgressiveRender
    w = ProgressiveRender(session, spp=256)   # starts rendering passes in a background thread
    w                                         # the last line of a cell: the image refines in place
    w.wait()                                  # block until the spp are done or Stop was pressed

The widget is an anywidget (PyPI `anywidget`, the optional extra `hybridgi[notebook]`): one ES module for
the page (`_ESM` below: an <img>, a status line and a Stop button), traitlets synced with the kernel. Passes
run in a thread of the kernel, so the notebook stays usable and the button's message is handled while it
renders; the Session is the widget's until the render stops (call wait() or stop() before editing the
scene, then start() again: the Session restarts its film after an edit).
"""
from __future__ import annotations

import threading
import time

from .codecs.display import check_display, png_bytes
from .errors import HybridGIError, MissingExtraError
from .render import Session

try:
    import anywidget
    import traitlets
except ImportError as e:  # the optional extra
    raise MissingExtraError("hybridgi.notebook needs anywidget, an optional dependency: pip install "
                        f"'hybridgi[notebook]' (or pip install anywidget); importing it failed: {e}") from None

PASS_SECONDS = 0.25  # target length of one pass: the image refreshes about this often

_ESM = r"""
function render({ model, el }) {
  const img = document.createElement("img");
  img.style.imageRendering = "pixelated";
  img.alt = "hybridgi render";
  const bar = document.createElement("div");
  const button = document.createElement("button");
  const status = document.createElement("span");
  status.style.marginLeft = "0.6em";
  bar.append(button, status);
  el.append(img, bar);
  let url = null;
  function show() {
    const png = model.get("png");  // a DataView over the PNG bytes (ipywidgets' binary Bytes)
    if (!png || png.byteLength === 0) return;
    const next = URL.createObjectURL(new Blob([png], { type: "image/png" }));
    img.src = next;
    if (url) URL.revokeObjectURL(url);
    url = next;
  }
  function state() {
    const running = model.get("running");
    button.textContent = running ? "Stop" : "Stopped";
    button.disabled = !running;
    status.textContent = model.get("status");
  }
  button.addEventListener("click", () => { model.set("running", false); model.save_changes(); });
  model.on("change:png", show);
  model.on("change:running", state);
  model.on("change:status", state);
  show();
  state();
  return () => { if (url) URL.revokeObjectURL(url); };
}
export default { render };
"""


class ProgressiveRender(anywidget.AnyWidget):
    """Render `session` up to `spp` samples per pixel in passes of about PASS_SECONDS, showing each pass's
    image (through `tonemap`/`exposure`, default the session's) in place; the Stop button, or stop(), ends
    it after the pass in flight. `history` lists (spp, seconds) after each pass. Starts at once unless
    start=False."""

    _esm = _ESM
    png = traitlets.Bytes(b"").tag(sync=True)
    running = traitlets.Bool(False).tag(sync=True)
    status = traitlets.Unicode("").tag(sync=True)

    def __init__(self, session: Session, spp: int = 64, tonemap: str | None = None, exposure: float | None = None,
                 start: bool = True, **kwargs):
        if not isinstance(session, Session):
            raise HybridGIError(f"ProgressiveRender: expected a hybridgi.Session, got {type(session).__name__}")
        super().__init__(**kwargs)
        self.session = session
        self.tonemap, self.exposure = check_display(session.tonemap if tonemap is None else tonemap,
                                                    session.exposure if exposure is None else exposure)
        self.history: list[tuple[int, float]] = []
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._target = 0
        if start:
            self.start(spp)

    @traitlets.observe("running")
    def _on_running(self, change):
        if not change["new"]:  # the Stop button (a message from the page) or stop()
            self._stop.set()

    def start(self, spp: int | None = None) -> "ProgressiveRender":
        """Render (on) until the session has `spp` samples per pixel (default: the last target). After a
        scene edit the session's film restarts, so this renders the edited scene from its first sample."""
        if self._thread is not None and self._thread.is_alive():
            raise HybridGIError("ProgressiveRender: already rendering; call stop() or wait() first")
        if spp is not None:
            if isinstance(spp, bool) or not isinstance(spp, int) or not 1 <= spp <= 1 << 24:
                raise HybridGIError(f"ProgressiveRender: spp must be an integer in 1..{1 << 24}, got {spp!r}")
            self._target = spp
        self._stop.clear()
        self.error = None
        self.running = True
        self._thread = threading.Thread(target=self._run, name="hybridgi-notebook", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """What the Stop button does: end the render after the pass in flight."""
        self.running = False

    def wait(self, timeout: float | None = None) -> "ProgressiveRender":
        """Block until the render is done or stopped; re-raise an error the render met."""
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise TimeoutError(f"ProgressiveRender: still rendering after {timeout} s")
        if self.error is not None:
            raise self.error
        return self

    def _show(self, note: str = "") -> None:
        s = self.session
        st = s.stats
        self.png = png_bytes(s.image(), self.tonemap, self.exposure)
        self.status = (f"{s.spp} / {self._target} spp, {st.get('time_s', 0.0):.2f} s, "
                       f"{st.get('samples_per_s', 0.0) / 1e6:.2f} M samples/s{note}")

    def _run(self) -> None:
        s, n, note = self.session, 1, ""
        try:
            t_start = time.perf_counter()
            s.sync()  # a scene edit since the last pass restarts the film: count from 0 then
            while not self._stop.is_set() and s.spp < self._target:
                n = max(1, min(n, self._target - s.spp))
                t0 = time.perf_counter()
                s.render_pass(n)
                dt = time.perf_counter() - t0
                self.history.append((s.spp, time.perf_counter() - t_start))
                self._show()
                # next pass: about PASS_SECONDS, at most twice this one (the first passes are 1 spp)
                n = max(1, min(2 * n, int(n * PASS_SECONDS / max(dt, 1e-6))))
            if self._stop.is_set() and s.spp < self._target:
                note = " (stopped)"
        except Exception as e:  # noqa: BLE001 - shown on the widget and re-raised by wait()
            self.error = e
            note = f" (error: {e})"
        finally:
            try:
                if s.spp:
                    self._show(note)
                elif note:
                    self.status = note.strip(" ()")
            finally:
                self.running = False
