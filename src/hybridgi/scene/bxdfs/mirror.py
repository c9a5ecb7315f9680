"""Ideal mirror (bsdfs/mirror.h): a delta lobe, no parameters."""
from . import register
from ._base import ComponentType


@register
class Mirror(ComponentType):
    name = "mirror"
    delta = True
