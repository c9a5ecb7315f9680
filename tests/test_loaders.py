"""Scene loading: built-in shapes, the Cornell box, JSON/OBJ/PLY loaders, image I/O, bad input.

Mesh files are written into tmp_path by the tests themselves (no binary blobs in the repo).
Reference values from Mitsuba 3.9.1 are hard-coded so the tests do not need Mitsuba.
"""
import json

import numpy as np
import plyfile
import pytest

from hybridgi.codecs.image import read_image, write_image
from hybridgi.errors import SceneError, SceneWarning
from hybridgi.io.obj import load_obj
from hybridgi.io.ply import load_ply
from hybridgi.loaders import json_scene
from hybridgi.loaders.json_scene import face_emission, face_material, load_dict, load_file
from hybridgi.math import transform
from hybridgi.scene.graph import MeshKernel, PointLightKernel
from hybridgi.scene.shapes import cube, rectangle
from hybridgi.scenes import cornell_box

# --------------------------------------------------------------------------- Mitsuba reference
# print(mi.cornell_box()[name]['to_world'].matrix) with mi.set_variant('scalar_rgb'), Mitsuba 3.9.1
MITSUBA_TO_WORLD = {
    "light": [[0.23, 0, 0, 0], [0, -8.30516e-09, -0.19, 0.99], [0, 0.19, -8.30516e-09, 0.01], [0, 0, 0, 1]],
    "floor": [[1, 0, 0, 0], [0, -4.37114e-08, 1, -1], [0, -1, -4.37114e-08, 0], [0, 0, 0, 1]],
    "ceiling": [[1, 0, 0, 0], [0, -4.37114e-08, -1, 1], [0, 1, -4.37114e-08, 0], [0, 0, 0, 1]],
    "back": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -1], [0, 0, 0, 1]],
    "green-wall": [[-4.37114e-08, 0, -1, 1], [0, 1, 0, 0], [1, 0, -4.37114e-08, 0], [0, 0, 0, 1]],
    "red-wall": [[-4.37114e-08, 0, 1, -1], [0, 1, 0, 0], [-1, 0, -4.37114e-08, 0], [0, 0, 0, 1]],
    "small-box": [[0.286891, 0, -0.0877115, 0.335], [0, 0.3, 0, -0.7], [0.0877115, 0, 0.286891, 0.38],
                  [0, 0, 0, 1]],
    "large-box": [[0.28491, 0, 0.0939491, -0.33], [0, 0.61, 0, -0.4], [-0.0939491, 0, 0.28491, -0.28],
                  [0, 0, 0, 1]],
}
MITSUBA_SENSOR = [[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 3.9], [0, 0, 0, 1]]
MITSUBA_BSDF = {"light": "white", "floor": "white", "ceiling": "white", "back": "white", "green-wall": "green",
                "red-wall": "red", "small-box": "white", "large-box": "white"}
MITSUBA_RGB = {"white": (0.885809, 0.698859, 0.666422), "green": (0.105421, 0.37798, 0.076425),
               "red": (0.570068, 0.0430135, 0.0443706)}


def test_cornell_box_matches_mitsuba():
    s = cornell_box()
    nodes = {n.name: n for n in s.root.children}
    assert list(nodes) == list(MITSUBA_TO_WORLD)
    for name, m in MITSUBA_TO_WORLD.items():
        n = nodes[name]
        np.testing.assert_allclose(n.transform, m, atol=1e-5, err_msg=name)
        assert n.material.name == MITSUBA_BSDF[name]
        np.testing.assert_allclose(n.material.reflectance, MITSUBA_RGB[MITSUBA_BSDF[name]])
        assert n.material.two_sided is False
        if "box" in name:
            assert n.kernel.num_triangles == 12
        else:  # Mitsuba's rectangle is analytic, and so is ours
            assert type(n.kernel).__name__ == "RectangleKernel"
        assert (n.emitter is not None) == (name == "light")
    assert nodes["light"].emitter.radiance == (18.387, 13.9873, 6.75357)
    assert nodes["light"].emitter.two_sided is False
    np.testing.assert_allclose(s.camera.to_world, MITSUBA_SENSOR, atol=1e-6)
    assert (s.camera.fov, s.camera.fov_axis, s.camera.width, s.camera.height) == (39.3077, "smaller", 256, 256)
    assert (s.integrator.type, s.integrator.max_depth) == ("path", 8)
    # shared kernels: one rectangle and one cube object for all nodes
    assert len({id(n.kernel) for n in nodes.values()}) == 2


# --------------------------------------------------------------------------- shapes
def _check_winding(k: MeshKernel):
    p = k.positions[k.indices]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    # counter-clockwise seen from the side the vertex normals point to
    for t in range(k.num_triangles):
        for v in k.indices[t]:
            assert np.dot(fn[t], k.normals[v]) > 0
    return p, fn


def test_rectangle_is_mitsubas():
    k = rectangle()
    np.testing.assert_array_equal(k.positions, [[-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0]])
    np.testing.assert_array_equal(k.indices, [[1, 2, 0], [1, 3, 2]])
    np.testing.assert_array_equal(k.normals, [[0, 0, 1]] * 4)
    np.testing.assert_array_equal(k.uvs, [[0, 0], [1, 0], [0, 1], [1, 1]])
    _check_winding(k)
    assert rectangle() is not k  # each call is a fresh kernel


def test_cube_is_mitsubas():
    k = cube()
    assert (k.num_vertices, k.num_triangles) == (24, 12)
    assert np.all(np.abs(k.positions) == 1)
    # Mitsuba 3.9.1's cube: first face (-y) and its two triangles
    np.testing.assert_array_equal(k.positions[:4], [[1, -1, -1], [1, -1, 1], [-1, -1, 1], [-1, -1, -1]])
    np.testing.assert_array_equal(k.indices[:2], [[0, 1, 2], [3, 0, 2]])
    np.testing.assert_array_equal(k.uvs[:4], [[0, 1], [1, 1], [1, 0], [0, 0]])
    p, fn = _check_winding(k)
    centroid = p.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", fn, centroid) > 0)  # outward
    # flat normals: every vertex normal is its face's axis, and each vertex lies on that face
    assert np.all(np.einsum("ij,ij->i", k.positions, k.normals) == 1)
    assert sorted(map(tuple, k.normals[::4])) == sorted(map(tuple, np.vstack([np.eye(3), -np.eye(3)])))


