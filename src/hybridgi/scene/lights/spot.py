"""Mitsuba's spot light (cpp/include/hybridgi/lights/spot.h)."""
import numpy as np

from ...errors import SceneError
from ..values import rgb
from .base import RGB, LightKernel, axis, origin, register

_ANGLE = {"type": "number", "exclusiveMinimum": 0, "maximum": 180, "x-expected": "an angle in degrees in (0, 180]"}


@register
class SpotLightKernel(LightKernel):
    """Mitsuba's `spot`: intensity I (W/sr) along the node's local +z axis from its
    origin, full inside `beam_width`, falling off linearly in angle to 0 at
    `cutoff_angle` (degrees; beam_width defaults to 3/4 of the cutoff, as Mitsuba)."""

    type_name, core_type = "spot", "LIGHT_SPOT"
    schema = {"properties": {"intensity": RGB, "cutoff_angle": _ANGLE, "beam_width": _ANGLE},
              "required": ["intensity"]}

    def __init__(self, intensity, cutoff_angle: float = 20.0, beam_width: float | None = None):
        self.intensity = rgb(intensity, "spot intensity")
        beam = 0.75 * cutoff_angle if beam_width is None else beam_width
        if not (0 < cutoff_angle <= 180) or not (0 <= beam <= cutoff_angle):
            raise SceneError(f"spot light: need 0 < cutoff_angle <= 180 and 0 <= beam_width <= cutoff_angle "
                             f"(degrees), got {cutoff_angle}, {beam}")
        self.cutoff_angle, self.beam_width = float(cutoff_angle), float(beam)

    def fill(self, r, m, c):
        r["position"], r["axis"], r["intensity"] = origin(m), axis(m), self.intensity
        r["cutoff"], r["beam"] = np.radians(self.cutoff_angle), np.radians(self.beam_width)
        r["cos_cutoff"] = np.cos(np.radians(self.cutoff_angle))

    def spec(self):
        return {"type": "spot", "intensity": list(self.intensity), "cutoff_angle": self.cutoff_angle,
                "beam_width": self.beam_width}
