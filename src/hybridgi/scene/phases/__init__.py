"""The closed set of phase functions of participating media (issue #17), one module per type,
each the Python half of one C++ file in cpp/include/hybridgi/phase/. A type registers itself with
`@register`; PHASE_TYPES is the registry that `Phase` checks against and packs from."""
from __future__ import annotations

from .base import PHASE_TYPES, Phase, PhaseType, phase_type, register  # noqa: F401

from ..registry import core_tables, import_types, order_by_core

import_types(__name__, __path__)  # every module here is a type
order_by_core(PHASE_TYPES, core_tables()["phases"])  # in C++ tag order (tests check they agree)