# --------------------------------------------------------------------------- helpers writing meshes
OBJ = """# two materials, a quad, a face before any usemtl
mtllib box.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
vn 0 0 1
f 1//1 2//1 5//1
usemtl red
f 1//1 2//1 3//1 4//1
usemtl lamp
f 1//1 3//1 4//1
usemtl undefined
f 2//1 3//1 5//1
"""
MTL = """newmtl red
Kd 0.8 0.1 0.1
Ke 0 0 0
newmtl lamp
Kd 0.2
Ke 10 9 8
"""


def write_obj(d, obj=OBJ, mtl=MTL, name="box.obj"):
    (d / name).write_text(obj)
    if mtl is not None:
        (d / "box.mtl").write_text(mtl)
    return d / name


def write_ply(path, text=True, faces=([0, 1, 2, 3], [0, 2, 4]), uv=("u", "v"), normals=True,
              key="vertex_indices", positions=None):
    pos = positions if positions is not None else [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1)]
    fields = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    rows = [list(p) for p in pos]
    if normals:
        fields += [("nx", "f4"), ("ny", "f4"), ("nz", "f4")]
        rows = [r + [0, 0, 1] for r in rows]
    if uv:
        fields += [(uv[0], "f4"), (uv[1], "f4")]
        rows = [r + [i / 10, 1 - i / 10] for i, r in enumerate(rows)]
    v = np.array([tuple(r) for r in rows], dtype=fields)
    f = np.empty(len(faces), dtype=[(key, "O")])
    f[key] = [np.array(x, np.int32) for x in faces]
    plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex"), plyfile.PlyElement.describe(f, "face")],
                    text=text).write(str(path))
    return path


def tri_set(k):
    """Triangles as sets of position tuples (independent of vertex numbering)."""
    return [frozenset(map(tuple, k.positions[t])) for t in k.indices]


# --------------------------------------------------------------------------- OBJ
def test_obj_with_mtl(tmp_path):
    k = load_obj(write_obj(tmp_path))
    assert k.num_triangles == 5
    assert k.slot_names == ["red", "lamp"]
    assert k.slot_materials["red"].reflectance == (0.8, 0.1, 0.1)
    assert k.slot_materials["lamp"].reflectance == (0.2, 0.2, 0.2)  # one value = grey
    assert k.slot_emission == {"lamp": (10.0, 9.0, 8.0)}  # Ke > 0 only
    np.testing.assert_array_equal(k.normals, np.tile([0, 0, 1], (k.num_vertices, 1)))
    by_slot = {}
    for t, s in zip(tri_set(k), k.face_slots):
        by_slot.setdefault(int(s), []).append(t)
    P = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1)]
    tri = lambda *i: frozenset(P[j - 1] for j in i)  # noqa: E731 - OBJ's 1-based indices
    # faces with no MTL material (none yet, and 'undefined') use the node's material: slot -1
    assert sorted(by_slot[-1], key=sorted) == sorted([tri(1, 2, 5), tri(2, 3, 5)], key=sorted)
    assert by_slot[0] == [tri(1, 2, 3), tri(1, 3, 4)]  # the quad, fan-triangulated in order
    assert by_slot[1] == [tri(1, 3, 4)]
    assert k.source.endswith("box.obj")


def test_obj_negative_indices_and_no_mtl(tmp_path):
    p = tmp_path / "neg.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nv 6 5 5\nv 5 6 5\nf -3 -2 -1\n")
    k = load_obj(p)
    assert k.num_triangles == 2 and k.slot_names == [] and list(k.face_slots) == [-1, -1]
    assert tri_set(k)[1] == frozenset({(5, 5, 5), (6, 5, 5), (5, 6, 5)})


def test_obj_corners_uvs_ngon(tmp_path):
    p = tmp_path / "uv.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 0 0\nvt 0 0\nvt 1 0\nvt 0.5\nvn 0 0 1\n"
                 "f 1/1/1 2/2/1 3/3/1 4/1/1 5/2/1\nf 1/1/1 3/3/1 4/2/1\n")
    k = load_obj(p)
    # pentagon fanned from its first corner, then the triangle; shared corners are one vertex
    np.testing.assert_array_equal(k.indices, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 2, 5]])
    np.testing.assert_array_equal(k.positions[5], [0, 1, 0])  # 4/2/1: new (v, vt) pair
    # 'vt 0.5' -> (0.5, 0); v is flipped to the image-top origin (v' = 1 - v, as Mitsuba 3 does)
    np.testing.assert_array_equal(k.uvs[[0, 2, 5]], [[0, 1], [0.5, 1], [1, 1]])
    assert k.normals.shape == (6, 3) and list(k.face_slots) == [-1] * 4
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 1 2 3\n")
    k = load_obj(p)  # a corner without vt: uvs can not line up, so none; same positions, new vertices
    assert k.uvs is None and k.normals is None and k.num_vertices == 6


@pytest.mark.parametrize("body, expect", [
    ("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", "line 2: expected 'v x y z' with 3 numbers"),
    ("v 0 0 0\nv 1 0 x\nv 0 1 0\nf 1 2 3\n", "line 2: expected 'v x y z'"),
    ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "line 2: v contains NaN or infinity"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "line 4: v index 9 is out of range (the file defines 3)"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -7\n", "line 4: v index -7 is out of range (3 defined before this face)"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4: v index 0 is out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "line 4: expected vertex references like '3', '3/1', '3//2' or '3/1/2', got 'x'"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "line 4: a face needs at least 3 vertices"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces found"),
    ("v 0 0 0\nv 1 0 0\nvt 0 0\nf 1/1 2/5 1/1\n", "vt index 5 is out of range"),
    ("", "no faces found"),
])
def test_obj_broken(tmp_path, body, expect):
    p = tmp_path / "bad.obj"
    p.write_text(body)
    with pytest.raises(SceneError) as e:
        load_obj(p)
    assert str(p) in str(e.value) and expect in str(e.value)


