"""Transfer functions for direct volume rendering (issue #17, docs/media.md "Direct volume rendering"):
a scalar s -> RGB colour in [0, 1] and an opacity, the extinction per unit (world) length. The `dvr`
medium (scene/media/dvr.py, media/dvr.h) bakes one into a table the kernels interpolate.

A transfer function is a piecewise-linear curve over x in [0, 1], the position of s in the window
[centre - width / 2, centre + width / 2] (window/level, as CT viewers use it), clamped outside it. The
curve comes from
  - a preset (PRESETS: bone, skin, mri, grayscale), whose window defaults to Hounsfield units for CT
    data (values below -500 and above 500) and to a fraction of the data's [min, max] otherwise
    (0..1, 0..255 or any other range);
  - control points, rows (x, r, g, b, opacity) with x increasing in [0, 1];
  - a 1-D image (PNG/EXR, codecs/image.py; its middle row, left = x 0): colour from RGB, opacity from
    alpha, or from the luminance where the image has no alpha (alpha 1 everywhere).
`opacity_scale` multiplies every opacity (the preset's and the points' opacities are per unit length).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError

TABLE_SIZE = 1024  # entries of the baked table (media/dvr.h interpolates it linearly)

# Presets: control points (x, r, g, b, opacity per unit length) over the window, and the default
# window as (centre, width) in Hounsfield units for CT data and as a fraction of [min, max] otherwise.
PRESETS: dict = {
    # bone: transparent soft tissue, then ivory bone from about 200 HU up (the CT bone window
    # centre 500, width 1500 spans -250..1250 HU)
    "bone": {"points": [(0.0, 0.0, 0.0, 0.0, 0.0), (0.30, 0.75, 0.55, 0.40, 0.0), (0.45, 0.90, 0.80, 0.65, 8.0),
                        (1.0, 1.0, 0.98, 0.92, 60.0)],
             "hu": (500.0, 1500.0), "fraction": (0.65, 0.7)},
    # skin / soft tissue: faint skin-coloured tissue from fat (-100 HU) up, bone brighter and denser
    "skin": {"points": [(0.0, 0.0, 0.0, 0.0, 0.0), (0.35, 0.85, 0.55, 0.45, 0.0), (0.45, 0.90, 0.62, 0.52, 2.0),
                        (0.70, 0.95, 0.80, 0.70, 6.0), (1.0, 1.0, 1.0, 0.95, 40.0)],
             "hu": (0.0, 1000.0), "fraction": (0.45, 0.8)},
    # mri / brain: background and CSF transparent, grey matter pinkish grey, white matter bright
    "mri": {"points": [(0.0, 0.0, 0.0, 0.0, 0.0), (0.15, 0.3, 0.2, 0.2, 0.0), (0.40, 0.65, 0.45, 0.45, 3.0),
                       (0.70, 0.92, 0.85, 0.80, 10.0), (1.0, 1.0, 1.0, 1.0, 25.0)],
            "hu": (40.0, 400.0), "fraction": (0.5, 1.0)},
    # grayscale: colour and opacity proportional to x
    "grayscale": {"points": [(0.0, 0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0, 20.0)],
                  "hu": (0.0, 2000.0), "fraction": (0.5, 1.0)},
}
PRESETS["brain"] = PRESETS["mri"]
PRESETS["soft_tissue"] = PRESETS["skin"]


def _number(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
        raise SceneError(f"{what}: expected a finite number, got {v!r}")
    return float(v)


def _points(v, what: str) -> np.ndarray:
    try:
        a = np.asarray(v, np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{what}: expected rows (x, r, g, b, opacity)") from None
    if a.ndim != 2 or a.shape[1] != 5 or a.shape[0] < 1:
        raise SceneError(f"{what}: expected rows (x, r, g, b, opacity), got shape {tuple(np.shape(a))}")
    if not np.all(np.isfinite(a)):
        raise SceneError(f"{what}: values must be finite")
    for i, row in enumerate(a):
        if not 0.0 <= row[0] <= 1.0:
            raise SceneError(f"{what}[{i}]: x must be in [0, 1], got {row[0]:g}")
        if np.any(row[1:4] < 0) or np.any(row[1:4] > 1):
            raise SceneError(f"{what}[{i}]: r, g, b must be in [0, 1] (the albedo), got {row[1:4].tolist()}")
        if row[4] < 0:
            raise SceneError(f"{what}[{i}]: opacity must be >= 0, got {row[4]:g}")
    if np.any(np.diff(a[:, 0]) < 0):
        raise SceneError(f"{what}: x must not decrease from one point to the next")
    return a


def _image_points(path, what: str) -> np.ndarray:
    from ..codecs.image import read_texture
    try:
        t = read_texture(path, srgb=None)
    except SceneError as e:
        raise SceneError(f"{what}: {e}") from None
    row = t[t.shape[0] // 2].astype(np.float64)
    rgb = np.clip(row[:, :3], 0.0, 1.0)
    a = row[:, 3]
    if np.all(a == 1.0):  # no alpha: opacity follows the luminance
        a = rgb @ np.array([0.2126, 0.7152, 0.0722])
    x = np.linspace(0.0, 1.0, len(row)) if len(row) > 1 else np.zeros(1)
    return np.column_stack([x, rgb, a])


class TransferFunction:
    """TransferFunction(preset="bone") or (points=[(x, r, g, b, opacity), ...]) or (image="tf.png"),
    with `window` = (centre, width) in data units (None: the preset's default for the data, or the
    data's [min, max]), `opacity_scale` >= 0 and, for images, `opacity` (the extinction of alpha 1).
    `table(lo, hi)` bakes it over data values lo..hi."""

    def __init__(self, preset: str | None = None, points=None, image=None, window=None, opacity_scale=1.0,
                 opacity=20.0, what: str = "transfer_function"):
        given = [k for k, v in (("preset", preset), ("points", points), ("image", image)) if v is not None]
        if len(given) > 1:
            raise SceneError(f"{what}: give one of preset, points or image, not {' and '.join(given)}")
        self.preset = None
        if image is not None:
            if not isinstance(image, (str, Path)):
                raise SceneError(f"{what}: image must be a file path, got {type(image).__name__}")
            pts = _image_points(image, what)
            pts[:, 4] *= _number(opacity, f"{what}: opacity")
            if pts[:, 4].min() < 0:
                raise SceneError(f"{what}: opacity must be >= 0, got {opacity!r}")
        elif points is not None:
            pts = _points(points, f"{what}: points")
        else:
            preset = "grayscale" if preset is None else preset
            if not isinstance(preset, str) or preset not in PRESETS:
                raise SceneError(f"{what}: unknown preset {preset!r} (expected one of {', '.join(PRESETS)})")
            self.preset = preset
            pts = np.asarray(PRESETS[preset]["points"], np.float64)
        self.points = pts
        self.image = image
        self.what = what
        self.window = None if window is None else self._window(window)
        s = _number(opacity_scale, f"{what}: opacity_scale")
        if s < 0:
            raise SceneError(f"{what}: opacity_scale must be >= 0, got {opacity_scale!r}")
        self.opacity_scale = s

    def _window(self, w) -> tuple:
        if np.ndim(w) != 1 or len(w) != 2:
            raise SceneError(f"{self.what}: window must be (centre, width), got {w!r}")
        c, width = _number(w[0], f"{self.what}: window centre"), _number(w[1], f"{self.what}: window width")
        if not width > 0:
            raise SceneError(f"{self.what}: window width must be positive, got {w[1]!r}")
        return (c, width)

    def with_changes(self, **kw) -> "TransferFunction":
        """A copy with some of preset/points/window/opacity_scale replaced (the viewer's edits)."""
        args = dict(preset=self.preset, points=None if self.preset else self.points, window=self.window,
                    opacity_scale=self.opacity_scale, what=self.what)
        if "preset" in kw or "points" in kw:
            args["preset"], args["points"] = None, None
        args.update(kw)
        return TransferFunction(**args)

    def resolved_window(self, lo: float, hi: float) -> tuple:
        """(centre, width) for data spanning lo..hi: the given window, else the preset's (Hounsfield
        units for CT-like data, else a fraction of lo..hi), else lo..hi itself."""
        if self.window is not None:
            return self.window
        span = max(hi - lo, 1e-30)
        if self.preset is not None:
            p = PRESETS[self.preset]
            if lo <= -500.0 and hi >= 500.0:
                return p["hu"]
            c, w = p["fraction"]
            return (lo + c * span, w * span)
        return (lo + 0.5 * span, span)

    def __call__(self, s, lo: float, hi: float) -> np.ndarray:
        """(..., 4) float64 (r, g, b, opacity) at data values s, for data spanning lo..hi."""
        c, w = self.resolved_window(lo, hi)
        x = np.clip((np.asarray(s, np.float64) - (c - 0.5 * w)) / w, 0.0, 1.0)
        p = self.points
        out = np.stack([np.interp(x, p[:, 0], p[:, k]) for k in range(1, 5)], axis=-1)
        out[..., 3] *= self.opacity_scale
        return out

    def table(self, lo: float, hi: float, n: int = TABLE_SIZE) -> np.ndarray:
        """(n, 4) float32: the function at n values evenly spaced over lo..hi (entry 0 at lo)."""
        return self(np.linspace(lo, hi, n), lo, hi).astype(np.float32)

    def spec(self) -> dict:
        """The JSON form (scene-format.md, "transfer_function")."""
        d: dict = {}
        if self.image is not None:
            d["image"] = str(self.image)
        elif self.preset is not None:
            d["preset"] = self.preset
        else:
            d["points"] = self.points.tolist()
        if self.window is not None:
            d["window"] = list(self.window)
        if self.opacity_scale != 1.0:
            d["opacity_scale"] = self.opacity_scale
        return d

    def __repr__(self):
        return f"TransferFunction({self.spec()})"


def transfer_function(v, what: str = "transfer_function", base: Path | None = None) -> TransferFunction:
    """A TransferFunction from a value: one already made, a preset name, or a JSON object with one of
    `preset`, `points`, `image` (relative to `base`) and optional `window`, `opacity_scale`, `opacity`."""
    if isinstance(v, TransferFunction):
        return v
    if isinstance(v, str):
        return TransferFunction(preset=v, what=what)
    if isinstance(v, dict):
        extra = set(v) - {"preset", "points", "image", "window", "opacity_scale", "opacity"}
        if extra:
            raise SceneError(f"{what}: unknown field(s) {sorted(extra)} (expected preset, points or image, "
                             f"window, opacity_scale, opacity)")
        kw = dict(v)
        if isinstance(kw.get("image"), str) and base is not None:
            kw["image"] = Path(base) / kw["image"]
        return TransferFunction(what=what, **kw)
    raise SceneError(f"{what}: expected a preset name ({', '.join(PRESETS)}) or an object with preset, points "
                     f"or image, got {type(v).__name__}")
