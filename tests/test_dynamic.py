"""Dynamic scenes: refit for deforming meshes, the refit/rebuild policy, scene.update /
set_vertices, animation keys (interpolation, JSON, errors), animated renders and the CLI's
--frames."""
import json
import math

from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
from hybridgi.loaders.json_scene import load_dict
from hybridgi.math.transform import rotate
from hybridgi.scene import shapes

from conftest import mesh_scene
from test_bvh import _leaf_and_bounds_invariants, random_rays, random_soup, spot_mesh
from test_cli import run


def wave(pos, amp, phase=0.0):
    """A smooth deformation (same topology): displace along z by a wave in x."""
    p = pos.copy()
    p[:, 2] += amp * np.sin(8 * p[:, 0] + phase)
    p[:, 1] += 0.5 * amp * np.cos(5 * p[:, 2] + phase)
    return p.astype(np.float32)


# --------------------------------------------------------------------------- refit
@pytest.mark.parametrize("builder", ["binned", "sbvh", "ploc"])
def test_refit_boxes_contain_moved_triangles_and_hits_match_a_rebuild(rng, builder, device):
    pos, idx = spot_mesh()
    scene = mesh_scene(pos, idx)
    s = hg.Session(scene, bvh_builder=builder, bvh_update="refit", device=device)
    assert s.stats["bvh_update"] == "build"
    moved = wave(pos, 0.05)
    scene.set_vertices("mesh", moved)
    o, d = random_rays(rng, 100_000, moved)
    hit = s.ray_intersect(o, d)
    assert s.stats["bvh_update"] == "refit" and s.stats["bvh_refits"] == 1 and s.stats["bvh_builds"] == 1
    _leaf_and_bounds_invariants(s, moved, idx)  # every box holds its moved triangles / children
    t_ref, prim_ref = _core.testing.brute_force_intersect(moved, idx, o, d)
    found = np.isfinite(t_ref)
    assert found.sum() > 20_000
    np.testing.assert_array_equal(np.isfinite(hit["t"]), found)
    np.testing.assert_array_equal(hit["t"][found], t_ref[found])
    fresh = hg.Session(mesh_scene(moved, idx), bvh_builder=builder, device=device)  # a rebuild on the moved mesh
    h2 = fresh.ray_intersect(o, d)
    np.testing.assert_array_equal(h2["t"], hit["t"])
    np.testing.assert_array_equal(s.ray_test(o, d), fresh.ray_test(o, d))
    # The refit tree keeps the topology, so its SAH differs from the rebuilt one's but stays close here.
    assert s.stats["sah_cost"] < 1.3 * fresh.stats["sah_cost"]


@pytest.mark.parametrize("traversal", ["wide", "cwbvh"])
def test_surface_points_come_from_the_current_vertices_after_a_refit(rng, traversal):
    # A mesh hit's surface point is read from its leaf block's copy of the vertices (Hit::block,
    # shapes/mesh.h), not from the position array: after set_vertices and a refit (which rewrites the
    # blocks) it must still be the barycentric combination of the current positions, bit for bit (the
    # module is built without FMA contraction, so NumPy's float32 arithmetic in the same order agrees).
    # CPU only: testing.surfaces is a host hook.
    pos, idx = spot_mesh()
    scene = mesh_scene(pos, idx)
    s = hg.Session(scene, bvh_update="refit", bvh_traversal=traversal)

    def check(p_now, p_other=None):
        o, d = random_rays(rng, 20_000, p_now)
        hit = s.ray_intersect(o, d)
        t, prim, p = _core.testing.surfaces(s._core, o, d, np.full(len(o), np.inf, np.float32))[:3]
        ok = np.isfinite(t)
        assert ok.sum() > 3000
        np.testing.assert_array_equal(prim[ok], hit["prim"][ok])
        b1, b2 = hit["b1"][ok], hit["b2"][ok]
        b0 = np.float32(1) - b1 - b2
        v = p_now[idx[prim[ok]]]  # (n, 3 corners, 3)
        want = (v[:, 0] * b0[:, None] + v[:, 1] * b1[:, None]) + v[:, 2] * b2[:, None]
        np.testing.assert_array_equal(p[ok], want.astype(np.float32))
        if p_other is not None:  # the control: the old vertices' combination is a different point
            v = p_other[idx[prim[ok]]]
            old = (v[:, 0] * b0[:, None] + v[:, 1] * b1[:, None]) + v[:, 2] * b2[:, None]
            assert (np.abs(p[ok] - old) > 1e-4).any(axis=1).mean() > 0.5

    check(pos)
    moved = wave(pos, 0.05)
    scene.set_vertices("mesh", moved)
    check(moved, pos)
    assert s.stats["bvh_update"] == "refit"


