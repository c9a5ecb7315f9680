"""Mitsuba 3 XML scene importer (docs/scene-format.md, section "Mitsuba 3 XML").

    scene = hybridgi.load_file("cbox.xml", params={"spp": 64}, lenient=False)

Two stages, like the JSON loader:

1. `reader.Reader` turns the XML files (xml.py keeps each element's file and line) into a tree of
   objects with named properties, with Mitsuba's parser rules.
2. `builder.Builder` maps the objects onto hybridgi's scene graph, each through the translator
   registered for its (kind, type) (registry.py): shapes.py, bsdfs.py, textures.py, emitters.py,
   sensors.py (sensors, films, rfilters, samplers) and integrators.py. Adding a plugin is one
   `@translator(kind, type)` function in the module of its kind; what hybridgi supports, and the
   error that lists it, follow from the registry.

Mitsuba's rules that the mapping follows are each checked against Mitsuba 3.9.1 and written next to
the code that follows them. Mesh files are found relative to the main scene file's folder (so
`fragments/shapes.xml` in the Cornell box names `meshes/...` relative to `cbox/`), then `<path>`
folders, then the naming file's own folder.
"""
from __future__ import annotations

from pathlib import Path

from ...scene.graph import Scene
from . import bsdfs, emitters, integrators, media, sensors, shapes, textures  # noqa: F401 - they register translators
from .builder import Builder
from .reader import Reader
from .registry import PLUGINS, TRANSLATORS, UnsupportedError, supported, translator


def load_file(path, params: dict | None = None, lenient: bool = False) -> Scene:
    """Load a Mitsuba 3 XML scene. `params` override the file's `<default>`s ($name substitution);
    `lenient` turns 'not supported yet' errors into warnings and skips those elements."""
    path = Path(path)
    reader = Reader(path, params or {})
    root = reader.read()
    return Builder(reader, root, lenient).build()


__all__ = ["PLUGINS", "TRANSLATORS", "UnsupportedError", "load_file", "supported", "translator"]
