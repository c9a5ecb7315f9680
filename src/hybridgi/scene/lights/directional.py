"""Mitsuba's directional light (cpp/include/hybridgi/lights/directional.h)."""
from ..values import rgb
from .base import RGB, LightKernel, axis, register


@register
class DirectionalLightKernel(LightKernel):
    """Mitsuba's `directional`: parallel light of irradiance E (W/m^2) travelling
    along the node's local +z axis, from infinitely far."""

    type_name, core_type = "directional", "LIGHT_DIRECTIONAL"
    schema = {"properties": {"irradiance": RGB}, "required": ["irradiance"]}

    def __init__(self, irradiance):
        self.irradiance = rgb(irradiance, "directional irradiance")

    def fill(self, r, m, c):
        r["direction"], r["irradiance"] = axis(m), self.irradiance

    def spec(self):
        return {"type": "directional", "irradiance": list(self.irradiance)}
