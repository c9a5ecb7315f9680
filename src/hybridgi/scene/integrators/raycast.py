"""Ray casting: primary rays and direct lighting, no secondary rays; always records the AOVs; through media:
transmittance, the medium's emission and single scattering of the lights along the primary ray
(cpp/include/hybridgi/integrators/raycast.h, docs/integrators.md)."""
from .base import IntegratorType, register


@register
class Raycast(IntegratorType):
    name = "raycast"
    doc = "primary rays + direct lighting (AOVs)"
