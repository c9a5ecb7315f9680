"""glTF 2.0 containers: the JSON document and GLB chunks, buffers (files, data: URIs, the BIN chunk),
buffer views and accessors decoded with NumPy (interleaved, normalized, sparse), each error naming the
file and the glTF JSON path. `Buffers` is a part of gltf._Importer (its `field`, `index`, `top` and
`fail` read the JSON)."""
from __future__ import annotations

import base64
import binascii
import re
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..errors import SceneError

# componentType -> (little-endian NumPy dtype, name, max for normalized integers)
_COMPONENTS = {
    5120: ("i1", "BYTE", 127.0),
    5121: ("u1", "UNSIGNED_BYTE", 255.0),
    5122: ("<i2", "SHORT", 32767.0),
    5123: ("<u2", "UNSIGNED_SHORT", 65535.0),
    5125: ("<u4", "UNSIGNED_INT", None),
    5126: ("<f4", "FLOAT", None),
}
_TYPES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
_FLOAT = 5126
_INT_ATTR = (5120, 5121, 5122, 5123)


def _ct(c) -> str:
    return f"{c} ({_COMPONENTS[c][1]})" if c in _COMPONENTS else str(c)


def parse_container(data: bytes, src: str, ext: str = ".gltf"):
    """(JSON document, BIN chunk or None) of a .gltf text or a .glb file (detected by its magic)."""
    from .json_scene import parse_json  # rejects NaN/Infinity and duplicate keys, reports line/column

    if data[:4] == _GLB_MAGIC:
        (text, bin_chunk), where = _glb_chunks(data, src), f"{src}: GLB JSON chunk"
    elif ext == ".glb":
        raise SceneError(f"{src}: GLB header: expected the magic bytes 'glTF' of a binary glTF file, "
                         f"got {bytes(data[:4])!r}")
    else:
        text, bin_chunk, where = data, None, src
    try:
        s = bytes(text).decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise SceneError(f"{where}: not UTF-8 text at byte {e.start}; expected glTF JSON") from None
    doc = parse_json(s, where)
    if not isinstance(doc, dict):
        raise SceneError(f"{where}: $: expected a JSON object (a glTF document), got {type(doc).__name__}")
    return doc, bin_chunk


def _glb_chunks(data: bytes, src: str):
    if len(data) < 12:
        raise SceneError(f"{src}: GLB header: the file has {len(data)} bytes; the header alone needs 12")
    _, version, length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise SceneError(f"{src}: GLB header: container version {version}; expected 2 (glTF 2.0)")
    if length > len(data):
        raise SceneError(f"{src}: GLB header: declares {length} bytes but the file has {len(data)} (truncated?)")
    if length < 12:
        raise SceneError(f"{src}: GLB header: declares a length of {length} bytes; expected at least 12")
    view = memoryview(data)[:length]
    chunks, pos = [], 12
    while pos < length:
        k = len(chunks)
        if pos + 8 > length:
            raise SceneError(f"{src}: GLB chunk {k} at byte {pos}: truncated chunk header "
                             f"({length - pos} of 8 bytes)")
        clen, ctype = struct.unpack_from("<II", view, pos)
        if pos + 8 + clen > length:
            raise SceneError(f"{src}: GLB chunk {k} at byte {pos}: chunk length {clen} runs past the end of "
                             f"the file ({length} bytes; truncated?)")
        chunks.append((ctype, view[pos + 8:pos + 8 + clen]))
        pos += 8 + clen
    if not chunks or chunks[0][0] != _CHUNK_JSON:
        raise SceneError(f"{src}: GLB chunk 0: expected the JSON chunk (type 0x4E4F534A) first")
    text = bytes(chunks[0][1]).rstrip(b" \x00")  # padding: spaces (some writers use zeros)
    bin_chunk = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _CHUNK_BIN else None
    return text, bin_chunk


