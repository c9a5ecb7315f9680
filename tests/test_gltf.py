"""glTF 2.0 importer (hybridgi/loaders/gltf.py): files generated here with NumPy + json (.glb packed by
hand), plus the Damaged Helmet from ../shared when that folder exists (it is CC BY-NC: never copied)."""
import base64
import json
import math
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.codecs.image import srgb_to_linear
from hybridgi.errors import SceneError, SceneWarning
from hybridgi.scene.storage import SceneStorages

HELMET = (Path(__file__).resolve().parents[1] / ".." / "shared" / "scenes" / "gltf-damaged-helmet" / "glTF" /
          "DamagedHelmet.gltf").resolve()

_CT = {np.dtype("int8"): 5120, np.dtype("uint8"): 5121, np.dtype("int16"): 5122, np.dtype("uint16"): 5123,
       np.dtype("uint32"): 5125, np.dtype("float32"): 5126}
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}

# a unit quad in the z = 0 plane facing +z (counter-clockwise seen from +z), and its uvs
QUAD_P = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
QUAD_I = np.array([0, 1, 2, 0, 2, 3], np.uint16)
QUAD_UV = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)


class G:
    """A tiny glTF writer: arrays go into one buffer; write() makes .gltf + .bin, a data: URI or a .glb."""

    def __init__(self):
        self.doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}], "nodes": [],
                    "meshes": [], "accessors": [], "bufferViews": [], "buffers": []}
        self.blob = bytearray()

    def view(self, data: bytes, stride=None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        bv = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride:
            bv["byteStride"] = stride
        self.blob += data
        self.doc["bufferViews"].append(bv)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, a, view=None, offset=0, normalized=False, **extra) -> int:
        a = np.asarray(a)
        n = 1 if a.ndim == 1 else a.shape[1]
        acc = {"componentType": _CT[a.dtype], "type": _TYPE[n], "count": len(a)}
        acc["bufferView"] = self.view(a.tobytes()) if view is None else view
        if offset:
            acc["byteOffset"] = offset
        if normalized:
            acc["normalized"] = True
        acc.update(extra)
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def primitive(self, positions, indices=None, normals=None, uvs=None, material=None, mode=None) -> dict:
        prim = {"attributes": {"POSITION": self.accessor(np.asarray(positions, np.float32))}}
        if normals is not None:
            prim["attributes"]["NORMAL"] = self.accessor(np.asarray(normals, np.float32))
        if uvs is not None:
            prim["attributes"]["TEXCOORD_0"] = self.accessor(np.asarray(uvs, np.float32))
        if indices is not None:
            prim["indices"] = self.accessor(np.asarray(indices))
        if material is not None:
            prim["material"] = material
        if mode is not None:
            prim["mode"] = mode
        return prim

    def mesh(self, *args, **kw) -> int:
        self.doc["meshes"].append({"primitives": [self.primitive(*args, **kw)]})
        return len(self.doc["meshes"]) - 1

    def node(self, root=True, **fields) -> int:
        self.doc["nodes"].append(fields)
        i = len(self.doc["nodes"]) - 1
        if root:
            self.doc["scenes"][0]["nodes"].append(i)
        return i

    def add(self, key, obj) -> int:
        self.doc.setdefault(key, []).append(obj)
        return len(self.doc[key]) - 1

    def emissive(self, rgb, strength=None, double_sided=False, base=(0, 0, 0, 1)) -> int:
        m = {"pbrMetallicRoughness": {"baseColorFactor": list(base)}, "emissiveFactor": list(rgb),
             "doubleSided": double_sided}
        if strength is not None:
            m["extensions"] = {"KHR_materials_emissive_strength": {"emissiveStrength": strength}}
        return self.add("materials", m)

    def camera(self, yfov, aspect=None, **node) -> int:
        p = {"yfov": yfov, "znear": 0.01}
        if aspect is not None:
            p["aspectRatio"] = aspect
        c = self.add("cameras", {"type": "perspective", "perspective": p})
        return self.node(camera=c, **node)

    def write(self, tmp_path, container="bin", name="scene") -> Path:
        doc = json.loads(json.dumps(self.doc))
        if not self.blob:
            doc.pop("buffers"), doc.pop("bufferViews"), doc.pop("accessors")
        elif container == "bin":
            (tmp_path / f"{name}.bin").write_bytes(bytes(self.blob))
            doc["buffers"] = [{"byteLength": len(self.blob), "uri": f"{name}.bin"}]
        elif container == "datauri":
            uri = "data:application/gltf-buffer;base64," + base64.b64encode(bytes(self.blob)).decode()
            doc["buffers"] = [{"byteLength": len(self.blob), "uri": uri}]
        if container == "glb":
            if self.blob:
                doc["buffers"] = [{"byteLength": len(self.blob)}]
            p = tmp_path / f"{name}.glb"
            p.write_bytes(pack_glb(doc, bytes(self.blob)))
            return p
        p = tmp_path / f"{name}.gltf"
        p.write_text(json.dumps(doc))
        return p


def pack_glb(doc, blob: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<I4s", len(js), b"JSON") + js
    if blob:
        b = blob + b"\0" * (-len(blob) % 4)
        chunks += struct.pack("<I4s", len(b), b"BIN\0") + b
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneWarning)  # a warning a test does not expect fails it
        return hg.load_file(path, **kw)


def render(scene, spp=4, max_depth=1, *, device):
    s = hg.Session(scene, seed=1, max_depth=max_depth, device=device)
    s.render_pass(spp)
    return s.image()


def centroid(mask):
    ys, xs = np.nonzero(mask)
    assert len(xs), "nothing visible"
    return xs.mean() + 0.5, ys.mean() + 0.5  # pixel centres, in pixel units from the top-left corner


def _quat(axis, deg):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    s = math.sin(math.radians(deg) / 2)
    return [*(a * s), math.cos(math.radians(deg) / 2)]


# --------------------------------------------------------------------------- geometry and hierarchy
@pytest.mark.parametrize("container", ["bin", "datauri", "glb"])
def test_shared_mesh_one_kernel_two_ranges(tmp_path, container):
    g = G()
    m = g.mesh(QUAD_P, QUAD_I, normals=[[0, 0, 1]] * 4, uvs=QUAD_UV)
    g.node(name="a", mesh=m, translation=[-2, 0, 0])
    g.node(name="b", mesh=m, translation=[2, 0, 0])
    sc = load(g.write(tmp_path, container))
    a, b = sc.find("a"), sc.find("b")
    assert a.kernel is b.kernel and isinstance(a.kernel, hg.MeshKernel)
    np.testing.assert_array_equal(a.kernel.indices, QUAD_I.reshape(-1, 3))
    np.testing.assert_array_equal(a.kernel.uvs, QUAD_UV)
    st = SceneStorages(sc)
    ra, rb = st.meshes.ranges[id(a)], st.meshes.ranges[id(b)]
    assert ra is not None and rb is not None and ra[0] != rb[0] and ra[2] != rb[2]
    pos = st.arrays()["positions"]
    np.testing.assert_allclose(pos[ra[0]:ra[0] + 4], QUAD_P + [-2, 0, 0])
    np.testing.assert_allclose(pos[rb[0]:rb[0] + 4], QUAD_P + [2, 0, 0])


