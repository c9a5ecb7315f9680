"""The CUDA backend: the same kernels as the CPU, so the same images in
expectation; the GPU BVH builder (PLOC) and primitives, checked exactly against the CPU and
NumPy; partial uploads after updates. Skipped where the module was built without CUDA or no GPU is
present (CI compiles the CUDA variant but has no GPU; run
scripts/gpu_check.sh on a GPU machine)."""
import numpy as np
import pytest

import hybridgi as hg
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
        sk, sv = _core.radix_sort_pairs(keys, vals, bits, "cuda")
        mask = dtype((1 << bits) - 1) if bits < 8 * np.dtype(dtype).itemsize else np.iinfo(dtype).max
        order = np.argsort(keys & mask, kind="stable")
        np.testing.assert_array_equal(sk, keys[order])
        np.testing.assert_array_equal(sv, vals[order])
    x = rng.integers(0, 5, n).astype(np.uint32)
    out, total = _core.exclusive_scan(x, "cuda")
    np.testing.assert_array_equal(out, np.concatenate([[0], np.cumsum(x, dtype=np.uint64)[:-1]]))
    assert total == int(x.sum())


@gpu
def test_cuda_ploc_tree_is_valid_and_matches_the_cpu_quality():
    from test_ploc import boxes_of, torus, tree_invariants
    b, c = boxes_of(*torus(500, 250))
    g = _core.build_bvh(b, c, "ploc", "cuda")
    cpu = _core.build_bvh(b, c, "ploc", "cpu")
    binned = _core.build_bvh(b, c, "binned", "cpu")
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
    assert plan["positions"] and plan["positions"][0] != "full" and plan["materials"] == []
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
