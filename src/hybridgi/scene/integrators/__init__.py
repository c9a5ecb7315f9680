"""The closed set of integrators: configurations of the paper's pipeline (§3, Fig. 1), one module
per type, each the Python half of one C++ file in cpp/include/hybridgi/integrators/. A type
registers itself with `@register`; INTEGRATOR_TYPES is what the scene graph's Integrator, the CLI,
the viewer and the schema list."""
from __future__ import annotations

from .base import INTEGRATOR_TYPES, IntegratorType, integrator_type, register  # noqa: F401

from ..registry import core_tables, import_types, order_by_core

import_types(__name__, __path__)  # every module here is a type
order_by_core(INTEGRATOR_TYPES, core_tables()["integrators"])  # C++ tag order: menus, errors, schema