class Buffers:
    """Accessors, buffer views and buffers of a glTF document, decoded once each."""

    def attribute(self, attrs, sem, ap, types, comps, why, count=None, normalized=None):
        a = self.accessor_of(attrs, sem, ap, types, comps, why, normalized=normalized)
        p = f"{ap}.{sem}"
        if count is not None and len(a) != count:
            self.fail(p, f"accessor {attrs[sem]} has {len(a)} elements; expected {count}, one per POSITION vertex")
        bad = ~np.isfinite(a)
        if bad.any():
            self.fail(p, f"accessor {attrs[sem]} contains NaN or infinity (first at element "
                      f"{np.nonzero(bad.any(axis=1))[0][0]}); expected finite numbers")
        return a

    def accessor_of(self, o, key, path, types, comps, why, normalized=None) -> np.ndarray:
        """Decode the accessor o[key], after checking its type and componentType for this use."""
        i = self.index(o, key, path, "accessors")
        p, acc, ap = f"{path}.{key}", self.top("accessors")[i], f"$.accessors[{i}]"
        t = self.field(acc, "type", ap, "str")
        c = self.field(acc, "componentType", ap, "int")
        if c not in _COMPONENTS:
            self.fail(f"{ap}.componentType", f"expected one of {', '.join(_ct(x) for x in _COMPONENTS)}, got {c}")
        if t not in types:
            self.fail(p, f"accessor {i} has type {t!r}; expected {' or '.join(map(repr, types))}")
        if c not in comps:
            self.fail(p, f"accessor {i} has componentType {_ct(c)}; expected {' or '.join(_ct(x) for x in comps)}"
                      + (f" ({why})" if why and c in _COMPONENTS and c != 5125 else ""))
        norm = self.field(acc, "normalized", ap, "bool", False)
        if normalized is not None and c != _FLOAT and norm != normalized:
            self.fail(p, f"accessor {i} has normalized={str(norm).lower()}; expected "
                      f"{str(normalized).lower()} for componentType {_ct(c)} here")
        raw = self.accessor(i)
        if c == _FLOAT:
            return raw.astype(np.float64)
        if key == "indices":
            return raw
        if not norm:
            return raw.astype(np.float64)
        r = raw.astype(np.float64) / _COMPONENTS[c][2]
        return np.maximum(r, -1.0) if c in (5120, 5122) else r

    def accessor(self, i) -> np.ndarray:
        """The raw (count, components) array of accessor i (sparse substitution applied), cached."""
        if i in self.accessors:
            return self.accessors[i]
        acc, ap = self.top("accessors")[i], f"$.accessors[{i}]"
        c = self.field(acc, "componentType", ap, "int")
        t = self.field(acc, "type", ap, "str")
        if t not in _TYPES:
            self.fail(f"{ap}.type", f"expected one of {', '.join(_TYPES)}, got {t!r}")
        if t.startswith("MAT"):
            self.fail(f"{ap}.type", f"matrix accessors ({t}) are not used by this importer")
        count = self.field(acc, "count", ap, "int", lo=1)
        norm = self.field(acc, "normalized", ap, "bool", False)
        if norm and c in (5125, _FLOAT):
            self.fail(f"{ap}.normalized", f"true is not allowed with componentType {_ct(c)}")
        n, dt = _TYPES[t], np.dtype(_COMPONENTS[c][0])
        if "bufferView" in acc:
            bv = self.index(acc, "bufferView", ap, "bufferViews")
            view, stride = self.buffer_view(bv)
            off = self.field(acc, "byteOffset", ap, "int", 0, lo=0)
            elem = n * dt.itemsize
            if stride is not None and stride < elem:
                self.fail(f"$.bufferViews[{bv}].byteStride", f"byteStride {stride} is smaller than one element "
                          f"of accessor {i} ({t} of {_COMPONENTS[c][1]}: {elem} bytes)")
            start = off + self.field(self.top("bufferViews")[bv], "byteOffset", f"$.bufferViews[{bv}]", "int", 0)
            if start % dt.itemsize:
                self.fail(f"{ap}.byteOffset", f"the accessor starts at byte {start} of its buffer (bufferView "
                          f"{bv} byteOffset + accessor byteOffset); expected a multiple of {dt.itemsize}, the "
                          f"size of {_COMPONENTS[c][1]}")
            a = self._read(view, off, count, n, dt, stride or elem, ap, f"bufferView {bv}")
        else:
            a = np.zeros((count, n), dt)  # all zeros (sparse values may follow)
        if "sparse" in acc:
            self._sparse(acc["sparse"], a, count, n, dt, f"{ap}.sparse")
        self.accessors[i] = a
        return a

    def _read(self, view, off, count, n, dt, stride, ap, what) -> np.ndarray:
        need = off + stride * (count - 1) + n * dt.itemsize
        if need > len(view):
            self.fail(ap, f"reads bytes {off}..{need} of {what}, which has {len(view)} bytes; expected count, "
                      f"byteOffset and byteStride to stay inside it")
        return np.ndarray((count, n), dt, buffer=view, offset=off, strides=(stride, dt.itemsize)).copy()

    def _sparse(self, sp, a, count, n, dt, spp):
        if not isinstance(sp, dict):
            self.fail(spp, f"expected an object, got {_short(sp)}")
        sc = self.field(sp, "count", spp, "int", lo=1, hi=count)
        ind = self.field(sp, "indices", spp, "object")
        ip = f"{spp}.indices"
        ic = self.field(ind, "componentType", ip, "int")
        if ic not in (5121, 5123, 5125):
            self.fail(f"{ip}.componentType", f"expected 5121 (UNSIGNED_BYTE), 5123 (UNSIGNED_SHORT) or "
                      f"5125 (UNSIGNED_INT), got {_ct(ic)}")
        bv = self.index(ind, "bufferView", ip, "bufferViews")
        idt = np.dtype(_COMPONENTS[ic][0])
        idx = self._read(self.buffer_view(bv)[0], self.field(ind, "byteOffset", ip, "int", 0, lo=0), sc, 1, idt,
                         idt.itemsize, ip, f"bufferView {bv}").reshape(-1).astype(np.int64)
        if np.any(np.diff(idx) <= 0):
            self.fail(ip, "sparse indices are not strictly increasing")
        if idx[-1] >= count:
            self.fail(ip, f"sparse index {idx[-1]} is out of range: the accessor has {count} elements")
        val = self.field(sp, "values", spp, "object")
        vp = f"{spp}.values"
        bv = self.index(val, "bufferView", vp, "bufferViews")
        a[idx] = self._read(self.buffer_view(bv)[0], self.field(val, "byteOffset", vp, "int", 0, lo=0), sc, n, dt,
                            n * dt.itemsize, vp, f"bufferView {bv}")

    def buffer_view(self, j):
        if j in self.views:
            return self.views[j]
        bv, p = self.top("bufferViews")[j], f"$.bufferViews[{j}]"
        b = self.index(bv, "buffer", p, "buffers")
        data = self.buffer(b)
        off = self.field(bv, "byteOffset", p, "int", 0, lo=0)
        length = self.field(bv, "byteLength", p, "int", lo=1)
        stride = self.field(bv, "byteStride", p, "int", None, lo=4, hi=252)
        if stride is not None and stride % 4:
            self.fail(f"{p}.byteStride", f"expected a multiple of 4 in 4..252, got {stride}")
        if off + length > len(data):
            self.fail(p, f"byteOffset + byteLength = {off + length} is past the end of buffer {b} "
                      f"({len(data)} bytes)")
        self.views[j] = (data[off:off + length], stride)
        return self.views[j]

    def buffer(self, b) -> memoryview:
        if b in self.buffers:
            return self.buffers[b]
        buf, p = self.top("buffers")[b], f"$.buffers[{b}]"
        length = self.field(buf, "byteLength", p, "int", lo=1)
        uri = self.field(buf, "uri", p, "str", None)
        if uri is None:
            if self.bin is None or b != 0:
                self.fail(p, "has no uri; expected one (only buffer 0 of a .glb file may omit it, "
                          "to use the GLB BIN chunk)" + ("" if self.bin is not None or b != 0 else
                                                         ", but this file has no BIN chunk"))
            data, what = self.bin, "the GLB BIN chunk"
        elif uri.startswith("data:"):
            data, what = self.data_uri(uri, f"{p}.uri")[0], "the data: URI"
        else:
            f = self.resolve(uri, f"{p}.uri")
            data, err = _read_bytes(f)
            if err is not None:
                self.fail(f"{p}.uri", f"buffer file not found: {f}" if err == "missing"
                          else f"cannot read buffer file {f} ({err})")
            what = f"buffer file {f.name}"
        if len(data) < length:
            self.fail(f"{p}.byteLength", f"is {length} but {what} has only {len(data)} bytes")
        self.buffers[b] = memoryview(data)[:length]
        return self.buffers[b]

    def data_uri(self, uri, p):
        """(bytes, media type) of a base64 data: URI."""
        head, sep, payload = uri.partition(",")
        if not sep or not head.endswith(";base64"):
            self.fail(p, f"expected a base64 data: URI ('data:<type>;base64,...'), got {_short(uri)}")
        try:
            return base64.b64decode(payload, validate=True), head[5:-7]
        except (binascii.Error, ValueError) as e:
            err = str(e)
        self.fail(p, f"invalid base64 data in the data: URI ({err})")

    def resolve(self, uri, p) -> Path:
        if re.match(r"[A-Za-z][A-Za-z0-9+.-]*:", uri) and not re.match(r"[A-Za-z]:[\\/]", uri):
            self.fail(p, f"unsupported URI {_short(uri)}: expected a relative file path or a data: URI")
        return self.base / unquote(uri)


def _read_bytes(f: Path):
    """(bytes, None) or (None, "missing" | reason), so that errors are raised outside `except`
    (no chained library traceback)."""
    try:
        return f.read_bytes(), None
    except FileNotFoundError:
        return None, "missing"
    except OSError as e:
        return None, e.strerror or str(e)


def _short(v) -> str:
    import json
    try:
        s = json.dumps(v)
    except (TypeError, ValueError):
        s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."
