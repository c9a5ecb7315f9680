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


def emitter_pixels(scene, device="cpu", spp=4):
    """Pixels that see an emitter (or the environment) directly: where a max_depth 1 render (emission
    only) is non-zero, grown by 2 pixels for the reconstruction filter's reach. Their pixel-coverage
    noise (a bright edge seen by some samples of a pixel, not others) dominates any noise-weighted
    sum, so the squared-error ratio and the reflected-light mean leave them out (issue #20)."""
    s = hg.Session(scene, seed=1, device=device, max_depth=1)
    s.render_pass(spp)
    return ndimage.binary_dilation(s.image().max(axis=-1) > 0, iterations=2)


def compare_to_reference(img, var, name, spp, block=8, unlit_only=False, emitters=None):
    """(reference mean, squared-error ratio, block z-scores, min p) of a render against a stored
    Mitsuba reference. The ratio covers reflected light only where it is told where that is:
    `emitters` (emitter_pixels) masks the pixels that see an emitter and their neighbours;
    unlit_only skips pixels whose reference is >= 1 and their neighbours (a pixel the light's edge
    crosses can average below 1 next to a dark ceiling). Their pixel-coverage noise would dominate
    the ratio's noise sum, so that a 2% error in the reflected light hardly moves it."""
    ref_mean, ref_se, ref_spp = load_reference(name)
    assert img.shape == ref_mean.shape
    # A relative floor of 1e-4 for pixels without noise (an emitter or environment seen
    # directly): Mitsuba's float32 accumulation leaves ~3e-6 relative rounding there.
    noise = noise_variance(var, ref_se, ref_spp, spp) + (1e-4 * ref_mean) ** 2
    keep = reflected(ref_mean, unlit_only, emitters)
    ratio = ((img - ref_mean) ** 2)[keep].sum() / noise[keep].sum()
    z = block_z(img, ref_mean, noise, b=block)
    return ref_mean, ratio, z, (2 * stats.norm.sf(np.abs(z))).min()


def reflected(ref_mean, unlit_only=False, emitters=None):
    """The pixels compare_to_reference's ratio and mean use (see there)."""
    keep = np.ones(ref_mean.shape[:2], bool)
    if unlit_only:
        keep &= ~ndimage.binary_dilation(ref_mean.max(axis=-1) >= 1.0)
    if emitters is not None:
        keep &= ~emitters
    return keep


def assert_matches_reference(img, var, name, spp, block=8, unlit_only=False, emitters=None):
    """The three checks every Mitsuba comparison makes (issue #20 tightened the first and third).
    With `emitters` (emitter_pixels), the mean is over reflected light; the block tests cover all."""
    ref_mean, ratio, z, p_min = compare_to_reference(img, var, name, spp, block, unlit_only, emitters)
    # 1. The blocks' squared z-scores average to 1 within 4 of their standard deviations (chi-square per
    #    degree of freedom, sqrt(2 / n) for n blocks). This replaced the pixel ratio sum err^2 / sum noise
    #    < 1.15, which pixels at light edges dominated: in the Cornell box (8 bounces, 256 spp) it moved
    #    from 0.99 to 1.00 when the reflected light was 2% low, while this statistic goes from 1.0 to 1.3
    #    at 0.5% and 2.2 at 1% (a block sums 64 pixels, so a small bias adds up against its noise).
    assert_block_chi2(z)
    # 2. Block z-test with a Bonferroni bound over all blocks.
    assert p_min > 0.01 / z.size, f"block z-test failed: max |z| = {np.abs(z).max():.2f}"
    # 3. The image mean (per channel) agrees to well within a percent.
    keep = reflected(ref_mean, False, emitters)
    np.testing.assert_allclose(img[keep].mean(axis=0), ref_mean[keep].mean(axis=0), rtol=0.01)


