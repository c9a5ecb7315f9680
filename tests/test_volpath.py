"""The volumetric path tracer (issue #17 step 2; integrators/volpath.h, docs/media.md): media on
nodes and the camera, null boundaries, delta tracking with spectral MIS, NEE through media.

Correctness: a white furnace (an albedo-1 medium under a constant environment is invisible),
Beer-Lambert per pixel for camera rays and in closed form for shadow rays, volpath estimates the
path tracer's image on medium-free scenes, and a Mitsuba 3 volpath reference (a chromatic HG
medium behind a null boundary, area and point light). Each has a negative control it must reject."""
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from hybridgi.render import camera_tangents
from hybridgi.scene.analytic.sphere import SphereKernel
from hybridgi.scene.media import Medium, medium_record_dtype
from hybridgi.scene.phases import Phase
from hybridgi.scene import shapes

from integrator_scenes import caustic_scene, small_cornell_box
from media_compare import masked_z, sphere_mask
from test_integrators import assert_same_image, render
from test_render import assert_matches_reference, compare_to_reference
from conftest import iid

NULL = hg.Material("boundary", type="bsdf", components=[{"type": "null"}])


def _ball_scene(medium, camera_inside=False, width=32, max_depth=-1):
    """A unit sphere of `medium` behind a null boundary under a constant environment of radiance 1."""
    root = hg.Node("root")
    root.add_child(hg.Node("ball", kernel=SphereKernel(), material=NULL, interior=medium))
    root.add_child(hg.Node("env", kernel=hg.ConstantLightKernel(1.0)))
    if camera_inside:
        cam = hg.Camera.look_at([0.1, 0.2, 0.3], [1, 0.2, -0.5], [0, 1, 0], fov=70, width=width, height=width,
                                medium=medium)
    else:
        cam = hg.Camera.look_at([0, 0, 4], [0, 0, 0], [0, 1, 0], fov=30, width=width, height=width)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type="volpath", max_depth=max_depth))