def test_refit_policy_rebuilds_when_the_sah_degrades(rng, device):
    """auto: moves that keep the tree good are refit; pulling one of two interleaved triangle
    soups away stretches every node that mixes them, the refit tree's SAH cost exceeds
    refit_limit x the built one's, and the BVH is rebuilt."""
    root = hg.Node("root")
    a = root.add_child(hg.Node("a", kernel=hg.MeshKernel(*random_soup(rng, 2000))))
    root.add_child(hg.Node("b", kernel=hg.MeshKernel(*random_soup(rng, 2000))))
    scene = hg.Scene(root, camera=hg.Camera(width=8, height=8))
    probe = (np.zeros((1, 3)), [[0, 0, 1]])
    s = hg.Session(scene, bvh_update="auto", device=device)
    m = np.eye(4)
    m[0, 3] = 0.01  # a small move: refit
    scene.set_transform(a, m)
    s.ray_test(*probe)
    assert s.stats["bvh_update"] == "refit"
    m[0, 3] = 10.0
    scene.set_transform(a, m)
    s.ray_test(*probe)
    assert s.stats["bvh_update"] == "build" and "refit SAH" in s.stats["bvh_note"], s.stats
    # "refit" keeps refitting however bad the tree gets, "rebuild" never refits
    r = hg.Session(scene, bvh_update="refit", device=device)
    m[0, 3] = -10.0
    scene.set_transform(a, m)
    r.ray_test(*probe)
    assert r.stats["bvh_update"] == "refit"
    b = hg.Session(scene, bvh_update="rebuild", device=device)
    scene.set_transform(a, np.eye(4))
    b.ray_test(*probe)
    assert b.stats["bvh_update"] == "build" and b.stats["bvh_builds"] == 2


def _triangle_cornell_box():
    # The box with its rectangles as 2-triangle meshes: triangles only (analytic shapes
    # refit too: test_moved_shapes_are_refit_and_hit_like_a_fresh_build).
    scene = hg.cornell_box()
    for n in scene.nodes():
        if type(n.kernel).__name__ == "RectangleKernel":
            n.kernel = shapes.rectangle()
    return scene


def shapes_box():
    """The Cornell box (analytic wall rectangles, triangle boxes) with two spheres and the
    Bezier teapot (32 patch primitives of one shape)."""
    from hybridgi.codecs.bezier_patches import read_patches
    from hybridgi.scene.analytic.bezier import BezierKernel
    from hybridgi.scene.analytic.sphere import SphereKernel
    scene = hg.cornell_box()
    for k, c in enumerate(((-0.5, 0.3, 0.2), (0.4, -0.2, 0.5))):
        scene.add_node(hg.Node(f"ball{k}", kernel=SphereKernel(c, 0.15)))
    teapot = BezierKernel(read_patches(Path(__file__).parent / "data" / "bezier" / "teapot"))
    scene.add_node(hg.Node("teapot", kernel=teapot, transform=np.diag([0.1, 0.1, 0.1, 1.0])))
    return scene


def move_shapes(scene, k):
    """Move a sphere, the teapot and a wall (rigidly; the same shape primitives)."""
    m = np.eye(4)
    m[:3, 3] = (0.1 * k, 0.05, -0.08 * k)
    scene.set_transform(scene.find("ball0"), m)
    t = np.diag([0.1, 0.1, 0.1, 1.0])
    t[:3, 3] = (-0.05 * k, 0.1, 0.0)
    scene.set_transform(scene.find("teapot"), t)
    w = scene.find("back")
    w.transform = w.transform.copy()
    w.transform[2, 3] -= 0.02
    scene.set_transform(w, w.transform)


