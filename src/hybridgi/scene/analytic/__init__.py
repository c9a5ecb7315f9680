"""Non-triangle shape kernels (paper §3.1.3): objects the core intersects
directly, without triangulation. One module per kind; each kernel maps onto
one core shape type (cpp/include/hybridgi/shapes/<kind>.h).

A kernel describes its object in its own space through

- ``object_matrix()``: the 4x4 map from the core's canonical object (unit
  sphere, unit disk, ...) to the kernel's object space (e.g. centre and
  radius); the node's world transform is applied on top of it;
- ``params()``: up to 8 floats the core reads (ShapeRecord.p);
- ``data()``: optional float32 data (control points, grids, programs).

``schema``: its kernel object's JSON Schema (properties, required), from which
  loaders/schema.py derives the scene schema's block for the kind.

``SHAPE_TYPES`` maps scene-format type names to kernel classes;
``from_spec`` builds a kernel from a JSON-style dict with clear errors.
"""
from __future__ import annotations

from .base import SHAPE_TYPES, ShapeKernel, positive, register, vec3  # noqa: F401
from ..registry import import_types

import_types(__name__, __path__)  # every module here is a kind (one may register several: quadric.py)
