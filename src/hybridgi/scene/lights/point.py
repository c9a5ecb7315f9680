"""An isotropic point light (cpp/include/hybridgi/lights/point.h)."""
from ..values import rgb
from .base import RGB, LightKernel, origin, register


@register
class PointLightKernel(LightKernel):
    """An isotropic point light at the node's origin; intensity in W/sr per RGB channel."""

    type_name, core_type = "point", "LIGHT_POINT"
    schema = {"properties": {"intensity": RGB}, "required": ["intensity"]}

    def __init__(self, intensity):
        self.intensity = rgb(intensity, "intensity")

    def fill(self, r, m, c):
        r["position"], r["intensity"] = origin(m), self.intensity

    def spec(self):
        return {"type": "point", "intensity": list(self.intensity)}
