"""The closed set of integrators: configurations of the paper's pipeline (§3, Fig. 1), one module
per type, each the Python half of one C++ file in cpp/include/hybridgi/integrators/. A type
registers itself with `@register`; INTEGRATOR_TYPES is what the scene graph's Integrator, the CLI,
the viewer and the schema list."""
from __future__ import annotations

from .base import INTEGRATOR_TYPES, IntegratorType, integrator_type, register  # noqa: F401

from . import raycast, whitted, path, bdpt  # noqa: E402,F401  (register, in tag order)