def test_trs_and_matrix_nodes(tmp_path):
    g = G()
    m = g.mesh(QUAD_P, QUAD_I, normals=[[0, 0, 1]] * 4)
    q = _quat([0, 0, 1], 90)
    child_m = np.array([[1, 0, 0, 5], [0, 0, -1, 6], [0, 1, 0, 7], [0, 0, 0, 1]], float)
    child = g.node(root=False, name="child", mesh=m, matrix=child_m.T.reshape(-1).tolist())  # column-major
    g.node(name="parent", translation=[1, 2, 3], rotation=q, scale=[2, 3, 4], children=[child])
    sc = load(g.write(tmp_path))
    rz = np.array([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], float)
    t = np.eye(4)
    t[:3, 3] = (1, 2, 3)
    expect_parent = t @ rz @ np.diag([2, 3, 4, 1])
    np.testing.assert_allclose(sc.find("parent").transform, expect_parent, atol=1e-12)
    np.testing.assert_allclose(sc.find("child").transform, child_m)
    np.testing.assert_allclose(sc.find("child").world_transform(), expect_parent @ child_m, atol=1e-12)
    st = SceneStorages(sc)
    p = st.arrays()["positions"][:4]
    np.testing.assert_allclose(p, (QUAD_P @ (expect_parent @ child_m)[:3, :3].T) + (expect_parent @ child_m)[:3, 3],
                               atol=1e-5)


def test_normals_kept_or_flat(tmp_path):
    # a bent quad (two triangles at an angle): with NORMAL they are used as given; without, flat normals
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 1]], np.float32)
    n = np.array([[0, 0, 1], [0, 0, 1], [0, -0.6, 0.8], [0, -0.6, 0.8]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    g = G()
    g.node(name="smooth", mesh=g.mesh(p, QUAD_I, normals=n))
    g.node(name="flat", mesh=g.mesh(p, QUAD_I, uvs=uv))
    sc = load(g.write(tmp_path))
    k = sc.find("smooth").kernel
    np.testing.assert_array_equal(k.normals, n)
    assert k.num_vertices == 4
    f = sc.find("flat").kernel
    assert f.num_vertices == 6 and f.num_triangles == 2  # un-welded: one vertex per corner
    np.testing.assert_array_equal(f.indices, np.arange(6).reshape(2, 3))
    np.testing.assert_allclose(f.positions, p[QUAD_I])
    np.testing.assert_allclose(f.uvs, uv[QUAD_I])
    np.testing.assert_allclose(f.normals[:3], [[0, 0, 1]] * 3, atol=1e-7)
    np.testing.assert_allclose(f.normals[3:], [[1 / math.sqrt(3), -1 / math.sqrt(3), 1 / math.sqrt(3)]] * 3,
                               atol=1e-6)  # (p2 - p0) x (p3 - p0) = (1, -1, 1)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.uint32])
def test_index_component_types(tmp_path, dtype):
    g = G()
    g.node(name="q", mesh=g.mesh(QUAD_P, QUAD_I.astype(dtype), normals=[[0, 0, 1]] * 4))
    k = load(g.write(tmp_path)).find("q").kernel
    np.testing.assert_array_equal(k.indices, [[0, 1, 2], [0, 2, 3]])
    assert g.doc["accessors"][-1]["componentType"] == {np.uint8: 5121, np.uint16: 5123, np.uint32: 5125}[dtype]


@pytest.mark.parametrize("container", ["bin", "glb"])
def test_interleaved_stride_and_normalized_uvs(tmp_path, container):
    # one bufferView, stride 32: position (12 bytes), normal (12), uv as normalized u16 (4), 4 bytes padding
    rec = np.zeros(4, np.dtype({"names": ["p", "n", "uv"], "formats": [("<f4", 3), ("<f4", 3), ("<u2", 2)],
                                "offsets": [0, 12, 24], "itemsize": 32}))
    rec["p"], rec["n"] = QUAD_P, [0, 0, 1]
    rec["uv"] = np.round(QUAD_UV * 65535).astype(np.uint16)
    rec["uv"][1] = (65535, 32768)
    g = G()
    bv = g.view(rec.tobytes(), stride=32)
    pa = g.accessor(np.zeros((4, 3), np.float32), view=bv)
    na = g.accessor(np.zeros((4, 3), np.float32), view=bv, offset=12)
    ua = g.accessor(np.zeros((4, 2), np.uint16), view=bv, offset=24, normalized=True)
    ia = g.accessor(QUAD_I)
    g.doc["meshes"].append({"primitives": [{"attributes": {"POSITION": pa, "NORMAL": na, "TEXCOORD_0": ua},
                                            "indices": ia}]})
    g.node(name="q", mesh=0)
    k = load(g.write(tmp_path, container)).find("q").kernel
    np.testing.assert_array_equal(k.positions, QUAD_P)
    np.testing.assert_array_equal(k.normals, [[0, 0, 1]] * 4)
    expect = QUAD_UV.copy()
    expect[1] = (1.0, 32768 / 65535)
    np.testing.assert_allclose(k.uvs, expect, rtol=1e-6)


def test_sparse_accessor(tmp_path):
    g = G()
    base = g.accessor(QUAD_P)
    g.doc["accessors"][base]["sparse"] = {
        "count": 2,
        "indices": {"bufferView": g.view(np.array([1, 3], np.uint8).tobytes()), "componentType": 5121},
        "values": {"bufferView": g.view(np.array([[3, -1, 0], [-1, 4, 0]], np.float32).tobytes())}}
    g.doc["meshes"].append({"primitives": [{"attributes": {"POSITION": base}, "indices": g.accessor(QUAD_I)}]})
    g.node(name="q", mesh=0)
    k = load(g.write(tmp_path)).find("q").kernel
    expect = QUAD_P[QUAD_I].copy()  # flat normals: un-welded
    expect[[1]] = (3, -1, 0)
    expect[[5]] = (-1, 4, 0)
    np.testing.assert_array_equal(k.positions, expect)


def test_strip_and_fan(tmp_path):
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 2, 0]], np.float32)
    n = [[0, 0, 1]] * 5
    g = G()
    g.node(name="strip", mesh=g.mesh(p, normals=n, mode=5))
    g.node(name="fan", mesh=g.mesh(p, np.array([0, 1, 3, 4], np.uint8), normals=n, mode=6))
    sc = load(g.write(tmp_path))
    np.testing.assert_array_equal(sc.find("strip").kernel.indices, [[0, 1, 2], [1, 3, 2], [2, 3, 4]])
    np.testing.assert_array_equal(sc.find("fan").kernel.indices, [[1, 3, 0], [3, 4, 0]])


