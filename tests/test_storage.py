"""Storages (paper §3.1.1): add/delete node, allocate, write, free; one range per node."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi.scene import shapes
from hybridgi.scene.storage import FREED, MaterialStorage, MeshStorage, SceneStorages


def _translate(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def test_storage_interface_semantics():
    mats = MaterialStorage()
    st = MeshStorage(mats)
    k = shapes.cube()
    a = hg.Node("a", kernel=k, transform=_translate(5, 0, 0))
    st.add_node(a)  # records the node, allocates nothing
    assert st.ranges[id(a)] is None and st.triangles.end == 0 and st.vertices.end == 0
    st.allocate(a)  # reserves space, writes nothing
    v0, nv, t0, nt = st.ranges[id(a)]
    assert (nv, nt) == (24, 12)
    assert np.all(st.triangles.view("material")[t0:t0 + nt] == FREED)
    st.write(a)  # fills it, applying the world transform
    np.testing.assert_allclose(st.vertices.view("positions")[v0:v0 + nv], k.positions + [5, 0, 0])
    assert np.all(st.triangles.view("material")[t0:t0 + nt] != FREED)
    st.free(a)  # releases the space, keeps the node
    assert id(a) in st.ranges and st.ranges[id(a)] is None and st.triangles.end == 0
    st.allocate(a)
    st.write(a)
    st.delete_node(a)  # removes the node and frees its space
    assert id(a) not in st.ranges and st.triangles.end == 0
    with pytest.raises(hg.SceneError, match="before allocate"):
        st.add_node(a)
        st.write(a)


def test_freed_space_is_reused_first_fit():
    st = MeshStorage(MaterialStorage())
    nodes = [hg.Node(f"n{i}", kernel=shapes.rectangle()) for i in range(3)]
    for n in nodes:
        st.add_node(n)
        st.allocate(n)
        st.write(n)
    hole = st.ranges[id(nodes[1])][2]
    st.free(nodes[1])
    assert np.all(st.triangles.view("material")[hole:hole + 2] == FREED)  # skipped by the BVH
    newcomer = hg.Node("new", kernel=shapes.rectangle())
    st.add_node(newcomer)
    st.allocate(newcomer)
    assert st.ranges[id(newcomer)][2] == hole


def test_one_kernel_many_nodes_gets_one_range_each():
    k = shapes.cube()
    root = hg.Node("root")
    a = root.add_child(hg.Node("a", kernel=k, transform=_translate(-2, 0, 0)))
    b = root.add_child(hg.Node("b", kernel=k, transform=_translate(2, 0, 0)))
    s = SceneStorages(hg.Scene(root))
    ra, rb = s.meshes.ranges[id(a)], s.meshes.ranges[id(b)]
    assert ra[0] != rb[0]
    p = s.meshes.vertices.view("positions")
    np.testing.assert_allclose(p[rb[0]:rb[0] + 24] - p[ra[0]:ra[0] + 24], np.tile([4, 0, 0], (24, 1)))


def test_a_node_appears_in_the_graph_at_most_once():
    n = hg.Node("x", kernel=shapes.cube())
    root = hg.Node("root")
    root.add_child(n)
    with pytest.raises(hg.SceneError, match="already has a parent"):
        hg.Node("other").add_child(n)


def test_children_inherit_transforms_and_materials():
    red = hg.Material("red", reflectance=(0.9, 0.1, 0.1))
    root = hg.Node("root", transform=_translate(0, 1, 0), material=red)
    child = root.add_child(hg.Node("c", kernel=shapes.rectangle(), transform=_translate(1, 0, 0)))
    s = SceneStorages(hg.Scene(root))
    v0 = s.meshes.ranges[id(child)][0]
    np.testing.assert_allclose(s.meshes.vertices.view("positions")[v0], [0, 0, 0])  # (-1,-1,0) + (1,1,0)
    a = s.arrays()
    mat = a["materials"][a["tri_material"][0]]
    comp = a["components"][mat["first_component"]]
    assert mat["num_components"] == 1
    np.testing.assert_allclose(comp["weight"], red.reflectance, rtol=1e-6)


def test_storage_arrays_are_views_of_the_pools():
    # CPU only: the host storages are checked, no backend work (the CPU backend uses them in place).
    scene = hg.cornell_box()
    sess = hg.Session(scene, device="cpu")
    arrays = sess._storages.arrays()
    pool = sess._storages.meshes.vertices.cols["positions"]
    assert np.shares_memory(arrays["positions"], pool)


def test_unused_material_records_are_freed_and_reused():
    """Soak finding (issue #20, scripts/soak.py edits): every new Material object assigned by an
    edit got a record that was never freed, so a long editing session grew the material,
    component and texel arrays (with every old texture kept alive) by an edit's worth each time.
    Records no node uses are now freed at sync and their slots reused; a render after many
    edits equals a fresh session's on the final scene, bit for bit."""
    rng = np.random.default_rng(3)

    def textured(k):
        tex = hg.Texture(texels=rng.uniform(0, 1, (16, 16, 4)).astype(np.float32), name=f"t{k}")
        return hg.Material(f"m{k}", type="bsdf", components=[hg.Component("lambert", weight=(0.7, 0.6, 0.5),
                                                                          weight_texture=tex)])

    scene = hg.cornell_box()
    scene.camera.width = scene.camera.height = 16
    s = hg.Session(scene, threads=1)
    s.render_pass(spp=1)
    sizes = []
    for k in range(40):
        scene.set_material(["floor", "back", "small-box"][k % 3], textured(k))
        if k % 4 == 0:
            scene.add_node(hg.Node(f"x{k}", kernel=shapes.cube(), transform=np.diag([0.1, 0.1, 0.1, 1.0]),
                                   material=textured(1000 + k)))
        if k % 4 == 2:
            scene.remove_node(f"x{k - 2}")
        s.render_pass(spp=1)
        a = s._storages.arrays()
        sizes.append((len(a["materials"]), len(a["texels"])))
    # Bounded: at most the records in use plus one sync's worth (freed after the sync that replaced them).
    # (Before the fix: 56 records and 50 textures after the 40 edits.)
    assert max(n for n, _ in sizes) <= 9 and max(t for _, t in sizes) <= 5 * 16 * 16 * 4, sizes
    # Every record a triangle or shape names is a live material; freed slots are not referenced.
    st = s._storages.materials
    live = {i for i, m in enumerate(st._materials) if m is not None}
    used = set(np.unique(s._storages.meshes.triangles.view("material"))) - {FREED}
    used |= set(np.unique(s._storages.shapes.records.view("rec")["material"])) - {FREED}
    assert used <= live, (used, live)
    s.reset()
    s.render_pass(spp=4)
    fresh = hg.Session(scene, threads=1)
    fresh.render_pass(spp=4)
    np.testing.assert_array_equal(s.image(), fresh.image())


def test_unused_media_are_dropped():
    """The same for media (issue #20): a node's interior replaced again and again kept every old
    Medium (and its grid) in the media arrays. Unused media are dropped at sync, the rest
    renumbered (their indices live only in the rebuilt material records and the camera's index);
    the camera's medium stays. A render after the edits equals a fresh session's, bit for bit."""
    from hybridgi.scene.analytic.sphere import SphereKernel
    from hybridgi.scene.media import Medium
    null = hg.Material("null", type="bsdf", components=[{"type": "null"}])
    fog = Medium("homogeneous", sigma_t=0.05, albedo=0.5)
    root = hg.Node("root")
    root.add_child(hg.Node("ball", kernel=SphereKernel(), material=null, interior=Medium("homogeneous", sigma_t=1.0)))
    root.add_child(hg.Node("ball2", kernel=SphereKernel((1.5, 0, 0), 0.5), material=null,
                           interior=Medium("homogeneous", sigma_t=2.0, albedo=0.9)))
    root.add_child(hg.Node("env", kernel=hg.ConstantLightKernel(1.0)))
    cam = hg.Camera.look_at([0, 0, 4], [0, 0, 0], [0, 1, 0], fov=40, width=16, height=16, medium=fog)
    scene = hg.Scene(root, camera=cam, integrator=hg.Integrator(type="volpath", max_depth=-1))
    s = hg.Session(scene, threads=1)
    s.render_pass(1)
    counts = []
    for k in range(30):
        scene.set_media("ball", interior=Medium("homogeneous", sigma_t=0.5 + 0.1 * k, albedo=0.8))
        s.render_pass(1)
        counts.append(len(s._storages.materials.media))
    assert max(counts) <= 4, counts  # ball's, ball2's, the camera's fog (+ the replaced one until the sync)
    assert fog in s._storages.materials.media
    s.reset()
    s.render_pass(4)
    fresh = hg.Session(scene, threads=1)
    fresh.render_pass(4)
    np.testing.assert_array_equal(s.image(), fresh.image())
