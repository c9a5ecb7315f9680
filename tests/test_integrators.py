"""The configurable pipeline (issue #7): ray casting with AOVs, Whitted ray tracing, path
tracing and bidirectional path tracing, selected in the scene, from Python and on the CLI.

Correctness: BDPT and the path tracer converge to the same image (two-sample z-tests), each
BDPT strategy alone (MIS off) is unbiased for its path length, the MIS weights of all
strategies sum to one over random paths (a C++ hook), Whitted matches Mitsuba 3's path
tracer on scenes where the two models coincide, and the AOVs match analytic values."""
import json

import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from hybridgi._core import testing
from hybridgi.errors import HybridGIError, SceneError, SceneWarning
from hybridgi.loaders.mitsuba import UnsupportedError
from hybridgi.scene import shapes
from hybridgi.scene.analytic.disk import DiskKernel
from hybridgi.scene.analytic.sphere import SphereKernel
from hybridgi.scene.graph import INTEGRATORS

from integrator_scenes import (caustic_scene, light_up_room, quad, small_cornell_box, sphere_kernel,
                               write_whitted_scene, _rot, _scale, _tr)
from conftest import assert_same_samples, iid
from test_render import block_z, load_reference, noise_variance

# ---------------------------------------------------------------- helpers


def render(scene, spp, seed=0, threads=None, strategy=None, *, device, **integ):
    integ.setdefault("sampler", "independent")  # the comparisons use the returned i.i.d. variance
    for k, v in integ.items():
        setattr(scene.integrator, k, v)
    s = hg.Session(scene, seed=seed, threads=threads, device=device)
    if strategy is not None:
        s.set_strategy(*strategy)
    s.render_pass(spp)
    return s.image().astype(np.float64), s.variance().astype(np.float64)