def test_multi_primitive_mesh_and_light_children(tmp_path):
    g = G()
    red = g.add("materials", {"name": "red", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.1, 0.1, 1]}})
    blue = g.add("materials", {"name": "blue", "doubleSided": True,
                               "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.1, 0.7, 1]}})
    g.doc["meshes"].append({"primitives": [g.primitive(QUAD_P, QUAD_I, material=red),
                                           g.primitive(QUAD_P + [0, 0, 1], QUAD_I, material=blue)]})
    g.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 3}]}}
    g.node(name="thing", mesh=0, extensions={"KHR_lights_punctual": {"light": 0}})
    g.node(name="plain", mesh=g.mesh(QUAD_P, QUAD_I))
    sc = load(g.write(tmp_path))
    thing = sc.find("thing")
    assert thing.kernel is None and [c.name for c in thing.children] == \
        ["thing/primitives[0]", "thing/primitives[1]", "thing/light"]
    m0, m1 = thing.children[0].material, thing.children[1].material
    assert (m0.name, m0.reflectance, m0.two_sided) == ("red", pytest.approx((0.8, 0.1, 0.1)), False)
    assert (m1.name, m1.reflectance, m1.two_sided) == ("blue", pytest.approx((0.1, 0.1, 0.7)), True)
    assert thing.children[2].kernel.intensity == (3.0, 3.0, 3.0)
    plain = sc.find("plain").material  # no material: glTF's default (white base colour)
    assert plain.reflectance == (1.0, 1.0, 1.0) and not plain.two_sided


def test_load_file_by_extension_and_names(tmp_path):
    g = G()
    m = g.mesh(QUAD_P, QUAD_I)
    g.node(name="same", mesh=m)
    g.node(name="same", mesh=m)
    g.node(mesh=m)
    for container in ("bin", "glb"):
        sc = hg.load_file(g.write(tmp_path, container))
        assert [n.name for n in sc.root.children] == ["same", "same (nodes[1])", "nodes[2]"]
        assert sc.name == "scene"


# --------------------------------------------------------------------------- camera and emission (renders)
def _camera_scene(tmp_path, **load_kw):
    """Camera at (5, 1, 0) looking down -x (rotated 90 degrees about +y, under a parent node); in front of
    it, at the image centre, a one-sided emissive quad; to its right (camera +x = world -z) a green quad,
    above it a blue one."""
    g = G()
    s = 0.25
    quad = g.mesh(QUAD_P * s, QUAD_I)
    rot = _quat([0, 1, 0], 90)  # the quads face +x, towards the camera
    red = g.emissive([1, 0.2, 0.1], strength=4)
    for name, mat, pos in (("red", red, [0, 1, 0]), ("green", g.emissive([0, 1, 0]), [0, 1, -0.8]),
                           ("blue", g.emissive([0, 0, 1]), [0, 1.6, 0])):
        g.doc["meshes"].append({"primitives": [dict(g.doc["meshes"][quad]["primitives"][0], material=mat)]})
        g.node(name=name, mesh=len(g.doc["meshes"]) - 1, translation=pos, rotation=rot)
    cam = g.camera(0.5, aspect=1.5, root=False, name="cam", rotation=rot)
    g.node(name="rig", translation=[5, 1, 0], children=[cam])
    return hg.load_file(g.write(tmp_path), **load_kw)


def test_camera_conversion_and_emission(tmp_path, device):
    sc = _camera_scene(tmp_path, width=48)
    cam = sc.camera
    assert (cam.width, cam.height, cam.fov_axis) == (48, 32, "y")
    assert cam.fov == pytest.approx(math.degrees(0.5))
    np.testing.assert_allclose(cam.to_world, sc.find("cam").world_transform() @ np.diag([-1, 1, -1, 1]),
                               atol=1e-12)
    img = render(sc, device=device)
    red = img[..., 0] > 1.0
    x, y = centroid(red)
    assert abs(x - 24) < 0.5 and abs(y - 16) < 0.5, (x, y)
    # fully covered pixels see the emitter directly: exactly emissiveFactor * emissiveStrength
    np.testing.assert_allclose(img[16, 24], (4.0, 0.8, 0.4), rtol=1e-6)
    half = 5 * math.tan(0.25)  # world half-height of the image at the quads' distance
    gx, gy = centroid((img[..., 1] > 0.5) & (img[..., 0] < 0.5))
    assert abs(gx - (24 + 0.8 / half * 16)) < 0.6 and abs(gy - 16) < 0.6, (gx, gy)  # right of centre
    bx, by = centroid(img[..., 2] > 0.5)
    assert abs(bx - 24) < 0.6 and abs(by - (16 - 0.6 / half * 16)) < 0.6, (bx, by)  # above centre


def test_camera_option_and_size(tmp_path):
    g = G()
    g.camera(0.4, aspect=2.0, name="wide")
    g.camera(0.3, name="square")
    p = g.write(tmp_path)
    assert (load(p).camera.width, load(p).camera.height) == (512, 256)
    sq = load(p, camera="square", height=64).camera
    assert (sq.width, sq.height, sq.fov) == (64, 64, pytest.approx(math.degrees(0.3)))
    assert load(p, camera=0, height=100).camera.width == 200
    assert (load(p, width=30, height=20).camera.width, load(p, width=30, height=20).camera.height) == (30, 20)
    with pytest.raises(SceneError, match=r"camera option: no node 'nope' with a camera .*'wide', 'square'"):
        load(p, camera="nope")


def test_default_camera_frames_the_scene(tmp_path, device):
    g = G()
    g.node(name="light", mesh=g.mesh(QUAD_P, QUAD_I, material=g.emissive([1, 1, 1])), translation=[3, 4, 5],
           scale=[2, 1, 1])
    sc = load(g.write(tmp_path), width=32)
    assert (sc.camera.width, sc.camera.height) == (32, 32)
    img = render(sc, device=device)
    x, y = centroid(img[..., 0] > 0.5)
    assert abs(x - 16) < 0.5 and abs(y - 16) < 0.5
    lit = np.nonzero((img[..., 0] > 0.5).any(axis=0))[0]
    assert 0 < lit.min() and lit.max() < 31  # all of it in view


