"""The closed set of BxDF components (paper §3.1.5), one module per type, each the Python
half of one C++ file in cpp/include/hybridgi/bsdfs/. A type registers itself with
`@register`; COMPONENT_TYPES is the registry everything else derives from (the scene graph's
checks, the storages' records, the JSON Schema, the importers' defaults)."""
from __future__ import annotations

from .base import COMPONENT_TYPES, component_type, register  # noqa: F401

from ..registry import core_tables, import_types, order_by_core

import_types(__name__, __path__)  # every module here is a type
order_by_core(COMPONENT_TYPES, core_tables()["components"])  # in C++ tag order (tests check they agree)
