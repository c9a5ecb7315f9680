"""Rendering correctness: analytic scenes, Mitsuba 3 references, determinism,
scene updates and serialization."""
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage, stats

import hybridgi as hg

from conftest import inward_cube, iid

REF = Path(__file__).parent / "data" / "references"


def load_reference(name):
    ref = np.load(REF / name)
    return ref["mean"].astype(np.float32), ref["stderr"].astype(np.float64), int(ref["spp_total"])


def noise_variance(var, ref_se, ref_spp, spp):
    """Variance of (ours - reference) per pixel. Where all of our few samples
    happened to be equal (a penumbra tail seen by no sample yet) the sample
    variance is 0; the reference's per-sample variance, scaled to our sample
    count, stands in as a floor there."""
    return np.maximum(var, ref_se ** 2 * ref_spp / spp) + ref_se ** 2


def compare_to_reference(img, var, name, spp, block=8, unlit_only=False):
    """(image mean, reference mean, squared-error ratio, block z-scores, min p) of a
    render against a stored Mitsuba reference. unlit_only skips pixels that see the
    light (reference > 1) and their neighbours (a pixel the light's edge crosses can
    average below 1 next to a dark ceiling), whose pixel-coverage noise would dominate
    the ratio."""
    ref_mean, ref_se, ref_spp = load_reference(name)
    assert img.shape == ref_mean.shape
    # A relative floor of 1e-4 for pixels without noise (an emitter or environment seen
    # directly): Mitsuba's float32 accumulation leaves ~3e-6 relative rounding there.
    noise = noise_variance(var, ref_se, ref_spp, spp) + (1e-4 * ref_mean) ** 2
    keep = ~ndimage.binary_dilation(ref_mean.max(axis=-1) >= 1.0) if unlit_only else np.ones(img.shape[:2], bool)
    ratio = ((img - ref_mean) ** 2)[keep].sum() / noise[keep].sum()
    z = block_z(img, ref_mean, noise, b=block)
    return ref_mean, ratio, z, (2 * stats.norm.sf(np.abs(z))).min()


def assert_matches_reference(img, var, name, spp, block=8, unlit_only=False):
    """The three checks every Mitsuba comparison makes."""
    ref_mean, ratio, z, p_min = compare_to_reference(img, var, name, spp, block, unlit_only)
    # 1. Squared error against the reference, bounded by what the noise alone explains.
    assert ratio < 1.15, f"squared error is {ratio:.3f}x what the noise explains"
    # 2. Block z-test with a Bonferroni bound over all blocks.
    assert p_min > 0.01 / z.size, f"block z-test failed: max |z| = {np.abs(z).max():.2f}"
    # 3. The image mean (per channel) agrees to well within a percent.
    np.testing.assert_allclose(img.mean(axis=(0, 1)), ref_mean.mean(axis=(0, 1)), rtol=0.01)


def block_z(img, ref_mean, noise, b=8):
    """z-scores of 8x8-pixel block sums: near-Gaussian even where pixels are not."""
    h, w, _ = img.shape
    blk = lambda x: x.reshape(h // b, b, w // b, b, 3).sum(axis=(1, 3))
    return (blk(img) - blk(ref_mean)) / np.sqrt(blk(noise) + 1e-12)


# ---------------------------------------------------------------- analytic scenes
@pytest.mark.parametrize("max_depth,expected", [(1, 1.0), (2, 1.5), (4, 1.875), (-1, 2.0)])
def test_white_furnace(max_depth, expected, device):
    # Inside a closed diffuse enclosure with albedo a and emitted radiance Le on
    # every surface, L = Le * sum_{k<D} a^k: exactly 1.875 for D = 4, a = 0.5, and
    # Le / (1 - a) = 2 without a depth limit (Russian roulette keeps it unbiased).
    cam = hg.Camera.look_at([0.2, -0.1, 0.3], [1, 0.4, -0.2], [0, 1, 0], fov=80, width=32, height=32)
    scene = hg.Scene(inward_cube(0.5, 1.0), camera=cam, integrator=hg.Integrator(max_depth=max_depth))
    s = hg.Session(iid(scene), seed=3, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(64)
    img, var = s.image(), s.variance()
    mean = img.mean()
    se = np.sqrt(var.sum()) / img.size  # pixels are independent
    assert abs(mean - expected) <= 5 * se + 1e-5, (mean, expected, se)
    assert np.all(np.isfinite(img))
    if max_depth == 1:  # emitters seen directly: every pixel is exact
        np.testing.assert_allclose(img, expected, rtol=1e-6)


def test_point_light_irradiance(device):
    # A point light of intensity I at height h above a large diffuse floor of
    # albedo a: the radiance straight below is a/pi * I / h^2 (max_depth 2).
    I, h, a = 10.0, 2.0, 0.8
    root = hg.Node("root")
    floor = hg.Node("floor", kernel=hg.scene.shapes.rectangle(), transform=np.diag([50, 50, 1, 1]),
                    material=hg.Material("f", reflectance=a))
    lamp = hg.Node("lamp", kernel=hg.PointLightKernel(I), transform=_translate(0, 0, h))
    root.add_child(floor)
    root.add_child(lamp)
    cam = hg.Camera.look_at([0, 0, 1], [0, 0, 0], [0, 1, 0], fov=1.0, width=8, height=8)
    s = hg.Session(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=2)), device=device)
    s.render_pass(4)
    np.testing.assert_allclose(s.image(), a / np.pi * I / h ** 2, rtol=1e-3)