@pytest.mark.parametrize("double_sided", [False, True])
def test_emission_is_one_sided_unless_double_sided(tmp_path, double_sided, device):
    g = G()
    g.node(name="panel", mesh=g.mesh(QUAD_P, QUAD_I, material=g.emissive([0.5, 0.5, 0.5], strength=2,
                                                                        double_sided=double_sided)))
    g.camera(0.3, aspect=1.0, translation=[0, 0, -4], rotation=_quat([0, 1, 0], 180))  # behind the panel
    sc = load(g.write(tmp_path), width=8)
    assert sc.find("panel").emitter.two_sided is double_sided
    np.testing.assert_allclose(render(sc, device=device)[4, 4], 1.0 if double_sided else 0.0)


def test_mirrored_node_keeps_front_faces(tmp_path, device):
    # glTF: a transform with det < 0 makes clockwise triangles the front; the emitter still faces +z
    g = G()
    m = g.mesh(QUAD_P, QUAD_I, material=g.emissive([1, 1, 1]))
    g.node(name="mirrored", mesh=m, scale=[-1, 1, 1])
    g.node(name="plain", mesh=m, translation=[0, 0, -10])
    g.camera(0.3, aspect=1.0, translation=[0, 0, 4])
    sc = load(g.write(tmp_path), width=8)
    a, b = sc.find("mirrored").kernel, sc.find("plain").kernel
    assert a is not b
    np.testing.assert_array_equal(a.indices, b.indices[:, [0, 2, 1]])
    np.testing.assert_allclose(render(sc, device=device)[4, 4], 1.0)


def test_point_light_irradiance(tmp_path, device):
    # as tests/test_render.py: radiance straight below a point light of intensity I at height h over a
    # diffuse floor of albedo a is a/pi * I / h^2 (max_depth 2). Here I = intensity (cd = W/sr) * color.
    # metallic 0, roughness 1 (default): Lambert 0.96 a plus the specular lobe 0.04 GGX at alpha 1, which at
    # normal incidence is D G F / (4 cos cos) = (1 / pi) / 4, so the floor's BRDF is (0.96 a + 0.01) / pi.
    a, h, intensity, color = 0.8, 2.0, 10.0, np.array([1.0, 0.5, 0.25])
    floor = np.array([[-1, 0, 1], [1, 0, 1], [1, 0, -1], [-1, 0, -1]], np.float32)  # faces +y
    g = G()
    mat = g.add("materials", {"pbrMetallicRoughness": {"baseColorFactor": [a, a, a, 1], "metallicFactor": 0}})
    g.node(name="floor", mesh=g.mesh(floor, QUAD_I, material=mat), scale=[50, 1, 50])
    g.doc["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "point", "intensity": intensity, "color": color.tolist(), "range": 100}]}}
    g.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    g.node(name="lamp", translation=[0, h, 0], extensions={"KHR_lights_punctual": {"light": 0}})
    g.camera(0.02, aspect=1.0, translation=[0, 1, 0], rotation=_quat([1, 0, 0], -90))  # looks down
    sc = load(g.write(tmp_path), width=8)
    assert sc.find("lamp").kernel.intensity == pytest.approx(tuple(intensity * color))
    img = render(sc, device=device, spp=4, max_depth=2)
    np.testing.assert_allclose(img, np.broadcast_to((0.96 * a + 0.01) / np.pi * intensity * color / h ** 2, img.shape),
                               rtol=1e-3)


@pytest.mark.parametrize("kind", ["spot", "directional"])
def test_spot_and_directional_lights(tmp_path, kind, device):
    # A light above a diffuse floor, shining down its node's -Z (rotated to point at -y): the
    # floor straight below gets E = I / h^2 (spot, inside the inner cone) or E (directional),
    # radiance (0.96 a + 0.01) / pi * E as in test_point_light_irradiance.
    a, h, intensity, color = 0.8, 2.0, 10.0, np.array([1.0, 0.5, 0.25])
    floor = np.array([[-1, 0, 1], [1, 0, 1], [1, 0, -1], [-1, 0, -1]], np.float32)
    g = G()
    mat = g.add("materials", {"pbrMetallicRoughness": {"baseColorFactor": [a, a, a, 1], "metallicFactor": 0}})
    g.node(name="floor", mesh=g.mesh(floor, QUAD_I, material=mat), scale=[50, 1, 50])
    light = {"type": kind, "intensity": intensity, "color": color.tolist()}
    if kind == "spot":
        light["spot"] = {"innerConeAngle": 0.3, "outerConeAngle": 0.5}
    g.doc["extensions"] = {"KHR_lights_punctual": {"lights": [light]}}
    g.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    g.node(name="l", translation=[0, h, 0], rotation=_quat([1, 0, 0], -90),
           extensions={"KHR_lights_punctual": {"light": 0}})
    g.camera(0.02, aspect=1.0, translation=[0, 1, 0], rotation=_quat([1, 0, 0], -90))  # looks down
    sc = load(g.write(tmp_path), width=8)
    lamp = sc.find("l/light")
    np.testing.assert_allclose(lamp.world_transform()[:3, :3] @ [0, 0, 1], [0, -1, 0], atol=1e-6)
    if kind == "spot":
        assert (lamp.kernel.cutoff_angle, lamp.kernel.beam_width) == pytest.approx((np.degrees(0.5), np.degrees(0.3)))
        e = intensity * color / h ** 2
    else:
        e = intensity * color
    img = render(sc, device=device, spp=4, max_depth=2)
    np.testing.assert_allclose(img, np.broadcast_to((0.96 * a + 0.01) / np.pi * e, img.shape), rtol=1e-3)


def test_bad_spot_cone_angles(tmp_path):
    g = G()
    g.doc["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "spot": {"innerConeAngle": 0.6, "outerConeAngle": 0.5}}]}}
    g.node(name="l", extensions={"KHR_lights_punctual": {"light": 0}})
    with pytest.raises(SceneError, match=r"lights\[0\]\.spot: expected 0 <= innerConeAngle < outerConeAngle"):
        load(g.write(tmp_path))


# --------------------------------------------------------------------------- materials and textures
def _png(path, pixels):
    from PIL import Image
    Image.fromarray(np.asarray(pixels, np.uint8), "RGB").save(path)


def _png_rgba(path, pixels):
    from PIL import Image
    Image.fromarray(np.asarray(pixels, np.uint8), "RGBA").save(path)


def _textured(tmp_path, mat, pixels=None, sampler=None, rgba=False, embedded=False, container=None):
    """A glTF quad with material `mat`; textures[0] is `pixels` as albedo.png (sampler 0 = `sampler`)."""
    g = G()
    if pixels is not None:
        (_png_rgba if rgba else _png)(tmp_path / "albedo.png", pixels)
        if embedded:
            g.add("images", {"bufferView": g.view((tmp_path / "albedo.png").read_bytes()), "mimeType": "image/png"})
        else:
            g.add("images", {"uri": "albedo.png"})
        t = {"source": 0}
        if sampler is not None:
            t["sampler"] = g.add("samplers", sampler)
        g.add("textures", t)
    mi = g.add("materials", mat)
    g.node(name="q", mesh=g.mesh(QUAD_P, QUAD_I, normals=[[0, 0, 1]] * 4, uvs=QUAD_UV, material=mi))
    return g.write(tmp_path, container or ("glb" if embedded else "bin"))


@pytest.mark.parametrize("metal", [0.0, 1.0, 0.5])
def test_metallic_roughness_components(tmp_path, metal):
    c, r = np.array([0.8, 0.4, 0.2]), 0.3
    p = _textured(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [*c, 1], "metallicFactor": metal,
                                                      "roughnessFactor": r}, "doubleSided": True})
    m = load(p).find("q").material
    expect = []
    if metal < 1:
        expect += [("lambert", (1 - metal) * 0.96 * c), ("rough_conductor", np.full(3, (1 - metal) * 0.04))]
    if metal > 0:
        expect += [("rough_conductor", metal * c)]
    assert [x.type for x in m.components] == [e[0] for e in expect]
    for comp, (_, w) in zip(m.components, expect):
        np.testing.assert_allclose(comp.weight, w, rtol=1e-9)
        if comp.type == "rough_conductor":  # white GGX: F ~ 1, alpha = roughness^2
            assert comp.params["alpha_x"] == pytest.approx(r * r) and comp.params["alpha_y"] == pytest.approx(r * r)
            assert comp.params["eta"] == (1e-4,) * 3 and comp.params["k"] == (1e4,) * 3
    assert np.all(np.sum([x.weight for x in m.components], axis=0) <= 1 + 1e-12)  # eq. 12 without normalize
    assert m.two_sided and m.alpha is None and m.normal_map is None