def test_obj_bad_files(tmp_path):
    with pytest.raises(SceneError, match=r"missing\.obj: file not found"):
        load_obj(tmp_path / "missing.obj")
    (tmp_path / "bin.obj").write_bytes(b"v 0 0 0\n\xff\xfe\x00")
    with pytest.raises(SceneError, match=r"bin\.obj: line 2: not a text file"):
        load_obj(tmp_path / "bin.obj")
    p = write_obj(tmp_path, mtl="newmtl red\nKd 0.8 oops 0.1\n")
    with pytest.raises(SceneError, match=r"box\.mtl: line 2: expected 'Kd r g b' with 3 numbers"):
        load_obj(p)
    p = write_obj(tmp_path, mtl="Kd 1 1 1\n")
    with pytest.raises(SceneError, match=r"box\.mtl: line 1: Kd before any 'newmtl'"):
        load_obj(p)


def test_obj_missing_mtl_warns_and_uses_node_material(tmp_path):
    p = write_obj(tmp_path, mtl=None)  # 'mtllib box.mtl' on line 2, no box.mtl (like the Happy Buddha OBJ)
    with pytest.warns(SceneWarning) as rec:
        k = load_obj(p)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert msg.startswith(f"{p}: line 2: material library not found: ") and str(tmp_path / "box.mtl") in msg
    assert "\n" not in msg
    assert k.num_triangles == 5 and k.slot_names == [] and list(k.face_slots) == [-1] * 5
    assert k.slot_materials == {} and k.slot_emission == {}
    # in a scene: every face gets the node's (inherited) material, no emission
    with pytest.warns(SceneWarning, match="material library not found"):
        s = load_dict({"materials": {"white": {"reflectance": 1}},
                       "kernels": {"o": {"type": "mesh", "file": "box.obj"}},
                       "nodes": [{"name": "g", "material": "white", "children": [{"name": "o", "kernel": "o"}]}]},
                      base_dir=tmp_path)
    o = s.find("o")
    assert face_material(o, -1).name == "white" and face_emission(o, -1) is None
    import hybridgi.errors
    assert issubclass(SceneWarning, UserWarning) and hybridgi.errors.SceneWarning is SceneWarning


def test_obj_mtllib_that_is_a_folder_is_an_error(tmp_path):
    p = write_obj(tmp_path, mtl=None)
    (tmp_path / "box.mtl").mkdir()
    with pytest.raises(SceneError, match=r"box\.obj: line 2: material library .*box\.mtl is not a file"):
        load_obj(p)


# --------------------------------------------------------------------------- vertex normals
# Two triangles folded along the x axis plus a zero-area one:
#   A = (0,1,2) in z=0, normal +z; angles: 90deg at 0, atan(1/2) at 1, atan(2) at 2
#   B = (0,3,1) in y=0, normal +y; angles: 90deg at 0, atan(3/2) at 1, atan(2/3) at 3
#   C = (0,1,4) collinear: contributes nothing, so vertex 4 gets Mitsuba's placeholder (1,0,0)
TINY_P = [(0, 0, 0), (2, 0, 0), (0, 1, 0), (0, 0, 3), (4, 0, 0)]
TINY_F = [(0, 1, 2), (0, 3, 1), (0, 1, 4)]
_a, _b = np.arctan(1.5), np.arctan(0.5)
TINY_N = [(0, 2 ** -0.5, 2 ** -0.5),                                     # equal angles: the bisector
          (0, _a / np.hypot(_a, _b), _b / np.hypot(_a, _b)),               # angle-weighted (not area: 3:1)
          (0, 0, 1), (0, 1, 0), (1, 0, 0)]
# Mitsuba 3.9.1 on the same mesh as a PLY (traverse(m)['vertex_normals']) gave
# [[0, .70710677, .70710677], [0, .9044083, .42666814], [0, 0, 1], [0, 1, 0], [1, 0, 0]]


def test_compute_vertex_normals_angle_weighted():
    k = MeshKernel(TINY_P, TINY_F)
    assert k.normals is None
    n = k.compute_vertex_normals()
    assert n is k.normals and n.dtype == np.float32 and n.shape == (5, 3)
    np.testing.assert_allclose(n, TINY_N, atol=1e-6)
    np.testing.assert_allclose(n[1], [0, 0.9044083, 0.42666814], atol=1e-6)  # Mitsuba's value
    # invariant to vertex numbering and to uniform scale; flipping the winding flips them
    perm = np.array([3, 0, 4, 1, 2])  # new vertex i is old perm[i]
    inv = np.argsort(perm)
    k2 = MeshKernel(np.array(TINY_P)[perm] * 7.5, inv[np.array(TINY_F)])
    np.testing.assert_allclose(k2.compute_vertex_normals(), np.array(TINY_N)[perm], atol=1e-6)
    k3 = MeshKernel(TINY_P, np.array(TINY_F)[:, ::-1])
    np.testing.assert_allclose(k3.compute_vertex_normals()[:4], -np.array(TINY_N)[:4], atol=1e-6)


def test_compute_vertex_normals_sphere_is_radial():
    # a larger mesh: a UV sphere's smooth normals are ~ radial
    th, ph = np.meshgrid(np.linspace(0.2, np.pi - 0.2, 20), np.linspace(0, 2 * np.pi, 40, endpoint=False),
                         indexing="ij")
    p = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(19), np.arange(40), indexing="ij")
    a, b = i * 40 + j, i * 40 + (j + 1) % 40
    c, d = a + 40, b + 40
    f = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    n = MeshKernel(p, f).compute_vertex_normals()
    inner = (np.arange(len(p)) >= 40) & (np.arange(len(p)) < len(p) - 40)  # boundary rings are one-sided
    assert np.all(np.einsum("ij,ij->i", n[inner], p[inner]) > 0.999)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1, atol=1e-6)


