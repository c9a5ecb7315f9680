"""Notebooks (docs/notebooks.md): the Session's and hg.Image's Jupyter representations, the progressive widget
(its Python side, and its page module in Chromium with a stand-in model), zero-copy hand-off through DLPack,
and examples/quickstart.ipynb executed by nbclient."""
from __future__ import annotations

import base64
import io
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.codecs.display import display8
from hybridgi.errors import HybridGIError

ROOT = Path(__file__).resolve().parent.parent
SRC = str(Path(hg.__file__).resolve().parent.parent)  # the hybridgi this test imported
CHROMIUM = "/usr/bin/chromium"


def small_session(w=24, h=16, **kw):
    sc = hg.cornell_box()
    sc.camera.width, sc.camera.height = w, h
    return hg.Session(sc, seed=0, threads=1, **kw)


def decode_png(data: bytes) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(data)))


# ---------------------------------------------------------------- representations
def test_session_shows_its_image_and_stats():
    s = small_session()
    assert s._repr_png_() is None and "no samples yet" in s._repr_html_()
    s.render_pass(4)
    png = s._repr_png_()
    assert np.array_equal(decode_png(png), display8(s.image()))  # the current image, sRGB by default
    s.tonemap, s.exposure = "agx", 1.0
    assert np.array_equal(decode_png(s._repr_png_()), display8(s.image(), "agx", 1.0))
    html = s._repr_html_()
    for cell in ("<th style='text-align:left'>spp</th><td style='text-align:left'>4</td>", "24 x 16", "cornell",
                 "agx, exposure +1", "samples/s", "primitives"):
        assert cell in html, cell
    b64 = re.search(r"data:image/png;base64,([A-Za-z0-9+/=]+)", html).group(1)
    assert base64.b64decode(b64) == s._repr_png_()
    s.scene.name = "<b>&"  # names are escaped
    assert "<b>&" not in s._repr_html_() and "&lt;b&gt;&amp;" in s._repr_html_()
    s.tonemap = "filmic"
    with pytest.raises(hg.SceneError, match="tonemap must be one of"):
        s._repr_png_()


def test_image_wrapper_is_a_view_that_shows_itself():
    s = small_session()
    s.render_pass(2)
    a = s.image()
    img = hg.Image(a, tonemap="aces", exposure=-1.0)
    assert isinstance(img, np.ndarray) and np.shares_memory(img, a) and img.shape == a.shape
    assert np.array_equal(decode_png(img._repr_png_()), display8(a, "aces", -1.0))
    assert (img[..., 0] * 2).tonemap == "aces"  # views and results keep the display settings
    assert isinstance(img.mean(), np.floating)  # reductions are plain scalars
    assert img[..., 0]._repr_png_() is not None  # (H, W): grey
    assert hg.Image(np.zeros((2, 3, 7)))._repr_png_() is None  # not a picture: the array's own repr
    with pytest.raises(hg.SceneError, match="exposure must be a number of stops"):
        hg.Image(a, exposure=float("inf"))


# ---------------------------------------------------------------- zero-copy hand-off (the CPU path)
def _address(a) -> int:
    return a.__array_interface__["data"][0]


def test_images_and_aovs_go_through_dlpack_without_a_copy():
    s = small_session()
    s.render_pass(2)
    img = s.image()
    assert type(img) is np.ndarray and img.dtype == np.float32 and img.shape == (16, 24, 3)
    outs = {"image": img, "variance": s.variance(), "wrapped": hg.Image(img, tonemap="agx")}
    s.scene.integrator.type = "raycast"
    s.render_pass(1)
    outs.update(s.aovs())
    assert set(outs) >= {"depth", "normal", "albedo", "prim_id", "shape_id"}
    for name, a in outs.items():
        assert isinstance(a, np.ndarray), name
        for view in (np.from_dlpack(a), np.asarray(a), a.__array__()):
            assert np.shares_memory(view, a) and _address(view) == _address(a), name
        before = np.array(a, copy=True)
        np.from_dlpack(a).reshape(-1)[0] += 1  # one buffer: a write through the view is seen by the image
        assert a.reshape(-1)[0] == before.reshape(-1)[0] + 1, name
    # negative control: a copy is told apart
    assert not np.shares_memory(np.from_dlpack(img.copy()), img)


def test_torch_takes_the_image_without_a_copy():
    torch = pytest.importorskip("torch")  # not a test dependency: runs where torch is installed
    s = small_session()
    s.render_pass(1)
    img = s.image()
    for a in (img, hg.Image(img)):
        t = torch.from_dlpack(a)
        assert t.data_ptr() == _address(img) and tuple(t.shape) == img.shape and t.dtype == torch.float32
    assert torch.from_dlpack(img.copy()).data_ptr() != _address(img)


# ---------------------------------------------------------------- the widget, kernel side
try:
    from hybridgi.notebook import _ESM, ProgressiveRender
except HybridGIError:  # the optional extra is missing: hybridgi.notebook says what to install
    ProgressiveRender, _ESM = None, None
needs_widget = pytest.mark.skipif(ProgressiveRender is None, reason="the notebook extra (anywidget) is not installed")