def test_roughness_zero_and_default_material(tmp_path):
    p = _textured(tmp_path, {"pbrMetallicRoughness": {"metallicFactor": 1, "roughnessFactor": 0}})
    (comp,) = load(p).find("q").material.components
    assert comp.type == "rough_conductor" and comp.params["alpha_x"] == pytest.approx(1e-3)  # clamped
    g = G()
    g.node(name="plain", mesh=g.mesh(QUAD_P, QUAD_I))  # no material: white, metallic 1, roughness 1
    (comp,) = load(g.write(tmp_path, name="plain")).find("plain").material.components
    assert (comp.type, comp.weight, comp.params["alpha_x"]) == ("rough_conductor", (1.0, 1.0, 1.0), 1.0)


@pytest.mark.parametrize("embedded", [False, True])
def test_base_color_texture_is_attached(tmp_path, embedded):
    px = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [128, 128, 128]]], np.uint8)
    p = _textured(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 1, 1, 1], "metallicFactor": 0.25,
                                                      "baseColorTexture": {"index": 0}}},
                  px, sampler={"magFilter": 9728, "wrapS": 33071, "wrapT": 33071}, embedded=embedded)
    m = load(p).find("q").material
    lam, spec, met = m.components
    assert lam.weight_texture is not None and met.weight_texture is lam.weight_texture  # one shared texture
    assert spec.weight_texture is None  # the dielectric specular is not tinted by the base colour
    t = lam.weight_texture
    np.testing.assert_allclose(t.texels[..., :3], srgb_to_linear(px / 255.0), rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(t.texels[..., 3], 1.0)
    assert (t.filter, t.wrap) == ("nearest", "clamp")
    np.testing.assert_allclose(lam.weight, 0.75 * 0.96 * np.array([0.5, 1, 1]))
    np.testing.assert_allclose(met.weight, 0.25 * np.array([0.5, 1, 1]))


@pytest.mark.parametrize("sampler,expect,warn", [
    (None, ("bilinear", "repeat"), None),
    ({"magFilter": 9729, "wrapS": 10497, "wrapT": 10497}, ("bilinear", "repeat"), None),
    ({"wrapS": 33648, "wrapT": 33648}, ("bilinear", "repeat"), r"\$\.samplers\[0\]\.wrapS: MIRRORED_REPEAT is not "
                                                               r"supported yet: REPEAT is used"),
    ({"wrapS": 33071, "wrapT": 10497}, ("bilinear", "clamp"), r"\$\.samplers\[0\]: different wrapS and wrapT"),
])
def test_sampler_mapping(tmp_path, sampler, expect, warn):
    p = _textured(tmp_path, {"pbrMetallicRoughness": {"metallicFactor": 0, "baseColorTexture": {"index": 0}}},
                  np.full((2, 2, 3), 200, np.uint8), sampler=sampler)
    if warn is None:
        sc = load(p)
    else:
        with pytest.warns(SceneWarning, match=warn):
            sc = hg.load_file(p)
    t = sc.find("q").material.components[0].weight_texture
    assert (t.filter, t.wrap) == expect


def test_alpha_mask_is_thresholded_and_blend_kept(tmp_path, device):
    px = np.zeros((1, 4, 4), np.uint8)
    px[..., :3] = 255
    px[0, :, 3] = [0, 100, 140, 255]  # alpha 0, 0.39, 0.55, 1 (alpha is linear: not sRGB-decoded)
    base = {"baseColorTexture": {"index": 0}, "baseColorFactor": [1, 1, 1, 0.9]}
    mask = load(_textured(tmp_path, {"pbrMetallicRoughness": base, "alphaMode": "MASK", "alphaCutoff": 0.45},
                          px, rgba=True)).find("q").material.alpha
    np.testing.assert_array_equal(mask.texels[0, :, 3], [0, 0, 1, 1])  # 0.9 * alpha >= 0.45
    blend = load(_textured(tmp_path, {"pbrMetallicRoughness": base, "alphaMode": "BLEND"},
                           px, rgba=True)).find("q").material.alpha
    np.testing.assert_allclose(blend.texels[0, :, 3], 0.9 * px[0, :, 3] / 255.0, rtol=1e-6)
    const = load(_textured(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 0.3]},
                                      "alphaMode": "MASK"})).find("q").material.alpha
    np.testing.assert_array_equal(const.texels[..., 3], [[0.0]])  # 0.3 < the default cutoff 0.5
    opaque = load(_textured(tmp_path, {"pbrMetallicRoughness": base, "alphaMode": "OPAQUE"}, px, rgba=True))
    assert opaque.find("q").material.alpha is None
    # the mask cuts the quad out for closest-hit rays: the left half (alpha 0) lets the ray through
    # (nearest: bilinear filtering would blend the 0/1 texels into stochastic opacity between texel centres)
    s = hg.Session(load(_textured(tmp_path, {"pbrMetallicRoughness": base, "alphaMode": "MASK", "alphaCutoff": 0.45},
                                  px, rgba=True, container="glb", sampler={"magFilter": 9728, "wrapS": 33071,
                                                                           "wrapT": 33071})), device=device)
    o = np.array([[-0.9, 0.0, 1.0], [0.9, 0.0, 1.0]], np.float32)
    hit = s.ray_intersect(o, np.array([[0, 0, -1]] * 2, np.float32))
    assert not np.isfinite(hit["t"][0]) or hit["t"][0] > 1e30
    assert hit["t"][1] == pytest.approx(1.0)