def two_sample(a, b, block=4):
    """Block z-scores of two independent renders (image, variance): block sums are close to
    Gaussian even where single pixels (caustics, light tracing splats) are heavy-tailed."""
    (ia, va), (ib, vb) = a, b
    h, w, _ = ia.shape
    blk = lambda x: x.reshape(h // block, block, w // block, block, 3).sum(axis=(1, 3))
    # a floor for blocks that are noise-free in both (float rounding, grazing measure-zero terms)
    floor = (1e-6 * max(float(ia.mean()), 1e-3)) ** 2 * block * block
    return (blk(ia) - blk(ib)) / np.sqrt(blk(va) + blk(vb) + floor)


def assert_same_image(a, b, block=4, robust=False):
    """Same expected image: no block beyond the Bonferroni bound, the blocks' mean z^2 within
    4 sigma of its chi-square expectation 1, and each channel's image mean within 4 standard errors.

    robust: the mean z^2 clips each block's at 9 and its sigma counts blocks, not blocks x channels
    (in grey scenes the three channels are one variable). The clip keeps a heavy-tailed block (a
    rare path that found the lamp, its variance estimate off by it) from deciding the mean; the
    block test still sees it. Measured over 24 seed pairs of each BDPT_CASE: 4 of 72 comparisons
    failed the plain mean z^2, none the robust one (one caustic failed the block test in both);
    all 72 with a 2% dimmer lamp fail both. The plain one stays where a test's power needs it
    (tiny images: test_bdpt_media's negative controls)."""
    z = two_sample(a, b, block)
    p_min = (2 * stats.norm.sf(np.abs(z))).min()
    assert p_min > 0.01 / z.size, f"block z-test failed: max |z| = {np.abs(z).max():.2f}"
    blocks = z.shape[0] * z.shape[1] if robust else z.size
    chi = np.minimum(z ** 2, 9.0).mean() if robust else np.mean(z ** 2)
    assert chi < 1 + 4 * np.sqrt(2 / blocks), f"mean block z^2 is {chi:.3f} ({blocks} blocks)"
    n = a[0].shape[0] * a[0].shape[1]
    se = np.sqrt((a[1] + b[1]).sum(axis=(0, 1))) / n
    d = a[0].mean(axis=(0, 1)) - b[0].mean(axis=(0, 1))
    assert np.all(np.abs(d) < 4 * se), f"image means differ by {d / se} standard errors"


# ---------------------------------------------------------------- selection and validation
def test_absorption_defaults_to_the_integrator_types_choice(tmp_path):
    # Unset, eq. 16's absorption event is on for bdpt only (docs/benchmarks.md, "Default termination");
    # a value set explicitly wins, None gives the choice back, and the scene format keeps the difference.
    from hybridgi.loaders.json_writer import scene_to_dict
    i = hg.Integrator()
    assert i.absorption is None and [(t, hg.Integrator(type=t).absorbs) for t in INTEGRATORS] == \
        [(t, t == "bdpt") for t in INTEGRATORS]
    i.type = "bdpt"
    i.absorption = False
    assert not i.absorbs
    i.absorption = None
    assert i.absorbs
    with pytest.raises(SceneError, match="absorption must be true or false .*got 'yes'"):
        i.absorption = "yes"
    sc = small_cornell_box(16, 16)
    assert "absorption" not in scene_to_dict(sc)["integrator"]
    sc.integrator.absorption = True
    assert scene_to_dict(sc)["integrator"]["absorption"] is True
    # the render follows it: with the event paths are shorter, so fewer rays for the same samples
    sc.integrator.type = "bdpt"
    rays = {}
    for a in (None, True, False):
        sc.integrator.absorption = a
        rays[a] = hg.Session(sc, seed=3).render_pass(4)["rays"]
    assert rays[None] == rays[True] < 0.8 * rays[False]


def test_integrator_names_and_field_checks():
    # CPU only: the checks run on the host before any backend is involved.
    assert INTEGRATORS == ("raycast", "whitted", "path", "bdpt", "volpath", "dvr")
    i = hg.Integrator()
    assert i.type == "path"
    for t in INTEGRATORS:
        i.type = t
    with pytest.raises(SceneError, match="integrator type must be one of raycast, whitted, path, bdpt, volpath, dvr, got 'bpt'"):
        i.type = "bpt"
    with pytest.raises(SceneError, match="integrator mis must be 'power' or 'balance'"):
        hg.Integrator(mis="cutoff")
    with pytest.raises(SceneError, match="light_length must be -1"):
        hg.Integrator(light_length=-2)
    with pytest.raises(SceneError, match="eye_length must be -1 .* or an integer >= 1, got 0"):
        hg.Integrator(eye_length=0)
    with pytest.raises(SceneError, match="max_depth must be -1"):
        i.max_depth = 0
    with pytest.raises(SceneError, match="has no field 'depth'"):
        i.depth = 3
    with pytest.raises(SceneError, match="bdpt needs a finite max_depth in 1..64"):
        hg.Integrator(type="bdpt", max_depth=-1)
    sc = small_cornell_box(8, 8)
    sc.integrator.type = "bdpt"
    sc.integrator.max_depth = -1  # fields are checked alone; the combination before rendering
    with pytest.raises(SceneError, match="bdpt needs a finite max_depth"):
        hg.Session(sc).render_pass(1)
    sc.integrator.max_depth = 4
    with pytest.raises(SceneError, match="bdpt needs a finite max_depth"):
        hg.Session(sc, max_depth=-1).render_pass(1)
    with pytest.raises(HybridGIError, match=r"no AOVs rendered yet: render a pass with Session\(\.\.\., aovs=True\)"):
        s = hg.Session(sc)
        s.render_pass(1)
        s.aovs()


def test_json_scene_selects_integrator(tmp_path):
    from pathlib import Path
    import hybridgi.scenes
    d = json.loads((Path(hybridgi.scenes.__file__).parent / "cornell_box.json").read_text())
    d["integrator"] = {"type": "bdpt", "max_depth": 5, "light_length": 3, "eye_length": 4, "mis": "balance"}
    d["camera"]["width"] = d["camera"]["height"] = 8
    p = tmp_path / "s.json"
    p.write_text(json.dumps(d))
    sc = hg.load_file(p)
    assert (sc.integrator.type, sc.integrator.light_length, sc.integrator.eye_length, sc.integrator.mis) == \
        ("bdpt", 3, 4, "balance")
    from hybridgi.loaders.json_writer import write_file
    write_file(sc, tmp_path / "back.json")
    assert hg.load_file(tmp_path / "back.json").integrator == sc.integrator
    d["integrator"] = {"type": "bidir"}
    p.write_text(json.dumps(d))
    with pytest.raises(SceneError, match=r'\$\.integrator\.type: expected one of "raycast", "whitted", "path", "bdpt", "volpath", "dvr", got "bidir"'):
        hg.load_file(p)
    d["integrator"] = {"type": "bdpt", "max_depth": -1}
    p.write_text(json.dumps(d))
    with pytest.raises(SceneError, match=r"\$\.integrator: integrator bdpt needs a finite max_depth"):
        hg.load_file(p)
    hg.save_scene_arrays(sc, tmp_path / "s.npz")
    assert hg.load_scene_arrays(tmp_path / "s.npz").integrator == sc.integrator


def _xml(tmp_path, integrator):
    p = tmp_path / "s.xml"
    p.write_text(f'''<scene version="3.0.0"><shape type="rectangle"/>
<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/>
<integer name="height" value="8"/><rfilter type="box"/></film></sensor>
{integrator}
</scene>''')
    return p


def test_mitsuba_xml_integrators(tmp_path):
    s = hg.load_file(_xml(tmp_path, '<integrator type="direct"><integer name="emitter_samples" value="4"/></integrator>'))
    assert (s.integrator.type, s.integrator.max_depth) == ("path", 2)  # Mitsuba's direct = paths of 2 edges
    s = hg.load_file(_xml(tmp_path, '<integrator type="bdpt"><integer name="max_depth" value="6"/>'
                                    '<boolean name="lightImage" value="true"/></integrator>'))
    assert (s.integrator.type, s.integrator.max_depth) == ("bdpt", 6)
    s = hg.load_file(_xml(tmp_path, '<integrator type="path"><boolean name="hide_emitters" value="true"/></integrator>'))
    assert s.integrator.hide_emitters is True and s.integrator.type == "path"
    from hybridgi.loaders.json_writer import write_file
    write_file(s, tmp_path / "h.json")
    assert hg.load_file(tmp_path / "h.json").integrator.hide_emitters is True
    with pytest.raises(SceneError, match="hide_emitters must be true or false"):
        s.integrator.hide_emitters = "yes"
    p = _xml(tmp_path, '<integrator type="bdpt"/>')
    with pytest.raises(UnsupportedError, match=r"s\.xml:4: integrator type 'bdpt': bdpt needs a finite max_depth"):
        hg.load_file(p)
    with pytest.warns(SceneWarning, match="using max_depth 8"):
        assert hg.load_file(p, lenient=True).integrator.max_depth == 8



@pytest.mark.parametrize("nested, expect", [
    ('<integrator type="path"><integer name="max_depth" value="3"/><integer name="rr_depth" value="2"/></integrator>',
     ("path", 3, 2)),
    ('<integrator type="bdpt"><integer name="max_depth" value="5"/></integrator>', ("bdpt", 5, 5)),
    ('<integrator type="direct"/>', ("path", 2, 5))])
def test_mitsuba_moment_renders_its_nested_integrator(tmp_path, nested, expect):
    # Mitsuba's test scenes wrap every integrator in `moment`: the nested one renders, with its own settings.
    s = hg.load_file(_xml(tmp_path, f'<integrator type="moment">{nested}</integrator>'))
    assert (s.integrator.type, s.integrator.max_depth, s.integrator.rr_depth) == expect
    assert s.integrator.moment is True
    from hybridgi.loaders.json_writer import write_file
    write_file(s, tmp_path / "m.json")
    assert hg.load_file(tmp_path / "m.json").integrator == s.integrator


def test_mitsuba_moment_errors(tmp_path):
    p = _xml(tmp_path, '<integrator type="moment"/>')
    with pytest.raises(SceneError, match=r"s\.xml:4: integrator type 'moment': expected a nested integrator"):
        hg.load_file(p)
    p = _xml(tmp_path, '<integrator type="moment"><integrator type="path"/>\n<integrator type="direct"/></integrator>')
    with pytest.raises(UnsupportedError, match=r"s\.xml:5: integrator type 'moment': more than one nested integrator"):
        hg.load_file(p)
    with pytest.warns(SceneWarning, match="rendering the first"):
        assert hg.load_file(p, lenient=True).integrator.max_depth == -1  # the first: path
    with pytest.raises(SceneError, match="moment must be true or false"):
        hg.Integrator(moment=1)


def test_session_moments_are_the_moments_of_the_samples(device):
    # m2 is the mean of the squared samples: rebuilt here from the running means after 1-spp passes.
    scene = iid(small_cornell_box(12, 10))  # m2 as the samples' mean square holds for either sampler
    s = hg.Session(scene, seed=4, device=device)
    means = []
    for _ in range(6):
        s.render_pass(1)
        means.append(s.image().astype(np.float64))
    samples = np.stack([(k + 1) * means[k] - k * (means[k - 1] if k else 0) for k in range(6)])
    mo = s.moments()
    assert set(mo) == {"m1", "m2", "variance"} and all(v.shape == (10, 12, 3) for v in mo.values())
    np.testing.assert_array_equal(mo["m1"], s.image())
    np.testing.assert_array_equal(mo["variance"], s.variance())
    np.testing.assert_allclose(mo["m2"], (samples ** 2).mean(axis=0), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(mo["variance"], samples.var(axis=0, ddof=1) / 6, rtol=1e-3, atol=1e-6)
    assert samples.std(axis=0).max() > 0.01  # the pixels are noisy: the check means something


def test_cli_writes_the_moments_as_exr_channels(tmp_path):
    import OpenEXR
    from test_cli import run as cli_run
    p = tmp_path / "m.xml"
    p.write_text('''<scene version="3.0.0"><integrator type="moment"><integrator type="path">
<integer name="max_depth" value="3"/></integrator></integrator>
<sensor type="perspective"><transform name="to_world"><lookat origin="0, 0, 3" target="0, 0, 0"/></transform>
<film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
</sensor><shape type="cube"/><emitter type="constant"/></scene>''')
    r = cli_run("render", p, "--spp", "4", "-o", "m.exr", cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    with OpenEXR.File(str(tmp_path / "m.exr"), separate_channels=True) as f:
        ch = {k: v.pixels for k, v in f.channels().items()}
    assert set(ch) == {"R", "G", "B"} | {f"{k}.{c}" for k in ("m2", "variance") for c in "RGB"}
    rgb, m2, var = (np.stack([ch[f"{k}{c}"] for c in "RGB"], axis=-1) for k in ("", "m2.", "variance."))
    assert rgb.shape == (8, 8, 3) and np.all(m2 >= rgb ** 2 * (1 - 1e-5) - 1e-7) and var.max() > 0
    r = cli_run("render", p, "--spp", "1", "-o", "m.png", cwd=tmp_path, timeout=120)
    assert r.returncode == 2 and "keeps the moments of the samples" in r.stderr and "give -o FILE.exr" in r.stderr

def test_cli_integrator_and_aovs(tmp_path):
    import OpenEXR
    from test_cli import run as cli_run
    run = lambda *a: cli_run("render", *a, cwd=tmp_path, timeout=120)
    small = ["--width", "16", "--height", "16", "--spp", "2"]
    r = run(*small, "--integrator", "bdpt", "-o", "b.exr")
    assert r.returncode == 0, r.stderr
    r = run(*small, "--integrator", "raycast", "-o", "r.exr", "--aov", "aov.exr")
    assert r.returncode == 0, r.stderr
    with OpenEXR.File(str(tmp_path / "aov.exr")) as f:
        ch = f.channels()
        assert {"depth", "normal.X", "normal.Y", "normal.Z", "prim_id"} <= set(ch)
        assert ch["prim_id"].pixels.dtype == np.uint32 and ch["shape_id"].pixels.dtype == np.uint32 and ch["depth"].pixels.shape == (16, 16)
    r = run(*small, "--integrator", "path", "-o", "p.exr", "--aov", "aov2.exr")  # any integrator (aov.h)
    assert r.returncode == 0, r.stderr
    with OpenEXR.File(str(tmp_path / "aov2.exr")) as f:
        alb = f.channels()["albedo"].pixels  # (OpenEXR groups albedo.R/G/B)
        assert alb.shape == (16, 16, 3) and 0.2 < float(alb.mean()) < 1.0  # the box's diffuse walls
    r = run(*small, "--integrator", "photon", "-o", "p.exr")
    assert r.returncode == 2 and "'photon' is not one of 'raycast', 'whitted', 'path', 'bdpt', 'volpath'" in r.stderr


# ---------------------------------------------------------------- ray casting
def test_raycast_aovs_are_analytic(device):
    # A plane z = -D facing +z, a cube in front of part of it; camera at the origin along -z.
    D, W = 3.0, 24
    root = hg.Node("root")
    root.add_child(quad("plane", _tr(0, 0, -D) @ _scale(10), hg.Material("grey", reflectance=(0.6, 0.5, 0.4))))
    root.add_child(hg.Node("cube", kernel=shapes.cube(), transform=_tr(0.5, 0.4, -2.0) @ _scale(0.3),
                           material=hg.Material("red", reflectance=(0.9, 0.1, 0.1))))
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(5.0), transform=_tr(0, 0, 0)))
    cam = hg.Camera(to_world=np.diag([-1.0, 1.0, -1.0, 1.0]), fov=40, width=W, height=W)  # looks along -z
    sc = hg.Scene(root, camera=cam, integrator=hg.Integrator(type="raycast", max_depth=2))
    s = hg.Session(sc, seed=3, device=device)
    s.render_pass(256)
    a = s.aovs()
    # prim ids: the pixel-centre rays, intersected through the API
    from hybridgi.render import camera_tangents
    tx, ty = camera_tangents(cam)
    fx, fy = np.meshgrid((np.arange(W) + 0.5) / W, (np.arange(W) + 0.5) / W)
    dc = np.stack([(1 - 2 * fx) * tx, (1 - 2 * fy) * ty, np.ones_like(fx)], -1)
    d = dc @ cam.to_world[:3, :3].T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    hit = s.ray_intersect(np.zeros((W * W, 3)), d.reshape(-1, 3))
    ours = a["prim_id"].reshape(-1)
    # The pass contracts the camera ray's multiply-adds into FMAs (nvcc; g++ -ffp-contract=fast in the
    # CPU passes), so a pixel-centre ray on a shared edge (the plane's diagonal) may take the other
    # triangle of the same object, nothing more
    np.testing.assert_array_equal(np.isin(ours, [0, 1]), np.isin(hit["prim"], [0, 1]))
    assert (ours != hit["prim"]).sum() <= 2 * W
    cube_tris = set(range(2, 14))  # storage order: plane (2 triangles), then the cube (12)
    on_plane = np.isin(a["prim_id"], [0, 1])
    # pixels whose whole footprint is on the plane: not next to a cube pixel
    covered = on_plane.copy()
    cube_px = np.isin(a["prim_id"], list(cube_tris))
    grown = cube_px | np.roll(cube_px, 1, 0) | np.roll(cube_px, -1, 0) | np.roll(cube_px, 1, 1) | np.roll(cube_px, -1, 1)
    covered &= ~grown
    assert covered.sum() > W * W // 2 and cube_px.sum() > 4
    # depth: the distance to the plane along each ray, D / cos(theta), averaged over the pixel
    # (a fine grid over the footprint stands in for the integral; the jittered mean of 256
    # samples is within about 3e-4 of it: the depth changes by up to 1% across a pixel)
    g = (np.arange(16) + 0.5) / 16
    ex = np.zeros((W, W))
    for oy in g:
        for ox in g:
            x = (1 - 2 * (np.arange(W)[None, :] + ox) / W) * tx
            y = (1 - 2 * (np.arange(W)[:, None] + oy) / W) * ty
            ex += D * np.sqrt(1 + x ** 2 + y ** 2)
    ex /= len(g) ** 2
    np.testing.assert_allclose(a["depth"][covered], ex[covered], rtol=1.5e-3)
    assert np.abs(a["depth"][covered] / ex[covered] - 1).mean() < 3e-4
    np.testing.assert_allclose(a["normal"][covered], np.broadcast_to([0, 0, 1], (covered.sum(), 3)), atol=1e-6)
    np.testing.assert_allclose(a["albedo"][covered], np.broadcast_to([0.6, 0.5, 0.4], (covered.sum(), 3)), rtol=1e-6)
    inner = cube_px & ~(np.roll(~cube_px, 1, 0) | np.roll(~cube_px, -1, 0) | np.roll(~cube_px, 1, 1) | np.roll(~cube_px, -1, 1))
    np.testing.assert_allclose(a["albedo"][inner], np.broadcast_to([0.9, 0.1, 0.1], (inner.sum(), 3)), rtol=1e-6)
    assert np.all(a["shape_id"] == -1)  # triangles only
    # the image: direct light of the point light at the camera, rho / pi * I cos / r^2 with cos = D / r
    r2 = (ex / 1.0) ** 2  # pixel-mean distance; the image is compared loosely where cos varies little
    img = s.image()
    centre = covered & (np.abs(ex - D) < 0.02)
    np.testing.assert_allclose(img[centre][:, 0], 0.6 / np.pi * 5.0 * (D / np.sqrt(r2[centre])) / r2[centre],
                               rtol=2e-3)


def test_raycast_aovs_name_shapes(device):
    # an analytic sphere in front of a triangle plane: shape_id is its shape row, prim_id -1 there
    root = hg.Node("root")
    root.add_child(quad("plane", _tr(0, 0, -3) @ _scale(10), hg.Material("grey", reflectance=0.5)))
    root.add_child(hg.Node("disk", kernel=DiskKernel(), transform=_tr(-2, 0, -1), material=hg.Material("d", reflectance=0.5)))
    root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=_tr(0, 0, -2) @ _scale(0.5),
                           material=hg.Material("w", reflectance=(0.2, 0.7, 0.3))))
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(5.0), transform=_tr(0, 0, 0)))
    cam = hg.Camera(to_world=np.diag([-1.0, 1.0, -1.0, 1.0]), fov=40, width=16, height=16)
    s = hg.Session(hg.Scene(root, camera=cam, integrator=hg.Integrator(type="raycast")), seed=1, device=device)
    s.render_pass(4)
    a = s.aovs()
    ball = a["shape_id"] >= 0
    assert ball[8, 8] and a["prim_id"][8, 8] == -1
    assert np.all(a["shape_id"][ball] == 1)  # storage rows: the disk (0), then the ball (1)
    assert np.all(a["prim_id"][~ball] >= 0) and 10 < ball.sum() < 16 * 16 // 2
    np.testing.assert_allclose(a["albedo"][8, 8], [0.2, 0.7, 0.3], rtol=1e-6)