def assert_block_chi2(z):
    """The blocks' squared z-scores average to 1 within 4 of their standard deviations, sqrt(2 / n) for
    n block-channels (a chi-square per degree of freedom): catches a small bias spread over many blocks
    that no single block shows."""
    chi2 = float(np.mean(z ** 2))
    assert chi2 < 1 + 4 * np.sqrt(2 / z.size), f"block z^2 averages {chi2:.3f} ({z.size} blocks)"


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
    img, var = s.image(), s.variance()
    em = emitter_pixels(hg.cornell_box(), device)
    assert 0.005 < em.mean() < 0.02  # the light and its edges
    assert_matches_reference(img, var, f"cbox_d{depth}.npz", spp, emitters=em)
    # Negative control: the reflected light 1% low fails (its chi-square: 2.1-2.3 at 8 bounces, 15 at 2).
    with pytest.raises(AssertionError):
        assert_matches_reference(np.where(em[..., None], img, 0.99 * img), var, f"cbox_d{depth}.npz", spp, emitters=em)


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
    # The camera sees a patch 0.009 wide; the falloff's curvature over it leaves at most 4e-4
    # relative (at 18 degrees), so 1.5e-3 holds and a 1% error (the negative control) fails.
    for ang, f in ((0.0, 1.0), (5.0, 1.0), (12.0, 0.8), (15.0, 0.5), (18.0, 0.2), (25.0, 0.0)):
        x = h * np.tan(np.radians(ang))
        cos_t = np.cos(np.radians(ang))
        expected = 0.8 / np.pi * I * f * cos_t / (h / cos_t) ** 2
        got = _radiance_at(root, x, 0, device)
        np.testing.assert_allclose(got, expected, rtol=1.5e-3, atol=1e-7)
        if f > 0:
            with pytest.raises(AssertionError):
                np.testing.assert_allclose(0.99 * got, expected, rtol=1.5e-3, atol=1e-7)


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
    # With and without eq. 16's absorption event (off by default) the Cornell box
    # converges to the same image; with it, paths are shorter (fewer rays per sample).
    ref_mean, ref_se, ref_spp = load_reference("cbox_d8.npz")
    scene = hg.cornell_box()
    assert scene.integrator.absorbs is False  # the path tracer's default
    scene.integrator.absorption = True
    # i.i.d. samples: the statistic uses Session.variance(). (Seed 13 of the eq. 16 render gives a block
    # at p = 0.007 of the Bonferroni bound; over 12 other seeds per mode the smallest was 0.018.)
    s = hg.Session(iid(scene), seed=14, device=device)
    s.render_pass(128)
    noise = noise_variance(s.variance(), ref_se, ref_spp, 128)
    assert ((s.image() - ref_mean) ** 2).sum() / noise.sum() < 1.15
    z = block_z(s.image(), ref_mean, noise)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size
    with_abs = hg.Session(scene, seed=13, device=device).render_pass(16)
    without = hg.Session(hg.cornell_box(), seed=13, device=device).render_pass(16)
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


def assert_renders_agree(a_img, a_var, b_img, b_var, block=4):
    """Two independent renders of the same scene estimate the same image (i.i.d. variances):
    block sums' z-scores (blocks of block x block pixels, near-Gaussian where single pixels at
    a few dozen spp are not), their worst (Bonferroni) and their average square (chi-square per
    degree of freedom within 4 of its standard deviations), and the image means within 4 of
    their standard errors per channel."""
    def blk(x):
        h, w, _ = x.shape
        return x.reshape(h // block, block, w // block, block, 3).sum(axis=(1, 3))
    z = (blk(a_img) - blk(b_img)) / np.sqrt(blk(a_var) + blk(b_var) + 1e-12)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size, f"worst block |z| = {np.abs(z).max():.2f}"
    assert_block_chi2(z)
    n = a_img[..., 0].size
    se = np.sqrt((a_var.sum(axis=(0, 1)) + b_var.sum(axis=(0, 1))) / n ** 2)
    d = a_img.mean(axis=(0, 1)) - b_img.mean(axis=(0, 1))
    assert np.all(np.abs(d) < 4 * se), f"image means differ by {d / se} standard errors"


def test_direct_lighting_one_and_all_agree(device):
    # The paper's two modes converge to the same image. (The per-pixel z-test this used before
    # needed a 5% error to fail; issue #20.)
    a = hg.Session(_many_lights_scene("one"), seed=1, device=device)
    a.render_pass(256)
    b = hg.Session(_many_lights_scene("all"), seed=2, device=device)
    st = b.render_pass(64)
    A, VA, B, VB = a.image(), a.variance(), b.image(), b.variance()
    assert_renders_agree(A, VA, B, VB)
    # Negative controls: `all` 2% off either way fails (measured 2% low, seeds 1-6: block chi-square 2.8-3.1
    # against a bound of 1.41, image means 8-12 standard errors apart; 1% low: means 4.3-6.6 apart, fails too).
    with pytest.raises(AssertionError):
        assert_renders_agree(A, VA, 1.02 * B, 1.02 ** 2 * VB)
    with pytest.raises(AssertionError):
        assert_renders_agree(A, VA, 0.98 * B, 0.98 ** 2 * VB)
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