def test_normal_texture_frame(tmp_path, device):
    # A glTF normal map tilted by 40 degrees towards +Y of its tangent space ("up" in the image). QUAD_UV puts
    # the top of the image at world +y, so the shading normal must lean towards +y: a lamp up there lights it
    # at ~cos 5 degrees, one at -y at ~cos 85 degrees. Stored texels are used as they are (no green flip).
    t = np.radians(40.0)
    px = np.tile(np.round(255 * np.array([0.5, 0.5 + 0.5 * np.sin(t), 0.5 + 0.5 * np.cos(t)])).astype(np.uint8),
                 (2, 2, 1))
    mat = {"pbrMetallicRoughness": {"metallicFactor": 0}, "normalTexture": {"index": 0}}
    m = load(_textured(tmp_path, mat, px)).find("q").material
    np.testing.assert_allclose(m.normal_map.texels[..., :3], px / 255.0, rtol=1e-6)  # linear, not sRGB-decoded
    out = []
    for y in (2.0, -2.0):
        sc = load(_textured(tmp_path, mat, px))
        lamp = np.eye(4); lamp[1, 3], lamp[2, 3] = y, 2.0
        sc.add_node(hg.Node("lamp", kernel=hg.PointLightKernel(10.0), transform=lamp))
        sc.camera = hg.Camera.look_at([0, 0, 1], [0, 0, 0], [0, 1, 0], fov=0.5, width=4, height=4)
        out.append(render(sc, device=device, spp=4, max_depth=2).mean())
    assert out[0] > 5 * out[1], out
    with pytest.warns(SceneWarning, match=r"\$\.materials\[0\]\.normalTexture\.scale: a normal scale of 0\.5"):
        hg.load_file(_textured(tmp_path, dict(mat, normalTexture={"index": 0, "scale": 0.5}), px))


def test_metallic_roughness_texture_per_texel(tmp_path):
    # roughness r(x) = factor * G as a textured alpha = r^2, metallic m(x) = factor * B as weight textures
    px = np.zeros((2, 2, 3), np.uint8)
    px[..., 1] = [[255, 0], [255, 0]]  # roughness 1 | 0
    px[..., 2] = [[255, 255], [0, 0]]  # metallic 1 above, 0 below
    p = _textured(tmp_path, {"pbrMetallicRoughness": {"metallicFactor": 0.8, "roughnessFactor": 0.6,
                                                      "metallicRoughnessTexture": {"index": 0}}}, px)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning now
        m = hg.load_file(p).find("q").material
    assert [c.type for c in m.components] == ["lambert", "rough_conductor", "rough_conductor"]
    np.testing.assert_allclose(m.components[2].weight, [1.0] * 3)
    # metallic as weight factors on the B channel: m(x) = 0.8 B, 1 - m(x) (no texture of their own)
    lam, spec, met = m.components
    assert all(c.weight_texture is None for c in m.components)
    assert (met.weight_factor.channel, met.weight_factor.scale, met.weight_factor.offset) == ("b", 0.8, 0.0)
    for c in (lam, spec):
        assert (c.weight_factor.channel, c.weight_factor.scale, c.weight_factor.offset) == ("b", -0.8, 1.0)
    assert met.weight_factor.range[:2] == ((0.0,), (pytest.approx(0.8),))
    a = m.components[2].params["alpha_x"]
    assert isinstance(a, hg.TexturedParam) and (a.channel, a.scale, a.square) == ("g", 0.6, True)
    assert m.components[2].params["alpha_y"] == a
    # G = 0 texels are raised to alpha 1e-3, as the constant roughness is
    assert a.range[0][0] == pytest.approx(1e-3) and a.range[1][0] == pytest.approx(0.36)
    # with a base colour texture too, the weights are products of two lookups: the base colour as weight
    # texture, the metallic as weight factor (no warning: tests/test_gltf_channels.py renders it)
    p2 = _textured(tmp_path, {"pbrMetallicRoughness": {"metallicFactor": 0.8, "roughnessFactor": 0.6,
                                                       "baseColorTexture": {"index": 0},
                                                       "metallicRoughnessTexture": {"index": 0}}}, px)
    m2 = load(p2).find("q").material
    lam, spec, met = m2.components
    assert lam.weight_texture is met.weight_texture is not None and spec.weight_texture is None
    assert met.weight_factor.scale == 0.8 and lam.weight_factor.offset == 1.0
    assert isinstance(met.params["alpha_x"], hg.TexturedParam)