def _translate(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


# ---------------------------------------------------------------- Mitsuba references
@pytest.mark.parametrize("depth,spp", [(2, 64), (8, 256)])  # 256: at 128 spp fireflies make the variance estimate heavy-tailed
def test_cornell_box_matches_mitsuba(depth, spp, device):
    # i.i.d. samples: the statistic uses Session.variance()
    s = hg.Session(iid(hg.cornell_box()), seed=11, max_depth=depth, device=device)
    s.render_pass(spp)
    assert_matches_reference(s.image(), s.variance(), f"cbox_d{depth}.npz", spp)


def test_a_wrong_render_fails_the_mitsuba_comparison(device):
    # The comparison must be able to fail: a 3% darker light is caught.
    ref_mean, ref_se, ref_spp = load_reference("cbox_d8.npz")
    scene = hg.cornell_box()
    light = scene.find("light")
    light.emitter = hg.AreaEmitter(radiance=tuple(0.97 * np.array(light.emitter.radiance)))
    s = hg.Session(iid(scene), seed=11, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(128)
    img, var = s.image(), s.variance()
    z = block_z(img, ref_mean, noise_variance(var, ref_se, ref_spp, 128))
    assert (2 * stats.norm.sf(np.abs(z))).min() < 0.01 / z.size


# ---------------------------------------------------------------- determinism
def test_same_seed_same_image_for_any_thread_count():
    # CPU only: the thread count is the CPU backend's (OpenMP) schedule.
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 48, 40
    a = hg.render(scene, spp=8, seed=5, threads=1)
    b = hg.render(scene, spp=8, seed=5, threads=2)
    assert a.tobytes() == b.tobytes()
    c = hg.render(scene, spp=8, seed=6, threads=2)
    assert a.tobytes() != c.tobytes()


def test_progressive_passes_accumulate_the_same_samples(device):
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 32, 32
    one = hg.render(scene, spp=8, seed=1, device=device)
    four = hg.render(scene, spp=8, seed=1, passes=4, device=device)
    np.testing.assert_allclose(one, four, rtol=1e-5, atol=1e-7)


# ---------------------------------------------------------------- updates and serialization
def test_moving_a_node_rewrites_only_its_range(device):
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 32, 32
    s = hg.Session(scene, seed=2, device=device)
    s.render_pass(4)
    before = s.image().copy()
    box = scene.find("small-box")
    m0 = box.transform.copy()
    m1 = m0.copy()
    m1[0, 3] -= 0.3
    scene.set_transform(box, m1)
    s.render_pass(4)
    assert s._storages.rewritten == 1
    assert s.spp == 4, "the film restarts after an edit"
    moved = s.image().copy()
    assert np.abs(moved - before).mean() > 1e-3
    scene.set_transform(box, m0)  # moving back reproduces the first image exactly
    s.render_pass(4)
    assert s.image().tobytes() == before.tobytes()


def test_changing_a_material_changes_the_image(device):
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 32, 32
    s = hg.Session(scene, seed=2, device=device)
    s.render_pass(4)
    base = s.image().copy()
    scene.set_material("large-box", hg.Material("blue", reflectance=(0.05, 0.05, 0.8)))
    s.render_pass(4)
    img = s.image()
    assert img[..., 2].mean() > base[..., 2].mean() and img[..., 0].mean() < base[..., 0].mean()


def test_changing_an_emitter_changes_the_image(device):
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 16, 16
    s = hg.Session(scene, seed=2, device=device)
    s.render_pass(4)
    base = s.image().mean()
    light = scene.find("light")
    scene.set_emitter(light, hg.AreaEmitter(radiance=tuple(2 * np.array(light.emitter.radiance))))
    s.render_pass(4)
    np.testing.assert_allclose(s.image().mean(), 2 * base, rtol=1e-5)  # same samples, twice the light


def test_adding_and_removing_nodes(device):
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 16, 16
    s = hg.Session(scene, seed=0, device=device)
    n0 = s.render_pass(1)["primitives"]
    extra = hg.Node("extra", kernel=hg.scene.shapes.cube(), transform=np.diag([0.1, 0.1, 0.1, 1.0]))
    scene.add_node(extra)
    assert s.render_pass(1)["primitives"] == n0 + 12
    scene.remove_node(extra)
    assert s.render_pass(1)["primitives"] == n0


def test_serialized_arrays_render_identically(tmp_path, device):
    scene = hg.cornell_box()
    scene.camera.width, scene.camera.height = 24, 24
    hg.save_scene_arrays(scene, tmp_path / "cbox.npz")
    loaded = hg.load_scene_arrays(tmp_path / "cbox.npz")
    a = hg.render(scene, spp=4, seed=9, device=device)
    b = hg.render(loaded, spp=4, seed=9, device=device)
    assert a.tobytes() == b.tobytes()


def test_bad_serialized_file(tmp_path):
    p = tmp_path / "junk.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(hg.SceneError, match="junk.npz"):
        hg.load_scene_arrays(p)
    with pytest.raises(hg.SceneError, match="no such file"):
        hg.load_scene_arrays(tmp_path / "missing.npz")


@pytest.mark.parametrize("kw,msg", [({"spp": 0}, "spp"), ({"spp": 2.5}, "spp"), ({"seed": -1}, "seed"),
                                    ({"threads": 0}, "threads"), ({"max_depth": 0}, "max_depth"),
                                    ({"device": "tpu"}, "device")])
def test_bad_api_arguments(kw, msg):
    # CPU only: the arguments are checked before any backend is touched.
    scene = hg.cornell_box()
    with pytest.raises(hg.HybridGIError, match=msg):
        hg.render(scene, **{"spp": 1, **kw})


# ---------------------------------------------------------------- materials in the furnace
def _furnace_with(material, device, max_depth=-1, spp=64):
    """An emissive diffuse enclosure (albedo 0.5, Le 1) holding a cube of `material`
    seen by the camera: lossless materials must look exactly like the walls, L = 2."""
    root = inward_cube(0.5, 1.0, size=3.0)
    root.add_child(hg.Node("obj", kernel=hg.scene.shapes.cube(), material=material,
                           transform=np.diag([0.8, 0.8, 0.8, 1.0])))
    cam = hg.Camera.look_at([0.5, 0.7, 2.9], [0, 0, 0], [0, 1, 0], fov=40, width=24, height=24)
    # i.i.d. samples: the statistic uses Session.variance()
    s = hg.Session(iid(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=max_depth))), seed=8, device=device)
    s.render_pass(spp)
    return s.image(), s.variance()