def test_raycast_is_path_tracing_with_two_edges(device):
    # Without delta surfaces, ray casting (light sampling only) estimates what the path tracer
    # with max_depth 2 (light and BSDF sampling, MIS) does.
    a = render(small_cornell_box(32, 32), 256, device=device, seed=1, type="raycast", max_depth=2)
    b = render(small_cornell_box(32, 32), 256, device=device, seed=2, type="path", max_depth=2)
    assert_same_image(a, b)


def test_whitted_is_raycast_at_diffuse_surfaces(device):
    # Whitted goes on only through delta lobes: in the all-diffuse Cornell box it is ray
    # casting, sample for sample.
    a = render(small_cornell_box(16, 16), 8, device=device, seed=5, type="raycast", max_depth=8)
    b = render(small_cornell_box(16, 16), 8, device=device, seed=5, type="whitted", max_depth=8)
    assert_same_samples(a[0], b[0], device)


# ---------------------------------------------------------------- Whitted vs Mitsuba 3
@pytest.mark.parametrize("kind,spp", [("mirror", 64), ("glass", 128)])
def test_whitted_matches_mitsuba(tmp_path, kind, spp, device):
    sc = hg.load_file(write_whitted_scene(kind, tmp_path))
    img, var = render(sc, spp, device=device, seed=7, type="whitted")
    ref, ref_se, ref_spp = load_reference(f"whitted_{kind}.npz")
    # Flat emitters and evenly lit posters are noise-free in both renderers; there the two
    # differ by float rounding (about 1e-5 relative), which a 1e-4 relative floor absorbs.
    noise = noise_variance(var, ref_se, ref_spp, spp) + (1e-4 * ref) ** 2
    z = block_z(img, ref, noise)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size, f"block z-test failed: max |z| = {np.abs(z).max():.2f}"
    # The noise sits in the few pixels on edges, so the squared-error ratio has few degrees of
    # freedom, n_eff = (sum noise)^2 / sum noise^2: bound it at its 4-sigma chi-square spread.
    ratio = ((img - ref) ** 2).sum() / noise.sum()
    n_eff = noise.sum() ** 2 / (noise ** 2).sum()
    assert ratio < 1 + 4 * np.sqrt(2 / n_eff), f"squared error is {ratio:.3f}x the noise (n_eff {n_eff:.0f})"
    np.testing.assert_allclose(img.mean(axis=(0, 1)), ref.mean(axis=(0, 1)), rtol=0.005)
    # ... and so does the path tracer on these scenes (they have no indirect diffuse light)
    pt, pvar = render(hg.load_file(write_whitted_scene(kind, tmp_path)), spp, device=device, seed=8, type="path")
    z = block_z(pt, ref, noise_variance(pvar, ref_se, ref_spp, spp) + (1e-4 * ref) ** 2)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size


