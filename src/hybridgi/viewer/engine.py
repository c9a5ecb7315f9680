"""The viewer's render loop: one background thread owns the progressive `Session`.

Control messages (already checked by protocol.parse_message) are queued by the server and
applied by the render thread between passes, so a change restarts accumulation at the next
pass. Each pass renders as many samples per pixel as fit the pass budget (the spp doubles
from 1 after a restart, for quick feedback while the camera moves, then follows the measured
cost, as cli.render_passes does); after it the image is tone mapped, encoded and handed to
`on_frame`. The thread sleeps while no client is connected, while paused, and once `max_spp`
is reached; the film and all settings stay, so a reconnecting client resumes where it left.

Denoising (display.denoise, docs/denoise.md): a frame whose film has fewer than `denoise_below` spp (0: any)
goes through Open Image Denoise before the tone curve, guided by the session's AOVs where it has them. It
runs in this thread, at publish time, once per film state (a display change re-encodes the cached result);
after a denoise of d seconds the next frame waits DENOISE_GAP x d (unless the view restarts), so a still
camera keeps most of the loop for rendering while a moving one shows a denoised frame per restart. OIDN's
qualities as its documentation suggests them for interactive use: "fast" for the first frames after a
restart (fewer than DENOISE_FAST_BELOW spp), "balanced" after.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from collections import deque

import numpy as np

from ..errors import HybridGIError, SceneError
from ..render import Session, camera_tangents
from ..scene.integrators import integrator_type
from .camera import CameraRig
from .protocol import FORMATS, TONEMAPS, ProtocolError, check_matrix
from .tonemap import MIME, encode, tonemap

MAX_PASS_SPP = 4096
DENOISE_GAP = 4.0          # a denoise of d seconds is followed by >= 4 d between frames: <= 1/4 of the loop
DENOISE_FAST_BELOW = 8     # films of fewer spp (a moving camera) are denoised at OIDN's "fast" quality
MAX_PENDING = 256          # queued control messages before the server says "slow down"
# messages that change the camera or the integrator: apply() checks the whole state they lead to
_RENDER_STATE = ("orbit", "pan", "zoom", "fly", "camera", "home", "settings")


def available_integrators() -> list[str]:
    """The integrator types the renderer supports (scene.graph.INTEGRATORS), in menu order."""
    from ..scene.graph import INTEGRATORS
    return list(INTEGRATORS)


def scene_has_animation(scene) -> bool:
    """Whether the scene animates itself: it has a callable `update` and says it has animation
    (`has_animation()` / `animated` / non-empty `animations`, or a node with an `animation`)."""
    if not callable(getattr(scene, "update", None)):
        return False
    h = getattr(scene, "has_animation", None)
    if h is not None:
        return bool(h() if callable(h) else h)
    if getattr(scene, "animated", False) or getattr(scene, "animations", None):
        return True
    nodes = getattr(scene, "nodes", None)
    return callable(nodes) and any(getattr(n, "animation", None) for n in nodes())


def advance_animation(scene, t: float) -> bool:
    """Pose an animated scene at time t (seconds) through its own `update(t)`; the session then
    rewrites the changed nodes and rebuilds the BVH at the next pass. False when the scene has no
    animation (the viewer then turns the camera around the pivot instead)."""
    if not scene_has_animation(scene):
        return False
    scene.update(t)
    return True


def _pivot(session: Session, cam) -> tuple[float, float]:
    """Orbit distance and scene size seen from the camera: the median and largest depth of a
    5x5 grid of primary rays that hit something (the renderer's own ray queries)."""
    m = np.asarray(cam.to_world, dtype=np.float64)
    tx, ty = camera_tangents(cam)
    fwd = m[:3, 2] / np.linalg.norm(m[:3, 2])
    g = np.linspace(-0.8, 0.8, 5)
    d = np.array([[u * tx, v * ty, 1.0] for v in g for u in g])
    d = d @ m[:3, :3].T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.repeat(m[None, :3, 3], len(d), axis=0)
    try:
        t = session.ray_intersect(o, d)["t"].astype(np.float64)
    except (HybridGIError, SceneError, ValueError, RuntimeError):
        t = np.full(len(d), np.inf)
    hit = np.isfinite(t)
    if not hit.any():
        r = max(float(np.linalg.norm(m[:3, 3])), 1.0)
        return r, r
    depth = t[hit] * (d[hit] @ fwd)
    depth = depth[depth > 0]
    if len(depth) == 0:
        return 1.0, 1.0
    return float(max(np.median(depth), 1e-3)), float(max(depth.max(), 1e-3))


class RenderEngine:
    """Owns the session and the viewer state; `start()` runs the render thread.

    on_frame(header: dict, data: bytes) and on_event(msg: dict, client) are called from the
    render thread (client None = everyone); the server forwards them to its event loop."""

    def __init__(self, scene, device: str = "cpu", threads: int | None = None, seed: int = 0,
                 pass_budget_s: float = 0.05, max_fps: float = 30.0, on_frame=None, on_event=None, farm=None,
                 max_memory=None, denoise: bool = False):
        self.scene = scene
        # `farm` (hybridgi.cluster.view.PassFarm, `hybridgi view --cluster`): workers that render sample
        # ranges of the same view; their exact sums merge into this session's film.
        self.farm = farm
        self._farm_epoch = None
        self._next_offset = 0   # the next sample index to hand out (to this session or a worker)
        self._redo: deque = deque()  # sample ranges a lost worker did not return
        self._film_spp = 0      # samples per pixel in the film (this session's and the workers')
        from ..denoising import available as _denoise_available
        self.denoise_available = _denoise_available()
        if denoise and not self.denoise_available:
            raise HybridGIError("denoising needs Intel Open Image Denoise's Python binding pyoidn, an optional "
                                "dependency: pip install hybridgi[denoise]")
        # with denoise on from the start the passes accumulate the AOVs that guide the filter
        self.session = Session(scene, seed=seed, threads=threads, device=device, max_memory=max_memory,
                               aovs=bool(denoise))
        self.device = self.session.device
        self.integrators = available_integrators()
        cam = scene.camera
        self.base_size = (cam.width, cam.height)
        self.rig = CameraRig(cam.to_world, *_pivot(self.session, cam))
        integ = scene.integrator
        self.settings = {"integrator": integ.type, "max_depth": integ.max_depth, "direct": integ.direct,
                         "sampler": integ.sampler, "scale": 1.0, "max_spp": 0}
        self.display = {"exposure": 0.0, "tonemap": "srgb", "format": "jpeg", "denoise": bool(denoise),
                        "denoise_below": 0}
        self._hidden: dict = {}  # id(node) -> its dvr medium while the volume is toggled off
        self.volume = self._volume_state()  # the transfer function's state (None: no dvr medium)
        self.paused = False
        self.animating = False
        # scene animation: time scale (1 = real time); turntable: radians per second
        self.anim_speed = 1.0 if scene_has_animation(scene) else 0.5
        self.anim_time = 0.0
        self.epoch = 0          # counts restarts of the accumulation
        self._home_fov = cam.fov
        self._anim_clock = time.perf_counter()
        self.pass_budget_s = pass_budget_s
        self.min_frame_s = 1.0 / max_fps
        self.on_frame = on_frame or (lambda header, data: None)
        self.on_event = on_event or (lambda msg, client: None)
        self._cond = threading.Condition()
        self._pending: deque = deque()
        self._clients = 0
        self._stop = False
        self._thread: threading.Thread | None = None
        self._image = None      # last image (float32, H x W x 3), replaced, never mutated
        self._image_spp = 0
        self._aux = None        # (albedo, normal) of the last image, when it is to be denoised and has them
        self._image_version = 0  # counts images: the denoised cache's key
        self._denoised = None   # (image version, denoised image, ms, guide)
        self._gap = self.min_frame_s  # the shortest interval to the next frame (longer after a denoise)
        self._redisplay = False
        self._seq = 0
        self.passes = 0         # render passes done (tests: the loop stops without clients)

    # ------------------------------------------------------------------ called from the server's thread
    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="hybridgi-viewer-render", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def attach(self) -> None:
        with self._cond:
            self._clients += 1
            self._redisplay = True  # the new client gets the current image at once
            self._cond.notify_all()

    def detach(self) -> None:
        with self._cond:
            self._clients = max(0, self._clients - 1)
            self._cond.notify_all()

    @property
    def clients(self) -> int:
        return self._clients

    def submit(self, msg: dict, client=None) -> None:
        """Queue a checked control message for the render thread."""
        with self._cond:
            if len(self._pending) >= MAX_PENDING:
                raise ProtocolError(f"too many messages waiting ({MAX_PENDING}); send fewer")
            self._pending.append((msg, client))
            self._cond.notify_all()

    def state(self) -> dict:
        with self._cond:
            return self._state()

    def snapshot(self):
        """(image, spp, display settings) of the last rendered image, or None before the first."""
        with self._cond:
            if self._image is None:
                return None
            return self._image, self._image_spp, dict(self.display)

    # ------------------------------------------------------------------ render thread
    def _state(self) -> dict:
        cam = self.scene.camera
        return {
            "type": "state", "scene": self.scene.name, "device": self.device,
            "integrators": list(self.integrators), "tonemaps": list(TONEMAPS), "formats": list(FORMATS),
            "denoise_available": self.denoise_available,
            "settings": dict(self.settings), "display": dict(self.display), "volume": self.volume,
            "paused": self.paused, "animating": self.animating, "anim_speed": self.anim_speed,
            "scene_animation": scene_has_animation(self.scene), "epoch": self.epoch,
            "width": cam.width, "height": cam.height, "base_width": self.base_size[0],
            "base_height": self.base_size[1],
            "camera": {"to_world": [float(x) for x in np.asarray(cam.to_world).reshape(-1)], "fov": float(cam.fov),
                       "pivot_distance": self.rig.distance},
        }

    def _set_camera_from_rig(self) -> None:
        m = self.rig.matrix()
        try:  # the bounds the `camera` message enforces hold for every camera the rig reaches
            check_matrix([float(x) for x in m.reshape(-1)], "camera.to_world")
        except ProtocolError as e:
            raise ProtocolError(f"the camera would leave the region the viewer accepts ({e})") from None
        self.scene.camera.to_world = m

    def _check_render_state(self) -> None:
        """The rules a render pass checks (Session.render_pass), on the whole state a change leads
        to: the camera, the integrator and their combination (bdpt needs an unscaled camera)."""
        cam, integ = self.scene.camera, self.scene.integrator
        cam.check()
        check_matrix([float(x) for x in np.asarray(cam.to_world).reshape(-1)], "camera.to_world")
        integ.check()
        kind = integrator_type(integ.type)
        kind.check_depth(integ.max_depth if self.session.max_depth is None else self.session.max_depth)
        kind.check_camera(cam)

    def _save(self):
        cam = self.scene.camera
        return (self.rig.origin.copy(), self.rig.forward.copy(), self.rig.up.copy(), self.rig.residual.copy(),
                self.rig.distance, np.array(cam.to_world, dtype=np.float64), cam.fov, cam.width, cam.height,
                self.scene.integrator, dict(self.settings))

    def _restore(self, saved) -> None:
        cam = self.scene.camera
        (self.rig.origin, self.rig.forward, self.rig.up, self.rig.residual, self.rig.distance, to_world,
         fov, width, height, self.scene.integrator, self.settings) = saved
        cam.to_world, cam.fov, cam.width, cam.height = to_world, fov, width, height

    def apply(self, msg: dict) -> tuple[bool, bool]:
        """Apply one checked message as a whole or not at all: the state it leads to is checked as a
        render pass would check it, and a refused change (ProtocolError) leaves the state as it was,
        so rendering goes on. Returns (restart accumulation, redisplay only)."""
        if msg["type"] not in _RENDER_STATE:
            return self._apply(msg)
        saved = self._save()
        try:
            r = self._apply(msg)
            self._check_render_state()
        except (SceneError, ProtocolError, np.linalg.LinAlgError) as e:
            self._restore(saved)
            text = str(e)
            raise ProtocolError(text if text.startswith(msg["type"] + ":") else f"{msg['type']}: {text}") from None
        return r

    def _apply(self, msg: dict) -> tuple[bool, bool]:
        """Apply one message (apply() checks the result and undoes it if refused)."""
        t = msg["type"]
        cam = self.scene.camera
        if t in ("orbit", "pan", "zoom", "fly", "camera", "home"):
            if t == "orbit":
                self.rig.orbit(msg["dx"], msg["dy"])
            elif t == "pan":
                self.rig.pan(msg["dx"], msg["dy"], camera_tangents(cam)[1])
            elif t == "zoom":
                self.rig.zoom(msg["amount"])
            elif t == "fly":
                self.rig.fly(msg.get("forward", 0.0), msg.get("right", 0.0), msg.get("up", 0.0), msg["dt"])
            elif t == "camera":
                self.rig.set_matrix(msg["to_world"])
                if "fov" in msg:
                    cam.fov = msg["fov"]
            else:
                self.rig.home()
                cam.fov = self._home_fov
            self._set_camera_from_rig()
            return True, False
        if t == "settings":
            new = {**self.settings, **{k: v for k, v in msg.items() if k in self.settings}}
            integ = self.scene.integrator
            if ((new["integrator"], new["max_depth"], new["direct"], new["sampler"])
                    != (integ.type, integ.max_depth, integ.direct, integ.sampler)):
                try:
                    self.scene.integrator = dataclasses.replace(integ, type=new["integrator"], max_depth=new["max_depth"],
                                                                direct=new["direct"], sampler=new["sampler"])
                except SceneError as e:
                    raise ProtocolError(f"settings: {e}") from None
            restart = any(new[k] != self.settings[k] for k in ("integrator", "max_depth", "direct", "sampler", "scale"))
            if new["scale"] != self.settings["scale"]:
                w, h = self.base_size
                cam.width, cam.height = max(1, round(w * new["scale"])), max(1, round(h * new["scale"]))
            self.settings = new
            return restart, False
        if t == "display":
            if msg.get("denoise") and not self.denoise_available:
                raise ProtocolError("display.denoise: the denoiser is not installed on the server (pip install "
                                    "hybridgi[denoise])")
            if msg.get("denoise") and self.farm is None:
                # from now on the passes also accumulate the AOVs that guide the filter (any integrator; they
                # are averaged over the passes that recorded them, so the film need not restart)
                self.session.record_aovs = True
            self.display.update({k: v for k, v in msg.items() if k in self.display})
            return False, True
        if t == "volume":
            return self._apply_volume(msg), False
        if t == "pause":
            self.paused = True
        elif t == "resume":
            self.paused = False
        elif t == "reset":
            return True, False
        elif t == "animate":
            if "speed" in msg:
                self.anim_speed = msg["speed"]
            if msg["play"] and not self.animating:
                self._anim_clock = time.perf_counter()
            self.animating = msg["play"]
        return False, False

    def _volumes(self) -> list:
        """(node, dvr medium) of every node whose interior is a dvr medium (hidden ones included)."""
        found = []
        for n in (self.scene.nodes() if hasattr(self.scene, "nodes") else []):
            m = self._hidden.get(id(n), n.interior)
            if m is not None and m.type == "dvr":
                found.append((n, m))
        return found

    def _apply_volume(self, msg: dict) -> bool:
        """A transfer-function edit or the volume toggled: each dvr medium is replaced by a copy with
        the new transfer function (its normalised grid and brick ranges reused: only the table and
        the majorants are recomputed, scene/media/dvr.py) or set to vacuum while hidden."""
        import copy
        vols = self._volumes()
        if not vols:
            raise ProtocolError("volume: the scene has no dvr medium")
        changed = []  # every medium's new transfer function first: a refused edit changes none of them
        for node, med in vols:
            tf = med.params["transfer_function"]
            kw = {}
            if "preset" in msg:
                kw["preset"] = msg["preset"]
            if "opacity_scale" in msg:
                kw["opacity_scale"] = msg["opacity_scale"]
            if "window_centre" in msg or "window_width" in msg:
                c, w = tf.resolved_window(med.params["lo"], med.params["hi"])
                kw["window"] = (msg.get("window_centre", c), msg.get("window_width", w))
            if kw:
                try:
                    tf = tf.with_changes(**kw)
                except SceneError as e:
                    raise ProtocolError(f"volume: {e}") from None
                med = copy.copy(med)
                med.params = {**med.params, "transfer_function": tf}
            changed.append((node, med))
        for node, med in changed:
            visible = msg.get("visible", id(node) not in self._hidden)
            if visible:
                self._hidden.pop(id(node), None)
                self.scene.set_media(node, med, node.exterior)
            else:
                self._hidden[id(node)] = med
                self.scene.set_media(node, None, node.exterior)
        self.volume = self._volume_state()
        return True

    def _volume_state(self) -> dict | None:
        vols = self._volumes()
        if not vols:
            return None
        node, med = vols[0]
        tf = med.params["transfer_function"]
        c, w = tf.resolved_window(med.params["lo"], med.params["hi"])
        from ..scene.transfer_functions import PRESETS
        return {"presets": list(PRESETS), "preset": tf.preset, "opacity_scale": tf.opacity_scale, "window_centre": c, "window_width": w,
                "visible": id(node) not in self._hidden, "range": [med.params["lo"], med.params["hi"]]}

    def _denoise_now(self, spp: int) -> bool:
        """Whether a frame of `spp` samples per pixel is shown denoised (display.denoise, denoise_below)."""
        d = self.display
        return bool(d["denoise"]) and (d["denoise_below"] == 0 or spp < d["denoise_below"])

    def _take_aux(self):
        """(albedo, normal) of the session's film for the denoiser, or None (no AOVs: the colour alone; a
        cluster's workers send no AOVs, so the merged film has only this session's)."""
        if self.farm is not None:
            return None
        try:
            a = self.session.aovs()
        except HybridGIError:
            return None
        return a["albedo"], a["normal"]

    def _shown(self, img, version: int, aux, spp: int):
        """The image as the page gets it: denoised when asked (cached per film state), else as rendered.
        Returns (image, ms spent denoising now, what guided it, or None when not denoised)."""
        if not self._denoise_now(spp):
            return img, 0.0, None
        c = self._denoised
        if c is not None and c[0] == version:
            return c[1], 0.0, c[3]
        from ..denoising import denoise
        t0 = time.perf_counter()
        dev = "auto" if self.device == "cuda" else "cpu"
        # noisy aux as they are (OIDN's cleanAux off): about a sixth of the prefiltered cost (docs/benchmarks.md)
        out = denoise(img, *(aux or ()), device=dev, prefilter=False,
                      quality="fast" if spp < DENOISE_FAST_BELOW else "balanced")
        ms = (time.perf_counter() - t0) * 1e3
        guide = "albedo + normal" if aux is not None else "colour only"
        self._denoised = (version, out, ms, guide)
        return out, ms, guide

    def _encode_and_publish(self, img, stats: dict, version: int = 0, aux=None) -> None:
        spp = self._image_spp
        try:
            shown, dms, guide = self._shown(img, version, aux, spp)
        except HybridGIError as e:  # OIDN failed: show the raw frame, turn denoising off, say why
            self.display["denoise"] = False
            self.on_event({"type": "error", "message": f"denoising stopped: {e}"}, None)
            self.on_event(self._state(), None)
            shown, dms, guide = img, 0.0, None
        stats["denoise_ms"] = (self._denoised[2] if guide is not None else None)
        stats["denoise"] = guide
        self._gap = max(self.min_frame_s, DENOISE_GAP * dms / 1e3)
        t0 = time.perf_counter()
        d = self.display
        data = encode(tonemap(shown, d["exposure"], d["tonemap"]), d["format"])
        stats["encode_ms"] = (time.perf_counter() - t0) * 1e3
        self._seq += 1
        header = {"type": "frame", "seq": self._seq, "epoch": self.epoch, "spp": spp,
                  "width": int(img.shape[1]), "height": int(img.shape[0]), "mime": MIME[d["format"]],
                  "bytes": len(data), "denoised": guide is not None, "stats": stats}
        self.on_frame(header, data)

    def _done(self) -> bool:
        m = self.settings["max_spp"]
        return m > 0 and self._film_spp >= m

    def _farm_draining(self) -> bool:
        # passes of an older epoch (cancelled, or finishing on a worker) are still out: the loop keeps
        # polling after max_spp so they are collected and their workers freed, not left pending forever
        return self.farm is not None and self.farm.in_flight() > 0

    def _take_range(self, n: int):
        """The next (sample offset, spp) to render, at most n samples and never past max_spp; None when
        every sample up to max_spp is handed out."""
        if self._redo:
            return self._redo.popleft()
        m = self.settings["max_spp"]
        if m > 0:
            n = min(n, m - self._next_offset)
            if n <= 0:
                return None
        r = (self._next_offset, n)
        self._next_offset += n
        return r

    def _farm_step(self, n: int, waiting: bool) -> bool:
        """Hand idle workers sample ranges and merge what they finished; True if the film changed. A
        failing cluster is dropped with a message: the viewer goes on alone, keeping its film."""
        farm = self.farm
        try:
            if not self.animating:  # an animation restarts every frame: the workers would only be cancelled
                if self._farm_epoch != self.epoch:
                    farm.restart(self.epoch, self.session)
                    self._farm_epoch = self.epoch
                for w in farm.idle():
                    r = self._take_range(n)
                    if r is None:
                        break
                    farm.submit(w, *r)
            done, lost = farm.poll(self.epoch, timeout=0.05 if waiting else 0.0)
        except Exception as e:  # noqa: BLE001 - Ray's errors are many; the viewer must survive them all
            self.farm = None
            self._next_offset = self._film_spp  # ranges in flight are rendered here again
            self._redo.clear()
            self.on_event({"type": "error", "message": f"cluster lost, rendering locally: {type(e).__name__}: {e}"},
                          None)
            try:
                farm.close()
            except Exception:  # noqa: BLE001
                pass
            return False
        self._redo.extend(lost)
        if not done:
            return False
        sums = self.session.film_sums()
        for _off, k, part in done:
            sums.add(part)
            self._film_spp += k
        self.session.set_film_sums(sums, spp=self.session.spp)
        return True

    def _run(self) -> None:
        while True:
            try:
                return self._loop()
            except Exception as e:  # noqa: BLE001 - a bug: tell the pages, pause, keep serving
                with self._cond:
                    self.paused, self.animating = True, False
                    state = self._state()
                self.on_event({"type": "error", "message": f"internal error in the render loop, paused: "
                                                          f"{type(e).__name__}: {e}"}, None)
                self.on_event(state, None)

    def _loop(self) -> None:
        n = 1                      # spp of the next pass
        last_pub = 0.0             # when the last frame went out
        frame_ms = None            # smoothed interval between frames
        unsent = None              # stats of a rendered frame the frame-rate cap held back
        stats: dict = {}
        while True:
            with self._cond:
                while True:
                    if self._stop:
                        return
                    if self._clients > 0:
                        if self._pending or self._redisplay or self.animating:
                            break
                        if not self.paused and (not self._done() or self._farm_draining()):
                            break
                        if unsent is not None:
                            wait = last_pub + self._gap - time.perf_counter()
                            if wait <= 0:
                                break
                            self._cond.wait(wait)
                            continue
                    self._cond.wait()
                batch = list(self._pending)
                self._pending.clear()
                redisplay, self._redisplay = self._redisplay, False
                restart, changed, errors = False, False, []
                for msg, client in batch:
                    try:
                        r, d = self.apply(msg)
                    except ProtocolError as e:
                        errors.append((client, {"type": "error", "message": str(e), "id": msg.get("id")}))
                        continue
                    restart |= r
                    redisplay |= d
                    changed = True
                if self.animating:
                    now = time.perf_counter()
                    dt = min(now - self._anim_clock, 0.1)
                    self._anim_clock = now
                    self.anim_time += dt * self.anim_speed
                    try:
                        if not advance_animation(self.scene, self.anim_time):
                            self.apply({"type": "orbit", "dx": dt * self.anim_speed, "dy": 0.0})
                    except (SceneError, HybridGIError, ProtocolError) as e:
                        self.animating = False
                        changed = True
                        errors.append((None, {"type": "error", "message": f"animation stopped: {e}"}))
                    restart = True
                if restart:
                    self.epoch += 1
                render = self._clients > 0 and (restart or self.animating or
                                                (not self.paused and (not self._done() or self._farm_draining())))
                state = self._state() if changed else None
            for client, err in errors:
                self.on_event(err, client)
            if changed:
                self.on_event(state, None)
            if restart:
                self.session.reset()
                n = 1
                self._next_offset, self._film_spp = 0, 0
                self._redo.clear()
            if render:
                # a restart while max_spp is reached still renders (_take_range gives >= 1 spp)
                rng = self._take_range(n)
                merged = False
                try:
                    if rng is not None:
                        n_pass = rng[1]
                        t0 = time.perf_counter()
                        st = self.session.render_pass(n_pass, sample_offset=rng[0])
                        dt = time.perf_counter() - t0
                        self._film_spp += n_pass
                    if self.farm is not None:
                        merged = self._farm_step(n, waiting=rng is None)
                except (HybridGIError, SceneError) as e:
                    with self._cond:
                        self.paused = True
                        self.animating = False
                        state = self._state()
                    self.on_event({"type": "error", "message": f"rendering stopped: {e}"}, None)
                    self.on_event(state, None)
                    continue
                if rng is None and not merged:
                    continue  # waiting for the workers: nothing new to show
                if rng is not None:
                    self.passes += 1
                    fit = int(self.pass_budget_s * n_pass / dt) if dt > 0 else 2 * n_pass
                    n = max(1, min(2 * n_pass, fit, MAX_PASS_SPP))
                st = self.session.stats
                img = self.session.image()
                aux = self._take_aux() if self._denoise_now(self._film_spp) else None
                var = self.session.variance() if self._film_spp > 1 else None
                mean = float(img.mean())
                stats = {
                    "spp": self._film_spp, "pass_spp": rng[1] if rng is not None else 0,
                    "pass_ms": dt * 1e3 if rng is not None else 0.0,
                    "workers": self.farm.size if self.farm is not None else 0,
                    "samples_per_s": st["samples_per_s"], "mrays_per_s": st["mrays_per_s"],
                    "time_s": st["time_s"], "bvh_build_ms": st.get("bvh_build_ms", 0.0),
                    "device": self.device,
                    # relative standard error of the mean image (how noisy it still is), from i.i.d. statistics:
                    # with the sobol sampler an upper bound (the stratification is what it misses)
                    "noise": (float(np.sqrt(var).mean()) / mean if var is not None and mean > 0 else None),
                }
                with self._cond:
                    self._image, self._image_spp, self._aux = img, self._film_spp, aux
                    self._image_version += 1
                unsent = stats
            elif redisplay and self._image is not None:
                unsent = dict(stats) if stats else {"spp": self._image_spp}
            now = time.perf_counter()
            if unsent is not None and (now - last_pub >= self._gap or restart or redisplay):
                iv = (now - last_pub) * 1e3
                if iv > 1000.0:  # after an idle spell (paused, done, no client) the rate starts afresh
                    frame_ms = None
                else:
                    frame_ms = iv if frame_ms is None else 0.8 * frame_ms + 0.2 * iv
                unsent["frame_ms"] = frame_ms
                unsent["fps"] = 1e3 / frame_ms if frame_ms else None
                with self._cond:
                    img, unsent["paused"], unsent["done"] = self._image, self.paused, self._done()
                    version, aux = self._image_version, self._aux
                if aux is None and self._denoise_now(self._image_spp) and img is not None and \
                        (self._denoised is None or self._denoised[0] != version):
                    aux = self._take_aux()  # denoising was turned on for an image rendered without it
                self._encode_and_publish(img, unsent, version, aux)
                last_pub, unsent = now, None