def _mean_and_se(scene, spp, device, seed=1):
    s = hg.Session(iid(scene), seed=seed, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(spp)
    img, var = s.image().astype(np.float64), s.variance().astype(np.float64)
    return img.mean(axis=(0, 1)), np.sqrt(var.sum(axis=(0, 1))) / (img.shape[0] * img.shape[1])


# ---------------------------------------------------------------- white furnace
FOG = dict(sigma_t=(1.0, 2.0, 4.0), phase=Phase("henyey_greenstein", g=0.5))


def _furnace_medium(kind, albedo):
    if kind == "homogeneous":
        return Medium("homogeneous", albedo=albedo, **FOG)
    # a random 16^3 density grid on the sphere's bounding cube: delta tracking with null collisions,
    # ratio tracking on the shadow rays (r_u, r_l differ per channel)
    dens = np.random.default_rng(0).random((16, 16, 16)).astype(np.float32) ** 2
    to_world = np.diag([2.0, 2.0, 2.0, 1.0])
    to_world[:3, 3] = -1.0
    return Medium("heterogeneous", density=dens, sigma_t=(2.0, 4.0, 8.0), albedo=albedo, to_world=to_world,
                  phase=Phase("henyey_greenstein", g=0.5))


@pytest.mark.parametrize("kind", ["homogeneous", "heterogeneous"])
@pytest.mark.parametrize("inside", [False, True], ids=["outside", "camera_in_fog"])
def test_white_furnace_medium_is_invisible(kind, inside, device):
    # Under a constant environment L = 1 an albedo-1 medium neither absorbs nor emits: the radiance
    # field stays 1 everywhere, whatever the (chromatic) extinction and phase function.
    mean, se = _mean_and_se(_ball_scene(_furnace_medium(kind, 1.0), inside), 128, device)
    assert np.all(np.abs(mean - 1.0) <= 5 * se + 1e-5), (mean, se)
    # negative control: albedo 0.98 loses energy at every scattering and must be seen
    mean, se = _mean_and_se(_ball_scene(_furnace_medium(kind, 0.98), inside), 128, device)
    assert np.abs((mean - 1.0) / se).max() > 5, (mean, se)


# ---------------------------------------------------------------- Beer-Lambert
SIGMA = np.array([0.5, 1.0, 2.0])


def _expected_transmittance(cam, sigma, sub=8, moments=False):
    """Pixel means of exp(-sigma * chord) through the unit sphere, over sub x sub points per pixel
    (box filter), for the pinhole camera at (0, 0, 4) looking down -z (the image is symmetric).
    moments: also the variance of one sample: with spectral MIS a path escapes with probability
    average(T) and then weighs T / average(T), so its second moment is T^2 / average(T)."""
    tx, ty = camera_tangents(cam)
    w, h = cam.width, cam.height
    u = (np.arange(w * sub) + 0.5) / (w * sub) * 2 - 1
    v = (np.arange(h * sub) + 0.5) / (h * sub) * 2 - 1
    x, y = np.meshgrid(u * tx, v * ty)
    d = np.stack([x, y, -np.ones_like(x)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.array([0.0, 0.0, 4.0])
    b = d @ o
    disc = b * b - (o @ o - 1.0)
    chord = 2 * np.sqrt(np.maximum(disc, 0.0))
    t = np.exp(-chord[..., None] * sigma)
    mean = t.reshape(h, sub, w, sub, 3).mean(axis=(1, 3))
    if not moments:
        return mean
    m2 = (t ** 2 / t.mean(axis=-1, keepdims=True)).reshape(h, sub, w, sub, 3).mean(axis=(1, 3))
    return mean, m2 - mean ** 2


def test_beer_lambert_per_pixel(device):
    # An absorbing-only sphere (albedo 0) in front of the environment: each pixel is the mean of
    # exp(-sigma_t * chord) over its area, per channel (delta tracking with spectral MIS).
    sc = _ball_scene(Medium("homogeneous", sigma_t=tuple(SIGMA), albedo=0.0))
    spp = 1024
    s = hg.Session(iid(sc), seed=2, device=device)  # i.i.d. samples: the z-scores use the per-sample variance
    s.render_pass(spp)
    img = s.image().astype(np.float64)

    def z_of(sigma):  # against the exact mean and variance of the pixel estimates
        ref, v1 = _expected_transmittance(sc.camera, sigma, moments=True)
        return (img - ref) / np.sqrt(v1 / spp + 1e-12)

    inside = _expected_transmittance(sc.camera, SIGMA) < 0.999  # pixels that see the sphere
    z = z_of(SIGMA)[inside]
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size, np.abs(z).max()
    assert abs(np.mean(z ** 2) - 1) < 4 * np.sqrt(2 / z.size), np.mean(z ** 2)
    assert np.all(img[~inside] == 1.0)  # the environment, seen past the sphere
    # negative control: the same sphere with sigma_t 2% off is rejected (sum of z over the sphere)
    zw = z_of(SIGMA * 1.02)[inside]
    assert np.abs(z.sum(axis=0) / np.sqrt(len(z))).max() < 4
    assert np.abs(zw.sum(axis=0) / np.sqrt(len(zw))).max() > 5


def test_emission_of_an_absorbing_medium(device):
    # An emitting, absorbing-only sphere (albedo 0, Le, no other light): L = Le (1 - exp(-sigma_t chord))
    # along each camera ray (pbrt-v4 §14.2.2: sigma_a Le at every collision).
    le = np.array([2.0, 1.0, 0.5])
    sc = _ball_scene(Medium("homogeneous", sigma_t=tuple(SIGMA), albedo=0.0, emission=tuple(le)))
    sc.remove_node("env")
    spp = 256
    s = hg.Session(iid(sc), seed=3, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(spp)
    img, var = s.image().astype(np.float64), s.variance().astype(np.float64)
    t = _expected_transmittance(sc.camera, SIGMA)
    assert np.all(img[t >= 0.999] == 0.0)
    inside = np.broadcast_to((t < 0.95).all(axis=-1, keepdims=True), t.shape)  # (edge pixels: few collisions)

    def z_of(le):
        ref = le * (1 - _expected_transmittance(sc.camera, SIGMA))
        return ((img - ref) / np.sqrt(var + 1e-12))[inside]

    z = z_of(le)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size, np.abs(z).max()
    assert np.abs(z.sum() / np.sqrt(z.size)) < 4
    # negative control: 2% less emission
    zw = z_of(le * 0.98)
    assert np.abs(zw.sum() / np.sqrt(zw.size)) > 5


def _shadow_slab_scene(sigma):
    # A point light above a diffuse floor, an absorbing slab (a null-bounded box, z in [1.2, 1.5])
    # between them; the camera (z = 1) looks straight down below the slab.
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=shapes.rectangle(), transform=np.diag([50, 50, 1, 1]),
                           material=hg.Material("f", reflectance=0.8)))
    slab = np.diag([5.0, 5.0, 0.15, 1.0])
    slab[2, 3] = 1.35
    root.add_child(hg.Node("slab", kernel=shapes.cube(), transform=slab, material=NULL,
                           interior=Medium("homogeneous", sigma_t=tuple(sigma), albedo=0.0)))
    lamp = np.eye(4)
    lamp[2, 3] = 2.0
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(10.0), transform=lamp))
    cam = hg.Camera.look_at([0, 0, 1], [0, 0, 0], [0, 1, 0], fov=1.0, width=8, height=8)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type="volpath", max_depth=2))


