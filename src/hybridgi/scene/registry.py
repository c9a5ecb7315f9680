"""What the closed sets' packages (bxdfs/, lights/, integrators/, analytic/, media/, phases/) share: a type is a
module of its package, found by listing the package (no import list to keep), and each registry
is ordered as the core's tag table (C++ HG_REGISTER lines), so menus, errors and the schema list
types in one stable order."""
from __future__ import annotations

import importlib
import pkgutil

from ..errors import SceneError


def import_types(package: str, path) -> None:
    """Import every module of `package` except its base; each registers its type(s)."""
    for m in sorted(pkgutil.iter_modules(path), key=lambda m: m.name):
        if m.name != "base" and not m.name.startswith("_"):
            importlib.import_module(f"{package}.{m.name}")


def lookup(registry: dict, name, what: str):
    """The type registered as `name`, or a SceneError listing the registered ones ("<what> type must be
    one of ..., got ..."). One lookup for the sets whose messages share that form."""
    t = registry.get(name) if isinstance(name, str) else None
    if t is None:
        raise SceneError(f"{what} type must be one of {', '.join(registry)}, got {name!r}")
    return t


def order_by_core(registry: dict, core: dict, core_name=lambda name, value: name) -> None:
    """Reorder `registry` (name -> type) in place by the core's tags (core: name -> tag); types the
    core does not know go last, by name (tests require every type to be known)."""
    def key(item):
        tag = core.get(core_name(*item))
        return (tag is None, tag if tag is not None else 0, item[0])
    items = sorted(registry.items(), key=key)
    registry.clear()
    registry.update(items)


def core_tables() -> dict:
    from .._core import record_layouts  # not `from .. import _core`: import-linter reads that as the facade
    return record_layouts()


def core_options() -> dict:
    """The renderer's named options, name lists in the core's order (cpp/src/bindings/options.h): filter,
    mis, sampler, light_selection, bvh_builder, bvh_update, bvh_traversal. Python checks user input
    against these; the core refuses any other name too."""
    return {k: tuple(v) for k, v in core_tables()["options"].items()}
