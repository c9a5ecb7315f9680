"""Volumetric path tracing: delta tracking with spectral MIS, NEE through null boundaries and media,
phase sampling (cpp/include/hybridgi/integrators/volpath.h; pbrt-v4 VolPathIntegrator). On surfaces
without media it estimates what `path` does."""
from .base import IntegratorType, register


@register
class Volpath(IntegratorType):
    name = "volpath"
    doc = "volumetric path tracing (participating media, null boundaries)"