def test_shadow_rays_accumulate_transmittance_through_null_boundaries(device):
    # Radiance straight below the lamp: a/pi * I/h^2 * exp(-sigma_t * 0.3), in closed form
    # (homogeneous media: ratio tracking is Beer-Lambert exactly).
    s = hg.Session(_shadow_slab_scene(SIGMA), device=device)
    s.render_pass(4)
    expected = 0.8 / np.pi * 10.0 / 4.0 * np.exp(-SIGMA * 0.3)
    img = s.image().reshape(-1, 3)
    np.testing.assert_allclose(img, np.broadcast_to(expected, img.shape), rtol=1e-3)
    # negative control: 2% more extinction is outside the tolerance
    assert not np.allclose(img, 0.8 / np.pi * 10.0 / 4.0 * np.exp(-SIGMA * 1.02 * 0.3), rtol=1e-3)


# ---------------------------------------------------------------- no media: the path tracer
@pytest.mark.parametrize("make", [small_cornell_box, caustic_scene], ids=["cornell_box", "caustic"])
def test_volpath_estimates_the_path_tracers_image_without_media(make, device):
    pt = render(make(32, 32), 384, device=device, seed=21, type="path")
    vp = render(make(32, 32), 384, device=device, seed=22, type="volpath")
    assert_same_image(pt, vp)


def test_a_wrong_volpath_image_fails_the_comparison(device):
    pt = render(small_cornell_box(32, 32), 384, device=device, seed=21, type="path")
    sc = small_cornell_box(32, 32)
    sc.find("light").emitter = hg.AreaEmitter(radiance=tuple(0.97 * np.array(sc.find("light").emitter.radiance)))
    vp = render(sc, 384, device=device, seed=22, type="volpath")
    with pytest.raises(AssertionError):
        assert_same_image(pt, vp)


# ---------------------------------------------------------------- Mitsuba 3 reference
MEDIA_XML = "data/mitsuba/media/hg_sphere.xml"


SPP = 1024


def _sphere_mask(cam, c=np.array([0.0, 0.6, 0.0]), r=0.6):
    """Pixels whose centre ray hits the medium sphere of hg_sphere.xml."""
    return sphere_mask(cam, c, r)


def _sphere_z(img, var, sc, name="media_hg_sphere.npz", spp=SPP):
    """Per channel: z of the sum over the sphere's pixels against the reference."""
    return masked_z(img, var, name, spp, _sphere_mask(sc.camera))