# ---------------------------------------------------------------- BDPT vs path tracing
SCENES = {"cornell_box": small_cornell_box, "caustic": caustic_scene, "light_up_room": light_up_room}


# The caustic compares 8x8 blocks: the path tracer reaches the lamp through the glass by chance, a
# few samples per 4x4 block, too few for the block sums to be Gaussian (measured over 32 seed pairs:
# 7 of 32 4x4 comparisons failed, 1 of 32 8x8 ones; a 2% dimmer lamp failed 32 of 32).
BDPT_CASES = [("cornell_box", 512, 128, 4), ("caustic", 2048, 192, 8), ("light_up_room", 1024, 128, 4)]


@pytest.mark.parametrize("name,pt_spp,bd_spp,block", BDPT_CASES)
def test_bdpt_converges_to_the_path_tracers_image(name, pt_spp, bd_spp, block, device):
    pt = render(SCENES[name](32, 32), pt_spp, device=device, seed=11, type="path")
    bd = render(SCENES[name](32, 32), bd_spp, device=device, seed=12, type="bdpt")
    assert_same_image(pt, bd, block, robust=True)
    # negative control: the same comparison rejects a 2% dimmer lamp
    sc = SCENES[name](32, 32)
    sc.find("light").emitter = hg.AreaEmitter(radiance=tuple(0.98 * np.array(sc.find("light").emitter.radiance)))
    with pytest.raises(AssertionError):
        assert_same_image(pt, render(sc, bd_spp, device=device, seed=12, type="bdpt"), block, robust=True)


def test_bdpt_converges_on_the_papers_fig8_light_up_scene(device):
    # The paper's Fig. 8 room itself (hybridgi render fig8-up: analytic spheres, a quaternion
    # Julia set, the Spot mesh; the light faces the ceiling, so all else is lit indirectly).
    from hybridgi.scenes import fig8
    images = []
    for integ, spp, seed in (("path", 2048, 1), ("bdpt", 384, 2)):
        sc = fig8("up")
        sc.camera.width, sc.camera.height = 32, 32
        sc.integrator.max_depth = 6
        images.append(render(sc, spp, device=device, seed=seed, type=integ))
    assert_same_image(*images)


@pytest.mark.parametrize("integ", [dict(mis="balance"), dict(light_length=0), dict(eye_length=1),
                                   dict(light_length=2, eye_length=3)],
                         ids=["balance", "light_stage_off", "light_tracing", "limits"])
def test_bdpt_variants_agree_with_path_tracing(integ, device):
    pt = render(small_cornell_box(32, 32, max_depth=4), 512, device=device, seed=13, type="path")
    bd = render(small_cornell_box(32, 32, max_depth=4), 192, device=device, seed=14, type="bdpt", **integ)
    assert_same_image(pt, bd)


def _light_scene(kind):
    root = hg.Node("root")
    root.add_child(quad("floor", _rot("x", -90) @ _scale(3), hg.Material("floor", reflectance=0.6)))
    root.add_child(hg.Node("box", kernel=shapes.cube(), transform=_tr(0.2, 0.3, 0) @ _rot("y", 30) @ _scale(0.3),
                           material=hg.Material("box", reflectance=(0.7, 0.4, 0.2))))
    if kind == "point":
        root.add_child(hg.Node("l", kernel=hg.PointLightKernel(6.0), transform=_tr(-0.6, 1.5, 0.5)))
    elif kind == "spot":
        root.add_child(hg.Node("l", kernel=hg.SpotLightKernel(20.0, cutoff_angle=35, beam_width=20),
                               transform=hg.look_at([0.5, 2.0, 1.0], [0, 0, 0], [0, 1, 0])))
    elif kind == "directional":
        root.add_child(hg.Node("l", kernel=hg.DirectionalLightKernel(2.0),
                               transform=hg.look_at([0, 0, 0], [0.4, -1.0, -0.3], [0, 0, 1])))
    elif kind == "constant":
        root.add_child(hg.Node("l", kernel=hg.ConstantLightKernel(0.8)))
    elif kind == "envmap":
        tex = np.ones((8, 16, 4), np.float32)
        tex[:4, :, :3] = (2.0, 1.5, 1.0)  # a bright upper half
        tex[:, :4, :3] *= 3.0
        root.add_child(hg.Node("l", kernel=hg.EnvmapKernel(hg.Texture(texels=tex, filter="nearest"))))
    elif kind == "sky":  # z-up sky rotated to the scene's y-up; sun widened so paths find it
        root.add_child(hg.Node("l", kernel=hg.SunskyKernel([0.3, 0.5, 0.8], sun_aperture=8.0, sun_scale=0.02,
                                                           sky_scale=0.1), transform=_rot("x", -90)))
    elif kind == "sphere_light":  # an analytic ellipsoid lamp: area-sampled light paths, cone-free density
        root.add_child(hg.Node("l", kernel=SphereKernel(), transform=_tr(-0.5, 1.3, 0.4) @ _scale(0.25, 0.12, 0.18),
                               material=hg.Material("lamp", reflectance=0.0), emitter=hg.AreaEmitter(radiance=(9.0, 8.0, 6.0))))
    elif kind == "disk_light":  # an analytic disk facing down, two-sided, under a shear
        sh = np.eye(4); sh[0, 1] = 0.4
        root.add_child(hg.Node("l", kernel=DiskKernel(), transform=_tr(0.3, 1.5, -0.2) @ sh @ _rot("x", 90) @ _scale(0.3),
                               material=hg.Material("lamp", reflectance=0.0),
                               emitter=hg.AreaEmitter(radiance=(6.0, 6.0, 7.0), two_sided=True)))
    cam = hg.Camera.look_at([0, 1.6, 3.0], [0, 0.2, 0], [0, 1, 0], fov=45, width=24, height=24)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=4))


