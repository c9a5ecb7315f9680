"""Direct volume rendering (issue #17 "DVR"; scene/transfer_functions.py, media/dvr.h, integrators/dvr.h,
scenes/volume.py, docs/media.md "Direct volume rendering").

- Transfer functions: presets, window/level, control points, 1-D images, baking, errors.
- The dvr medium: its properties are the float64 model (trilinear scalar, table lerp); its majorant
  bricks bound sigma_t on every DDA segment and are zero over transparent space (negative control:
  bricks from the voxel centres alone are violated).
- The dvr integrator against a float64 quadrature of the emission-absorption integral on a random
  grid and transfer function, pixel by pixel (negative control: opacity 2% off is rejected).
- Lit DVR: the same medium under volpath, white furnace (colour 1 invisible; 0.98 is seen).
- `hybridgi render vol.nrrd --tf bone` on a generated NRRD, and its errors."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
from hybridgi.errors import SceneError
from hybridgi.math.transform import scale, translate
from hybridgi.render import camera_tangents
from hybridgi.scene.media import Medium, pack_media
from hybridgi.scene.media.dvr import Dvr
from hybridgi.scene.transfer_functions import PRESETS, TransferFunction, transfer_function
from hybridgi.scene.shapes import cube
from hybridgi.scenes.volume import volume_scene

from test_media import trilinear
from conftest import iid

T = _core.testing
CUBE_TO_WORLD = translate([-1.0, -1.0, -1.0]) @ scale(2.0)  # the grid's unit cube onto [-1, 1]^3
NULL = hg.Material("boundary", type="bsdf", components=[{"type": "null"}])


def f32(a):
    return np.ascontiguousarray(a, np.float32)


# ----------------------------------------------------------------------------- transfer functions
def test_presets_and_window_level():
    for name in ("bone", "skin", "mri", "grayscale"):
        assert name in PRESETS
    # CT data in Hounsfield units: bone's default window is the CT bone window (500, 1500)
    bone = TransferFunction(preset="bone")
    assert bone.resolved_window(-1024.0, 3071.0) == (500.0, 1500.0)
    air, tissue, cortical = bone(np.array([-1000.0, 40.0, 1200.0]), -1024.0, 3071.0)
    assert air[3] == 0 and tissue[3] == 0 and cortical[3] > 40  # soft tissue transparent, bone dense
    # 0..255 data: the window is a fraction of the range, so the same curve spans it
    c, w = bone.resolved_window(0.0, 255.0)
    assert c == pytest.approx(0.65 * 255) and w == pytest.approx(0.7 * 255)
    # an explicit window maps its two ends to x = 0 and 1; opacity_scale multiplies the opacity
    g = TransferFunction(preset="grayscale", window=(100.0, 50.0), opacity_scale=0.5)
    v = g(np.array([0.0, 75.0, 100.0, 125.0, 300.0]), 0.0, 255.0)
    np.testing.assert_allclose(v[:, 0], [0, 0, 0.5, 1, 1])
    np.testing.assert_allclose(v[:, 3], [0, 0, 5.0, 10.0, 10.0])


def test_control_points_image_and_table(tmp_path):
    pts = [(0.0, 0.0, 0.0, 0.0, 0.0), (0.5, 1.0, 0.5, 0.0, 4.0), (1.0, 0.0, 0.0, 1.0, 2.0)]
    tf = TransferFunction(points=pts)
    v = tf(np.array([0.25, 0.5, 0.75]), 0.0, 1.0)
    np.testing.assert_allclose(v, [[0.5, 0.25, 0, 2.0], [1, 0.5, 0, 4.0], [0.5, 0.25, 0.5, 3.0]])
    tab = tf.table(0.0, 1.0, 5)
    np.testing.assert_allclose(tab[2], [1, 0.5, 0, 4.0])
    assert tab.dtype == np.float32 and tab.shape == (5, 4)
    # a 1-D image: RGBA, alpha is the opacity (times `opacity`), x from left to right
    from PIL import Image
    row = np.zeros((1, 3, 4), np.uint8)
    row[0, :, 3] = [0, 255, 128]
    row[0, :, 0] = 255
    Image.fromarray(row, "RGBA").save(tmp_path / "tf.png")
    ti = transfer_function({"image": "tf.png", "opacity": 10.0}, base=tmp_path)
    v = ti(np.array([0.0, 0.5, 1.0]), 0.0, 1.0)
    np.testing.assert_allclose(v[:, 3], [0.0, 10.0, 10 * 128 / 255], rtol=1e-6)
    np.testing.assert_allclose(v[:, 0], 1.0)  # sRGB 255 is linear 1
    # JSON form round trip
    assert transfer_function(tf.spec()).spec() == tf.spec()
    assert transfer_function("bone").preset == "bone"


@pytest.mark.parametrize("kw, msg", [
    (dict(preset="bones"), "unknown preset 'bones'"),
    (dict(points=[(0, 0, 0, 0, 1), (0.5, 2.0, 0, 0, 1)]), "r, g, b must be in [0, 1]"),
    (dict(points=[(0.5, 0, 0, 0, 1), (0.2, 0, 0, 0, 1)]), "x must not decrease"),
    (dict(points=[(0, 0, 0, 0, -1)]), "opacity must be >= 0"),
    (dict(points=[(0, 0, 0, 1)]), "expected rows (x, r, g, b, opacity)"),
    (dict(preset="bone", window=(0, 0)), "window width must be positive"),
    (dict(preset="bone", opacity_scale=-1), "opacity_scale must be >= 0"),
    (dict(preset="bone", points=[(0, 0, 0, 0, 0)]), "give one of preset, points or image"),
    (dict(image="missing.png"), "file not found"),
])
def test_transfer_function_errors(kw, msg):
    with pytest.raises(SceneError, match=None) as e:
        TransferFunction(**kw)
    assert msg in str(e.value)


def test_dvr_medium_errors():
    for kw, msg in [(dict(), "scalars is required"),
                    (dict(scalars=np.zeros((2, 2))), "expected a (z, y, x) array"),
                    (dict(scalars=np.array([[[0.0, np.nan]]])), "NaN or infinite, the first at (z, y, x) = (0, 0, 1)"),
                    (dict(scalars=np.zeros((2, 2, 2)), transfer_function=3), "transfer_function: expected a preset"),
                    (dict(scalars=np.zeros((2, 2, 2)), table_size=1), "table_size must be an integer"),
                    (dict(scalars=np.zeros((2, 2, 2)), to_world=np.zeros((4, 4))), "to_world must be"),
                    (dict(scalars="nope.nrrd"), "file not found")]:
        with pytest.raises(SceneError) as e:
            Medium("dvr", name="ct", **kw)
        assert msg in str(e.value) and "dvr medium 'ct'" in str(e.value), str(e.value)


# ----------------------------------------------------------------------------- the medium
def random_volume(seed=0, shape=(6, 7, 5)):
    """Smooth-ish random scalars (z, y, x) in 0..200 and a random transfer function with a
    transparent low end (so some bricks are empty)."""
    rng = np.random.default_rng(seed)
    s = rng.random(shape)
    s = (s + np.roll(s, 1, 0) + np.roll(s, 1, 1) + np.roll(s, 1, 2)) / 4 * 200.0
    pts = [(0.0, 0.2, 0.3, 0.4, 0.0), (0.35, 0.3, 0.5, 0.9, 0.0)]
    for x in (0.55, 0.8, 1.0):
        pts.append((x, *rng.random(3), rng.random() * 2.5))
    return s, TransferFunction(points=pts)


def model(p: dict, tf: TransferFunction, q_local: np.ndarray):
    """Float64 (opacity, colour) of the dvr model at unit-cube points (media/dvr.h): trilinear of the
    normalised scalar, then the baked table interpolated linearly."""
    u = np.clip(trilinear(p["scalars"], q_local)[:, 0], 0.0, 1.0)
    tab = tf.table(p["lo"], p["hi"], p["table_size"]).astype(np.float64)
    x = u * (p["table_size"] - 1)
    i = np.minimum(np.floor(x).astype(int), p["table_size"] - 2)
    f = (x - i)[:, None]
    v = tab[i] * (1 - f) + tab[i + 1] * f
    inside = np.all((q_local >= 0) & (q_local <= 1), axis=1)
    return np.where(inside, v[:, 3], 0.0), v[:, :3]


def test_dvr_properties_are_the_float64_model():
    s, tf = random_volume()
    med = Medium("dvr", scalars=s, transfer_function=tf, to_world=CUBE_TO_WORLD, emission_scale=(1.0, 2.0, 0.5))
    recs, data = pack_media([med])
    rec = np.frombuffer(recs.tobytes(), np.uint8)
    q = np.random.default_rng(1).random((5000, 3))
    sa, ss, le = T.medium_properties(rec, data, 0, f32(q * 2 - 1))
    op, col = model(med.params, tf, q)
    np.testing.assert_allclose(sa + ss, np.repeat(op[:, None], 3, 1), rtol=2e-5, atol=1e-5)
    np.testing.assert_allclose(ss, op[:, None] * col, rtol=2e-5, atol=1e-5)
    np.testing.assert_allclose(le, col * [1.0, 2.0, 0.5], rtol=2e-5, atol=1e-5)


def _bound_violations(rec, data, rays=300, per_segment=8, seed=0):
    rng = np.random.default_rng(seed)
    bad, empty = 0, 0
    for _ in range(rays):
        a, b = rng.random(3) * 1.4 - 0.2, rng.random(3)
        o, d = a * 2 - 1, b - a
        d /= np.linalg.norm(d)
        t0, t1, smaj, _brick = T.medium_majorants(rec, data, 0, f32(o), f32(d), 10.0)
        ts = t0[:, None] + (t1 - t0)[:, None] * rng.random((t0.size, per_segment))
        sa, ss, _ = T.medium_properties(rec, data, 0, f32(o + ts.reshape(-1, 1) * d))
        st = (sa.astype(np.float64) + ss).reshape(t0.size, per_segment, 3)
        bad += int(np.sum(st > smaj[:, None, :].astype(np.float64)))
        empty += int(np.sum(smaj[:, 0] == 0))
    return bad, empty


def test_majorants_bound_sigma_t_and_skip_transparent_bricks():
    s, tf = random_volume(seed=3, shape=(11, 9, 10))
    s[:, :, :5] = 0.0  # half the volume below the transparent end of the transfer function
    med = Medium("dvr", scalars=s, transfer_function=tf, to_world=CUBE_TO_WORLD, majorant_res=(4, 3, 3))
    recs, data = pack_media([med])
    rec = np.frombuffer(recs.tobytes(), np.uint8)
    bad, empty = _bound_violations(rec, data)
    assert bad == 0
    assert empty > 50  # transparent bricks have majorant 0: the integrators skip them
    # a new transfer function rewrites only the table and the majorants
    tf2 = tf.with_changes(opacity_scale=2.0)
    table, maj = Dvr.table_and_majorants(med.params, tf2)
    from hybridgi.scene.media.base import medium_record_dtype
    r = np.frombuffer(recs.tobytes(), medium_record_dtype("dvr"))[0]
    recs2, data2 = pack_media([Medium("dvr", scalars=s, transfer_function=tf2, to_world=CUBE_TO_WORLD,
                                      majorant_res=(4, 3, 3))])
    np.testing.assert_array_equal(data2[r["table_offset"]:r["table_offset"] + table.size], table.reshape(-1))
    np.testing.assert_array_equal(data2[r["maj_offset"]:r["maj_offset"] + maj.size], maj.reshape(-1))
    assert recs2.tobytes() == recs.tobytes()
    # negative control: bricks from the opacity at their own voxel centres only (no neighbours, no
    # table range) must be caught by the same check
    p = med.params
    n = p["table_size"]
    tab = tf.table(p["lo"], p["hi"], n)
    u = p["scalars"]
    naive = np.zeros((3, 3, 4), np.float32)
    for bz in range(3):
        for by in range(3):
            for bx in range(4):
                sl = [slice(int(np.ceil(b * m / k - 0.5)), int(np.ceil((b + 1) * m / k - 0.5)))
                      for b, m, k in ((bz, 11, 3), (by, 9, 3), (bx, 10, 4))]
                block = u[sl[0], sl[1], sl[2]]
                naive[bz, by, bx] = np.interp(block, np.linspace(0, 1, n), tab[:, 3]).max() if block.size else 0
    data_bad = data.copy()
    data_bad[r["maj_offset"]:r["maj_offset"] + naive.size] = naive.reshape(-1)
    bad, _ = _bound_violations(rec, data_bad)
    assert bad > 0


def test_the_core_checks_the_table_range():
    s, tf = random_volume()
    recs, data = pack_media([Medium("dvr", scalars=s, transfer_function=tf)])
    bad = recs.copy()
    from hybridgi.scene.media.base import medium_record_dtype
    bad = np.frombuffer(bad.tobytes(), medium_record_dtype("dvr")).copy()
    bad[0]["table_offset"] = 10 ** 6  # a table past the pool
    with pytest.raises(ValueError, match="transfer-function table outside the data"):
        T.medium_properties(np.frombuffer(bad.tobytes(), np.uint8), data, 0, f32(np.zeros((1, 3))))


# ----------------------------------------------------------------------------- the dvr integrator
W = 12
SUB = 4  # sub x sub reference rays per pixel (the camera samples pixels uniformly: box filter)


def _dvr_scene(s, tf, step=0.25, integrator="dvr", env=None, **kw):
    med = Medium("dvr", name="vol", scalars=s, transfer_function=tf, to_world=CUBE_TO_WORLD, **kw)
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=cube(), material=NULL, interior=med))
    if env is not None:
        root.add_child(hg.Node("env", kernel=hg.ConstantLightKernel(env)))
    cam = hg.Camera.look_at([0.3, 0.4, 4.0], [0, 0, 0], [0, 1, 0], fov=32, width=W, height=W)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(type=integrator, step=step, max_depth=-1)), med


def _reference(sc, med, tf, opacity_factor=1.0, steps=3000, chunk=192):
    """Pixel means (over SUB x SUB rays each) of the emission-absorption integral int T q dt,
    q = opacity * colour (emission scale 1), by the trapezoid rule in float64; and of the
    transmittance through the volume (what reaches an environment behind it), and the pixels whose
    rays meet the volume's box."""
    cam = sc.camera
    tx, ty = camera_tangents(cam)
    m = np.asarray(cam.to_world, np.float64)
    u = (np.arange(W * SUB) + 0.5) / (W * SUB) * 2 - 1
    x, y = np.meshgrid(-u * tx, -u * ty)  # film x left to right is local -x, rows top down local -y (perspective.h)
    d = np.stack([x, y, np.ones_like(x)], -1).reshape(-1, 3) @ m[:3, :3].T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = m[:3, 3]
    with np.errstate(divide="ignore"):  # the chord through [-1, 1]^3
        ta, tb = (-1 - o) / d, (1 - o) / d
    t0 = np.maximum(np.minimum(ta, tb).max(axis=1), 0)
    t1 = np.maximum(np.maximum(ta, tb).min(axis=1), t0)
    L, Tr = np.zeros((len(d), 3)), np.ones(len(d))
    s = np.linspace(0.0, 1.0, steps)
    for k in range(0, len(d), chunk):
        sl = slice(k, k + chunk)
        t = t0[sl, None] + (t1 - t0)[sl, None] * s  # (n, steps)
        q = (o + t[..., None] * d[sl, None, :] + 1) / 2
        op, col = model(med.params, tf, np.clip(q.reshape(-1, 3), 0, 1))
        op = op.reshape(t.shape) * opacity_factor
        col = col.reshape(*t.shape, 3)
        dt = np.diff(t, axis=1)
        tau = np.concatenate([np.zeros((t.shape[0], 1)), np.cumsum(0.5 * (op[:, 1:] + op[:, :-1]) * dt, axis=1)], axis=1)
        f = np.exp(-tau)[..., None] * op[..., None] * col
        L[sl] = (0.5 * (f[:, 1:] + f[:, :-1]) * dt[..., None]).sum(axis=1)
        Tr[sl] = np.exp(-tau[:, -1])
    mean = lambda a: a.reshape(W, SUB, W, SUB, *a.shape[1:]).mean(axis=(1, 3))
    return mean(L), (t1 > t0).reshape(W, SUB, W, SUB).any(axis=(1, 3)), mean(Tr)