@pytest.mark.parametrize("builder", ["binned", "ploc"])
def test_moved_shapes_are_refit_and_hit_like_a_fresh_build(rng, builder, device):
    """Analytic shapes moved by their node transforms keep their shape primitives, so the BVH
    is refit as for moved vertices (leaves name shape primitives; intersection reads the
    moved records): closest hits and occlusion equal a fresh build's; the refit SAH is costed
    as the builders cost shapes, so it equals the build's when nothing moved."""
    scene = shapes_box()
    s = hg.Session(scene, bvh_builder=builder, bvh_update="refit", device=device)
    built = s.stats["sah_cost"]
    scene.set_material("floor", hg.Material("red", reflectance=(0.8, 0.1, 0.1)))  # nothing moved
    s.ray_test(np.zeros((1, 3)), [[0, 0, 1]])
    assert s.stats["bvh_update"] == "refit" and s.stats["sah_cost"] == pytest.approx(built, rel=1e-5)
    o = rng.uniform(-0.95, 0.95, (50_000, 3))
    d = rng.normal(size=(50_000, 3))
    for k in (1, 2):
        move_shapes(scene, k)
        hit = s.ray_intersect(o, d)
        assert s.stats["bvh_update"] == "refit" and s.stats["bvh_builds"] == 1
        fresh = hg.Session(shapes_box_moved(k), bvh_builder=builder, device=device)
        ref = fresh.ray_intersect(o, d)
        assert fresh.stats["bvh_update"] == "build"
        assert np.isfinite(ref["t"]).mean() > 0.8  # rays inside the box (open at the front)
        # The teapot's patches are solved iteratively from the current tmax, which depends on
        # the order the tree visits leaves in: distances agree to a few ulps, not bit for bit.
        np.testing.assert_array_equal(np.isfinite(hit["t"]), np.isfinite(ref["t"]))
        np.testing.assert_allclose(hit["t"], ref["t"], rtol=1e-6)
        assert np.mean(hit["prim"] != ref["prim"]) < 1e-3
        np.testing.assert_array_equal(s.ray_test(o, d), fresh.ray_test(o, d))


def shapes_box_moved(k):
    scene = shapes_box()
    scene.set_material("floor", hg.Material("red", reflectance=(0.8, 0.1, 0.1)))
    for j in range(1, k + 1):
        move_shapes(scene, j)
    return scene


def test_topology_changes_rebuild(device):
    scene = _triangle_cornell_box()
    s = hg.Session(scene, device=device)
    scene.add_node(hg.Node("extra", kernel=shapes.cube(), transform=np.diag([0.1, 0.1, 0.1, 1.0])))
    s.ray_test(np.zeros((1, 3)), [[0, 0, 1]])
    assert s.stats["bvh_update"] == "build" and s.stats["bvh_builds"] == 2
    scene.set_material("extra", hg.Material("red", reflectance=(0.8, 0.1, 0.1)))  # no vertex moved
    s.ray_test(np.zeros((1, 3)), [[0, 0, 1]])
    assert s.stats["bvh_update"] == "refit"


# --------------------------------------------------------------------------- set_vertices / update
def test_set_vertices_moves_every_instance_and_checks_input(device):
    k = shapes.cube()
    root = hg.Node("root")
    root.add_child(hg.Node("a", kernel=k, transform=np.diag([1, 1, 1, 1.0])))
    t = np.eye(4)
    t[0, 3] = 5
    root.add_child(hg.Node("b", kernel=k, transform=t))
    scene = hg.Scene(root)
    s = hg.Session(scene, bvh_update="refit", device=device)
    scene.set_vertices("a", k.positions * 2)
    o = np.array([[0, 0, -10], [5, 0, -10]], np.float32)
    d = np.array([[0, 0, 1], [0, 0, 1]], np.float32)
    hit = s.ray_intersect(o, d)
    np.testing.assert_allclose(hit["t"], [8, 8])  # both instances doubled: faces at z = -2
    assert s.stats["bvh_update"] == "refit"
    with pytest.raises(hg.SceneError, match=r"expected positions of shape \(24, 3\)"):
        scene.set_vertices("a", np.zeros((5, 3)))
    with pytest.raises(hg.SceneError, match="NaN or infinity"):
        scene.set_vertices("a", np.full((24, 3), np.nan))
    with pytest.raises(hg.SceneError, match="needs a node with a mesh kernel"):
        scene.set_vertices("root", np.zeros((24, 3)))
    with pytest.raises(hg.SceneError, match="no node named"):
        scene.update(vertices={"nope": k.positions})


