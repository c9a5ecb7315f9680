// hybridgi viewer page: shows the frames the server streams over the WebSocket and sends
// control messages (the schema is in docs/viewer.md and hybridgi/viewer/protocol.py).
"use strict";
(() => {
  const $ = (id) => document.getElementById(id);
  const canvas = $("image");
  const ctx = canvas.getContext("2d");
  const token = new URLSearchParams(location.search).get("token");
  const query = token ? "?token=" + encodeURIComponent(token) : "";

  // What tests and scripts read; `send`/`sendRaw` go through the page's own WebSocket.
  const api = { frames: 0, lastFrame: null, errors: [], state: null, connected: false, connects: 0 };
  window.hgViewer = api;

  let ws = null;
  let header = null;            // the "frame" message announcing the next binary message
  let decoding = false;
  let queued = null;            // newest frame that arrived while one was being decoded
  let retry = 500;

  // ------------------------------------------------------------------ connection
  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    ws = new WebSocket(`${proto}//${location.host}/ws${query}`);
    ws.binaryType = "blob";
    ws.onopen = () => { api.connected = true; api.connects++; retry = 500; status("connected"); };
    ws.onclose = (ev) => {
      api.connected = false;
      status(`disconnected (${ev.code}${ev.reason ? ": " + ev.reason : ""}); reconnecting…`, true);
      setTimeout(connect, retry);
      retry = Math.min(2 * retry, 5000);
    };
    ws.onmessage = (ev) => (typeof ev.data === "string" ? onText(ev.data) : onImage(ev.data));
  }
  function sendRaw(data) {
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(data);
  }
  function send(msg) { sendRaw(JSON.stringify(msg)); }
  api.send = send;
  api.sendRaw = sendRaw;

  function status(text, error = false) {
    const el = $("status");
    el.textContent = text;
    el.classList.toggle("error", error);
  }

  function onText(text) {
    let m;
    try { m = JSON.parse(text); } catch (e) { return; }
    if (m.type === "frame") header = m;
    else if (m.type === "state") applyState(m);
    else if (m.type === "error") {
      api.errors.push(m);
      status("rejected: " + m.message, true);
    }
  }

  function onImage(blob) {
    const h = header;
    header = null;
    if (decoding) { queued = [blob, h]; return; }
    draw(blob, h);
  }

  async function draw(blob, h) {
    decoding = true;
    try {
      const bmp = await createImageBitmap(blob);
      if (canvas.width !== bmp.width || canvas.height !== bmp.height) {
        canvas.width = bmp.width;
        canvas.height = bmp.height;
        fit();
      }
      ctx.drawImage(bmp, 0, 0);
      bmp.close();
      api.frames++;
      api.lastFrame = h;
      hud(h);
    } catch (e) {
      status("cannot decode a frame: " + e, true);
    }
    decoding = false;
    if (queued) { const [b, q] = queued; queued = null; draw(b, q); }
  }

  // ------------------------------------------------------------------ HUD and controls
  const rate = (x) => x == null ? "-" : x >= 1e9 ? (x / 1e9).toFixed(2) + " G" : x >= 1e6 ? (x / 1e6).toFixed(2) + " M"
    : x >= 1e3 ? (x / 1e3).toFixed(1) + " k" : x.toFixed(0);
  const ms = (x) => x == null ? "-" : x.toFixed(1) + " ms";

  function hud(h) {
    if (!h) return;
    const s = h.stats || {};
    const st = api.state;
    const res = st ? `${h.width}x${h.height}` + (st.settings.scale !== 1 ? ` (${st.settings.scale * 100} % of ${st.base_width}x${st.base_height})` : "")
      : `${h.width}x${h.height}`;
    const lines = [
      `spp         ${h.spp}${s.done ? " (done)" : s.paused ? " (paused)" : ""}`,
      `samples/s   ${rate(s.samples_per_s)}`,
      `MRays/s     ${s.mrays_per_s == null ? "-" : s.mrays_per_s.toFixed(2)}`,
      `frame       ${ms(s.frame_ms)}${s.fps ? " (" + s.fps.toFixed(1) + " /s)" : ""}`,
      `pass        ${ms(s.pass_ms)} (${s.pass_spp ?? "-"} spp)`,
      `BVH build   ${ms(s.bvh_build_ms)}`,
      `resolution  ${res}`,
      // the i.i.d. estimate: with sobol (stratified samples) an upper bound in practice (docs/integrators.md)
      `noise       ${s.noise == null ? "-" : (st && st.settings.sampler === "sobol" ? "<= " : "") + (100 * s.noise).toFixed(2) + " %"}`,
      `device      ${s.device ?? (st ? st.device : "-")}`,
      `denoise     ${h.denoised ? ms(s.denoise_ms) + " (" + s.denoise + ")" : "off"}`,
    ];
    $("hud").textContent = lines.join("\n");
  }

  function fillSelect(el, values) {
    const have = Array.from(el.options).map((o) => o.value);
    if (have.length === values.length && have.every((v, i) => v === values[i])) return;
    el.replaceChildren(...values.map((v) => new Option(v, v)));
  }
  function setValue(el, v) {
    if (document.activeElement !== el) el.value = String(v);
  }

  function applyState(s) {
    api.state = s;
    $("scene").textContent = s.scene;
    fillSelect($("integrator"), s.integrators);
    fillSelect($("tonemap"), s.tonemaps);
    fillSelect($("format"), s.formats);
    setValue($("integrator"), s.settings.integrator);
    setValue($("max_depth"), s.settings.max_depth);
    setValue($("direct"), s.settings.direct);
    setValue($("sampler"), s.settings.sampler);
    setValue($("scale"), s.settings.scale);
    setValue($("max_spp"), s.settings.max_spp);
    setValue($("exposure"), s.display.exposure);
    $("exposure_out").textContent = Number(s.display.exposure).toFixed(1);
    setValue($("tonemap"), s.display.tonemap);
    setValue($("format"), s.display.format);
    // as the volume checkbox: a state sent before the user's click must not undo it
    if (document.activeElement !== $("denoise")) $("denoise").checked = s.display.denoise;
    $("denoise").disabled = !s.denoise_available;
    if (!s.denoise_available) $("denoise").title = "not installed on the server: pip install hybridgi[denoise]";
    setValue($("denoise_below"), s.display.denoise_below);
    $("pause").textContent = s.paused ? "Resume" : "Pause";
    $("animate").textContent = s.animating ? "Pause animation" : (s.scene_animation ? "Play animation" : "Play turntable");
    const v = s.volume;  // dvr media only (docs/viewer.md, "volume")
    $("volume").hidden = !v;
    if (v) {
      fillSelect($("tf_preset"), v.presets);
      setValue($("tf_preset"), v.preset === null ? "" : v.preset);
      setValue($("tf_opacity"), v.opacity_scale);
      setValue($("tf_centre"), Number(v.window_centre.toPrecision(6)));
      setValue($("tf_width"), Number(v.window_width.toPrecision(6)));
      // as setValue: a state that left the server before the user's click must not undo it
      if (document.activeElement !== $("tf_visible")) $("tf_visible").checked = v.visible;
    }
    $("save_exr").href = "download/image.exr" + query;
    $("save_png").href = "download/image.png" + query;
  }

  const num = (el) => (el.value.trim() === "" ? null : Number(el.value));  // the server checks the value
  $("integrator").addEventListener("change", (e) => send({ type: "settings", integrator: e.target.value }));
  $("direct").addEventListener("change", (e) => send({ type: "settings", direct: e.target.value }));
  $("tf_preset").addEventListener("change", (e) => send({ type: "volume", preset: e.target.value }));
  $("tf_opacity").addEventListener("change", (e) => send({ type: "volume", opacity_scale: num(e.target) }));
  $("tf_centre").addEventListener("change", (e) => send({ type: "volume", window_centre: num(e.target) }));
  $("tf_width").addEventListener("change", (e) => send({ type: "volume", window_width: num(e.target) }));
  $("tf_visible").addEventListener("change", (e) => send({ type: "volume", visible: e.target.checked }));
  $("sampler").addEventListener("change", (e) => send({ type: "settings", sampler: e.target.value }));
  $("max_depth").addEventListener("change", (e) => send({ type: "settings", max_depth: num(e.target) }));
  $("scale").addEventListener("change", (e) => send({ type: "settings", scale: Number(e.target.value) }));
  $("max_spp").addEventListener("change", (e) => send({ type: "settings", max_spp: num(e.target) }));
  $("exposure").addEventListener("input", (e) => {
    $("exposure_out").textContent = Number(e.target.value).toFixed(1);
    send({ type: "display", exposure: Number(e.target.value) });
  });
  $("tonemap").addEventListener("change", (e) => send({ type: "display", tonemap: e.target.value }));
  $("format").addEventListener("change", (e) => send({ type: "display", format: e.target.value }));
  $("denoise").addEventListener("change", (e) => send({ type: "display", denoise: e.target.checked }));
  $("denoise_below").addEventListener("change", (e) => send({ type: "display", denoise_below: num(e.target) }));
  $("pause").addEventListener("click", () => send({ type: api.state && api.state.paused ? "resume" : "pause" }));
  $("reset").addEventListener("click", () => send({ type: "reset" }));
  $("home").addEventListener("click", () => send({ type: "home" }));
  $("animate").addEventListener("click", () => send({ type: "animate", play: !(api.state && api.state.animating) }));

  // ------------------------------------------------------------------ camera: mouse and keyboard
  const clamp = (x, lo, hi) => Math.min(hi, Math.max(lo, x));
  const acc = { ox: 0, oy: 0, px: 0, py: 0, zoom: 0 };
  let drag = null;

  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    drag = { pan: e.button !== 0 || e.shiftKey, x: e.clientX, y: e.clientY };
    canvas.focus();
    e.preventDefault();
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const h = canvas.clientHeight || 1;
    const dx = (e.clientX - drag.x) / h, dy = (e.clientY - drag.y) / h;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (drag.pan) { acc.px += dx; acc.py += dy; } else { acc.ox += dx * Math.PI; acc.oy += dy * Math.PI; }
  });
  const endDrag = () => { drag = null; };
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("wheel", (e) => {
    const unit = e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? 400 : 1;  // lines, pages -> pixels
    acc.zoom -= e.deltaY * unit * 0.002;
    e.preventDefault();
  }, { passive: false });

  const FLY = { KeyW: ["forward", 1], KeyS: ["forward", -1], KeyD: ["right", 1], KeyA: ["right", -1],
                KeyE: ["up", 1], KeyQ: ["up", -1] };
  const held = new Set();
  const typing = (e) => e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement;
  window.addEventListener("keydown", (e) => { if (FLY[e.code] && !typing(e)) { held.add(e.code); e.preventDefault(); } });
  window.addEventListener("keyup", (e) => held.delete(e.code));
  window.addEventListener("blur", () => held.clear());

  let lastTick = performance.now(), flyDt = 0;
  function tick(now) {
    const dt = Math.min((now - lastTick) / 1000, 0.1);
    lastTick = now;
    // one message of each kind per animation frame at most; the server coalesces them
    if (acc.ox || acc.oy) { send({ type: "orbit", dx: clamp(acc.ox, -10, 10), dy: clamp(acc.oy, -10, 10) }); acc.ox = acc.oy = 0; }
    if (acc.px || acc.py) { send({ type: "pan", dx: clamp(acc.px, -10, 10), dy: clamp(acc.py, -10, 10) }); acc.px = acc.py = 0; }
    if (acc.zoom) { send({ type: "zoom", amount: clamp(acc.zoom, -10, 10) }); acc.zoom = 0; }
    if (held.size) {
      flyDt += dt;
      if (flyDt >= 1 / 30) {
        const m = { type: "fly", forward: 0, right: 0, up: 0, dt: Math.min(flyDt, 1) };
        for (const k of held) m[FLY[k][0]] = clamp(m[FLY[k][0]] + FLY[k][1], -1, 1);
        send(m);
        flyDt = 0;
      }
    } else flyDt = 0;
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);

  // ------------------------------------------------------------------ layout: fit the image to the view
  function fit() {
    const view = $("view");
    const k = Math.min(view.clientWidth / canvas.width, view.clientHeight / canvas.height);
    canvas.style.width = Math.max(1, Math.floor(canvas.width * k)) + "px";
    canvas.style.height = Math.max(1, Math.floor(canvas.height * k)) + "px";
  }
  window.addEventListener("resize", fit);
  fit();
  connect();
})();
