"""Mitsuba scene files as XML elements that keep their file, line and column (for the error messages).

Parsing: defusedxml's SAX driver over the standard library's expat (`defusedxml.expatreader`), so an
entity declaration (the only way to build an entity-expansion bomb such as "billion laughs", and to
name an external file, XXE) is refused where it is declared, and no external entity or DTD is ever
fetched. Scene files need neither. Malformed XML gives "<file>:<line>:<column>: malformed XML: ...";
include loops are found by reader.py (an error naming the chain of files).
"""
from __future__ import annotations

import io
from pathlib import Path
from xml.sax import SAXParseException
from xml.sax.handler import ContentHandler, feature_external_ges, feature_external_pes

from defusedxml import DTDForbidden, EntitiesForbidden, ExternalReferenceForbidden
from defusedxml.expatreader import DefusedExpatParser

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


class _Builder(ContentHandler):
    """SAX events -> XElement tree, each element with the line and column of its start tag."""

    def __init__(self, display, path):
        super().__init__()
        self.display, self.path, self.stack, self.root, self.loc = display, path, [], [], None

    def setDocumentLocator(self, locator):
        self.loc = locator

    def startElement(self, name, attrs):
        x = XElement(name, attrs.items(), self.display, self.loc.getLineNumber(), self.loc.getColumnNumber() + 1,
                     self.path)
        (self.stack[-1].children if self.stack else self.root).append(x)
        self.stack.append(x)

    def endElement(self, name):
        self.stack.pop()


def parse_xml(path: Path, display: str) -> XElement:
    """Parse one XML file into XElement elements (line and column per element)."""
    data = read_bytes(path, "scene file", display)
    b = _Builder(display, path)
    p = DefusedExpatParser(forbid_dtd=False, forbid_entities=True, forbid_external=True)
    p.setFeature(feature_external_ges, False)
    p.setFeature(feature_external_pes, False)
    p.setContentHandler(b)

    def where():
        return f"{display}:{b.loc.getLineNumber()}:{b.loc.getColumnNumber() + 1}" if b.loc else display

    try:
        p.parse(io.BytesIO(data))
    except SAXParseException as e:
        raise SceneError(f"{display}:{e.getLineNumber()}:{e.getColumnNumber() + 1}: malformed XML: "
                         f"{e.getMessage()}") from None
    except EntitiesForbidden as e:
        what = f"external entity '{e.name}' (system id {e.sysid!r})" if e.sysid else f"entity '{e.name}'"
        raise SceneError(f"{where()}: XML entity declarations are not allowed ({what})") from None
    except ExternalReferenceForbidden as e:
        raise SceneError(f"{where()}: XML external references are not allowed (system id {e.sysid!r})") from None
    except DTDForbidden as e:  # (not raised with forbid_dtd=False; kept so a change of that setting stays one line)
        raise SceneError(f"{where()}: XML document type declarations are not allowed ('{e.name}')") from None
    if not b.root:
        raise SceneError(f"{display}: no root element")
    return b.root[0]