def _tiny_ply(path, normals=False):
    v = np.array([p + ((0, 0, -1) if normals else ()) for p in TINY_P],
                 dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")] + ([("nx", "f4"), ("ny", "f4"), ("nz", "f4")]
                                                                  if normals else []))
    f = np.empty(len(TINY_F), dtype=[("vertex_indices", "O")])
    f["vertex_indices"] = [np.array(t, np.int32) for t in TINY_F]
    plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex"), plyfile.PlyElement.describe(f, "face")]).write(str(path))
    return path


def test_loader_computes_normals_for_file_and_inline_meshes(tmp_path):
    _tiny_ply(tmp_path / "tiny.ply")
    _tiny_ply(tmp_path / "tiny_n.ply", normals=True)
    obj = ("".join(f"v {x} {y} {z}\n" for x, y, z in TINY_P)
           + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in TINY_F))
    (tmp_path / "tiny.obj").write_text(obj)
    assert load_ply(tmp_path / "tiny.ply").normals is None  # the file readers return what the file has
    inline = {"positions": [list(p) for p in TINY_P], "indices": [list(f) for f in TINY_F]}
    kernels = {"ply": {"type": "mesh", "file": "tiny.ply"}, "obj": {"type": "mesh", "file": "tiny.obj"},
               "inline": {"type": "mesh", **inline},
               "ply_flat": {"type": "mesh", "file": "tiny.ply", "face_normals": True},
               "ply_n_flat": {"type": "mesh", "file": "tiny_n.ply", "face_normals": True},
               "ply_n": {"type": "mesh", "file": "tiny_n.ply", "face_normals": False},
               "inline_flat": {"type": "mesh", **inline, "face_normals": True},
               "inline_n_flat": {"type": "mesh", **inline, "normals": [[0, 0, 1]] * 5, "face_normals": True},
               "rect": {"type": "rectangle"}, "cube": {"type": "cube"}}
    s = load_dict({"kernels": kernels, "nodes": [{"name": n, "kernel": n} for n in kernels]}, base_dir=tmp_path)
    k = {n: s.find(n).kernel for n in kernels}
    for n in ("ply", "obj", "inline"):
        np.testing.assert_allclose(k[n].normals, TINY_N, atol=1e-6, err_msg=n)
    for n in ("ply_flat", "ply_n_flat", "inline_flat", "inline_n_flat"):
        assert k[n].normals is None, n  # Mitsuba: face_normals discards existing normals too
    np.testing.assert_array_equal(k["ply_n"].normals, [[0, 0, -1]] * 5)  # the file's own normals are kept
    assert type(k["rect"]).__name__ == "RectangleKernel"  # analytic: no vertex normals
    np.testing.assert_array_equal(k["cube"].normals, cube().normals)
    # the scene still serializes and has normals where computed
    from hybridgi.scene.storage import SceneStorages
    assert SceneStorages(s).arrays()["normals"] is not None


@pytest.mark.parametrize("d, msg", [
    ({"kernels": {"k": {"type": "mesh", "file": "a.ply", "face_normals": 1}}},
     "$.kernels.k.face_normals: expected true or false, got 1"),
    ({"kernels": {"k": {"type": "rectangle", "face_normals": True}}}, "$.kernels.k: unknown field 'face_normals'"),
])
def test_face_normals_schema(d, msg):
    with pytest.raises(SceneError) as e:
        load_dict(d, source="s.json")
    assert msg in str(e.value), str(e.value)


# --------------------------------------------------------------------------- PLY
@pytest.mark.parametrize("text", [True, False], ids=["ascii", "binary"])
@pytest.mark.parametrize("uv", [("u", "v"), ("s", "t"), ("texture_u", "texture_v")])
def test_ply(tmp_path, text, uv):
    k = load_ply(write_ply(tmp_path / "m.ply", text=text, uv=uv))
    assert k.num_vertices == 5
    np.testing.assert_array_equal(k.indices, [[0, 1, 2], [0, 2, 3], [0, 2, 4]])  # quad fanned, order kept
    np.testing.assert_array_equal(k.normals, np.tile([0, 0, 1], (5, 1)))
    np.testing.assert_allclose(k.uvs[:, 0], np.arange(5) / 10, atol=1e-7)
    assert k.face_slots is None


def test_ply_vertex_index_no_normals_no_uv(tmp_path):
    k = load_ply(write_ply(tmp_path / "m.ply", text=False, key="vertex_index", normals=False, uv=None,
                           faces=([0, 1, 2],)))
    assert k.normals is None and k.uvs is None and k.num_triangles == 1


@pytest.mark.parametrize("text", [True, False], ids=["ascii", "binary"])
def test_ply_broken(tmp_path, text):
    good = write_ply(tmp_path / "good.ply", text=text).read_bytes()
    cases = {
        "truncated": (good[:-6], "not a valid PLY file: element 'face': row 1"),
        "header": (good.replace(b"element face", b"elemnt face"), "not a valid PLY file: line 12: expected one of"),
        "notply": (b"hello\n", "not a valid PLY file"),
    }
    if text:
        cases["malformed"] = (good.replace(b"\n1 0 0 ", b"\n1 x 0 "), "element 'vertex': row 1: property 'y'")
    for name, (data, expect) in cases.items():
        p = tmp_path / f"{name}.ply"
        p.write_bytes(data)
        with pytest.raises(SceneError) as e:
            load_ply(p)
        assert str(p) in str(e.value) and expect in str(e.value), name


def test_ply_bad_content(tmp_path):
    with pytest.raises(SceneError, match=r"missing\.ply: file not found"):
        load_ply(tmp_path / "missing.ply")
    p = write_ply(tmp_path / "oor.ply", faces=([0, 1, 7],))
    with pytest.raises(SceneError, match=r"oor\.ply: triangle index out of range \(mesh has 5 vertices\)"):
        load_ply(p)
    p = write_ply(tmp_path / "nan.ply", text=False, positions=[(0, 0, 0), (np.nan, 0, 0), (0, 1, 0)],
                  faces=([0, 1, 2],))
    with pytest.raises(SceneError, match=r"nan\.ply: vertex positions contain NaN"):
        load_ply(p)
    p = write_ply(tmp_path / "line.ply", faces=([0, 1],))
    with pytest.raises(SceneError, match=r"line\.ply: face 0 has 2 vertices; expected at least 3"):
        load_ply(p)
    p = write_ply(tmp_path / "noface.ply", faces=())
    with pytest.raises(SceneError, match=r"noface\.ply: mesh has no faces"):
        load_ply(p)
    p = write_ply(tmp_path / "key.ply", key="corners")
    with pytest.raises(SceneError, match=r"key\.ply: face element has no 'vertex_indices' or 'vertex_index'"):
        load_ply(p)


