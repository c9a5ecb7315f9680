"""Whitted ray tracing: direct lighting and ideal reflection/refraction only
(cpp/include/hybridgi/integrators/whitted.h)."""
from .base import IntegratorType, register


@register
class Whitted(IntegratorType):
    name = "whitted"
    doc = "direct lighting + ideal reflection/refraction"