def _check_orientation(sc):
    # the reference's pixel layout matches the camera's: row 0 is the top of the image
    tx, ty = camera_tangents(sc.camera)
    assert tx > 0 and ty > 0


def test_dvr_matches_a_float64_emission_absorption_quadrature(device):
    s, tf = random_volume(seed=5)
    sc, med = _dvr_scene(s, tf)
    _check_orientation(sc)
    sess = hg.Session(iid(sc), seed=3, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    spp = 256
    sess.render_pass(spp)
    img = sess.image().astype(np.float64)
    var = sess.variance().astype(np.float64)
    ref, hit, _ = _reference(sc, med, tf)
    assert hit.sum() > W * W // 3 and ref[hit].max() > 0.1
    assert np.all(img[~hit] == 0.0)
    # Tolerance: the noise of the pixel means (jitter and pixel footprint) plus the step's quadrature
    # bias. Jittered marching converges as O(h^2): on this grid the image's summed relative error was
    # -1.8%, -0.26%, -0.08%, -0.04%, -0.035% at steps 2, 1, 0.5, 0.25, 0.125 voxels (1024 spp; the
    # floor is the 4 x 4-ray reference's own), so BIAS = 0.2% bounds it at h = 0.25.
    BIAS = 2e-3
    z = (img - ref)[hit] / np.sqrt(var[hit] + (BIAS * ref[hit]) ** 2 + 1e-12)
    assert np.abs(z).max() < 5, np.abs(z).max()  # per pixel (144 pixels x 3 channels)

    def summed(r):  # the whole image's relative error and its standard error
        return (img - r)[hit].sum() / r[hit].sum(), np.sqrt(var[hit].sum()) / r[hit].sum()

    e, se = summed(ref)
    assert abs(e) < BIAS + 4 * se, (e, se)
    # negative control: the opacity 2% higher or lower (about 0.55% in the image) is rejected
    for factor in (1.02, 0.98):
        e, se = summed(_reference(sc, med, tf, opacity_factor=factor)[0])
        assert abs(e) > BIAS + 4 * se, (factor, e, se)


def test_dvr_surfaces_and_environment_behind(device):
    # A constant environment of radiance 1 behind the volume (its light passes the null box) adds the
    # volume's transmittance: pixel = int T q dt + T(end), against the float64 quadrature; negative
    # control: the transmitted part 2% higher or lower is rejected. Step 1 voxel vs 0.25 agree within
    # the measured bias (0.26% of the image at step 1).
    s, tf = random_volume(seed=2)
    sc, med = _dvr_scene(s, tf, env=1.0, step=0.5)
    sess = hg.Session(iid(sc), seed=1, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    sess.render_pass(256)
    img, var = sess.image().astype(np.float64), sess.variance().astype(np.float64)
    L, hit, Tr = _reference(sc, med, tf)
    ref = L + Tr[..., None]
    BIAS = 2e-3
    z = (img - ref) / np.sqrt(var + (BIAS * ref) ** 2 + 1e-12)
    assert np.abs(z).max() < 5, np.abs(z).max()
    assert np.all(img[~hit] == 1.0)
    e = (img - ref)[hit].sum() / ref[hit].sum()
    se = np.sqrt(var[hit].sum()) / ref[hit].sum()
    assert abs(e) < BIAS + 4 * se, (e, se)
    for f in (0.98, 1.02):  # negative control: the transmitted environment 2% off
        wrong = L + f * Tr[..., None]
        e = (img - wrong)[hit].sum() / wrong[hit].sum()
        assert abs(e) > BIAS + 4 * se, (f, e, se)
    coarse, _ = _dvr_scene(s, tf, env=1.0, step=1.0)
    sc1 = hg.Session(coarse, seed=1, device=device)
    sc1.render_pass(256)
    d = (sc1.image().astype(np.float64) - img)[hit].sum() / img[hit].sum()
    assert abs(d) < 5e-3, d


# ----------------------------------------------------------------------------- lit DVR
@pytest.mark.parametrize("colour, invisible", [(1.0, True), (0.98, False)])
def test_lit_dvr_white_furnace(colour, invisible, device):
    # The dvr medium under volpath scatters with albedo = the transfer function's colour: colour 1
    # (emission 0) under a constant environment of 1 is invisible; 0.98 (negative control) is seen.
    rng = np.random.default_rng(4)
    s = rng.random((6, 6, 6)) * 100.0
    tf = TransferFunction(points=[(0.0, colour, colour, colour, 0.5), (1.0, colour, colour, colour, 6.0)])
    sc, _ = _dvr_scene(s, tf, integrator="volpath", env=1.0, emission_scale=0.0)
    sess = hg.Session(iid(sc), seed=2, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    sess.render_pass(128)
    img, var = sess.image().astype(np.float64), sess.variance().astype(np.float64)
    mean = img.mean(axis=(0, 1))
    se = np.sqrt(var.sum(axis=(0, 1))) / (W * W)
    z = np.abs(mean - 1.0) / se
    assert (z.max() < 5) == invisible, (mean, se)


# ----------------------------------------------------------------------------- the CLI
def _nrrd(path: Path, values: np.ndarray):
    import nrrd
    nrrd.write(str(path), np.ascontiguousarray(np.transpose(values, (2, 1, 0))),
               {"space directions": np.diag([1.0, 1.0, 2.0]), "space": "left-posterior-superior",
                "space origin": [0.0, 0.0, 0.0]})


def _run(*args, cwd):
    from test_cli import _env
    return subprocess.run([sys.executable, "-m", "hybridgi", *map(str, args)], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=120)


def test_render_a_volume_file(tmp_path, device):
    z, y, x = np.mgrid[0:10, 0:12, 0:12]
    ball = np.maximum(0.0, 1.0 - np.sqrt((x - 5.5) ** 2 + (y - 5.5) ** 2 + (z - 4.5) ** 2) / 5.0) * 1500.0 - 1000.0
    _nrrd(tmp_path / "ct.nrrd", ball.astype(np.int16))
    for integ in ("dvr", "volpath"):
        out = tmp_path / f"{integ}.exr"
        r = _run("render", "ct.nrrd", "--tf", "bone", "--integrator", integ, "--width", "24", "--height", "24",
                 "--spp", "2", "--device", device, "-o", out.name, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        from hybridgi.codecs.image import read_image
        img = read_image(out)
        assert img.shape == (24, 24, 3) and np.all(np.isfinite(img)) and img.max() > 0.01, integ
    # the scene built around it: the box fits the grid (z spacing 2: 10 x 2 = 20 of 12 x 1, longest 1)
    sc = volume_scene(tmp_path / "ct.nrrd", "bone")
    m = sc.root.children[0].interior.params["to_world"]
    corners = np.array([[a, b, c, 1.0] for a in (0, 1) for b in (0, 1) for c in (0, 1)]) @ m.T
    np.testing.assert_allclose(corners[:, :3].max(axis=0) - corners[:, :3].min(axis=0), [0.6, 0.6, 1.0])


def test_volume_cli_errors(tmp_path):
    from test_cli import assert_user_error
    _nrrd(tmp_path / "v.nrrd", np.zeros((3, 3, 3), np.uint8))
    assert_user_error(_run("render", "v.nrrd", "--tf", "bones", cwd=tmp_path), "--tf", "bone, skin")
    assert_user_error(_run("render", "missing.nrrd", cwd=tmp_path), "missing.nrrd", "not found")
    assert_user_error(_run("render", "--tf", "bone", cwd=tmp_path), "--tf", "volume files")
    (tmp_path / "bad.nrrd").write_text("NRRD0004\ntype: float\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n\n1234")
    assert_user_error(_run("render", "bad.nrrd", cwd=tmp_path), "bad.nrrd")


# ----------------------------------------------------------------------------- the viewer
def test_viewer_volume_messages():
    from hybridgi.viewer.engine import RenderEngine
    from hybridgi.viewer.protocol import ProtocolError, parse_message
    assert parse_message('{"type":"volume","preset":"bone","opacity_scale":2,"window_centre":1,"window_width":3,'
                         '"visible":false}') == {"type": "volume", "preset": "bone", "opacity_scale": 2.0,
                                                 "window_centre": 1.0, "window_width": 3.0, "visible": False}
    for raw, frag in [('{"type":"volume"}', "give at least one of"),
                      ('{"type":"volume","preset":"bones"}', "volume.preset must be one of bone"),
                      ('{"type":"volume","window_width":0}', "volume.window_width"),
                      ('{"type":"volume","opacity_scale":-1}', "volume.opacity_scale"),
                      ('{"type":"volume","visible":1}', "volume.visible must be true or false")]:
        with pytest.raises(ProtocolError) as e:
            parse_message(raw)
        assert frag in str(e.value)
    s, tf = random_volume(seed=1)
    sc = volume_scene(s, TransferFunction(preset="grayscale"), width=16, height=16)
    eng = RenderEngine(sc, threads=1)
    assert eng.volume["preset"] == "grayscale" and eng.volume["visible"]
    node = sc.root.children[0]
    grid = node.interior.params["scalars"]
    eng.session.render_pass(4)
    before = eng.session.image().copy()
    assert before.max() > 0
    assert eng._apply(parse_message('{"type":"volume","opacity_scale":0.25,"window_width":50}')) == (True, False)
    tf2 = node.interior.params["transfer_function"]
    assert tf2.opacity_scale == 0.25 and tf2.window[1] == 50.0
    assert node.interior.params["scalars"] is grid  # the grid is reused, only the table and majorants change
    eng.session.reset()
    eng.session.render_pass(4)
    assert not np.allclose(eng.session.image(), before)
    eng._apply(parse_message('{"type":"volume","visible":false}'))
    assert node.interior is None and eng.volume["visible"] is False
    eng.session.reset()
    eng.session.render_pass(1)
    assert eng.session.image().max() == 0.0  # nothing but the null box
    eng._apply(parse_message('{"type":"volume","visible":true,"preset":"bone"}'))
    assert node.interior.params["transfer_function"].preset == "bone" and eng.volume["visible"]
    with pytest.raises(ProtocolError, match="no dvr medium"):
        RenderEngine(hg.cornell_box(), threads=1)._apply(parse_message('{"type":"volume","opacity_scale":1}'))


def test_json_dvr_medium(tmp_path):
    import json
    s, _tf = random_volume(seed=6)
    np.save(tmp_path / "vol.npy", s.astype(np.float32))
    d = {"version": 1, "camera": {"width": 8, "height": 8, "to_world": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -4],
                                                                          [0, 0, 0, 1]]},
         "integrator": {"type": "dvr", "step": 0.5},
         "media": {"ct": {"type": "dvr", "scalars": "vol.npy", "to_world": CUBE_TO_WORLD.tolist(),
                          "transfer_function": {"preset": "bone", "window": [120, 100], "opacity_scale": 2}}},
         "materials": {"boundary": {"type": "bsdf", "components": [{"type": "null"}]}},
         "kernels": {"box": {"type": "cube"}},
         "nodes": [{"name": "box", "kernel": "box", "material": "boundary", "interior": "ct"}]}
    p = tmp_path / "s.json"
    p.write_text(json.dumps(d))
    sc = hg.load_file(p)
    med = sc.find("box").interior
    tf = med.params["transfer_function"]
    assert med.type == "dvr" and tf.preset == "bone" and tf.window == (120.0, 100.0) and tf.opacity_scale == 2.0
    assert sc.integrator.type == "dvr" and sc.integrator.step == 0.5
    img = hg.render(sc, spp=2, seed=1)
    assert np.all(np.isfinite(img)) and img.max() > 0
    for patch, msg in [(lambda d: d["media"]["ct"].update(transfer_function={"preset": "bones"}), "unknown preset"),
                       (lambda d: d["media"]["ct"].update(transfer_function={"colour": 1}), "unknown field"),
                       (lambda d: d["integrator"].update(step=0), r"\$\.integrator"),
                       (lambda d: d["media"]["ct"].update(scalars="none.npy"), "file not found")]:
        bad = json.loads(json.dumps(d))
        patch(bad)
        p.write_text(json.dumps(bad))
        with pytest.raises(hg.SceneError, match=msg):
            hg.load_file(p)


def test_viewer_page_volume_panel():
    """The page's Volume panel (headless Chromium, as tests/test_viewer.py) changes the transfer
    function and hides the volume."""
    from test_viewer import CHROMIUM, open_page, require_browser, wait_until
    require_browser()  # a skip, or a failure with HYBRIDGI_REQUIRE_BROWSER=1 (scripts/test.sh)
    from hybridgi.viewer.engine import RenderEngine
    from hybridgi.viewer.server import ViewerServer
    from playwright.sync_api import sync_playwright
    s, _tf = random_volume(seed=1)
    engine = RenderEngine(volume_scene(s, "grayscale", width=16, height=16), threads=1)
    server = ViewerServer(engine)
    url = server.start_in_thread()
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, headless=True)
            page = open_page(b, url)
            assert page.is_visible("#volume")
            page.fill("#tf_opacity", "0.5")
            page.dispatch_event("#tf_opacity", "change")
            wait_until(lambda: engine.volume["opacity_scale"] == 0.5, what="the opacity scale")
            page.select_option("#tf_preset", "bone")
            wait_until(lambda: engine.volume["preset"] == "bone", what="the preset")
            # the page has the state that follows the preset change, so no older state can come after the click
            wait_until(lambda: page.evaluate("window.hgViewer && window.hgViewer.state && "
                                             "window.hgViewer.state.volume.preset") == "bone",
                       what="the page's state after the preset change")
            page.uncheck("#tf_visible")
            wait_until(lambda: engine.volume["visible"] is False, what="the volume hidden")
            assert not page.js_errors, page.js_errors
            b.close()
    finally:
        server.stop_thread()


def test_integrator_step_is_checked():
    assert hg.Integrator(type="dvr").step == 0.5
    for bad in (0, -1, float("nan"), True, "half", 1e4):
        with pytest.raises(SceneError, match="integrator step must be a number of voxels"):
            hg.Integrator(type="dvr", step=bad)
