"""Lambertian reflection (cpp/include/hybridgi/bsdfs/lambert.h): no parameters; the
component weight is the albedo."""
from . import register
from ._base import ComponentType


@register
class Lambert(ComponentType):
    name = "lambert"
