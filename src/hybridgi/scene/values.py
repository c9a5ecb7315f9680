"""Value checks shared by the scene's type declarations (BxDF components, lights,
integrators): each returns the normalised value or raises SceneError naming `what`."""
from __future__ import annotations

import numpy as np

from ..errors import SceneError


def rgb(v, what) -> tuple:
    """A non-negative RGB triple; one number means grey."""
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.size == 1:
        a = np.repeat(a, 3)
    if a.size != 3 or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise SceneError(f"{what}: expected a non-negative RGB triple, got {v!r}")
    return tuple(float(x) for x in a)


def is_bool(v) -> bool:
    return isinstance(v, (bool, np.bool_))


def quoted(names) -> str:
    """'a', 'b' or 'c': a list of names for messages."""
    q = [f"'{n}'" for n in names]
    return q[0] if len(q) == 1 else ", ".join(q[:-1]) + " or " + q[-1]


def choice(value, names, what):
    """`value` if it is one of `names`, else a SceneError naming `what` and the names."""
    if not isinstance(value, str) or value not in names:
        raise SceneError(f"{what} must be {quoted(names)}, got {value!r}")
    return value
