"""Lambertian reflection (cpp/include/hybridgi/bsdfs/lambert.h): no parameters; the
component weight is the albedo."""
from .base import register, ComponentType


@register
class Lambert(ComponentType):
    name = "lambert"
