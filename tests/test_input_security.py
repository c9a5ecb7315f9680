"""Hostile input files (issue #20, "Security of inputs"; docs/reliability.md, "Input security"): XML external
entities and entity-expansion bombs, include loops, pickles inside .npz/.npy files, and headers that claim
more data than the file holds. Every case must end in a one-line HybridGIError naming the file."""
import re
import socket
from pathlib import Path

import numpy as np
import pytest

import hybridgi
from hybridgi.errors import HybridGIError, SceneError

SRC = Path(hybridgi.__file__).resolve().parent

SCENE_TAIL = '<shape type="rectangle"/></scene>'


def _one_line(e):
    msg = str(e.value)
    assert "\n" not in msg and msg, msg
    return msg


# --------------------------------------------------------------------------- XML
def test_xxe_cannot_read_a_local_file(tmp_path):
    secret = Path("/etc/hostname")
    content = secret.read_text().strip() if secret.is_file() else socket.gethostname()
    p = tmp_path / "xxe.xml"
    p.write_text('<?xml version="1.0"?>\n<!DOCTYPE scene [\n  <!ENTITY h SYSTEM "file:///etc/hostname">\n]>\n'
                 '<scene version="3.0.0"><shape type="rectangle" id="&h;"/></scene>')
    with pytest.raises(SceneError) as e:
        hybridgi.load_file(p)
    msg = _one_line(e)
    assert msg.startswith(f"{p}:3:") and "entity declarations are not allowed" in msg and "file:///etc/hostname" in msg
    assert content not in msg.replace("file:///etc/hostname", "")


def test_parameter_entity_and_external_dtd_are_not_fetched(tmp_path):
    # the external DTD defines the entity the document uses: were it fetched, &x; would expand
    (tmp_path / "evil.dtd").write_text('<!ENTITY x "EXPANDED-FROM-DTD">')
    p = tmp_path / "dtd.xml"
    p.write_text(f'<!DOCTYPE scene SYSTEM "{(tmp_path / "evil.dtd").as_uri()}">\n'
                 f'<scene version="3.0.0"><shape type="rectangle" id="&x;"/></scene>')
    with pytest.raises(SceneError) as e:
        hybridgi.load_file(p)
    msg = _one_line(e)
    assert msg.startswith(f"{p}:1:") and "XML external references are not allowed (system id 'file:" in msg
    assert "EXPANDED" not in msg
    p2 = tmp_path / "pe.xml"
    p2.write_text(f'<!DOCTYPE scene [<!ENTITY % p SYSTEM "{(tmp_path / "evil.dtd").as_uri()}"> %p;]>\n'
                  f'<scene version="3.0.0"><shape type="rectangle" id="&x;"/></scene>')
    with pytest.raises(SceneError, match="entity declarations are not allowed") as e:
        hybridgi.load_file(p2)
    assert "EXPANDED" not in _one_line(e)


def test_billion_laughs_is_refused_at_the_declaration(tmp_path):
    ents = ['<!ENTITY lol "lol">'] + [f'<!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">'
                                      for i in range(1, 10)]
    p = tmp_path / "lol.xml"
    p.write_text("<!DOCTYPE scene [\n" + "\n".join(ents) + "\n]>\n"
                 '<scene version="3.0.0"><shape type="rectangle" id="&lol9;"/></scene>')
    with pytest.raises(SceneError) as e:
        hybridgi.load_file(p)
    msg = _one_line(e)
    assert re.match(re.escape(str(p)) + r":2:\d+: XML entity declarations are not allowed \(entity 'lol'\)", msg), msg


def test_include_loop_names_the_files(tmp_path):
    (tmp_path / "a.xml").write_text('<scene version="3.0.0"><include filename="b.xml"/>' + SCENE_TAIL)
    (tmp_path / "b.xml").write_text('<scene version="3.0.0"><include filename="a.xml"/></scene>')
    with pytest.raises(SceneError) as e:
        hybridgi.load_file(tmp_path / "a.xml")
    msg = _one_line(e)
    assert "include cycle" in msg and "a.xml" in msg and "b.xml" in msg, msg
    (tmp_path / "self.xml").write_text('<scene version="3.0.0"><include filename="self.xml"/></scene>')
    with pytest.raises(SceneError, match=r"self\.xml:1: <include filename=\"self.xml\">: include cycle"):
        hybridgi.load_file(tmp_path / "self.xml")


