"""Hosek-Wilkie sky and sun, Mitsuba's sunsky (cpp/include/hybridgi/lights/sky.h, host tables
in cpp/include/hybridgi/lights/sky_tables.h)."""
import numpy as np

from ...errors import SceneError
from ..values import rgb
from .base import LightKernel, register, rotation


@register
class SunskyKernel(LightKernel):
    """Mitsuba's `sunsky`: the Hosek-Wilkie 2012 sky-dome model with the sun of their
    2013 solar radiance function, in Mitsuba 3's RGB units (cpp/include/hybridgi/lights/sky.h,
    docs/lights.md). The node's local +z is the zenith (Mitsuba's convention: rotate the
    node for a y-up scene); nothing arrives from below the horizon, and the whole light is
    black when the sun is below it. At most one environment per scene.

    sun_direction: towards the sun, in world space. turbidity in [1, 10]; albedo: the
    ground's, grey or RGB in [0, 1]; sun_scale, sky_scale: factors (0 turns a part off);
    sun_aperture: the sun's angular diameter in degrees, in (0, 90) (its irradiance is kept);
    sun_model: "limb_darkened" (Mitsuba's complex_sun) or "uniform" (a disk of the same
    mean radiance, Mitsuba's default)."""

    type_name, core_type, environment = "sunsky", "LIGHT_SKY", True
    schema = {"properties": {
        "sun_direction": {"$ref": "#/$defs/vec3"},
        "turbidity": {"type": "number", "minimum": 1, "maximum": 10, "x-expected": "a number in [1, 10]"},
        "albedo": {"x-expected": "a number or a list of 3 numbers (RGB) in [0, 1]",
                   "anyOf": [{"type": "number", "minimum": 0, "maximum": 1},
                             {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1},
                              "minItems": 3, "maxItems": 3}]},
        "sun_scale": {"type": "number", "minimum": 0, "x-expected": "a non-negative number"},
        "sky_scale": {"type": "number", "minimum": 0, "x-expected": "a non-negative number"},
        "sun_aperture": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 90,
                         "x-expected": "a number of degrees in (0, 90)"},
        "sun_model": {"enum": ["limb_darkened", "uniform"], "x-expected": "\"limb_darkened\" or \"uniform\""}},
        "required": ["sun_direction"]}
    SUN_MODELS = ("limb_darkened", "uniform")

    def __init__(self, sun_direction, turbidity: float = 3.0, albedo=0.3, sun_scale: float = 1.0,
                 sky_scale: float = 1.0, sun_aperture: float = 0.5358, sun_model: str = "limb_darkened"):
        d = np.asarray(sun_direction, dtype=np.float64).reshape(-1)
        if d.size != 3 or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
            raise SceneError(f"sunsky: sun_direction must be a non-zero 3-vector, got {sun_direction!r}")
        self.sun_direction = tuple(float(x) for x in d / np.linalg.norm(d))

        def number(name, v, lo, hi, lo_open=False, hi_open=False):
            ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and np.isfinite(v)
            ok = ok and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
            if not ok:
                rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
                raise SceneError(f"sunsky: {name} must be a number in {rng}, got {v!r}")
            return float(v)

        self.turbidity = number("turbidity", turbidity, 1, 10)
        self.sun_scale = number("sun_scale", sun_scale, 0, np.inf, hi_open=True)
        self.sky_scale = number("sky_scale", sky_scale, 0, np.inf, hi_open=True)
        self.sun_aperture = number("sun_aperture", sun_aperture, 0, 90, lo_open=True, hi_open=True)
        a = rgb(albedo, "sunsky albedo")
        if max(a) > 1:
            raise SceneError(f"sunsky: albedo must be in [0, 1], got {albedo!r}")
        self.albedo = a
        if sun_model not in self.SUN_MODELS:
            raise SceneError(f"sunsky: sun_model must be one of {', '.join(self.SUN_MODELS)}, got {sun_model!r}")
        self.sun_model = sun_model

    def fill(self, r, m, c):
        rot = rotation(m)
        r["ground_albedo"], r["to_world"] = self.albedo, rot.ravel()
        r["flags"] = c["LIGHT_SUN_UNIFORM"] if self.sun_model == "uniform" else 0
        r["turbidity"], r["sky_scale"], r["sun_scale"] = self.turbidity, self.sky_scale, self.sun_scale
        r["sun_direction"] = rot.T @ np.asarray(self.sun_direction)  # world -> the sky's frame (+z the zenith)
        r["sun_half_aperture"] = np.radians(0.5 * self.sun_aperture)

    def spec(self):
        return {"type": "sunsky", "sun_direction": list(self.sun_direction), "turbidity": self.turbidity,
                "albedo": list(self.albedo), "sun_scale": self.sun_scale, "sky_scale": self.sky_scale,
                "sun_aperture": self.sun_aperture, "sun_model": self.sun_model}
