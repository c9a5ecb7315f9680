"""Ray casting: primary rays and direct lighting, no secondary rays; writes the AOVs
(cpp/include/hybridgi/integrators/raycast.h)."""
from .base import IntegratorType, register


@register
class Raycast(IntegratorType):
    name = "raycast"
    doc = "primary rays + direct lighting (AOVs)"
