"""The integrator registry and what every integrator type declares (see the package docstring)."""
from __future__ import annotations

from ..registry import lookup

INTEGRATOR_TYPES: dict = {}  # name -> IntegratorType instance, in C++ tag order (core/records.h)


def register(cls):
    INTEGRATOR_TYPES[cls.name] = cls()
    return cls


class IntegratorType:
    """name: the scene format's and the core's; doc: one line for menus and help; absorption:
    whether eq. 16's absorption event is on when the scene leaves `Integrator.absorption` unset
    (measured per integrator: docs/benchmarks.md, "Default termination")."""

    name = "abstract"
    doc = ""
    absorption = False

    def check_depth(self, max_depth: int) -> None:
        """Rules on the path depth this configuration renders with (Mitsuba's meaning: -1 unbounded)."""

    def check_camera(self, camera) -> None:
        """Rules on the camera this configuration renders with (checked before each pass)."""


def integrator_type(name: str) -> IntegratorType:
    return lookup(INTEGRATOR_TYPES, name, "integrator")