def _hg_sphere(device, scale=1.0, spp=SPP):
    from pathlib import Path
    sc = hg.load_file(Path(__file__).parent / MEDIA_XML)
    if scale != 1.0:
        m = sc.find("ball").interior
        sc.set_media("ball", interior=Medium("homogeneous", phase=m.phase, sigma_t=tuple(np.array(m.params["sigma_t"]) * scale),
                                             albedo=m.params["albedo"], scale=m.params["scale"]))
    s = hg.Session(sc, seed=5, device=device)
    s.render_pass(spp)
    return s.image().astype(np.float64), s.variance().astype(np.float64), sc


def test_hg_sphere_matches_mitsuba_volpath(device):
    img, var, sc = _hg_sphere(device)
    assert_matches_reference(img, var, "media_hg_sphere.npz", SPP)
    assert np.all(np.abs(_sphere_z(img, var, sc)) < 4)  # the medium's own pixels, summed


@pytest.mark.parametrize("scale", [1.02, 0.98])
def test_hg_sphere_comparison_rejects_a_wrong_extinction(scale, device):
    # sigma_t 2% off: the sphere's pixels (the environment seen through it) give it away
    img, var, sc = _hg_sphere(device, scale=scale)
    assert np.abs(_sphere_z(img, var, sc)).max() > 5


# ---------------------------------------------------------------- plumbing and bad input
def test_media_reach_the_material_records():
    from hybridgi.scene.storage import SceneStorages, record_dtypes
    c = record_dtypes()["constants"]
    fog, smoke = Medium("homogeneous", sigma_t=2.0), Medium("homogeneous", sigma_t=0.5)
    glass = hg.Material("g", type="bsdf", components=[{"type": "dielectric"}])
    root = hg.Node("root")
    for i, (inside, outside) in enumerate([(fog, None), (smoke, fog), (None, None)]):
        root.add_child(hg.Node(f"s{i}", kernel=SphereKernel(center=(3.0 * i, 0, 0)), material=glass,
                               interior=inside, exterior=outside))
    st = SceneStorages(hg.Scene(root, camera=hg.Camera(medium=smoke)))
    a = st.arrays()
    mats = a["materials"][a["shapes"]["material"]]
    # one shared Material, three records: one per medium interface (and the plain one)
    assert len(set(a["shapes"]["material"].tolist())) == 3
    assert [tuple(r) for r in zip(mats["medium_interior"], mats["medium_exterior"])] == [(0, -1), (1, 0), (-1, -1)]
    assert [bool(f & c["MATERIAL_MEDIUM_INTERFACE"]) for f in mats["flags"]] == [True, True, False]
    assert len(a["media"]) == 2 and int(a["camera_medium"]) == 1
    np.testing.assert_allclose(a["media"].view(medium_record_dtype("homogeneous"))["sigma_t"][:, 0], [2.0, 0.5])


def test_the_core_checks_medium_indices():
    from hybridgi.render import SerializedScene
    from hybridgi.scene.storage import SceneStorages
    sc = _ball_scene(_furnace_medium("homogeneous", 1.0), width=8)
    a = dict(SceneStorages(sc).arrays())
    a["materials"] = a["materials"].copy()
    a["materials"]["medium_interior"] = 3  # only medium 0 exists
    with pytest.raises(hg.SceneError, match="material 0: medium index out of range"):
        hg.Session(SerializedScene(a, sc.camera, sc.integrator, "bad"))
    a = dict(SceneStorages(sc).arrays())
    a["camera_medium"] = np.int32(1)
    with pytest.raises(hg.SceneError, match="camera_medium: medium index out of range"):
        hg.Session(SerializedScene(a, sc.camera, sc.integrator, "bad"))