# --------------------------------------------------------------------------- pickles
class _Planted:
    """Unpickling this creates the marker file (what a malicious pickle would do instead)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _object_array(marker):
    a = np.empty(1, dtype=object)
    a[0] = _Planted(marker)
    return a


def test_npz_and_npy_inputs_are_never_unpickled(tmp_path):
    from hybridgi.codecs.volume_files import read_volume
    from hybridgi.film import read_checkpoint
    marker = tmp_path / "UNPICKLED"
    ok = hybridgi.load_dict({"kernels": {"r": {"type": "rectangle"}}, "nodes": [{"kernel": "r"}]})
    hybridgi.save_scene_arrays(ok, tmp_path / "good.npz")
    with np.load(tmp_path / "good.npz") as z:
        good = {k: z[k] for k in z.files}
    np.savez(tmp_path / "scene.npz", **dict(good, positions=_object_array(marker)))
    np.savez(tmp_path / "meta.npz", **dict(good, __meta__=_object_array(marker)))
    with pytest.raises(SceneError, match=r"scene\.npz: not a hybridgi scene-array file \(.*allow_pickle=False"):
        hybridgi.load_scene_arrays(tmp_path / "scene.npz")
    with pytest.raises(SceneError, match=r"meta\.npz: not a hybridgi scene-array file"):
        hybridgi.load_scene_arrays(tmp_path / "meta.npz")
    np.savez(tmp_path / "ckpt.npz", sum_hi=_object_array(marker), sum_lo=np.zeros(1), sumsq=np.zeros(1),
             count=np.zeros(1), meta=np.zeros(1, np.uint8))
    with pytest.raises(HybridGIError, match=r"ckpt\.npz: not a readable hybridgi checkpoint"):
        read_checkpoint(tmp_path / "ckpt.npz")
    np.save(tmp_path / "vol.npy", _object_array(marker), allow_pickle=True)
    np.savez(tmp_path / "vol.npz", values=_object_array(marker))
    for name in ("vol.npy", "vol.npz"):
        with pytest.raises(SceneError, match=re.escape(name)) as e:
            read_volume(tmp_path / name)
        _one_line(e)
    assert not marker.exists()
    # negative control: the same object array, loaded with pickles allowed, does run the planted code
    np.load(tmp_path / "vol.npy", allow_pickle=True)
    assert marker.exists()


def test_every_np_load_in_the_package_refuses_pickles():
    calls = []
    for f in SRC.rglob("*.py"):
        text = f.read_text()
        for m in re.finditer(r"\bnp\.load\(", text):
            depth, i = 1, m.end()
            while depth and i < len(text):
                depth += {"(": 1, ")": -1}.get(text[i], 0)
                i += 1
            calls.append((f.relative_to(SRC), text[m.start():i]))
    assert len(calls) >= 5, calls  # film, render, isosurface, volume_files (2)
    bad = [(f, c) for f, c in calls if "allow_pickle=False" not in c]
    assert not bad, bad
    assert "pickle.load" not in "".join(f.read_text() for f in SRC.rglob("*.py") if "cluster" not in f.parts)


# --------------------------------------------------------------------------- counts larger than the file
def test_ply_header_claiming_1e12_vertices_is_refused_before_allocating(tmp_path):
    for fmt, body in (("ascii 1.0", b"0 0 0\n3 0 0 0\n"), ("binary_little_endian 1.0", b"\0" * 12)):
        p = tmp_path / "big.ply"
        p.write_bytes(f"ply\nformat {fmt}\nelement vertex 1000000000000\nproperty float x\nproperty float y\n"
                      f"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".encode()
                      + body)
        with pytest.raises(SceneError) as e:
            from hybridgi.io.ply import load_ply
            load_ply(p)
        msg = _one_line(e)
        assert msg.startswith(f"{p}: header claims 1000000000000 'vertex' rows") and "bytes after its header" in msg


def test_serialized_counts_larger_than_the_record_are_refused(tmp_path):
    import struct
    import zlib
    from hybridgi.io.serialized import load_serialized
    body = struct.pack("<I", 0x1000) + b"m\0" + struct.pack("<QQ", 10**12, 1) + b"\0" * 48
    data = struct.pack("<HH", 0x041C, 4) + zlib.compress(body) + struct.pack("<QI", 0, 1)
    (tmp_path / "big.serialized").write_bytes(data)
    with pytest.raises(SceneError, match=r"big\.serialized: mesh 0: truncated record: 1000000000000 vertices"):
        load_serialized(tmp_path / "big.serialized")


def test_gltf_accessor_count_larger_than_its_buffer_is_refused(tmp_path):
    import base64
    import json
    blob = np.zeros(9, np.float32).tobytes()
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
           "bufferViews": [{"buffer": 0, "byteLength": 36}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 10**12, "type": "VEC3"}]}
    (tmp_path / "big.gltf").write_text(json.dumps(doc))
    with pytest.raises(SceneError) as e:
        hybridgi.load_file(tmp_path / "big.gltf")
    msg = _one_line(e)
    assert msg.startswith(str(tmp_path / "big.gltf")) and "accessors[0]" in msg, msg


def test_serialized_zlib_bomb_is_not_inflated_past_its_counts(tmp_path):
    """A record whose zlib stream inflates to far more than its counts say (16 MiB of zeros behind a
    one-triangle header: 16 KiB compressed) is read only up to the counts' size, then refused."""
    import struct
    import zlib
    from hybridgi.io.serialized import load_serialized
    head = struct.pack("<I", 0x1000) + b"m\0" + struct.pack("<QQ", 3, 1)
    for extra, fragment in ((16 << 20, r"truncated compressed data \(or more data than its counts say\)"),
                            (0, None)):
        body = head + np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes() + np.array([0, 1, 2], "<u4").tobytes()
        data = struct.pack("<HH", 0x041C, 4) + zlib.compress(body + b"\0" * extra, 9) + struct.pack("<QI", 0, 1)
        (tmp_path / "b.serialized").write_bytes(data)
        if fragment is None:  # control: the same record without the padding loads
            assert load_serialized(tmp_path / "b.serialized").num_triangles == 1
        else:
            assert len(data) < 64 << 10
            with pytest.raises(SceneError, match=fragment):
                load_serialized(tmp_path / "b.serialized")