@pytest.mark.parametrize("material", [
    hg.Material("mirror", type="bsdf", components=[{"type": "mirror"}]),
    hg.Material("glass", type="bsdf", components=[{"type": "dielectric", "eta": 1.5}]),
    hg.Material("mix", type="bsdf", components=[{"type": "mirror", "weight": 0.5}, {"type": "lambert", "weight": 0.5}],
                two_sided=True),
], ids=lambda m: m.name)
def test_furnace_lossless_materials_are_invisible(material, device):
    # In the furnace the radiance field is uniform (L = Le / (1 - a) = 2), and a
    # lossless surface (total albedo 1: a mirror, smooth glass, half mirror +
    # half white Lambert) reflects or transmits exactly that. (Rough
    # dielectrics lose energy to single-scattering masking, as in Mitsuba.)
    img, var = _furnace_with(material, device)
    se = np.sqrt(var.sum()) / img.size
    assert abs(img.mean() - 2.0) <= 5 * se + 2e-3, (img.mean(), se)


def test_component_selection_rules_agree(device):
    # Eq. 16 (throughput-weighted choice) and plain weight choice estimate the same image.
    comps = [{"type": "lambert", "weight": (0.5, 0.2, 0.1)}, {"type": "ward", "weight": 0.3, "alpha_x": 0.2}]
    a_img, a_var = _furnace_with(hg.Material("a", type="bsdf", components=comps), device, max_depth=6)
    b_img, b_var = _furnace_with(hg.Material("b", type="bsdf", components=comps, selection="weight"), device, max_depth=6)
    z = (a_img.mean(axis=(0, 1)) - b_img.mean(axis=(0, 1))) / np.sqrt((a_var.sum(axis=(0, 1)) + b_var.sum(axis=(0, 1))) / (24 * 24) ** 2)
    assert np.all(np.abs(z) < 4), z


