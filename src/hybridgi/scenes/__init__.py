"""Built-in scenes, shipped as JSON package data (with the files they use; see LICENSE.md)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..scene.graph import Scene

_DIR = Path(__file__).resolve().parent


def cornell_box() -> Scene:
    """The Cornell box exactly as `mitsuba.cornell_box()` defines it (same shapes, transforms,
    reflectances, emitter, camera; 256x256, path tracer max_depth 8)."""
    from ..loaders.json_scene import load_file
    return load_file(_DIR / "cornell_box.json")


def fig8(light: str = "down") -> Scene:
    """The setup of the paper's Fig. 8 (§4.3): a room with spheres (analytic), a quaternion Julia
    set (distance-estimated) and a triangle mesh (Spot), lit by a one-sided area light below the
    ceiling. light='down': the light faces the objects; light='up': it faces the ceiling, so the
    objects receive only indirect light. Path traced (max_depth 12), 320x320."""
    if light not in ("down", "up"):
        raise SceneError(f"fig8 light: expected 'down' or 'up', got {light!r}")
    from ..loaders.json_scene import load_file
    scene = load_file(_DIR / "fig8_room.json")
    scene.name = f"fig8-{light}"
    if light == "up":  # the same lamp turned over: a half turn about its own x axis
        lamp = scene.find("light")
        scene.set_transform(lamp, lamp.transform @ np.diag([1.0, -1.0, -1.0, 1.0]))
    return scene


def smoke_room() -> Scene:
    """The paper's "clouds of smoke in a room" (§1): the Cornell box with a heterogeneous smoke plume
    (smoke_room.vol, 40^3, made by scripts/make_smoke_grid.py; sigma_t up to 12, albedo 0.85, HG g = 0.4)
    inside a null-bounded box, lit by the room's light, the camera outside the smoke. volpath,
    max_depth 8, 256x256."""
    from ..loaders.json_scene import load_file
    scene = load_file(_DIR / "smoke_room.json")
    scene.name = "smoke-room"
    return scene


def aquarium() -> Scene:
    """The paper's "water in a transparent aquarium" (§1): a closed glass tank (dielectric walls 0.02
    thick, eta 1.5) filled with slightly blue, absorbing and scattering water (homogeneous, HG g = 0.6,
    behind a water-glass interface of eta 1.33 / 1.5) holding an analytic sphere and a mesh (Spot), on a
    table in a room lit by a ceiling light, the camera outside. volpath, max_depth 16, 256x256."""
    from ..loaders.json_scene import load_file
    scene = load_file(_DIR / "aquarium.json")
    scene.name = "aquarium"
    return scene


# Names the CLI accepts in place of a scene file (`hybridgi render fig8-up`).
BUILTIN = {"cornell-box": cornell_box, "fig8-down": lambda: fig8("down"), "fig8-up": lambda: fig8("up"),
           "smoke-room": smoke_room, "aquarium": aquarium}
