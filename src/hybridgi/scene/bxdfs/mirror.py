"""Ideal mirror (bsdfs/mirror.h): a delta lobe, no parameters."""
from .base import register, ComponentType


@register
class Mirror(ComponentType):
    name = "mirror"
    delta = True
