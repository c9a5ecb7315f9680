"""The closed set of BxDF components (paper §3.1.5), one module per type, each the Python
half of one C++ file in cpp/include/hybridgi/bsdfs/. A type registers itself with
`@register`; COMPONENT_TYPES is the registry everything else derives from (the scene graph's
checks, the storages' records, the JSON Schema, the importers' defaults)."""
from __future__ import annotations

from .base import COMPONENT_TYPES, component_type, register  # noqa: F401

# The order is the C++ tag order (bsdfs/component.h); tests check the two registries agree.
from . import (lambert, oren_nayar, ward, blinn, rough_conductor, rough_dielectric, mirror,  # noqa: E402,F401
               dielectric, conductor, plastic, rough_plastic, thin_dielectric)