@pytest.mark.parametrize("kind", ["point", "spot", "directional", "constant", "envmap", "sky", "sphere_light",
                                  "disk_light"])
def test_bdpt_light_types(kind, device):
    k = 4 if kind.endswith("_light") else 1  # small lamps: heavier tails, more samples for the variance estimate
    pt = render(_light_scene(kind), 512 * k, device=device, seed=21, type="path")
    bd = render(_light_scene(kind), 128 * k, device=device, seed=22, type="bdpt")
    assert_same_image(pt, bd)


def _material_scene(kind):
    # floor + an object + a small area light: the BSDF and normal cases light tracing must get right
    root = hg.Node("root")
    root.add_child(quad("floor", _rot("x", -90) @ _scale(3), hg.Material("floor", reflectance=0.6)))
    emitter = hg.AreaEmitter(radiance=(12.0, 12.0, 12.0), two_sided=kind == "two_sided_light")
    light_tr = _tr(-0.4, 1.4, 0.3) @ _rot("x", 90 if kind != "two_sided_light" else -60) @ _scale(0.25)
    root.add_child(quad("lamp", light_tr, hg.Material("lamp", reflectance=0.3), emitter))
    obj_tr = None
    if kind == "smooth_normals":  # a coarse sphere with interpolated vertex normals: shading != geometric
        obj = sphere_kernel((0.1, 0.45, 0.0), 0.45, rings=6, segments=10)
        mat = hg.Material("m", reflectance=(0.8, 0.6, 0.3))
    elif kind == "bump_map":  # a bumped analytic sphere: perturbed normals and the shadow-terminator factor
        u = np.linspace(0, 1, 64, endpoint=False)
        h = (0.5 + 0.5 * np.sin(2 * np.pi * 8 * u)[None, :] * np.cos(2 * np.pi * 4 * u)[:, None]).astype(np.float32)
        bm = hg.scene.graph.Texture(np.repeat(h[:, :, None], 3, axis=2), filter="bilinear")
        obj, obj_tr = SphereKernel(), _tr(0.1, 0.45, 0.0) @ _scale(0.45)
        mat = hg.Material("m", reflectance=(0.8, 0.6, 0.3), bump_map=bm, bump_scale=0.02)
    elif kind == "analytic_glass":  # rough glass on an analytic sphere (shape surfaces through every strategy)
        obj, obj_tr = SphereKernel(), _tr(0.1, 0.45, 0.0) @ _scale(0.45)
        mat = hg.Material("m", type="bsdf", components=[hg.Component("rough_dielectric", params={"eta": 1.5, "alpha_x": 0.3})])
    elif kind == "sdf":  # an implicit surface: the extra ray offset (SurfaceHit::eps) at every vertex
        from hybridgi import sdf
        obj = hg.SdfKernel(sdf.smooth_union(sdf.sphere(0.35), sdf.box([0.25, 0.25, 0.25]).translate([0.3, 0, 0]), k=0.1))
        obj_tr = _tr(0.0, 0.4, 0.0)
        mat = hg.Material("m", type="bsdf", components=[hg.Component("lambert", (0.3, 0.2, 0.1)),
                                                       hg.Component("rough_conductor", (0.6, 0.6, 0.6), {"alpha_x": 0.2})])
    else:
        obj = sphere_kernel((0.1, 0.45, 0.0), 0.45, rings=24, segments=48)
        comps = {"rough_glass": [hg.Component("rough_dielectric", params={"eta": 1.5, "alpha_x": 0.3})],
                 "glossy": [hg.Component("lambert", (0.3, 0.2, 0.1)),
                            hg.Component("rough_conductor", (0.6, 0.6, 0.6), {"alpha_x": 0.2})],
                 "two_sided_light": [hg.Component("oren_nayar", (0.7, 0.7, 0.7))]}[kind]
        mat = hg.Material("m", type="bsdf", components=comps)
    root.add_child(hg.Node("obj", kernel=obj, material=mat, transform=obj_tr))
    cam = hg.Camera.look_at([0, 1.1, 2.6], [0, 0.35, 0], [0, 1, 0], fov=45, width=24, height=24)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=5))


@pytest.mark.parametrize("kind", ["smooth_normals", "rough_glass", "glossy", "two_sided_light", "bump_map",
                                  "analytic_glass", "sdf"])
def test_bdpt_materials_and_normals(kind, device):
    pt = render(_material_scene(kind), 768, device=device, seed=41, type="path")
    bd = render(_material_scene(kind), 192, device=device, seed=42, type="bdpt")
    assert_same_image(pt, bd)


@pytest.mark.parametrize("filt,kw", [("tent", dict(filter_radius=1.5)), ("gaussian", dict(filter_stddev=0.5))])
def test_bdpt_with_a_pixel_filter_converges_to_the_path_tracers_image(filt, kw, device):
    # Splats spread over neighbouring pixels correlate them, so block sums would understate the
    # variance; each pixel's own z^2 keeps its expectation whatever the correlation. The statistic
    # is the mean over pixels of min(z^2, 9) (about 0.97 for Gaussian z): clipping keeps the few
    # heavy-tailed pixels (paths that reach the lamp late) from deciding it, and the pixels that
    # see the lamp itself, whose variance estimate from a few thousand samples is poor, are left
    # out. Measured over seeds: 0.77-1.02 when right, 1.52-1.77 for a 2% dimmer light.
    def scene(scale=1.0):
        sc = small_cornell_box(32, 32, max_depth=4)
        sc.camera = hg.Camera(to_world=sc.camera.to_world, fov=sc.camera.fov, width=32, height=32, filter=filt, **kw)
        if scale != 1.0:
            sc.find("light").emitter = hg.AreaEmitter(radiance=tuple(scale * np.array(sc.find("light").emitter.radiance)))
        return sc
    pt = render(scene(), 4096, device=device, seed=31, type="path")
    keep = pt[0].max(-1) < 1.0  # not the lamp's pixels (radiance ~17)

    def stat(b):
        z2 = (pt[0] - b[0]) ** 2 / (pt[1] + b[1] + 1e-12)
        return np.minimum(z2[keep], 9.0).mean()
    assert stat(render(scene(), 1024, device=device, seed=32, type="bdpt")) < 1.2
    assert stat(render(scene(0.98), 1024, device=device, seed=32, type="bdpt")) > 1.35


@pytest.mark.parametrize("integ", ["path", "bdpt", "raycast", "whitted"])
def test_hide_emitters_blacks_out_only_what_the_camera_sees_directly(integ, device):
    # Mitsuba's hide_emitters: the lamp seen by the camera is black, the light it casts is not.
    def scene(hide):
        sc = small_cornell_box(32, 32, max_depth=4)
        sc.integrator.type, sc.integrator.hide_emitters = integ, hide
        return sc
    n = 512 if integ in ("path", "bdpt") else 64
    shown, hidden = render(scene(False), n, device=device, seed=51), render(scene(True), n, device=device, seed=52)
    lamp = shown[0].max(-1) > 5.0  # the lamp's pixels (its radiance is ~17; lit walls are < 1)
    assert 4 <= lamp.sum() < 40
    assert hidden[0][lamp].max() < 1.0  # black, or what little light its pixels' edges reflect
    rest = ~(lamp | np.roll(lamp, 1, 0) | np.roll(lamp, -1, 0) | np.roll(lamp, 1, 1) | np.roll(lamp, -1, 1))
    a = (shown[0] * rest[..., None], shown[1] * rest[..., None])
    b = (hidden[0] * rest[..., None], hidden[1] * rest[..., None])
    assert_same_image(a, b)


