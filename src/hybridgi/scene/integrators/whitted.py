"""Whitted ray tracing: direct lighting and ideal reflection/refraction only; through media each
segment of the chain as raycast's primary ray (cpp/include/hybridgi/integrators/whitted.h)."""
from .base import IntegratorType, register


@register
class Whitted(IntegratorType):
    name = "whitted"
    doc = "direct lighting + ideal reflection/refraction"