# --------------------------------------------------------------------------- JSON: every field
FULL = {
    "$schema": "../scene.schema.json",
    "version": 1,
    "camera": {"type": "perspective", "fov": 45, "fov_axis": "x", "width": 320, "height": 200,
               "to_world": [{"look_at": {"origin": [0, 1, 5], "target": [0, 1, 0], "up": [0, 1, 0]}}]},
    "integrator": {"type": "path", "max_depth": -1, "rr_depth": 3},
    "materials": {"white": {"type": "diffuse", "reflectance": 0.7, "two_sided": True},
                  "blue": {"reflectance": [0.1, 0.2, 0.9]}},
    "kernels": {
        "rect": {"type": "rectangle"}, "box": {"type": "cube"},
        "obj": {"type": "mesh", "file": "meshes/box.obj"},
        "ply": {"type": "mesh", "file": "meshes/m.ply"},
        "tri": {"type": "mesh", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "indices": [[0, 1, 2]],
                "normals": [[0, 0, 1]] * 3, "uvs": [[0, 0], [1, 0], [0, 1]]},
        "lamp": {"type": "point", "intensity": [5, 4, 3]},
    },
    "nodes": [
        {"name": "group", "material": "blue", "transform": [{"translate": [1, 0, 0]}, {"scale": 2}],
         "children": [
             {"name": "a", "kernel": "rect"},
             {"name": "b", "kernel": "rect", "material": "white",
              "transform": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 3], [0, 0, 0, 1]]},
             {"name": "obj", "kernel": "obj"},
         ]},
        {"name": "light", "kernel": "tri", "emitter": {"type": "area", "radiance": 2, "two_sided": True},
         "transform": [{"rotate": {"axis": [0, 0, 2], "angle": 90}}, {"matrix": np.eye(4).tolist()}]},
        {"name": "ply", "kernel": "ply", "transform": [{"scale": [1, 2, 3]}]},
        {"name": "box", "kernel": "box"},
        {"kernel": "lamp", "transform": [{"translate": [0, 2, 0]}]},
    ],
}


def write_scene(tmp_path, d=FULL, name="scene.json"):
    (tmp_path / "meshes").mkdir(exist_ok=True)
    write_obj(tmp_path / "meshes")
    write_ply(tmp_path / "meshes" / "m.ply", text=False)
    p = tmp_path / name
    p.write_text(json.dumps(d, indent=1))
    return p