def test_a_wrong_bdpt_image_fails_the_comparison(device):
    # The two-sample test must be able to fail: a 3% dimmer light is caught.
    pt = render(small_cornell_box(32, 32), 512, device=device, seed=11, type="path")
    sc = small_cornell_box(32, 32)
    sc.find("light").emitter = hg.AreaEmitter(radiance=tuple(0.97 * np.array(sc.find("light").emitter.radiance)))
    bd = render(sc, 128, device=device, seed=12, type="bdpt")
    with pytest.raises(AssertionError, match="block z-test failed"):
        assert_same_image(pt, bd)


# ---------------------------------------------------------------- single strategies, MIS weights
def _big_light_box(k):
    # The Cornell box with its light 3x wider (and 9x dimmer): the strategies that must hit the
    # light by chance (s = 0) are then not so heavy-tailed that 512 spp misjudge their variance.
    sc = small_cornell_box(16, 16, max_depth=k)
    light = sc.find("light")
    sc.set_transform(light, light.transform @ np.diag([3.0, 3.0, 1.0, 1.0]))
    light.emitter = hg.AreaEmitter(radiance=tuple(np.array(light.emitter.radiance) / 9))
    return sc


@pytest.mark.parametrize("k", [2, 3])
def test_each_strategy_alone_is_unbiased_for_its_path_length(k, device):
    # MIS off: strategy (s, t) alone estimates all paths of k = s + t - 1 edges, i.e. the path
    # tracer's max_depth k image minus its max_depth k - 1 image.
    a = render(_big_light_box(k), 2048, device=device, seed=31, type="path")
    b = render(_big_light_box(k - 1), 2048, device=device, seed=32, type="path")
    ref = (a[0] - b[0], a[1] + b[1])
    for s in range(k + 1):
        t = k + 1 - s
        est = render(_big_light_box(k), 512, device=device, seed=33 + s, type="bdpt", strategy=(s, t))
        assert_same_image(ref, est)
        assert est[0].mean() > 0.01 * a[0].mean()  # the strategy did render something


def _delta_scene():
    # a mirror, a point light and an area light: delta vertices and a delta light in the paths
    root = hg.Node("root")
    root.add_child(quad("floor", _rot("x", -90) @ _scale(3), hg.Material("floor", reflectance=0.6)))
    root.add_child(quad("mirror", _tr(0, 0.8, -1.0) @ _scale(0.8),
                        hg.Material("m", type="bsdf", components=[hg.Component("mirror", (0.5, 0.5, 0.5)),
                                                                  hg.Component("lambert", (0.4, 0.4, 0.4))])))
    root.add_child(hg.Node("l", kernel=hg.PointLightKernel(4.0), transform=_tr(0.6, 1.2, 0.6)))
    root.add_child(quad("lamp", _tr(-0.5, 1.8, 0) @ _rot("x", 90) @ _scale(0.3), hg.Material("lamp", reflectance=0.2),
                        hg.AreaEmitter(radiance=(5.0, 5.0, 5.0))))
    cam = hg.Camera.look_at([0, 1.0, 3.0], [0, 0.4, 0], [0, 1, 0], fov=50, width=16, height=16)
    return hg.Scene(root, camera=cam)


@pytest.mark.parametrize("scene", ["cornell_box", "delta"])
def test_mis_weights_sum_to_one(scene):
    # CPU only: bdpt_mis_check is a C++ hook that runs on the host.
    sc = small_cornell_box(16, 16) if scene == "cornell_box" else _delta_scene()
    core = hg.Session(sc)._core
    interior = 0.0
    saw_delta = False
    for k in (1, 2, 3, 5):
        for ll, el, mis in [(-1, -1, "power"), (-1, -1, "balance"), (2, -1, "power"), (-1, 3, "power"),
                            (0, -1, "power"), (1, 2, "balance")]:
            w, delta = testing.bdpt_mis_check(core, 100, k, seed=k, light_length=ll, eye_length=el, mis=mis)
            smax = k if ll < 0 else min(ll, k)
            tmax = k + 1 if el < 0 else min(el, k + 1)
            longest = max(tmax, smax + tmax - 1) if smax >= 1 else tmax  # s = 1 needs no light subpath
            none = np.isnan(w).all(axis=1)
            assert none.all() == (k > longest), (k, ll, el)  # no strategy renders longer paths
            total = np.nansum(w, axis=1)[~none]
            np.testing.assert_allclose(total, 1.0, atol=2e-5, err_msg=f"k={k} light {ll} eye {el} {mis}")
            assert np.all(np.isnan(w) | ((w >= 0) & (w <= 1)))
            interior = max(interior, np.mean((w > 0.05) & (w < 0.95)))
            saw_delta |= bool(delta.any())
            if ll == 0:  # light stage off: only s = 0 and s = 1 remain
                assert np.isnan(w[:, 2:]).all()
    assert interior > 0.2  # the weights really mix strategies
    assert saw_delta == (scene == "delta")


# ---------------------------------------------------------------- determinism
def test_bdpt_determinism(device):
    sc = lambda: small_cornell_box(24, 24)
    one = 1 if device == "cpu" else None  # one CPU thread: the splats are added in a fixed order
    a = render(sc(), 4, device=device, seed=5, threads=one, type="bdpt")[0]
    b = render(sc(), 4, device=device, seed=5, threads=one, type="bdpt")[0]
    if device == "cpu":
        assert a.tobytes() == b.tobytes()
    else:  # splats are atomic adds from many GPU threads: their order (the double sums' rounding) varies
        np.testing.assert_allclose(b, a, rtol=1e-6, atol=1e-9)
    # without the light stage nothing is splatted: bit-identical on either backend
    d = render(sc(), 4, device=device, seed=5, type="bdpt", light_length=0)[0]
    e = render(sc(), 4, device=device, seed=5, type="bdpt", light_length=0)[0]
    assert d.tobytes() == e.tobytes()
    f = render(sc(), 4, device=device, seed=6, threads=one, type="bdpt")[0]
    assert not np.allclose(a, f)


def test_bdpt_splats_for_any_thread_count():
    # CPU only: the thread count is the CPU backend's (OpenMP) schedule.
    sc = lambda: small_cornell_box(24, 24)
    a = render(sc(), 4, device="cpu", seed=5, threads=1, type="bdpt")[0]
    # splats (light paths reaching the camera) are added atomically: with threads their order,
    # hence the rounding of the double sums, may change; nothing else does
    c = render(sc(), 4, device="cpu", seed=5, threads=2, type="bdpt")[0]
    np.testing.assert_allclose(c, a, rtol=1e-6, atol=1e-9)
    # without the light stage nothing is splatted: bit-identical for any thread count
    d = render(sc(), 4, device="cpu", seed=5, threads=1, type="bdpt", light_length=0)[0]
    e = render(sc(), 4, device="cpu", seed=5, threads=2, type="bdpt", light_length=0)[0]
    assert d.tobytes() == e.tobytes()