# --------------------------------------------------------------------------- images that claim more than is free
@pytest.mark.parametrize("ext", [".exr", ".png", ".jpg"])
def test_an_image_larger_than_free_memory_is_refused_before_decoding(tmp_path, monkeypatch, ext):
    # A few KB of compressed file can claim gigabytes of pixels; the decoder would allocate them before any
    # other check (OpenEXR tried 35 GiB for one fuzzed header). The header's size is checked against the
    # free memory first. Here "free" is made 1 MiB, and a 1024 x 512 image needs 7.5-14 MiB.
    from hybridgi.codecs import files, image
    p = tmp_path / f"big{ext}"
    hybridgi.write_image(p, np.full((512, 1024, 3), 0.25, np.float32))
    monkeypatch.setattr(files, "available_memory", lambda: 1 << 20)
    with pytest.raises(SceneError) as e:
        image.read_image(p)
    assert re.search(r"1024 x 512 pixels would need 0\.\d+ GiB to decode, more than the 0\.00 GiB", _one_line(e))
    assert str(p) in str(e.value)
    # negative control: with 64 MiB free the same file reads
    monkeypatch.setattr(files, "available_memory", lambda: 64 << 20)
    assert image.read_image(p).shape == (512, 1024, 3)


def test_available_memory_reads_this_machine():
    from hybridgi.codecs.files import available_memory
    n = available_memory()
    assert n is None or 0 < n < 1 << 50
