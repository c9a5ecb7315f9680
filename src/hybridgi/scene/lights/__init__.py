"""The closed set of lights that are kernels of their own (point, spot, directional and the
environments), one module per type, each the Python half of one C++ file in
cpp/include/hybridgi/lights/. Area lights are emitters on geometry (graph.AreaEmitter on a mesh or
a shape), not kernels. A type registers itself with `@register`; LIGHT_TYPES is the registry the
storages, the JSON reader and writer and the schema derive from."""
from __future__ import annotations

from .base import (LIGHT_TYPES, RGB, LightFields, LightKernel, light_record, new_light_record,  # noqa: F401
                   register, rotation)

from ..registry import core_tables, import_types, order_by_core

import_types(__name__, __path__)  # every module here is a type
# in the core's tag order (its constant LIGHT_<NAME> names the type)
order_by_core(LIGHT_TYPES, core_tables()["constants"], lambda name, cls: cls.core_type)