def test_material_weights_must_conserve_energy():
    with pytest.raises(hg.SceneError, match="eq. 12"):
        hg.Material("bad", type="bsdf", components=[{"type": "lambert", "weight": 0.7}, {"type": "blinn", "weight": 0.5}])
    m = hg.Material("ok", type="bsdf", normalize=True,
                    components=[{"type": "lambert", "weight": 0.7}, {"type": "blinn", "weight": 0.5}])
    np.testing.assert_allclose(np.sum([c.weight for c in m.components], axis=0), 1.0)
    with pytest.raises(hg.SceneError, match="unknown parameter"):
        hg.Material("bad", type="bsdf", components=[{"type": "ward", "roughness": 0.1}])
    with pytest.raises(hg.SceneError, match="unknown"):
        hg.Material("bad", type="bsdf", components=[{"type": "velvet"}])


# ---------------------------------------------------------------- delta lights (issue #5 in part)
def _floor_with(light_node, h=2.0):
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=hg.scene.shapes.rectangle(), transform=np.diag([50, 50, 1, 1]),
                           material=hg.Material("f", reflectance=0.8)))
    root.add_child(light_node)
    return root


def _radiance_at(root, x, y, device, fov=0.5):
    cam = hg.Camera.look_at([x, y, 1], [x, y, 0], [0, 1, 0], fov=fov, width=4, height=4)
    return hg.render(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=2)), spp=4, device=device).mean(axis=(0, 1))


def test_spot_light_falloff_like_mitsuba(device):
    # Pointing straight down from h = 2: full intensity inside the beam (10 deg),
    # linear in angle to 0 at the cutoff (20 deg), nothing beyond.
    I, h = 10.0, 2.0
    m = np.diag([1.0, -1.0, -1.0, 1.0]); m[2, 3] = h  # local +z -> world -z
    root = _floor_with(hg.Node("spot", kernel=hg.SpotLightKernel(I, cutoff_angle=20, beam_width=10), transform=m))
    for ang, f in ((0.0, 1.0), (5.0, 1.0), (15.0, 0.5), (25.0, 0.0)):
        x = h * np.tan(np.radians(ang))
        cos_t = np.cos(np.radians(ang))
        expected = 0.8 / np.pi * I * f * cos_t / (h / cos_t) ** 2
        np.testing.assert_allclose(_radiance_at(root, x, 0, device), expected, rtol=2e-2, atol=1e-6)


def test_directional_light_irradiance(device):
    # Irradiance E at 60 degrees from the normal: radiance a/pi * E cos(60).
    E = 3.0
    t = np.radians(60.0)
    # local +z -> the direction of travel, (sin t, 0, -cos t)
    z = np.array([np.sin(t), 0.0, -np.cos(t)]); x = np.array([0.0, 1.0, 0.0]); y = np.cross(z, x)
    m = np.eye(4); m[:3, 0], m[:3, 1], m[:3, 2] = x, y, z
    root = _floor_with(hg.Node("sun", kernel=hg.DirectionalLightKernel(E), transform=m))
    np.testing.assert_allclose(_radiance_at(root, 0, 0, device), 0.8 / np.pi * E * np.cos(t), rtol=1e-3)


def test_delta_lights_from_json():
    s = hg.load_dict({"kernels": {"s": {"type": "spot", "intensity": 5, "cutoff_angle": 30},
                                  "d": {"type": "directional", "irradiance": [1, 2, 3]}},
                      "nodes": [{"name": "a", "kernel": "s"}, {"name": "b", "kernel": "d"}]})
    assert s.find("a").kernel.beam_width == 22.5  # Mitsuba's default: 3/4 of the cutoff
    with pytest.raises(hg.SceneError, match="cutoff"):
        hg.load_dict({"kernels": {"s": {"type": "spot", "intensity": 5, "cutoff_angle": 200}}})