def test_update_applies_time_transforms_and_vertices():
    k = shapes.cube()
    root = hg.Node("root")
    a = root.add_child(hg.Node("a", kernel=k, animation=hg.Animation([0, 1], translate=[[0, 0, 0], [2, 0, 0]])))
    b = root.add_child(hg.Node("b", kernel=shapes.cube()))
    scene = hg.Scene(root)
    t = np.eye(4)
    t[1, 3] = 3
    scene.update(time=0.5, transforms={"b": t}, vertices={"a": (k.positions * 0.5, k.normals)})
    np.testing.assert_allclose(a.transform[:3, 3], [1, 0, 0])
    np.testing.assert_allclose(b.transform[:3, 3], [0, 3, 0])
    np.testing.assert_allclose(k.positions.max(0), [0.5, 0.5, 0.5])
    with pytest.raises(hg.SceneError, match="scene time must be a finite number"):
        scene.set_time(float("nan"))


# --------------------------------------------------------------------------- animation keys
def test_animation_interpolates_translate_slerps_rotate_and_holds_ends():
    a = hg.Animation([0, 2], translate=[[0, 0, 0], [4, 2, 0]], rotate=[{"axis": [0, 0, 1], "angle": 0},
                                                                          {"axis": [0, 0, 1], "angle": 90}],
                     scale=[1, 3])
    m = a.at(1.0)
    np.testing.assert_allclose(m[:3, 3], [2, 1, 0])
    half = rotate([0, 0, 1], 45)[:3, :3] @ np.diag([2, 2, 2])  # slerp halfway = 45 degrees; scale lerps to 2
    np.testing.assert_allclose(m[:3, :3], half, atol=1e-12)
    np.testing.assert_allclose(a.at(-5), a.at(0))  # before the first key: the first key holds
    np.testing.assert_allclose(a.at(9)[:3, :3], rotate([0, 0, 1], 90)[:3, :3] * 3, atol=1e-12)
    step = hg.Animation([0, 1, 2], translate=[[0, 0, 0], [1, 0, 0], [5, 0, 0]], interpolation="step")
    assert step.at(1.99)[0, 3] == 1 and step.at(2)[0, 3] == 5 and step.at(0.5)[0, 3] == 0


def test_slerp_takes_the_shorter_arc():
    # 350 degrees is -10 degrees: halfway is -5 degrees, not 175.
    a = hg.Animation([0, 1], rotate=[{"axis": [1, 0, 0], "angle": 0}, {"axis": [1, 0, 0], "angle": 350}])
    np.testing.assert_allclose(a.at(0.5)[:3, :3], rotate([1, 0, 0], -5)[:3, :3], atol=1e-12)


def test_matrix_keys_are_reproduced_at_key_times_and_interpolate_rigidly(rng):
    keys = []
    for i in range(3):
        m = rotate(rng.normal(size=3), rng.uniform(-180, 180)) @ np.diag([*rng.uniform(0.5, 2, 3), 1])
        m[:3, 3] = rng.normal(size=3)
        keys.append(m)
    a = hg.Animation([0, 1, 3], matrix=keys)
    for t, m in zip([0, 1, 3], keys):
        np.testing.assert_allclose(a.at(t), m, atol=1e-12)
    r = hg.Animation([0, 1], matrix=[rotate([0, 1, 0], 10), rotate([0, 1, 0], 70)])
    np.testing.assert_allclose(r.at(0.5), rotate([0, 1, 0], 40), atol=1e-12)  # a rotation, not a blend


def _animated_doc(animation, transform=None):
    node = {"name": "box", "kernel": "cube", "animation": animation}
    if transform is not None:
        node["transform"] = transform
    return {"kernels": {"cube": {"type": "cube"}}, "nodes": [node]}


