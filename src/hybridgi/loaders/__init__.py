"""Scene loaders, chosen by file extension. Each format is one module with a
`load_file(path, **options) -> Scene`; adding a format is one line here.

- .json: hybridgi's own format (docs/scene-format.md), json_scene.py
- .gltf, .glb: glTF 2.0, gltf.py
- .xml: Mitsuba 3 XML, the mitsuba/ package (also .serialized meshes, io/serialized.py)
"""
from __future__ import annotations

import importlib
from pathlib import Path

from ..errors import SceneError
from .json_scene import load_dict

# extension -> module in this package
FORMATS = {
    ".json": "json_scene",
    ".gltf": "gltf",  # glTF 2.0 (JSON + buffers); docs/scene-format.md "glTF 2.0"
    ".glb": "gltf",   # binary glTF 2.0
    ".xml": "mitsuba",  # Mitsuba 3 XML; docs/scene-format.md "Mitsuba 3 XML"
}


def load_file(path, **options):
    ext = Path(path).suffix.lower()
    module = FORMATS.get(ext)
    if module is None:
        known = ", ".join(sorted(FORMATS))
        raise SceneError(f"{path}: unknown scene format '{ext or '(none)'}' (expected one of: {known})")
    return importlib.import_module(f".{module}", __name__).load_file(path, **options)


__all__ = ["FORMATS", "load_dict", "load_file"]