def test_constant_metallic_roughness_texture_renders_as_its_factors(tmp_path, device):
    # A constant texture (G = 128, B = 64) renders as the untextured factors times those values.
    g, b = 128 / 255, 64 / 255
    px = np.zeros((2, 2, 3), np.uint8); px[..., 1], px[..., 2] = 128, 64
    imgs = []
    for k, mat in enumerate(({"metallicFactor": 0.8, "roughnessFactor": 0.6, "metallicRoughnessTexture": {"index": 0}},
                             {"metallicFactor": 0.8 * b, "roughnessFactor": 0.6 * g})):
        d = tmp_path / str(k); d.mkdir()
        sc = load(_textured(d, {"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.6, 0.3, 1], **mat}}, px))
        lamp = np.eye(4); lamp[:3, 3] = (0.3, 0.2, 1.5)
        sc.add_node(hg.Node("lamp", kernel=hg.PointLightKernel(10.0), transform=lamp))
        sc.camera = hg.Camera.look_at([0, 0, 2], [0, 0, 0], [0, 1, 0], fov=30, width=8, height=8)
        imgs.append(render(sc, device=device, spp=4, max_depth=3))
    assert imgs[0].mean() > 0
    np.testing.assert_allclose(imgs[0], imgs[1], rtol=1e-4, atol=1e-7)  # alpha differs by float rounding


def test_emissive_texture_makes_a_textured_emitter(tmp_path, device):
    # emissiveTexture (sRGB) x emissiveFactor: radiance looked up at the surface's TEXCOORD_0, seen by a
    # camera straight in front of the quad: the red texel's half red, the green one's green.
    px = np.array([[[255, 0, 0], [0, 255, 0]]], np.uint8)
    p = _textured(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}, "emissiveFactor": [1, 0.5, 1],
                             "emissiveTexture": {"index": 0}}, px, sampler={"magFilter": 9728})
    sc = load(p)
    e = sc.find("q").emitter
    assert e.radiance == (1.0, 0.5, 1.0) and e.texture is not None
    np.testing.assert_allclose(e.texture.texels[0, :, :3], [[1, 0, 0], [0, 1, 0]], atol=1e-6)
    sc.camera = hg.Camera.look_at([0, 0, 3], [0, 0, 0], [0, 1, 0], fov=20, width=8, height=8)
    img = render(sc, device=device, spp=4, max_depth=1)
    left, right = img[3:5, :3].reshape(-1, 3), img[3:5, 5:].reshape(-1, 3)  # camera x is left: +x shows on the left
    red, green = (left, right) if left[:, 0].mean() > right[:, 0].mean() else (right, left)
    np.testing.assert_allclose(red, np.broadcast_to([1, 0, 0], red.shape), atol=1e-6)
    np.testing.assert_allclose(green, np.broadcast_to([0, 0.5, 0], green.shape), atol=1e-6)


def test_textured_quad_in_a_render(tmp_path, device):
    # As tests/test_textures.py: a quad whose base colour is a 2x2 texture (nearest, clamp), metallic 0 and
    # roughness 1, under a point light straight above. Each quadrant's radiance is (0.96 T + 0.01) I / (pi h^2):
    # Lambert (1 - 0.04) T plus the 0.04 GGX lobe at alpha 1, (1 / pi) / 4 at normal incidence.
    px = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)
    p = _textured(tmp_path, {"pbrMetallicRoughness": {"metallicFactor": 0, "baseColorTexture": {"index": 0}}},
                  px, sampler={"magFilter": 9728, "wrapS": 33071, "wrapT": 33071})
    sc = load(p)
    sc.find("q").transform = np.diag([0.05, 0.05, 1, 1])
    lamp = np.eye(4); lamp[2, 3] = 2.0
    sc.add_node(hg.Node("lamp", kernel=hg.PointLightKernel(40.0), transform=lamp))
    sc.camera = hg.Camera.look_at([0, 0, 4], [0, 0, 0], [0, 1, 0], fov=1.0, width=2, height=2)
    img = render(sc, device=device, spp=16, max_depth=2) / (40 / np.pi / 4.0)
    # uv (0, 0), the image's top-left texel, sits at world (-x, +y): the top-left of this camera's view
    expect = 0.96 * px / 255.0 + 0.01
    np.testing.assert_allclose(img, expect, rtol=2e-3, atol=1e-4)


# --------------------------------------------------------------------------- bad input
def _base(g=None):
    g = g or G()
    g.node(name="q", mesh=g.mesh(QUAD_P, QUAD_I, normals=[[0, 0, 1]] * 4))
    return g


def _nan_positions(g):
    p = QUAD_P.copy()
    p[2, 1] = np.nan
    g.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = g.accessor(p)


BAD_DOCS = [
    ("asset", lambda g: g.doc["asset"].update(version="1.0"),
     r"\$\.asset\.version: glTF version '1\.0' is not supported"),
    ("no-asset", lambda g: g.doc.pop("asset"), r": \$: missing required field 'asset'"),
    ("required-ext", lambda g: g.doc.update(extensionsRequired=["KHR_draco_mesh_compression"]),
     r"\$\.extensionsRequired\[0\]: required extension 'KHR_draco_mesh_compression' is not supported"),
    ("accessor-range", lambda g: g.doc["accessors"][0].update(count=5),
     r"\$\.accessors\[0\]: reads bytes 0\.\.60 of bufferView 0, which has 48 bytes"),
    ("accessor-index", lambda g: g.doc["meshes"][0]["primitives"][0]["attributes"].update(POSITION=9),
     r"\$\.meshes\[0\]\.primitives\[0\]\.attributes\.POSITION: index 9 is out of range: \$\.accessors has 3"),
    ("vertex-index", lambda g: g.doc["meshes"][0]["primitives"][0].update(indices=g.accessor(
        np.array([0, 1, 7], np.uint16))),
     r"\$\.meshes\[0\]\.primitives\[0\]\.indices: index 7 \(element 2\) is out of range: POSITION has 4 vertices"),
    ("component-type", lambda g: g.doc["accessors"][1].update(componentType=5124),
     r"\$\.accessors\[1\]\.componentType: expected one of 5120 \(BYTE\),.* got 5124"),
    ("position-type", lambda g: g.doc["accessors"][0].update(componentType=5123),
     r"\$\.meshes\[0\]\.primitives\[0\]\.attributes\.POSITION: accessor 0 has componentType 5123 "
     r"\(UNSIGNED_SHORT\); expected 5126 \(FLOAT\) \(integer positions need KHR_mesh_quantization\)"),
    ("vec2", lambda g: g.doc["accessors"][1].update(type="VEC2"),
     r"\.attributes\.NORMAL: accessor 1 has type 'VEC2'; expected 'VEC3'"),
    ("nan", _nan_positions, r"\$\.meshes\[0\]\.primitives\[0\]\.attributes\.POSITION: accessor 3 contains NaN or "
                            r"infinity \(first at element 2\)"),
    ("view-range", lambda g: g.doc["bufferViews"][0].update(byteLength=4000),
     r"\$\.bufferViews\[0\]: byteOffset \+ byteLength = 4000 is past the end of buffer 0"),
    ("stride", lambda g: g.doc["bufferViews"][0].update(byteStride=6),
     r"\$\.bufferViews\[0\]\.byteStride: expected a multiple of 4 in 4\.\.252, got 6"),
    ("points", lambda g: g.doc["meshes"][0]["primitives"][0].update(mode=0),
     r"\$\.meshes\[0\]\.primitives\[0\]\.mode: mode 0 \(POINTS\) is not supported"),
    ("ortho", lambda g: (g.add("cameras", {"type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1,
                                                                                    "zfar": 9, "znear": 0}}),
                         g.node(camera=0)),
     r"\$\.cameras\[0\]\.type: orthographic cameras are not supported yet"),
    ("child-twice", lambda g: (g.node(name="x", children=[0])),
     r"\$\.scenes\[0\]\.nodes\[0\]: node 0 is a child of node 1; a scene lists root nodes only"),
    ("trs-and-matrix", lambda g: g.doc["nodes"][0].update(matrix=np.eye(4).reshape(-1).tolist(), scale=[1, 1, 1]),
     r"\$\.nodes\[0\]: has both 'matrix' and 'scale'"),
    ("bad-field", lambda g: g.doc["nodes"][0].update(translation=[1, 2]),
     r"\$\.nodes\[0\]\.translation: expected a list of 3 numbers, got \[1, 2\]"),
    ("triangles", lambda g: g.doc["accessors"][2].update(count=5),
     r"\$\.meshes\[0\]\.primitives\[0\]\.indices: 5 vertices do not make whole triangles"),
]