@pytest.mark.parametrize("anim,message", [
    ({"times": [0, 1], "translate": [[0, 0, 0]]},
     r"\.animation\.translate: 1 key for 2 key times \(expected one key per time\)"),
    ({"times": [0, 1, 1], "translate": [[0, 0, 0]] * 3},
     r"\.animation\.times: key times must increase strictly; times\[2\] = 1 follows times\[1\] = 1"),
    ({"times": [0, 1]}, r"\.animation: no keys"),
    ({"translate": [[0, 0, 0]]}, r"\.animation: missing required field 'times'"),
    ({"times": [0], "rotate": [{"axis": [0, 0, 0], "angle": 5}]},
     r"\.animation\.rotate\[0\]: rotation axis must be 3 finite numbers, not all zero"),
    ({"times": [0], "rotate": [[0, 0, 1]]}, r"\.animation\.rotate\[0\]: expected"),
    ({"times": [0, 1], "scale": [1, 0]}, r"\.animation\.scale\[1\]: has a zero factor"),
    ({"times": [0], "scale": [1], "interpolation": "cubic"},
     r"\.animation\.interpolation: expected one of \"linear\", \"step\", got \"cubic\""),
    ({"times": [0], "matrix": [[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]], "translate": [[1, 2, 3]]},
     r"\.animation: give matrix keys or translate/rotate/scale keys, not both"),
    ({"times": [0], "matrix": [[[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]]},
     r"\.animation\.matrix\[0\]: the matrix is singular"),
    ({"times": [0], "matrix": [[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 1, 0, 1]]]},
     r"\.animation\.matrix\[0\]: the last row must be \[0, 0, 0, 1\]"),
    ({"times": [0], "translate": [[0, 0, 0]], "speed": 2}, r"\.animation: unknown field 'speed'"),
])
def test_bad_animation_keys_are_named_errors(anim, message):
    with pytest.raises(hg.SceneError, match=r"^anim\.json: \$\.nodes\[0\]" + message):
        load_dict(_animated_doc(anim), source="anim.json")


def test_bad_bvh_settings_are_named_errors():
    # CPU only: the settings are checked and resolved on the host.
    doc = _animated_doc({"times": [0], "translate": [[0, 0, 0]]})
    with pytest.raises(hg.SceneError, match=r"\$\.bvh\.builder: expected one of \"binned\", \"ploc\""):
        load_dict({**doc, "bvh": {"builder": "sah"}}, source="s.json")
    with pytest.raises(hg.SceneError, match=r"\$\.bvh\.refit_limit: expected a number >= 1"):
        load_dict({**doc, "bvh": {"refit_limit": 0.5}}, source="s.json")
    s = load_dict({**doc, "bvh": {"builder": "ploc", "update": "rebuild"}})
    assert (s.bvh.builder, s.bvh.update) == ("ploc", "rebuild")
    sess = hg.Session(s, device="cpu")
    assert sess.stats["bvh_builder"] == "ploc"


def test_json_animation_composes_with_the_static_transform_and_round_trips(tmp_path):
    doc = _animated_doc({"times": [0, 1], "translate": [[0, 0, 0], [1, 0, 0]],
                         "rotate": [[0, 0, 0, 1], {"axis": [0, 1, 0], "angle": 90}]},
                        transform=[{"scale": 0.5}])
    s = load_dict(doc)
    box = s.find("box")
    np.testing.assert_allclose(box.transform, np.diag([0.5, 0.5, 0.5, 1]))  # time 0
    s.set_time(1.0)
    expect = rotate([0, 1, 0], 90) @ np.diag([0.5, 0.5, 0.5, 1])  # A(t) @ static transform
    expect[0, 3] = 1
    np.testing.assert_allclose(box.transform, expect, atol=1e-12)
    assert s.time_range() == (0.0, 1.0)
    from hybridgi.loaders.json_writer import write_file
    out = tmp_path / "anim.json"
    write_file(s, out)
    back = hg.load_file(out)
    for t in (0.0, 0.3, 1.0):
        s.set_time(t)
        back.set_time(t)
        np.testing.assert_allclose(back.find("box").transform, box.transform, atol=1e-12)
    assert "animation" in json.loads(out.read_text())["nodes"][0]


