"""The CUDA backend: the same kernels as the CPU, so the same images in
expectation; the GPU BVH builder (PLOC) and primitives, checked exactly against the CPU and
NumPy; partial uploads after updates. Skipped where the module was built without CUDA or no GPU is
present (CI compiles the CUDA variant but has no GPU; run
scripts/gpu_check.sh on a GPU machine)."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi._core import testing
from hybridgi import _core

from test_render import block_z, load_reference, noise_variance

gpu = pytest.mark.skipif(not _core.cuda_available() or _core.cuda_device_count()[0] == 0,
                         reason="no CUDA device (or built without CUDA)")


def test_cuda_build_is_reported():
    n, err = _core.cuda_device_count()
    assert n >= 0
    if not _core.cuda_available():
        assert "without CUDA" in err


@gpu
@pytest.mark.parametrize("depth,spp", [(2, 256), (8, 512)])
def test_cuda_cornell_box_matches_mitsuba(depth, spp):
    ref_mean, ref_se, ref_spp = load_reference(f"cbox_d{depth}.npz")
    s = hg.Session(hg.cornell_box(), seed=21, max_depth=depth, device="cuda")
    s.render_pass(spp)
    img, var = s.image(), s.variance()
    noise = noise_variance(var, ref_se, ref_spp, spp)
    assert ((img - ref_mean) ** 2).sum() / noise.sum() < 1.15
    from scipy import stats
    z = block_z(img, ref_mean, noise)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size


@gpu
def test_cuda_and_cpu_agree_in_expectation():
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 64, 64
    a = hg.Session(scene, seed=1, device="cpu"); a.render_pass(256)
    b = hg.Session(scene, seed=2, device="cuda"); b.render_pass(256)
    z = (a.image() - b.image()) / np.sqrt(a.variance() + b.variance() + 1e-12)
    assert np.abs(z.mean()) < 0.05 and np.mean(np.abs(z) > 4) < 1e-3


@gpu
def test_cuda_is_deterministic_and_updates_work():
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 32, 32
    s = hg.Session(scene, seed=4, device="cuda")
    s.render_pass(8)
    first = s.image().copy()
    box = scene.find("small-box")
    m0 = box.transform.copy()
    m1 = m0.copy(); m1[0, 3] -= 0.3
    scene.set_transform(box, m1)
    s.render_pass(8)
    assert np.abs(s.image() - first).mean() > 1e-3
    scene.set_transform(box, m0)
    s.render_pass(8)
    assert s.image().tobytes() == first.tobytes()


# --------------------------------------------------------------------------- GPU BVH, parallel primitives, updates
@gpu
@pytest.mark.parametrize("dtype", [np.uint32, np.uint64])
def test_cuda_radix_sort_and_scan_equal_numpy(dtype):
    rng = np.random.default_rng(5)
    n = 300_001
    keys = rng.integers(0, np.iinfo(dtype).max, n, dtype=dtype, endpoint=True)
    keys[: n // 3] = keys[0]
    vals = rng.permutation(n).astype(np.uint32)
    for bits in (8 * np.dtype(dtype).itemsize, 30):
        sk, sv = _core.testing.radix_sort_pairs(keys, vals, bits, "cuda")
        mask = dtype((1 << bits) - 1) if bits < 8 * np.dtype(dtype).itemsize else np.iinfo(dtype).max
        order = np.argsort(keys & mask, kind="stable")
        np.testing.assert_array_equal(sk, keys[order])
        np.testing.assert_array_equal(sv, vals[order])
    x = rng.integers(0, 5, n).astype(np.uint32)
    out, total = _core.testing.exclusive_scan(x, "cuda")
    np.testing.assert_array_equal(out, np.concatenate([[0], np.cumsum(x, dtype=np.uint64)[:-1]]))
    assert total == int(x.sum())


@gpu
def test_cuda_ploc_tree_is_valid_and_matches_the_cpu_quality():
    from test_ploc import boxes_of, torus, tree_invariants
    b, c = boxes_of(*torus(500, 250))
    g = _core.testing.build_bvh(b, c, "ploc", "cuda")
    cpu = _core.testing.build_bvh(b, c, "ploc", "cpu")
    binned = _core.testing.build_bvh(b, c, "binned", "cpu")
    tree_invariants(g, b[:, :3], b[:, 3:])
    assert g["sah_cost"] <= 1.10 * binned["sah_cost"]
    assert abs(g["sah_cost"] - cpu["sah_cost"]) <= 0.03 * cpu["sah_cost"]  # FMA rounding may change ties


@gpu
def test_cuda_built_bvh_closest_hits_equal_cpu():
    from conftest import mesh_scene
    from test_bvh import random_rays
    from test_ploc import torus
    pos, idx = torus(500, 250)
    g = hg.Session(mesh_scene(pos, idx), device="cuda")  # PLOC on the GPU
    assert g.stats["bvh_builder"] == "ploc (cuda)"
    c = hg.Session(mesh_scene(pos, idx), device="cpu")
    o, d = random_rays(np.random.default_rng(2), 200_000, pos)
    hg_, hc = g.ray_intersect(o, d), c.ray_intersect(o, d)
    np.testing.assert_array_equal(hg_["t"], hc["t"])


# --------------------------------------------------------------------------- the BVH kept on the GPU
def _collapse_cases():
    from test_bvh import random_soup, spot_mesh
    from test_ploc import torus
    rng = np.random.default_rng(11)
    flat = random_soup(rng, 4000)
    flat[0][:, 2] = 0
    one = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32), np.array([[0, 1, 2]], np.uint32)
    return {"spot": spot_mesh(), "soup": random_soup(rng, 20000), "flat": flat, "one": one, "torus1m": torus(1000, 500)}


@gpu
@pytest.mark.parametrize("builder", ["binned", "ploc"])
def test_cuda_collapse_equals_host_collapse(builder):
    from test_collapse import assert_same_wide, tree_of
    for name, (pos, idx) in _collapse_cases().items():
        if name == "torus1m" and builder == "ploc":
            continue  # (the 1M PLOC build on the CPU takes seconds; binned covers the size)
        r = tree_of(pos, idx, builder)
        args = (r["nodes"], r["prim_index"], pos, idx)
        assert_same_wide(_core.testing.collapse_bvh(*args, mode="host"), _core.testing.collapse_bvh(*args, mode="cuda"))
    rng = np.random.default_rng(3)  # with shape primitives (ids >= num_tris)
    from test_bvh import random_soup
    pos, idx = random_soup(rng, 3000)
    lo = rng.uniform(-1, 1, (700, 3))
    r = tree_of(pos, idx, builder, np.concatenate([lo, lo + 0.1], 1).astype(np.float32))
    args = (r["nodes"], r["prim_index"], pos, idx, len(idx))
    assert_same_wide(_core.testing.collapse_bvh(*args, mode="host"), _core.testing.collapse_bvh(*args, mode="cuda"))


@gpu
def test_cuda_session_builds_and_collapses_on_the_device():
    from conftest import mesh_scene
    from test_ploc import torus
    pos, idx = torus(300, 200)
    s = hg.Session(mesh_scene(pos, idx), device="cuda")
    assert s.stats["bvh_builder"] == "ploc (cuda)" and s.stats["bvh_update"] == "build"
    plan = s.upload_plan()
    assert plan["bvh_nodes"][0] == "device" and plan["bvh_blocks"][0] == "device"
    nodes, prim = testing.bvh_arrays(s._core)  # downloaded on demand
    host = _core.testing.collapse_bvh(nodes, prim, pos, idx, mode="host")
    wn, wb, src = testing.wide_arrays(s._core)
    np.testing.assert_array_equal(wn, host["nodes"])
    np.testing.assert_array_equal(wb, host["blocks"])
    np.testing.assert_array_equal(src, host["src"])
    assert s.stats["bvh_build_ms"] >= s.stats["bvh_ploc_ms"] > 0 and s.stats["bvh_collapse_ms"] > 0
    s.render_pass(1)  # the kernels read the device-built tree


@gpu
def test_cuda_refit_on_the_device_is_exact_and_hits_equal_the_cpu():
    from conftest import mesh_scene
    from test_bvh import spot_mesh
    pos, idx = spot_mesh()
    scene = mesh_scene(pos, idx)
    s = hg.Session(scene, device="cuda", bvh_update="refit")
    _refit_exactly_with_brute_force_hits(s, [scene], pos, idx, 0.08, seed=5, rays=50_000)


def _refit_exactly_with_brute_force_hits(s, scenes, pos, idx, amp, seed, rays):
    """Move the mesh of every scene in `scenes` (s renders scenes[0]); s must refit, exactly,
    and its closest hits must equal brute force."""
    from test_bvh import random_rays
    from test_collapse import assert_exact_refit
    from test_dynamic import wave
    before = [a.copy() for a in testing.wide_arrays(s._core)]
    moved = wave(pos, amp)
    for sc in scenes:
        sc.set_vertices("mesh", moved)
    o, d = random_rays(np.random.default_rng(seed), rays, moved)
    hit = s.ray_intersect(o, d)
    assert s.stats["bvh_update"] == "refit"
    assert_exact_refit(s, moved, idx, before)
    t_ref, _ = _core.testing.brute_force_intersect(moved, idx, o, d)
    np.testing.assert_array_equal(hit["t"], t_ref)


@gpu
def test_cuda_too_deep_ploc_tree_falls_back_to_a_binned_tree_refit_on_the_device():
    """As tests/test_collapse.py's fallback test, on the GPU: a PLOC tree past the depth
    limit (lowered to 8) is replaced by the host's binned tree, uploaded and collapsed on
    the device (byte-equal to the host collapse), then refit there."""
    import re
    from conftest import mesh_scene
    from test_bvh import spot_mesh
    from test_collapse import assert_same_session_bvh
    pos, idx = spot_mesh()
    scenes = mesh_scene(pos, idx), mesh_scene(pos, idx)
    s = hg.Session(scenes[0], device="cuda", bvh_update="refit")
    ref = hg.Session(scenes[1], bvh_builder="binned", bvh_update="refit")
    for x in (s, ref):
        testing.set_bvh_max_depth(x._core, 8)
        x._scene_version = None
        x._upload()
    assert s.stats["bvh_builder"] == "binned", s.stats["bvh_builder"]
    assert re.fullmatch(r"PLOC tree depth \d+ > 8: built with binned SAH instead", s.stats["bvh_note"])
    assert_same_session_bvh(s, ref)
    _refit_exactly_with_brute_force_hits(s, scenes, pos, idx, 0.05, seed=8, rays=20_000)


@gpu
def test_cuda_kernels_trace_the_device_refit_tree():
    from test_dynamic import _triangle_cornell_box
    scene = _triangle_cornell_box()
    scene.camera.width, scene.camera.height = 32, 32
    s = hg.Session(scene, seed=3, device="cuda", bvh_update="refit")
    s.render_pass(2)
    box = scene.find("small-box")
    m = box.transform.copy()
    m[0, 3] -= 0.2
    scene.set_transform(box, m)
    s.render_pass(4)
    assert s.stats["bvh_update"] == "refit"
    fresh = hg.Session(scene, seed=3, device="cuda")  # a tree built on the moved scene
    fresh.render_pass(2); fresh.reset(); fresh.render_pass(4)
    a, b = s.image(), fresh.image()
    assert fresh.stats["bvh_update"] == "build" and a.mean() > 1e-3
    assert np.mean(np.any(a != b, axis=-1)) < 0.01  # equal but for exact ties between the trees


@gpu
def test_cuda_partial_uploads_give_the_same_image_as_a_fresh_upload():
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 32, 32
    s = hg.Session(scene, seed=3, device="cuda")
    s.render_pass(4)
    box = scene.find("small-box")
    m = box.transform.copy()
    m[0, 3] -= 0.2
    scene.set_transform(box, m)
    plan = s.upload_plan()
    # the GPU refit reads the positions, so set_scene sent their changed rows already
    moved = plan["uploaded_for_bvh"]["positions"]
    assert moved and moved[0] != "full" and plan["positions"] == [] and plan["materials"] == []
    assert plan["bvh_nodes"][0] == "device" and plan["bvh_blocks"][0] == "device"  # made there, never uploaded
    s.render_pass(4)
    fresh = hg.Session(scene, seed=3, device="cuda")
    fresh.render_pass(4)
    assert s.image().tobytes() == fresh.image().tobytes()
    assert s.upload_plan()["last_upload_bytes"] < fresh.upload_plan()["last_upload_bytes"]
@gpu
@pytest.mark.parametrize("integ", [dict(type="raycast"), dict(type="whitted"), dict(type="bdpt"),
                                   dict(type="bdpt", light_length=0), dict(type="bdpt", mis="balance")],
                         ids=["raycast", "whitted", "bdpt", "bdpt_light_stage_off", "bdpt_balance"])
def test_cuda_integrators_agree_with_cpu(integ):
    # the wavefront stages (BDPT: CUB scans, atomic splats) and the megakernels on the GPU
    from test_integrators import assert_same_image
    images = []
    for device, seed in (("cpu", 1), ("cuda", 2)):
        scene = hg.cornell_box()
        scene.camera.width, scene.camera.height = 32, 32
        scene.integrator.max_depth = 5
        for k, v in integ.items():
            setattr(scene.integrator, k, v)
        s = hg.Session(scene, seed=seed, device=device)
        s.render_pass(128)
        images.append((s.image().astype(np.float64), s.variance().astype(np.float64)))
    assert_same_image(*images)
    if integ["type"] == "raycast":
        s = hg.Session(scene, seed=3, device="cuda")
        s.render_pass(4)
        a = s.aovs()
        hit = s.ray_intersect(np.zeros((1, 3)) + scene.camera.to_world[:3, 3], scene.camera.to_world[:3, 2])
        assert a["prim_id"][16, 16] >= 0 and hit["prim"][0] >= 0


# --------------------------------------------------------------------------- every kind of scene on both backends
def _data(*p):
    from pathlib import Path
    return Path(__file__).parent.joinpath("data", *p)


def _xml(*p):
    return lambda: hg.load_file(_data("mitsuba", *p))


def _matpreview():
    # the Mitsuba file as it is, over the stand-in meshes and environment (tests/matpreview_standin.py)
    import tempfile
    import warnings
    from pathlib import Path
    from hybridgi.errors import SceneWarning
    from matpreview_standin import write_standin
    p = write_standin(Path(tempfile.mkdtemp(prefix="hg_matpreview_")))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        return hg.load_file(p)


def _fig8_down():
    from hybridgi.scenes import fig8
    return fig8("down")


def _implicit_kinds():
    # a Bezier teapot, an isosurface, an SDF smooth union and a quadric over a floor, one area light
    from hybridgi import sdf
    from hybridgi.scene.analytic.bezier import BezierKernel
    from hybridgi.scene.analytic.isosurface import IsosurfaceKernel
    from hybridgi.scene.analytic.quadric import EllipsoidKernel
    from integrator_scenes import quad, _rot, _scale, _tr
    root = hg.Node("root")
    root.add_child(quad("floor", _rot("x", -90) @ _scale(4), hg.Material("floor", reflectance=0.6)))
    root.add_child(quad("lamp", _tr(0, 2.5, 0) @ _rot("x", 90) @ _scale(0.6), hg.Material("lamp", reflectance=0.0),
                        hg.AreaEmitter(radiance=(8.0, 8.0, 8.0))))
    root.add_child(hg.Node("teapot", kernel=BezierKernel.from_file(_data("bezier", "teapot")),
                           transform=_tr(-0.8, 0, 0) @ _rot("x", -90) @ _scale(0.25),
                           material=hg.Material("t", reflectance=(0.8, 0.5, 0.3))))
    g = np.linspace(-1, 1, 24)
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    root.add_child(hg.Node("iso", kernel=IsosurfaceKernel((1 - (x * x + y * y + z * z)).astype(np.float32), 0.5, brick=4),
                           transform=_tr(0.8, 0.45, 0) @ _scale(0.03), material=hg.Material("i", reflectance=(0.3, 0.6, 0.8))))
    root.add_child(hg.Node("sdf", kernel=hg.SdfKernel(sdf.smooth_union(sdf.sphere(0.3), sdf.box([0.2, 0.2, 0.2]).translate([0.3, 0, 0]), k=0.1)),
                           transform=_tr(0, 0.35, -0.8), material=hg.Material("s", reflectance=(0.7, 0.7, 0.7))))
    root.add_child(hg.Node("ell", kernel=EllipsoidKernel(radii=(0.3, 0.2, 0.25)), transform=_tr(0, 0.2, 0.8),
                           material=hg.Material("e", reflectance=(0.9, 0.2, 0.2))))
    cam = hg.Camera.look_at([0, 1.6, 3.2], [0, 0.3, 0], [0, 1, 0], fov=45)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=5))


GPU_SCENES = {
    "shapes_and_shape_lights": _xml("shapes", "shapes.xml"),
    "sunsky": _xml("lights", "sunsky.xml"),
    "envmap": _xml("lights", "envmap.xml"),
    "texture_and_normal_maps": _xml("materials", "maps.xml"),
    "textured_rough_glass": _xml("materials", "textured_rough_glass.xml"),
    "plastic": _xml("materials", "plastic.xml"),
    "matpreview": _matpreview,
    "fig8_julia_spheres_mesh": _fig8_down,
    "bezier_isosurface_sdf_quadric": _implicit_kinds,
}


def scenes_agree_across_devices(make, devices=("cpu", "cuda"), spp=(256, 256), res=32):
    """Render make() on two devices with different seeds; the images must agree statistically."""
    from test_integrators import assert_same_image
    images = []
    for device, n, seed in zip(devices, spp, (1, 2)):
        sc = make()
        sc.camera.width, sc.camera.height = res, res
        s = hg.Session(sc, seed=seed, device=device)
        s.render_pass(n)
        images.append((s.image().astype(np.float64), s.variance().astype(np.float64)))
    for img, _ in images:  # something is seen and lit, in most pixels
        assert img.mean() > 1e-3 and np.mean(img.sum(axis=-1) > 0) > 0.5
    assert_same_image(*images)


@gpu
@pytest.mark.parametrize("name", list(GPU_SCENES))
def test_cuda_renders_every_kind_like_the_cpu(name):
    # issue #8: all shapes, materials, lights and textures run on the GPU from the same kernels
    scenes_agree_across_devices(GPU_SCENES[name])
