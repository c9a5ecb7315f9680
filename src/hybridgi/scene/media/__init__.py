"""The closed set of participating media (issue #17), one module per type, each the Python half of
one C++ file in cpp/include/hybridgi/media/. A type registers itself with `@register`;
MEDIUM_TYPES is the registry `Medium` checks against. `pack_media` (_storage.py) writes the
MediumRecords (a header and the type's payload, `medium_record_dtype(type)`) and the float pool of
their grids that the core's media/ kernels read; media reach the scene through nodes' interior/exterior
and the camera (docs/media.md)."""
from __future__ import annotations

from .base import MEDIUM_TYPES, Medium, MediumType, medium_record_dtype, medium_type, record_dtype, register  # noqa: F401
from ._grids import majorant_grid  # noqa: F401
from ._storage import pack_media  # noqa: F401

from ..registry import core_tables, import_types, order_by_core

import_types(__name__, __path__)  # every module here is a type
order_by_core(MEDIUM_TYPES, core_tables()["media"])  # in C++ tag order (tests check they agree)