def test_json_media_round_trip_and_errors(tmp_path):
    from hybridgi.loaders.json_writer import write_file
    d = {"version": 1, "camera": {"width": 8, "height": 8, "medium": "fog"}, "integrator": {"type": "volpath"},
         "media": {"fog": {"type": "homogeneous", "sigma_t": [1, 2, 3], "albedo": 0.9,
                           "phase": {"type": "henyey_greenstein", "g": 0.3}}},
         "materials": {"boundary": {"type": "bsdf", "components": [{"type": "null"}]}},
         "kernels": {"ball": {"type": "sphere", "radius": 2.0}, "sky": {"type": "constant", "radiance": 1.0}},
         "nodes": [{"name": "ball", "kernel": "ball", "material": "boundary", "interior": "fog"}, {"kernel": "sky"}]}
    p = tmp_path / "s.json"
    p.write_text(json.dumps(d))
    sc = hg.load_file(p)
    assert sc.find("ball").interior is sc.camera.medium and sc.camera.medium.phase == Phase("henyey_greenstein", g=0.3)
    write_file(sc, tmp_path / "back.json")
    back = hg.load_file(tmp_path / "back.json")
    assert hg.render(sc, spp=2, seed=1).tobytes() == hg.render(back, spp=2, seed=1).tobytes()
    for where, patch, msg in [
            ("node", lambda d: d["nodes"][0].update(exterior="smoke"),
             r"\$\.nodes\[0\]\.exterior: unknown medium 'smoke' \(defined: fog\)"),
            ("camera", lambda d: d["camera"].update(medium="smog"), r"\$\.camera\.medium: unknown medium 'smog'"),
            ("value", lambda d: d["media"]["fog"].update(albedo=1.5), r"\$\.media\.fog: .*albedo"),
            ("field", lambda d: d["media"]["fog"].update(colour=1), r"\$\.media\.fog: unknown field 'colour'")]:
        bad = json.loads(json.dumps(d))
        patch(bad)
        p.write_text(json.dumps(bad))
        with pytest.raises(hg.SceneError, match=msg):
            hg.load_file(p)


def test_media_must_be_medium_objects():
    with pytest.raises(hg.SceneError, match="node 'n': interior must be a Medium or None, got str"):
        hg.Node("n", interior="fog")
    with pytest.raises(hg.SceneError, match="camera medium must be a Medium or None"):
        hg.Camera(medium=0.5)


# ---------------------------------------------------------------- camera in fog, dielectric boundary
def _fog_glass(device, spp, edit=None):
    from pathlib import Path
    sc = hg.load_file(Path(__file__).parent / "data/mitsuba/media/fog_glass.xml")
    if edit is not None:
        edit(sc)
    s = hg.Session(sc, seed=7, device=device)
    s.render_pass(spp)
    return s.image().astype(np.float64), s.variance().astype(np.float64)


def test_camera_in_fog_with_a_glass_sphere_matches_mitsuba_volpath(device):
    # The camera's medium, a null-bounded fog box, a dielectric boundary between the fog (exterior)
    # and a dense medium (interior): the medium followed across reflection and refraction.
    img, var = _fog_glass(device, 1024)
    assert_matches_reference(img, var, "media_fog_glass.npz", 1024)


def _no_camera_medium(sc):
    sc.camera.medium = None


def _glass_exterior_vacuum(sc):
    g = sc.find("glass")
    sc.set_media(g, interior=g.interior, exterior=None)


@pytest.mark.parametrize("edit", [_no_camera_medium, _glass_exterior_vacuum], ids=["camera_in_vacuum", "no_exterior"])
def test_fog_glass_comparison_rejects_wrong_media(edit, device):
    # the camera outside the fog (its 3.6 m of fog missing), or the fog missing around the glass
    img, var = _fog_glass(device, 1024, edit)
    from test_render import compare_to_reference
    _, ratio, z, p_min = compare_to_reference(img, var, "media_fog_glass.npz", 1024)
    assert ratio > 1.15 or p_min < 0.01 / z.size, (ratio, p_min)