def test_absorption_event_is_unbiased_and_shortens_paths(device):
    # With and without eq. 16's absorption event the Cornell box converges to the
    # same image; with it, paths are shorter (fewer rays per sample).
    ref_mean, ref_se, ref_spp = load_reference("cbox_d8.npz")
    scene = hg.cornell_box()
    scene.integrator.absorption = False
    s = hg.Session(iid(scene), seed=13, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(128)
    noise = noise_variance(s.variance(), ref_se, ref_spp, 128)
    assert ((s.image() - ref_mean) ** 2).sum() / noise.sum() < 1.15
    z = block_z(s.image(), ref_mean, noise)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size
    with_abs = hg.Session(hg.cornell_box(), seed=13, device=device).render_pass(16)
    without = hg.Session(scene, seed=13, device=device).render_pass(16)
    assert with_abs["rays"] < 0.8 * without["rays"]


def _many_lights_scene(direct):
    # Five small emitters of different colours above a diffuse floor, plus a point light.
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=hg.scene.shapes.rectangle(), transform=np.diag([3, 3, 1, 1]),
                           material=hg.Material("f", reflectance=0.7)))
    rng = np.random.default_rng(4)
    for i in range(5):
        m = np.diag([0.15, 0.15, 1.0, 1.0]) @ np.diag([1, -1, -1, 1])  # facing down
        m[:3, 3] = (rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(0.5, 1.5))
        root.add_child(hg.Node(f"lamp{i}", kernel=hg.scene.shapes.rectangle(), transform=m,
                               emitter=hg.AreaEmitter(radiance=tuple(rng.uniform(1, 8, 3)))))
    p = np.eye(4); p[:3, 3] = (0.3, -0.2, 1.0)
    root.add_child(hg.Node("point", kernel=hg.PointLightKernel(0.5), transform=p))
    cam = hg.Camera.look_at([0, -2.5, 2.5], [0, 0, 0], [0, 0, 1], fov=50, width=32, height=32)
    # i.i.d. samples: the z-tests (here and in test_lights.py) use Session.variance()
    return iid(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=3, direct=direct)))


def test_direct_lighting_one_and_all_agree(device):
    # The paper's two modes converge to the same image: a per-pixel z-test.
    a = hg.Session(_many_lights_scene("one"), seed=1, device=device)
    a.render_pass(256)
    b = hg.Session(_many_lights_scene("all"), seed=2, device=device)
    st = b.render_pass(64)
    z = (a.image() - b.image()) / np.sqrt(a.variance() + b.variance() + 1e-10)
    p = 2 * stats.norm.sf(np.abs(z))
    assert p.min() > 0.01 / p.size, np.abs(z).max()
    assert abs(a.image().mean() / b.image().mean() - 1) < 0.01
    # `all` traces one shadow ray per light (6) at each vertex instead of one.
    one = hg.Session(_many_lights_scene("one"), seed=2, device=device).render_pass(64)
    assert st["rays"] > 2.5 * one["rays"]


def test_white_furnace_under_a_constant_environment(device):
    # The classic white furnace: a white Lambertian convex object under a uniform
    # environment of radiance 1 is invisible (it reflects exactly 1 everywhere),
    # with NEE, BSDF sampling and MIS all active.
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=hg.scene.shapes.cube(), material=hg.Material("white", reflectance=1.0)))
    root.add_child(hg.Node("sky", kernel=hg.ConstantLightKernel(1.0)))
    cam = hg.Camera.look_at([2.5, 1.5, 3.0], [0, 0, 0], [0, 1, 0], fov=40, width=24, height=24)
    for direct in ("one", "all"):
        # i.i.d. samples: the statistic uses Session.variance()
        s = hg.Session(iid(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=-1, direct=direct))), seed=5, device=device)
        s.render_pass(64)
        img, var = s.image(), s.variance()
        se = np.sqrt(var.sum()) / img.size
        assert abs(img.mean() - 1.0) < 5 * se + 1e-4, (direct, img.mean(), se)
        assert np.abs(img - 1.0).max() < 0.25  # no pixel far off: no leaks, no acne
    # A grey (0.5) box with a depth limit of 2 shows exactly 0.5 (one bounce of a uniform field).
    root.children[0].material = hg.Material("grey", reflectance=0.5)
    s = hg.Session(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=2)), seed=5, device=device)
    s.render_pass(64)
    box_pixels = s.image()[8:16, 8:16]
    np.testing.assert_allclose(box_pixels.mean(), 0.5, rtol=0.02)