# ---------------------------------------------------------------- chi-square: BDPT's sampling routines
# (tests/chi2.py harness; significance Bonferroni-corrected over the accept-expected runs below)
from chi2 import ChiSquareTest, SphericalDomain  # noqa: E402
from hybridgi import _core  # noqa: E402
from test_bxdf import record  # noqa: E402

EMISSION_KINDS = ["area", "area_two_sided", "point", "spot", "constant", "envmap", "sky", "disk_shape"]
VERTEX_CASES = [(True, False), (False, False), (True, True)]  # (absorb, light_mode)
CHI2_ALPHA = 0.01 / (len(EMISSION_KINDS) + len(VERTEX_CASES))
CHI2_N = 400_000


def _emission_scene(kind):
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=shapes.cube(), material=hg.Material("box", reflectance=0.5)))
    if kind.startswith("area"):
        root.add_child(quad("lamp", _tr(0.2, 1.5, 0.1) @ _rot("x", 70) @ _rot("z", 20) @ _scale(0.4, 0.2, 1),
                            hg.Material("lamp", reflectance=0.0),
                            hg.AreaEmitter(radiance=(3.0, 2.0, 1.0), two_sided=kind == "area_two_sided")))
    elif kind == "point":
        root.add_child(hg.Node("l", kernel=hg.PointLightKernel(2.0), transform=_tr(0.3, 2.0, -0.2)))
    elif kind == "spot":
        root.add_child(hg.Node("l", kernel=hg.SpotLightKernel(5.0, cutoff_angle=40, beam_width=25),
                               transform=hg.look_at([0.5, 2.0, 1.0], [0, 0, 0], [0, 1, 0])))
    elif kind == "constant":
        root.add_child(hg.Node("l", kernel=hg.ConstantLightKernel(0.8)))
    elif kind == "sky":  # sun widened so the 32 x 64 grid resolves it
        root.add_child(hg.Node("l", kernel=hg.SunskyKernel([0.4, -0.3, 0.6], sun_aperture=10.0), transform=_rot("x", 20)))
    elif kind == "disk_shape":  # an analytic disk under a non-uniform scale, two-sided
        root.add_child(hg.Node("l", kernel=DiskKernel(), transform=_tr(0.2, 1.5, 0.1) @ _rot("x", 70) @ _scale(0.4, 0.2, 1),
                               material=hg.Material("lamp", reflectance=0.0),
                               emitter=hg.AreaEmitter(radiance=(3.0, 2.0, 1.0), two_sided=True)))
    else:
        tex = np.ones((8, 16, 4), np.float32)
        tex[:3, :, :3] = (5.0, 4.0, 3.0)
        tex[:, 2:5, :3] *= 4.0
        root.add_child(hg.Node("l", kernel=hg.EnvmapKernel(hg.Texture(texels=tex, filter="nearest")),
                               transform=_rot("z", 30)))
    return hg.Scene(root, camera=hg.Camera(width=8, height=8))


@pytest.mark.parametrize("kind", EMISSION_KINDS)
def test_light_emission_sampling_chi2(kind):
    # CPU only: sample_light_emission / light_emission_pdf are C++ hooks that run on the host.
    core = hg.Session(_emission_scene(kind))._core
    store = {}

    def sample(u):
        p, n, d, pp, pd, ok = testing.sample_light_emission(core, 0, np.ascontiguousarray(u, np.float32))
        store.update(p=p, n=n, d=d, pp=pp, pd=pd, ok=ok.astype(bool))
        return d.astype(np.float64), ok.astype(bool)

    def pdf(d):
        n = np.broadcast_to(store["n"][0], d.shape).astype(np.float32)
        return testing.light_emission_pdf(core, 0, np.ascontiguousarray(n), np.ascontiguousarray(d, np.float32))

    r = ChiSquareTest(SphericalDomain(), sample, pdf, 4, sample_count=CHI2_N, res=(32, 64), seed=7,
                      expected_mass=1.0, mass_tol=3e-3).run(CHI2_ALPHA)
    assert r.passed, r.summary()
    ok = store["ok"]
    assert ok.mean() > 0.999
    # the density each sample reports is the one pdf() gives (an envmap sample on a texel edge may
    # be looked up in the neighbouring texel: allow that for a few)
    rel = np.abs(store["pd"][ok] / testing.light_emission_pdf(core, 0, store["n"][ok], store["d"][ok]) - 1)
    assert np.mean(rel < 1e-4) > (0.99 if kind == "envmap" else 0.99999), np.mean(rel < 1e-4)
    p = store["p"][ok].astype(np.float64)
    if kind in ("constant", "envmap", "sky"):  # origins uniform on the disk of the bounding sphere facing the light
        w = store["n"][ok].astype(np.float64)  # towards the light
        c = np.array([0.0, 0.0, 0.0])  # the box's centre
        r0 = np.sqrt(3.0) * 1.01
        q = p - c - r0 * w
        np.testing.assert_allclose(np.einsum("ij,ij->i", q, w), 0.0, atol=1e-4)
        rr = (q ** 2).sum(axis=1) / r0 ** 2
        assert rr.max() <= 1 + 1e-4 and abs(rr.mean() - 0.5) < 0.005  # (r / R)^2 is uniform on [0, 1]
        np.testing.assert_allclose(store["pp"][ok], 1 / (np.pi * r0 ** 2), rtol=1e-5)
        np.testing.assert_allclose(store["d"][ok], -w, atol=1e-6)
    elif kind in ("point", "spot"):
        assert np.ptp(p, axis=0).max() < 1e-6 and np.all(store["pp"][ok] == 1.0)
    elif kind == "disk_shape":  # uniform on the scaled disk: density 1 / (pi 0.4 0.2)
        np.testing.assert_allclose(store["pp"][ok], 1 / (np.pi * 0.08), rtol=1e-4)


def _ellipsoid_area(a, b, c, n=1500):
    th = (np.arange(n) + 0.5) * np.pi / n
    ph = (np.arange(2 * n) + 0.5) * np.pi / n
    T, P = np.meshgrid(th, ph, indexing="ij")
    st, ct, sp, cp = np.sin(T), np.cos(T), np.sin(P), np.cos(P)
    # |r_theta x r_phi| for r = (a st cp, b st sp, c ct)
    nx, ny, nz = b * c * st * st * cp, a * c * st * st * sp, a * b * st * ct
    return np.sqrt(nx ** 2 + ny ** 2 + nz ** 2).sum() * (np.pi / n) ** 2


