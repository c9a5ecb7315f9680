"""Mitsuba's constant environment (cpp/include/hybridgi/lights/constant.h)."""
from ..values import rgb
from .base import RGB, LightKernel, register


@register
class ConstantLightKernel(LightKernel):
    """Mitsuba's `constant`: radiance L (W/(m^2 sr)) arriving from every direction
    at infinity (the node's transform does not matter). At most one per scene."""

    type_name, core_type, environment = "constant", "LIGHT_CONSTANT", True
    schema = {"properties": {"radiance": RGB}, "required": ["radiance"]}

    def __init__(self, radiance):
        self.radiance = rgb(radiance, "constant environment radiance")

    def fill(self, r, m, c):
        r["radiance"] = self.radiance

    def spec(self):
        return {"type": "constant", "radiance": list(self.radiance)}