def test_scene_arrays_carry_the_media(tmp_path):
    # .npz scene arrays: the medium records, grids and the camera's medium travel with the rest
    from pathlib import Path
    sc = hg.load_file(Path(__file__).parent / "data/mitsuba/media/fog_glass.xml")
    sc.camera.width = sc.camera.height = 16
    hg.save_scene_arrays(sc, tmp_path / "s.npz")
    a, b = hg.render(sc, spp=4, seed=1), hg.render(hg.load_scene_arrays(tmp_path / "s.npz"), spp=4, seed=1)
    assert a.tobytes() == b.tobytes()
    sc.camera.medium = None  # (and the camera's medium matters)
    assert hg.render(sc, spp=4, seed=1).tobytes() != a.tobytes()


# ---------------------------------------------------------------- a heterogeneous grid against Mitsuba 3
GRID_XML = Path(__file__).parent / "data/mitsuba/media/grid_sphere.xml"
GRID_SPP = 4096  # the smoke is thin: a 2% sigma_t error moves the sphere's pixel sum by about 8 sigma here


def _grid_sphere(device, scale=None):
    """grid_sphere.xml: Mitsuba's heterogeneous medium with gridvolume sigma_t and albedo (.vol files,
    placed by to_world), translated by loaders/mitsuba/media.py; `scale` overrides the file's 1.5."""
    sc = hg.load_file(GRID_XML, params=None if scale is None else {"scale": repr(scale)})
    s = hg.Session(sc, seed=5, device=device)
    s.render_pass(GRID_SPP)
    return s.image().astype(np.float64), s.variance().astype(np.float64), sc


def test_grid_medium_matches_mitsuba_volpath(device):
    img, var, sc = _grid_sphere(device)
    assert_matches_reference(img, var, "media_grid_sphere.npz", GRID_SPP)
    assert np.all(np.abs(_sphere_z(img, var, sc, "media_grid_sphere.npz", GRID_SPP)) < 4)  # the medium's pixels, summed


@pytest.mark.parametrize("scale", [1.5 * 1.02, 1.5 * 0.98])
def test_grid_comparison_rejects_a_wrong_scale(scale, device):
    # sigma_t 2% off: the sphere's pixels (the grid's smoke and what is seen through it) give it away
    img, var, sc = _grid_sphere(device, scale)
    assert np.abs(_sphere_z(img, var, sc, "media_grid_sphere.npz", GRID_SPP)).max() > 5


def test_gridvolume_translation_follows_mitsuba():
    from hybridgi.codecs.mitsuba_vol import load_vol
    m = hg.load_file(GRID_XML).find("ball").interior
    assert m.type == "heterogeneous" and m.params["scale"] == 1.5
    # Mitsuba's default use_grid_bbox=false: the grid fills the unit cube under to_world, not the file's box
    want = np.array([[1.2, 0, 0, -0.6], [0, 1.2, 0, 0], [0, 0, 1.2, -0.6], [0, 0, 0, 1]])
    np.testing.assert_allclose(m.params["to_world"], want, atol=1e-12)
    grid, _box = load_vol(GRID_XML.parent / "smoke8.vol")
    np.testing.assert_array_equal(m.params["density"], grid)


def test_gridvolume_errors_name_the_element(tmp_path):
    xml = GRID_XML.read_text().replace('value="smoke8.vol"', 'value="missing.vol"')
    (tmp_path / "s.xml").write_text(xml)
    with pytest.raises(hg.SceneError, match=r"s\.xml:\d+.*file 'missing\.vol' not found"):
        hg.load_file(tmp_path / "s.xml")
    bad = tmp_path / "bad.vol"
    bad.write_bytes((GRID_XML.parent / "smoke8.vol").read_bytes()[:100])
    (tmp_path / "t.xml").write_text(GRID_XML.read_text().replace('value="smoke8.vol"', f'value="{bad}"'))
    with pytest.raises(hg.SceneError, match=r"t\.xml:\d+.*gridvolume.*truncated"):
        hg.load_file(tmp_path / "t.xml")
