"""The closed set of BxDF components (paper §3.1.5), one module per type, each the Python
half of one C++ file in cpp/include/hybridgi/bsdfs/. A type registers itself with
`@register`; COMPONENT_TYPES is the registry everything else derives from (the scene graph's
checks, the storages' records, the JSON Schema, the importers' defaults)."""
from __future__ import annotations

from ...errors import SceneError

COMPONENT_TYPES: dict = {}  # name -> ComponentType instance, in registration (= C++ tag) order


def register(cls):
    COMPONENT_TYPES[cls.name] = cls()
    return cls


def component_type(name: str):
    t = COMPONENT_TYPES.get(name)
    if t is None:
        raise SceneError(f"component type '{name}' is unknown (expected one of: {', '.join(COMPONENT_TYPES)})")
    return t


# The order is the C++ tag order (bsdfs/component.h); tests check the two registries agree.
from . import (lambert, oren_nayar, ward, blinn, rough_conductor, rough_dielectric, mirror,  # noqa: E402,F401
               dielectric, conductor, plastic, rough_plastic, thin_dielectric)