def _raises(p, pattern, **kw):
    with pytest.raises(SceneError, match=pattern) as e:
        load(p, **kw)
    err = e.value
    assert str(err).startswith(str(p) + ": "), str(err)
    assert err.__cause__ is None and (err.__context__ is None or err.__suppress_context__), "chained traceback"
    return err


@pytest.mark.parametrize("name,mutate,pattern", BAD_DOCS, ids=[b[0] for b in BAD_DOCS])
def test_bad_documents(tmp_path, name, mutate, pattern):
    g = _base()
    mutate(g)
    _raises(g.write(tmp_path), pattern)



def test_extensions_come_from_the_registry(tmp_path, monkeypatch):
    from hybridgi.loaders import gltf_extensions as ge
    assert ge.supported() == ["KHR_lights_punctual", "KHR_materials_clearcoat", "KHR_materials_emissive_strength",
                              "KHR_materials_ior", "KHR_materials_specular", "KHR_materials_transmission",
                              "KHR_materials_volume", "KHR_mesh_quantization", "KHR_texture_transform"]
    g = _base()
    g.doc.update(extensionsRequired=["EXT_test_marker"], extensionsUsed=["EXT_test_marker"])
    p = g.write(tmp_path)
    _raises(p, r"required extension 'EXT_test_marker' is not supported \(supported: KHR_lights_punctual, ")
    seen = []
    monkeypatch.setitem(ge.EXTENSIONS, "EXT_test_marker", {"document": lambda imp: seen.append(imp.src)})
    load(p)  # registered: supported, and its handler runs
    assert seen == [str(p)]

def test_lenient_skips_points(tmp_path):
    g = _base()
    g.doc["meshes"][0]["primitives"][0]["mode"] = 0
    g.node(name="tri", mesh=g.mesh(QUAD_P, QUAD_I, normals=[[0, 0, 1]] * 4))
    with pytest.warns(SceneWarning, match=r"mode 0 \(POINTS\) is not supported.*; skipped \(lenient\)"):
        sc = hg.load_file(g.write(tmp_path), lenient=True)
    assert sc.find("q").kernel is None and sc.find("tri").kernel.num_triangles == 2


def test_bad_containers(tmp_path):
    p = _base().write(tmp_path)
    (tmp_path / "scene.bin").unlink()
    _raises(p, r"\$\.buffers\[0\]\.uri: buffer file not found: .*scene\.bin")
    p.write_text('{"asset": {"version": "2.0"},\n "nodes": [}')
    _raises(p, r"scene\.gltf: line 2, column 12: invalid JSON")
    p.write_text('{"asset": {"version": "2.0"}, "nodes": [{"translation": [NaN, 0, 0]}]}')
    _raises(p, r"NaN is not a number")
    g = _base()
    g.doc["buffers"] = [{"byteLength": 8, "uri": "data:application/octet-stream;base64,@@@="}]
    p = tmp_path / "d.gltf"
    p.write_text(json.dumps(g.doc))
    _raises(p, r"\$\.buffers\[0\]\.uri: invalid base64 data in the data: URI")
    g.doc["buffers"] = [{"byteLength": 800, "uri": "data:application/octet-stream;base64,AAAA"}]
    p.write_text(json.dumps(g.doc))
    _raises(p, r"\$\.buffers\[0\]\.byteLength: is 800 but the data: URI has only 3 bytes")
    glb = _base().write(tmp_path, "glb")
    data = glb.read_bytes()
    glb.write_bytes(b"GLTF" + data[4:])
    _raises(glb, r"GLB header: expected the magic bytes 'glTF'")
    glb.write_bytes(data[:-20])
    _raises(glb, r"GLB header: declares \d+ bytes but the file has \d+ \(truncated\?\)")
    glb.write_bytes(data[:8])
    _raises(glb, r"GLB header: the file has 8 bytes; the header alone needs 12")
    bad = bytearray(data)
    struct.pack_into("<I", bad, 12, 10 ** 6)  # JSON chunk length past the end
    glb.write_bytes(bytes(bad))
    _raises(glb, r"GLB chunk 0 at byte 12: chunk length 1000000 runs past the end of the file")
    struct.pack_into("<I", bad, 8, 2)
    struct.pack_into("<I", bad, 4, 1)
    glb.write_bytes(bytes(bad))
    _raises(glb, r"GLB header: container version 1; expected 2")


def test_glb_without_bin_chunk(tmp_path):
    g = _base()
    doc = json.loads(json.dumps(g.doc))
    doc["buffers"] = [{"byteLength": len(g.blob)}]
    p = tmp_path / "nobin.glb"
    p.write_bytes(pack_glb(doc, b""))
    _raises(p, r"\$\.buffers\[0\]: has no uri; expected one .*but this file has no BIN chunk")


# --------------------------------------------------------------------------- third-party asset (not in the repo)
@pytest.mark.skipif(not HELMET.is_file(), reason="../shared/scenes/gltf-damaged-helmet is not on this machine")
def test_damaged_helmet(device):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        sc = hg.load_file(HELMET, width=32, height=32)
    msgs = [str(w.message) for w in rec]
    assert not any("averaged" in m for m in msgs), msgs  # base colour, metallic, roughness, emission: per texel
    m = [n for n in sc.nodes() if isinstance(n.kernel, hg.MeshKernel)][0].material
    assert m.components[2].weight_factor is not None and m.components[2].weight_texture is not None
    e = [n for n in sc.nodes() if isinstance(n.kernel, hg.MeshKernel)][0].emitter
    assert e is not None and e.texture is not None  # emissiveTexture x emissiveFactor
    assert m.normal_map is not None and m.components[0].weight_texture is not None
    meshes = [n for n in sc.nodes() if isinstance(n.kernel, hg.MeshKernel)]
    assert len(meshes) == 1 and meshes[0].kernel.num_triangles == 15452
    assert meshes[0].kernel.normals is not None and meshes[0].kernel.uvs is not None
    s = hg.Session(sc, device=device, seed=0)
    s.render_pass(1)
    img = s.image()
    assert img.shape == (32, 32, 3) and np.all(np.isfinite(img))