def test_json_every_field(tmp_path):
    s = load_file(write_scene(tmp_path))
    assert s.name == "scene"
    c = s.camera
    assert (c.fov, c.fov_axis, c.width, c.height) == (45, "x", 320, 200)
    np.testing.assert_allclose(c.to_world[:3, 3], [0, 1, 5])
    np.testing.assert_allclose(c.to_world[:3, 2], [0, 0, -1])  # looks along -z
    assert (s.integrator.max_depth, s.integrator.rr_depth) == (-1, 3)
    n = {x.name: x for x in s.nodes()}
    assert set(n) == {"root", "group", "a", "b", "obj", "light", "ply", "box", "nodes[4]"}
    assert n["group"].kernel is None and n["group"].material.name == "blue"
    assert n["a"].material is None and n["a"].effective_material().name == "blue"  # inherited
    assert n["b"].material.name == "white" and n["b"].material.reflectance == (0.7,) * 3
    assert n["b"].material.two_sided is True
    np.testing.assert_allclose(n["group"].transform, [[2, 0, 0, 1], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(n["b"].world_transform()[:3, 3], [1, 0, 6])  # parent @ child
    np.testing.assert_allclose(n["light"].transform[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert n["light"].emitter.radiance == (2.0, 2.0, 2.0) and n["light"].emitter.two_sided is True
    np.testing.assert_array_equal(n["light"].kernel.uvs, [[0, 0], [1, 0], [0, 1]])
    assert n["light"].kernel.normals is not None
    np.testing.assert_allclose(np.diag(n["ply"].transform), [1, 2, 3, 1])
    assert n["ply"].kernel.num_triangles == 3 and n["box"].kernel.num_triangles == 12
    assert isinstance(n["nodes[4]"].kernel, PointLightKernel)
    assert n["nodes[4]"].kernel.intensity == (5.0, 4.0, 3.0)
    assert s.root.children[0].children[0].parent is n["group"]


def test_json_defaults():
    s = load_dict({})
    assert s.root.children == [] and s.camera.width == 256 and s.integrator.max_depth == 8
    s = load_dict({"materials": {"m": {}}, "kernels": {"r": {"type": "rectangle"}},
                   "nodes": [{"kernel": "r", "material": "m"}]})
    assert s.root.children[0].material.reflectance == (0.5, 0.5, 0.5)
    np.testing.assert_array_equal(s.root.children[0].transform, np.eye(4))


def test_transform_ops_left_to_right():
    t = transform.compose([{"translate": [1, 2, 3]}, {"rotate": {"axis": [0, 1, 0], "angle": 90}}, {"scale": 2}])
    # the point (1,0,0): scaled to (2,0,0), rotated about +y to (0,0,-2), then translated
    np.testing.assert_allclose(t @ [1, 0, 0, 1], [1, 2, 1, 1], atol=1e-12)
    # Mitsuba: rotate([1,0,0], 90) maps +y to +z (right-handed)
    np.testing.assert_allclose(transform.rotate([1, 0, 0], 90) @ [0, 1, 0, 0], [0, 0, 1, 0], atol=1e-12)


def test_obj_material_rule(tmp_path):
    write_scene(tmp_path)
    s = load_dict({"materials": {"white": {"reflectance": 1}},
                   "kernels": {"obj": {"type": "mesh", "file": "meshes/box.obj"}},
                   "nodes": [{"name": "p", "material": "white", "children": [{"name": "plain", "kernel": "obj"}]},
                             {"name": "own", "kernel": "obj", "material": "white"}]},
                  base_dir=tmp_path)
    plain, own = s.find("plain"), s.find("own")
    assert plain.kernel is own.kernel
    assert face_material(plain, 0).name == "red"      # MTL material beats an inherited one
    assert face_material(plain, -1).name == "white"   # no MTL material: inherited
    assert face_material(own, 0).name == "white"      # the node's own material overrides MTL
    assert face_emission(plain, 1) == (10.0, 9.0, 8.0) and face_emission(plain, 0) is None
    assert face_emission(own, 1) is None               # overridden material: no MTL emission


def test_shared_kernels_loaded_once(tmp_path, monkeypatch):
    write_scene(tmp_path)
    import hybridgi.io.ply as ply_mod
    calls = []
    real = ply_mod.load_ply
    monkeypatch.setattr(ply_mod, "load_ply", lambda p: calls.append(p) or real(p))
    s = load_dict({"kernels": {"m": {"type": "mesh", "file": "meshes/m.ply"}, "r": {"type": "rectangle"}},
                   "nodes": [{"name": "a", "kernel": "m"}, {"name": "b", "kernel": "m"},
                             {"name": "c", "kernel": "r", "children": [{"name": "d", "kernel": "r"}]}]},
                  base_dir=tmp_path)
    assert len(calls) == 1
    assert s.find("a").kernel is s.find("b").kernel
    assert s.find("c").kernel is s.find("d").kernel
    assert s.find("a").kernel is not s.find("c").kernel


# --------------------------------------------------------------------------- JSON: bad input
@pytest.mark.parametrize("text, where", [
    ('{"camera": {"fov": 40,}}', "line 1, column 23: invalid JSON"),
    ('{\n  "nodes": [\n    {"name": "a"\n    {"name": "b"}\n  ]\n}', "line 4, column 5: invalid JSON"),
    ('{"camera": {"fov": NaN}}', "line 1, column 20: invalid JSON: NaN is not a number"),
    ('{"nodes": [], "nodes": []}', "invalid JSON: duplicate key 'nodes'"),
    ("", "line 1, column 1: invalid JSON"),
])
def test_malformed_json(tmp_path, text, where):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(SceneError) as e:
        load_file(p)
    assert str(e.value).startswith(f"{p}: ") and where in str(e.value)


def test_missing_scene_file(tmp_path):
    with pytest.raises(SceneError, match=r"nope\.json: scene file not found"):
        load_file(tmp_path / "nope.json")


R = {"r": {"type": "rectangle"}}


@pytest.mark.parametrize("d, msg", [
    ({"bogus": 1}, "$: unknown field 'bogus' (allowed: $schema, version, camera"),
    ([1], "$: expected an object, got [1]"),
    ({"version": 2}, "$.version: expected format version 1, got 2"),
    ({"camera": {"fov": 180}}, "$.camera.fov: expected a number of degrees in (0, 180), got 180"),
    ({"camera": {"fov": 0}}, "$.camera.fov: expected a number of degrees in (0, 180), got 0"),
    ({"camera": {"width": 0}}, "$.camera.width: expected an integer in 1..16384, got 0"),
    ({"camera": {"height": 16385}}, "$.camera.height: expected an integer in 1..16384, got 16385"),
    ({"camera": {"width": 2.5}}, "$.camera.width: expected an integer in 1..16384, got 2.5"),
    ({"camera": {"type": "ortho"}}, '$.camera.type: expected one of "perspective", got "ortho"'),
    ({"camera": {"fov_axis": "z"}}, '$.camera.fov_axis: expected one of "x", "y", "smaller"'),
    ({"integrator": {"max_depth": 0}}, "$.integrator.max_depth: expected -1 (unbounded) or an integer >= 1, got 0"),
    ({"integrator": {"rr_depth": 0}}, "$.integrator.rr_depth: expected an integer >= 1, got 0"),
    ({"materials": {"m": {"reflectance": "red"}}},
     '$.materials.m.reflectance: expected a non-negative number or a list of 3 non-negative numbers (RGB), got "red"'),
    ({"materials": {"m": {"reflectance": [1, 2]}}}, "$.materials.m.reflectance: expected a non-negative number"),
    ({"materials": {"m": {"reflectance": -1}}}, "$.materials.m.reflectance: expected a non-negative number"),
    ({"materials": {"m": {"type": "glass"}}}, '$.materials.m.type: expected one of "diffuse", "bsdf", got "glass"'),
    ({"materials": {"m": {"two_sided": 1}}}, "$.materials.m.two_sided: expected true or false, got 1"),
    ({"kernels": {"k": {"type": "torus"}}}, '$.kernels.k.type: expected one of "rectangle", "cube", "mesh", "point"'),
    ({"kernels": {"k": {"type": "sphere", "radius": -1}}}, '$.kernels.k.radius: expected a positive number, got -1'),
    ({"kernels": {"k": {"type": "cylinder", "p0": [0, 0]}}}, '$.kernels.k.p0: expected a list of 3 numbers'),
    ({"kernels": {"k": {}}}, "$.kernels.k: missing required field 'type'"),
    ({"kernels": {"green-wall": {"type": "cube", "size": 1}}}, "$.kernels[\"green-wall\"]: unknown field 'size'"),
    ({"kernels": {"k": {"type": "point"}}}, "$.kernels.k: missing required field 'intensity'"),
    ({"kernels": {"k": {"type": "mesh"}}}, "$.kernels.k: missing required field 'positions'"),
    ({"kernels": {"k": {"type": "mesh", "file": "a.ply", "indices": [[0, 1, 2]]}}},
     '$.kernels.k: expected either "file" or inline'),
    ({"kernels": {"k": {"type": "mesh", "positions": [[0, 0, 0], [1, 0, 0], [0, 1]], "indices": [[0, 1, 2]]}}},
     "$.kernels.k.positions[2]: expected a list of 3 numbers, got [0, 1]"),
    ({"kernels": {"k": {"type": "mesh", "positions": [[0, 0, 0]] * 3, "indices": [[0, 1, -2]]}}},
     "$.kernels.k.indices[0][2]: expected a non-negative integer vertex index, got -2"),
    ({"nodes": {"name": "a"}}, '$.nodes: expected a list of nodes, got {"name": "a"}'),
    ({"nodes": [{}, {}, {"transform": [[1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}]},
     "$.nodes[2].transform[0]: expected a matrix row of 4 numbers, got [1, 0, 0]"),
    ({"nodes": [{"transform": [[1, 0, 0, 0]] * 3}]}, "$.nodes[0].transform: expected a 4x4 matrix"),
    ({"nodes": [{"transform": "identity"}]},
     '$.nodes[0].transform: expected a 4x4 matrix or a list of transform ops, got "identity"'),
    ({"nodes": [{"transform": [{"rotat": {}}]}]},
     "$.nodes[0].transform[0]: unknown field 'rotat' (allowed: translate, rotate, scale, matrix, look_at)"),
    ({"nodes": [{"transform": [{"translate": [1, 2]}]}]},
     "$.nodes[0].transform[0].translate: expected a list of 3 numbers, got [1, 2]"),
    ({"nodes": [{"transform": [{"scale": [1, 2]}]}]},
     "$.nodes[0].transform[0].scale: expected a number or a list of 3 numbers, got [1, 2]"),
    ({"nodes": [{"transform": [{"rotate": {"axis": [0, 1, 0]}}]}]},
     "$.nodes[0].transform[0].rotate: missing required field 'angle'"),
    ({"nodes": [{"transform": [{"translate": [1, 2, 3], "scale": 2}]}]},
     "$.nodes[0].transform[0]: expected one transform op"),
    ({"nodes": [{"children": [{"name": 3}]}]}, "$.nodes[0].children[0].name: expected a non-empty string, got 3"),
    ({"nodes": [{"emitter": {"type": "area"}}]}, "$.nodes[0].emitter: missing required field 'radiance'"),
    ({"nodes": [{"kids": []}]}, "$.nodes[0]: unknown field 'kids'"),
])
def test_schema_violations(d, msg):
    with pytest.raises(SceneError) as e:
        load_dict(d, source="s.json")
    assert str(e.value).startswith("s.json: ") and msg in str(e.value), str(e.value)


@pytest.mark.parametrize("d, msg", [
    ({"kernels": R, "nodes": [{"kernel": "r"}, {"kernel": "rect"}]},
     "$.nodes[1].kernel: unknown kernel 'rect' (defined: r)"),
    ({"materials": {"white": {}}, "nodes": [{"children": [{"material": "whte"}]}]},
     "$.nodes[0].children[0].material: unknown material 'whte' (defined: white)"),
    ({"nodes": [{"emitter": {"type": "area", "radiance": 1}}]},
     "$.nodes[0].emitter: an area emitter needs a node with a mesh or shape kernel"),
    ({"nodes": [{"transform": [{"scale": [1, 0, 1]}]}]}, "$.nodes[0].transform: transform is singular"),
    ({"nodes": [{"transform": [{"rotate": {"axis": [0, 0, 0], "angle": 5}}]}]},
     "$.nodes[0].transform: rotation axis must not be zero"),
    ({"camera": {"to_world": [{"look_at": {"origin": [0, 0, 0], "target": [0, 0, 0], "up": [0, 1, 0]}}]}},
     "$.camera.to_world: look_at: origin and target coincide"),
    ({"kernels": {"t": {"type": "mesh", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "indices": [[0, 1, 3]]}},
      "nodes": [{"kernel": "t"}]}, "$.kernels.t: triangle index out of range (mesh has 3 vertices)"),
    ({"kernels": {"t": {"type": "mesh", "positions": [[0, 0, 0], [1, 0, 0], [0, float("nan"), 0]],
                        "indices": [[0, 1, 2]]}}, "nodes": [{"kernel": "t"}]},
     "$.kernels.t: vertex positions contain NaN or infinity"),
    ({"kernels": {"t": {"type": "mesh", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "indices": [[0, 1, 2]],
                        "normals": [[0, 0, 1]]}}, "nodes": [{"kernel": "t"}]}, "$.kernels.t: 1 normals for 3 vertices"),
    ({"kernels": {"m": {"type": "mesh", "file": "missing.ply"}}, "nodes": [{"kernel": "m"}]},
     "$.kernels.m.file: mesh file not found: "),
    ({"kernels": {"m": {"type": "mesh", "file": "bunny.stl"}}, "nodes": [{"kernel": "m"}]},
     "$.kernels.m.file: unsupported mesh file 'bunny.stl' (expected a .obj or .ply file)"),
])
def test_semantic_errors(tmp_path, d, msg):
    with pytest.raises(SceneError) as e:
        load_dict(d, base_dir=tmp_path, source="s.json")
    assert str(e.value).startswith("s.json: ") and msg in str(e.value), str(e.value)


def test_broken_mesh_files_via_scene(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
    (tmp_path / "bad.ply").write_bytes(write_ply(tmp_path / "g.ply", text=False).read_bytes()[:-5])
    for f, inner in [("bad.obj", "bad.obj: line 4: v index 4 is out of range"),
                     ("bad.ply", "bad.ply: not a valid PLY file: element 'face'")]:
        d = {"kernels": {"m": {"type": "mesh", "file": f}}, "nodes": [{"kernel": "m"}]}
        p = tmp_path / "scene.json"
        p.write_text(json.dumps(d))
        with pytest.raises(SceneError) as e:
            load_file(p)
        assert str(e.value).startswith(f"{p}: $.kernels.m: ") and inner in str(e.value)


def test_schema_is_valid_draft_2020_12():
    import jsonschema
    schema = json.loads(json_scene._SCHEMA_PATH.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$schema"].endswith("2020-12/schema")
    json_scene.validate(json.loads((json_scene._SCHEMA_PATH.parent.parent / "scenes" / "cornell_box.json")
                                   .read_text()))


# --------------------------------------------------------------------------- images
def test_image_roundtrip(tmp_path):
    rng = np.random.default_rng(1)
    rgb = (rng.random((5, 7, 3)) * 4).astype(np.float32)
    write_image(tmp_path / "a.exr", rgb)
    back = read_image(tmp_path / "a.exr")
    assert back.dtype == np.float32 and back.shape == (5, 7, 3)
    np.testing.assert_array_equal(back, rgb)  # lossless float32
    write_image(tmp_path / "a.png", rgb)
    png = read_image(tmp_path / "a.png")
    # clamped to [0,1], sRGB-encoded to 8 bit: linear error of a code step near 1 is ~1%
    np.testing.assert_allclose(png, np.clip(rgb, 0, 1), atol=0.01)
    from PIL import Image
    assert Image.open(tmp_path / "a.png").mode == "RGB"
    # sRGB OETF: linear 0.5 -> code 188; 0.0031308 is the linear-segment knee
    write_image(tmp_path / "h.png", np.full((1, 1, 3), 0.5, np.float32))
    assert np.asarray(Image.open(tmp_path / "h.png"))[0, 0, 0] == 188
    write_image(tmp_path / "a.jpg", rgb)
    assert read_image(tmp_path / "a.jpg").shape == (5, 7, 3)


def test_image_errors(tmp_path):
    with pytest.raises(SceneError, match=r"a\.bmp: unknown image extension '\.bmp' \(expected \.exr, \.pfm, \.png or \.jpg\)"):
        write_image(tmp_path / "a.bmp", np.zeros((2, 2, 3)))
    with pytest.raises(SceneError, match=r"expected an \(H, W, 3\) array"):
        write_image(tmp_path / "a.png", np.zeros((2, 2, 5)))
    (tmp_path / "bad.exr").write_bytes(b"garbage")
    with pytest.raises(SceneError, match=r"bad\.exr: not a readable EXR file"):
        read_image(tmp_path / "bad.exr")
    with pytest.raises(SceneError, match=r"none\.png: file not found"):
        read_image(tmp_path / "none.png")
    with pytest.raises(SceneError, match=r"cannot write image"):
        write_image(tmp_path / "no" / "dir" / "a.exr", np.zeros((2, 2, 3)))


def test_json_plastic_and_thin_dielectric_components(tmp_path, device):
    # The Mitsuba-model components in JSON: parameters, defaults, validation, convert round trip.
    from hybridgi.loaders.json_writer import scene_to_dict
    d = {"materials": {
        "p": {"type": "bsdf", "components": [{"type": "plastic", "diffuse_reflectance": [0.8, 0.2, 0.1],
                                              "eta": 1.9, "nonlinear": True}]},
        "rp": {"type": "bsdf", "components": [{"type": "rough_plastic", "alpha": 0.2, "distribution": "beckmann"}]},
        "t": {"type": "bsdf", "components": [{"type": "thin_dielectric", "eta": 1.33}]},
        "rc": {"type": "bsdf", "components": [{"type": "rough_conductor", "distribution": "beckmann",
                                               "alpha_x": 0.3}]}},
        "kernels": {"r": {"type": "rectangle"}},
        "nodes": [{"kernel": "r", "material": m, "transform": [{"translate": [i, 0, -3]}]}
                  for i, m in enumerate(["p", "rp", "t", "rc"])]}
    s = load_dict(d)
    c = {n.material.name: n.material.components[0] for n in s.root.children}
    assert c["p"].params == {"diffuse_reflectance": (0.8, 0.2, 0.1), "specular_reflectance": (1.0, 1.0, 1.0),
                             "eta": 1.9, "nonlinear": True}
    assert c["rp"].params["distribution"] == "beckmann" and c["rp"].params["alpha"] == 0.2
    assert abs(c["rp"].params["eta"] - 1.49 / 1.000277) < 1e-12  # Mitsuba's polypropylene / air
    assert c["t"].params == {"eta": 1.33} and c["rc"].params["alpha_y"] == 0.3
    again = load_dict(scene_to_dict(s, tmp_path))
    for n in again.root.children:
        assert n.material.components[0].params == c[n.material.name].params
    assert np.all(np.isfinite(__import__("hybridgi").render(s, spp=2, device=device)))
    for comp, msg in [({"type": "plastic", "diffuse_reflectance": 1.2}, "diffuse_reflectance must be in \\[0, 1\\]"),
                      ({"type": "rough_plastic", "distribution": "phong"}, "distribution"),
                      ({"type": "plastic", "nonlinear": 1}, "nonlinear"),
                      ({"type": "rough_plastic", "alpha": 0}, "alpha")]:
        with pytest.raises(SceneError, match=msg):
            load_dict({"materials": {"m": {"type": "bsdf", "components": [comp]}}})


def test_json_texture_uv_transform_and_map_options(tmp_path):
    from PIL import Image
    Image.fromarray(np.full((2, 2, 3), 128, np.uint8)).save(tmp_path / "t.png")
    p = tmp_path / "s.json"
    p.write_text(json.dumps({
        "textures": {"t": {"file": "t.png", "uv_transform": [[2, 0, 0.5], [0, 3, 0]]}},
        "materials": {"m": {"type": "diffuse", "bump_texture": "t", "flip_invalid_normals": True,
                            "shadow_terminator": True}}}))
    assert load_file(p).camera is not None  # loads as a whole
    t = json_scene._Builder(json.loads(p.read_text()), tmp_path, str(p)).textures["t"]
    np.testing.assert_allclose(t.uv_transform, [[2, 0, 0.5], [0, 3, 0]])
    b = json_scene._Builder(json.loads(p.read_text()), tmp_path, str(p)).materials["m"]
    assert b.flip_invalid_normals and b.shadow_terminator and b.bump_map is not None
    bad = json.loads(p.read_text())
    bad["textures"]["t"]["uv_transform"] = [[1, 0], [0, 1]]
    p.write_text(json.dumps(bad))
    with pytest.raises(SceneError, match="uv_transform"):
        load_file(p)
