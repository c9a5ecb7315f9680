"""Built-in scenes, shipped as JSON package data."""
from __future__ import annotations

from pathlib import Path

from ..scene.graph import Scene

_DIR = Path(__file__).resolve().parent


def cornell_box() -> Scene:
    """The Cornell box exactly as `mitsuba.cornell_box()` defines it (same shapes, transforms,
    reflectances, emitter, camera; 256x256, path tracer max_depth 8)."""
    from ..loaders.json_scene import load_file
    return load_file(_DIR / "cornell_box.json")