# --------------------------------------------------------------------------- animated renders
def _moving_box_scene(width=64):
    """An emitting box on black, moving along world +x from x = -1 to x = 1 over t in [0, 1],
    seen from z = -5 (Mitsuba's camera: +x of the camera is the image's left)."""
    return load_dict({
        "camera": {"fov": 40, "width": width, "height": width,
                   "to_world": [{"look_at": {"origin": [0, 0, -5], "target": [0, 0, 0], "up": [0, 1, 0]}}]},
        "integrator": {"max_depth": 1},
        "kernels": {"cube": {"type": "cube"}},
        "nodes": [{"name": "box", "kernel": "cube", "transform": [{"scale": 0.3}],
                   "emitter": {"type": "area", "radiance": 1.0},
                   "animation": {"times": [0, 1], "translate": [[-1, 0, 0], [1, 0, 0]]}}],
    })


def _centroid_column(img):
    w = img.sum(axis=2)
    return float((w.sum(axis=0) * np.arange(img.shape[1])).sum() / w.sum())


def test_moving_box_moves_in_the_image_as_projected(device):
    scene = _moving_box_scene()
    s = hg.Session(scene, bvh_builder="ploc", device=device)
    cols, updates = [], []
    for t in (0.0, 0.5, 1.0):
        s.set_time(t)
        s.render_pass(16)
        cols.append(_centroid_column(s.image()))
        updates.append(s.stats["bvh_update"])
    # Pinhole projection of the box centre (x, 0, 0) at depth 5: column = W/2 - x / (5 tan 20 deg) * W/2.
    # The box's near face is at depth 4.7, so its image centre sits a little farther out; 2 px allowed.
    expect = [32 - x / (5 * math.tan(math.radians(20))) * 32 for x in (-1, 0, 1)]
    np.testing.assert_allclose(cols, expect, atol=2.0)
    assert cols[0] > cols[1] > cols[2]  # world +x is the image's left
    # Built once when the session started; a lone rigid box: every frame's refit tree is as good as a rebuild.
    assert updates == ["refit"] * 3 and s.stats["bvh_builds"] == 1


def test_cli_renders_numbered_frames(tmp_path):
    scene = tmp_path / "anim.json"
    doc = {
        "camera": {"fov": 40, "width": 16, "height": 16,
                   "to_world": [{"look_at": {"origin": [0, 0, -5], "target": [0, 0, 0], "up": [0, 1, 0]}}]},
        "integrator": {"max_depth": 1},
        "kernels": {"cube": {"type": "cube"}},
        "nodes": [{"kernel": "cube", "transform": [{"scale": 0.3}], "emitter": {"type": "area", "radiance": 1.0},
                   "animation": {"times": [0, 1], "translate": [[-1, 0, 0], [1, 0, 0]]}}],
    }
    scene.write_text(json.dumps(doc))
    r = run("render", scene, "--frames", "0:5:2", "--fps", "4", "--spp", "2", "-o", "f_%03d.exr", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    from hybridgi.codecs.image import read_image
    imgs = [read_image(tmp_path / f"f_{i:03d}.exr") for i in (0, 2, 4)]
    assert not (tmp_path / "f_001.exr").exists()
    cols = [_centroid_column(im) for im in imgs]
    assert cols[0] > cols[1] > cols[2]  # t = 0, 0.5, 1
    assert "frame 4 (t = 1 s)" in r.stdout and "1 build(s), 3 refit(s)" in r.stdout
    for args, msg in ((["--frames", "3:1"], "no frames"), (["--frames", "a:b"], "expected A:B"),
                      (["--frames", "0:2:0"], "step S >= 1"), (["--frames", "0:2", "-o", "same.exr"],
                                                               "exactly one frame number pattern"),
                      (["--frames", "0:2", "--fps", "0"], "--fps")):
        r = run("render", scene, "--spp", "1", *args, cwd=tmp_path)
        assert r.returncode == 2 and msg in r.stderr, (args, r.stderr)


def test_set_time_needs_a_scene_graph(tmp_path):
    # CPU only: the error is raised on the host.
    scene = _moving_box_scene(8)
    hg.save_scene_arrays(scene, tmp_path / "a.npz")
    s = hg.Session(hg.load_scene_arrays(tmp_path / "a.npz"), device="cpu")
    with pytest.raises(hg.SceneError, match="no scene graph to animate"):
        s.set_time(0.5)
