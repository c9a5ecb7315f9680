"""Moved to hybridgi.codecs.files; this re-export remains while loaders/gltf.py and loaders/mitsuba_xml.py
(restructured elsewhere) import it from here. Remove it once they import hybridgi.codecs.files."""
from ..codecs.files import read_bytes  # noqa: F401
