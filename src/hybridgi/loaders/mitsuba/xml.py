"""Mitsuba scene files as XML elements that keep their file, line and column (for the error messages).

Parsing uses the standard library's expat (`xml.parsers.expat`, what `xml.etree` runs on) directly.
defusedxml is not needed: the parser refuses entity declarations (the only way to build
entity-expansion bombs), expat fetches no external entities without a handler, and scene files have
no DTD. Malformed XML gives "<file>:<line>:<column>: malformed XML: ...".
"""
from __future__ import annotations

from pathlib import Path
from xml.parsers import expat

from ...errors import SceneError
from ...codecs.files import read_bytes
from .registry import PLUGINS

OBJECT_TAGS = set(PLUGINS) | {"scene"}


class XElement:
    """One XML element: tag, attributes (dict, in document order), children, and where it is."""

    __slots__ = ("tag", "attrs", "children", "file", "line", "col", "path")

    def __init__(self, tag, attrs, file, line, col, path):
        self.tag, self.attrs, self.children = tag, dict(attrs), []
        self.file, self.line, self.col, self.path = file, line, col, path

    @property
    def loc(self) -> str:
        return f"{self.file}:{self.line}"

    def desc(self) -> str:
        a = self.attrs
        if self.tag in OBJECT_TAGS or (self.tag == "spectrum" and "type" in a):
            return f"{self.tag} type '{a.get('type', '?')}'" if "type" in a else f"<{self.tag}>"
        if "name" in a:
            return f'<{self.tag} name="{a["name"]}">'
        return f"<{self.tag}>"


class _NoEntities(Exception):
    pass


def parse_xml(path: Path, display: str) -> XElement:
    """Parse one XML file into XElement elements (line and column per element)."""
    data = read_bytes(path, "scene file", display)
    p = expat.ParserCreate()
    stack: list[XElement] = []
    root: list[XElement] = []

    def start(tag, attrs):
        x = XElement(tag, attrs, display, p.CurrentLineNumber, p.CurrentColumnNumber + 1, path)
        (stack[-1].children if stack else root).append(x)
        stack.append(x)

    def end(tag):
        stack.pop()

    def entity(name, *args):
        raise _NoEntities(name)

    p.StartElementHandler, p.EndElementHandler, p.EntityDeclHandler = start, end, entity
    try:
        p.Parse(data, True)
    except expat.ExpatError as e:
        raise SceneError(f"{display}:{e.lineno}:{e.offset + 1}: malformed XML: {expat.ErrorString(e.code)}") from None
    except _NoEntities as e:
        raise SceneError(f"{display}:{p.CurrentLineNumber}:{p.CurrentColumnNumber + 1}: XML entity declarations "
                         f"are not allowed (entity '{e}')") from None
    return root[0]