def test_shape_light_emission_positions_have_the_reported_area_density():
    # CPU only: the emission hooks run on the host.
    # Light paths start on an analytic ellipsoid (a sphere under a non-uniform scale) by
    # object area; the reported world density (Nanson's formula) must integrate the surface:
    # E[1 / p] = area and E[g / p] = the integral of g, and equal the density the pdf hook gives.
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=shapes.cube(), transform=_tr(0, -3, 0), material=hg.Material("box", reflectance=0.5)))
    radii = (0.6, 0.25, 0.4)
    root.add_child(hg.Node("l", kernel=SphereKernel(), transform=_tr(0.1, 0.2, -0.3) @ _rot("z", 30) @ _scale(*radii),
                           material=hg.Material("lamp", reflectance=0.0), emitter=hg.AreaEmitter(radiance=(1.0, 1.0, 1.0))))
    core = hg.Session(hg.Scene(root, camera=hg.Camera(width=8, height=8)))._core
    u = np.random.default_rng(3).random((400_000, 4)).astype(np.float32)
    p, n, d, pp, pd, ok = testing.sample_light_emission(core, 0, u)
    ok = ok.astype(bool)
    assert ok.all()
    np.testing.assert_allclose(testing.light_emission_pdf_pos(core, 0, p, n), pp, rtol=1e-5)
    area = _ellipsoid_area(*radii)
    w = 1.0 / pp.astype(np.float64)
    assert abs(w.mean() / area - 1) < 4 * w.std() / np.sqrt(len(w)) / area + 1e-4
    # a weight that varies over the surface: the local height above the centre, squared
    q = np.linalg.solve(_tr(0.1, 0.2, -0.3) @ _rot("z", 30), np.c_[p, np.ones(len(p))].T).T[:, :3]
    g = q[:, 1] ** 2
    th = (np.arange(1500) + 0.5) * np.pi / 1500
    # integral of y^2 dA over the ellipsoid, by the same parametrisation
    a, b, c = radii
    T, P = np.meshgrid(th, (np.arange(3000) + 0.5) * np.pi / 1500, indexing="ij")
    st, ct, sp, cp = np.sin(T), np.cos(T), np.sin(P), np.cos(P)
    dA = np.sqrt((b * c * st * st * cp) ** 2 + (a * c * st * st * sp) ** 2 + (a * b * st * ct) ** 2) * (np.pi / 1500) ** 2
    ref = ((b * st * sp) ** 2 * dA).sum()
    est = g * w
    assert abs(est.mean() - ref) < 4 * est.std() / np.sqrt(len(est)), (est.mean(), ref)
    # directions are cosine-weighted about each point's normal
    cos = np.einsum("ij,ij->i", n.astype(np.float64), d.astype(np.float64))
    assert cos.min() > -1e-5 and abs(np.mean(cos) - 2 / 3) < 0.003
    np.testing.assert_allclose(pd, cos / np.pi, rtol=1e-3, atol=1e-6)


def test_light_emission_chi2_rejects_a_wrong_density():
    # CPU only: the emission hooks run on the host.
    # cosine-weighted emission tested against a uniform-hemisphere density
    core = hg.Session(_emission_scene("area"))._core
    n0 = testing.sample_light_emission(core, 0, np.full((1, 4), 0.5, np.float32))[1][0].astype(np.float64)

    def sample(u):
        d = testing.sample_light_emission(core, 0, np.ascontiguousarray(u, np.float32))[2]
        return d.astype(np.float64)

    r = ChiSquareTest(SphericalDomain(), sample, lambda d: np.where(d @ n0 > 0, 1 / (2 * np.pi), 0.0), 4,
                      sample_count=CHI2_N, res=(32, 64), seed=8).run(CHI2_ALPHA)
    assert not r.passed and r.p_value < 1e-12


MIXED = np.concatenate([record("lambert", weight=(0.3, 0.25, 0.2)),
                        record("rough_conductor", [0.2, 0.9, 1.1, 3.9, 2.4, 2.2, 0.3, 0.3], weight=(0.4, 0.4, 0.4)),
                        record("ward", [0.2, 0.2], weight=(0.1, 0.1, 0.1)),
                        record("mirror", weight=(0.1, 0.1, 0.1))])
GIVEN = np.array([0.35, -0.2, 0.9], np.float32) / np.linalg.norm([0.35, -0.2, 0.9])


@pytest.mark.parametrize("absorb,light_mode", VERTEX_CASES)
def test_bdpt_vertex_sampling_chi2(absorb, light_mode):
    # BDPT picks a component by weight (absorption: the rest), samples it, and reports the
    # mixture density sum_i q_i p_i; delta (mirror) samples are not part of that density.
    bx = _core.testing.bxdf
    store = {}

    def sample(u):
        wi, w, pdf, pr, valid, delta = bx.bdpt_sample(MIXED, GIVEN, np.ascontiguousarray(u, np.float32),
                                                      light_mode, absorb)
        store.update(wi=wi, w=w, pdf=pdf, pr=pr, valid=valid.astype(bool), delta=delta.astype(bool))
        return wi.astype(np.float64), valid.astype(bool) & ~delta.astype(bool)

    def pdf(wi):
        return bx.bdpt_eval(MIXED, GIVEN, np.ascontiguousarray(wi, np.float32), absorb)[1].astype(np.float64)

    r = ChiSquareTest(SphericalDomain(), sample, pdf, 4, sample_count=CHI2_N, res=(32, 64), seed=9,
                      expected_mass=None).run(CHI2_ALPHA)
    assert r.passed, r.summary()
    ok = store["valid"] & ~store["delta"]
    wi = store["wi"][ok]
    f, p = bx.bdpt_eval(MIXED, GIVEN, wi, absorb)
    np.testing.assert_allclose(store["pdf"][ok], p, rtol=1e-4)
    # the reverse density is the density of sampling `given` from wi
    pr = np.array([bx.bdpt_eval(MIXED, w, GIVEN[None, :], absorb)[1][0] for w in wi[:200]])
    np.testing.assert_allclose(store["pr"][ok][:200], pr, rtol=1e-4)
    if light_mode:  # f(wi -> given) |cos given| |cos_g wi| / (|cos_g given| p), ng = ns here
        fl = np.array([bx.bdpt_eval(MIXED, w, GIVEN[None, :], absorb)[0][0] for w in wi[:200]])
        ref = fl * (np.abs(wi[:200, 2]) / abs(GIVEN[2]) / p[:200])[:, None]
        np.testing.assert_allclose(store["w"][ok][:200], ref, rtol=2e-4, atol=1e-7)
    else:
        np.testing.assert_allclose(store["w"][ok], f / p[:, None], rtol=2e-4, atol=1e-7)
    # the mirror is chosen with probability q = its mean weight 0.1, or 0.1 / 0.85 without absorption
    # (the mean weights sum to 0.25 + 0.4 + 0.1 + 0.1); its throughput is alpha / q
    total = 0.25 + 0.4 + 0.1 + 0.1
    q_mirror = 0.1 if absorb else 0.1 / total
    frac = store["delta"].mean()
    assert abs(frac - q_mirror) < 5 * np.sqrt(q_mirror * (1 - q_mirror) / CHI2_N)
    np.testing.assert_allclose(store["w"][store["delta"]], 1.0 if absorb else total, rtol=1e-5)


def _sphere_lamp_over_floor(gap, radiance=3.0):
    """A floor lit by a spherical emitter `gap` above it: the light's solid-angle (cone) samples
    there graze the sphere, and a shadow ray not aimed at its sample from the offset origin
    clipped them (path 1.5% darker than light tracing at gap 0.01, before the fix)."""
    from hybridgi.scene.analytic.sphere import SphereKernel
    root = hg.Node("root")
    root.add_child(quad("floor", _rot("x", -90) @ _scale(3), hg.Material("floor", reflectance=0.6)))
    root.add_child(hg.Node("ball", kernel=SphereKernel(), transform=_tr(0.0, 0.3 + gap, 0.0) @ _scale(0.3),
                           material=hg.Material("lamp", reflectance=0.0),
                           emitter=hg.AreaEmitter(radiance=(radiance,) * 3)))
    cam = hg.Camera.look_at([0, 1.2, 3.0], [0, 0.2, 0], [0, 1, 0], fov=40, width=24, height=24)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=2))


@pytest.mark.parametrize("gap", [0.01, 0.002])
def test_nee_next_to_a_sphere_light_matches_light_tracing(gap, device):
    pt = render(_sphere_lamp_over_floor(gap), 1024, device=device, seed=1, type="path")
    lt = render(_sphere_lamp_over_floor(gap), 2048, device=device, seed=2, type="bdpt", eye_length=1)
    assert_same_image(pt, lt)


def test_nee_next_to_a_sphere_light_sees_a_dimmer_light(device):
    pt = render(_sphere_lamp_over_floor(0.01), 1024, device=device, seed=1, type="path")
    lt = render(_sphere_lamp_over_floor(0.01, radiance=3.0 * 0.98), 2048, device=device, seed=2, type="bdpt",
                eye_length=1)
    assert np.abs(two_sample(pt, lt)).max() > 5