@needs_widget
def test_widget_renders_passes_and_updates_in_place():
    s = small_session()
    w = ProgressiveRender(s, spp=40, tonemap="agx")
    w.wait(120)
    assert s.spp == 40 and not w.running and w.error is None
    spps = [n for n, _ in w.history]
    assert spps[0] == 1 and spps[-1] == 40 and spps == sorted(set(spps)) and len(spps) >= 3  # several passes
    assert np.array_equal(decode_png(w.png), display8(s.image(), "agx"))  # the synced image is the last pass
    assert w.status.startswith("40 / 40 spp")
    state = w.get_state()  # what the page receives: the PNG bytes and the status
    assert state["png"] == w.png and state["running"] is False
    # an edit restarts the film; start() renders the edited scene
    s.scene.set_material("large-box", hg.Material("blue", reflectance=(0.1, 0.2, 0.7)))
    w.start(8).wait(120)
    assert s.spp == 8 and w.history[-1][0] == 8


@needs_widget
def test_widget_stop_button_ends_the_render():
    s = small_session()
    w = ProgressiveRender(s, spp=1 << 24)
    deadline = time.monotonic() + 60
    while not w.history and time.monotonic() < deadline:
        time.sleep(0.02)
    assert w.history, "no pass was rendered"
    with pytest.raises(HybridGIError, match="already rendering"):
        w.start()
    w.set_state({"running": False})  # what the page's Stop button sends (model.set + save_changes)
    w.wait(60)
    assert not w.running and 0 < s.spp < 1 << 24 and w.status.endswith("(stopped)")
    n = s.spp
    time.sleep(0.3)
    assert s.spp == n  # nothing renders after the stop


@needs_widget
def test_widget_reports_a_failing_pass():
    s = small_session()
    s.scene.integrator.type = "bdpt"
    s.scene.integrator.max_depth = 100  # refused by the bdpt checks at the first pass
    w = ProgressiveRender(s, spp=4)
    with pytest.raises(hg.SceneError):
        w.wait(60)
    assert not w.running and "error" in w.status
    with pytest.raises(HybridGIError, match="expected a hybridgi.Session"):
        ProgressiveRender(np.zeros(3))


def test_missing_extra_names_what_to_install():
    import subprocess
    import sys
    code = ("import sys; sys.modules['anywidget'] = None  # as if not installed\n"
            "try:\n    import hybridgi.notebook\nexcept ImportError as e:\n    print(type(e).__name__, '|', e)")
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.stdout.startswith("MissingExtraError |") and "pip install 'hybridgi[notebook]'" in r.stdout, r
    import hybridgi.errors
    assert issubclass(hybridgi.errors.MissingExtraError, HybridGIError)


# ---------------------------------------------------------------- the widget, page side (Chromium)
@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("Playwright for Python is not installed (pip install playwright; no browser download needed)")
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"Debian's chromium is not installed at {CHROMIUM} (apt-get install chromium)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True)
        yield b
        b.close()


_HARNESS = """async ([esm, png]) => {
  // a stand-in for anywidget's model: get/set/save_changes/on, as the widget uses them
  const values = { png: new DataView(new Uint8Array(png).buffer), running: true, status: "3 / 8 spp" };
  const handlers = {}, sets = [];
  const model = {
    get: (k) => values[k],
    set: (k, v) => { values[k] = v; sets.push([k, v]); },
    save_changes: () => { sets.push(["save"]); (handlers["change:running"] || []).forEach((f) => f()); },
    on: (ev, f) => { (handlers[ev] = handlers[ev] || []).push(f); },
  };
  const mod = await import("data:text/javascript;base64," + btoa(esm));
  const el = document.createElement("div");
  document.body.append(el);
  mod.default.render({ model, el });
  window.hgTest = { model, values, handlers, sets, el };
}"""


@needs_widget
def test_widget_page_shows_the_png_and_its_button_stops(browser):
    s = small_session()
    s.render_pass(2)
    png = hg.Image(s.image())._repr_png_()
    page = browser.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.set_content("<html><body></body></html>")
    page.evaluate(_HARNESS, [_ESM, list(png)])
    page.wait_for_function("document.querySelector('img').complete && document.querySelector('img').naturalWidth > 0")
    assert page.evaluate("[document.querySelector('img').naturalWidth, document.querySelector('img').naturalHeight]") \
        == [24, 16]
    assert page.inner_text("button") == "Stop" and "3 / 8 spp" in page.inner_text("span")
    page.click("button")
    assert page.evaluate("hgTest.sets") == [["running", False], ["save"]]
    assert page.inner_text("button") == "Stopped" and page.is_disabled("button")
    # a new image from the kernel replaces the picture in place
    s.render_pass(2)
    png2 = hg.Image(np.zeros((5, 7, 3), np.float32))._repr_png_()
    page.evaluate("""(png) => { hgTest.values.png = new DataView(new Uint8Array(png).buffer);
        hgTest.handlers["change:png"].forEach((f) => f()); }""", list(png2))
    page.wait_for_function("document.querySelector('img').naturalWidth === 7")
    assert page.evaluate("document.querySelectorAll('img').length") == 1
    assert errors == []
    page.close()


# ---------------------------------------------------------------- the example notebook
@needs_widget
def test_quickstart_notebook_executes(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("MPLBACKEND", None)  # the kernel's inline backend puts the plot in the outputs
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute(env=env)  # raises CellExecutionError, naming the cell, on any error
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    data = [o.get("data", {}) for o in outputs]
    assert any("hybridgi.Session" in d.get("text/html", "") and "image/png" in d for d in data)  # the Session
    assert any("application/vnd.jupyter.widget-view+json" in d for d in data)                     # the widget
    assert sum("image/png" in d for d in data) >= 3  # Session, hg.Image, the convergence plot
    text = "".join(o.get("text", "") for o in outputs)
    assert "128 / 128 spp" in text and "np.from_dlpack shares memory: True" in text
