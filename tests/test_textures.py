"""Textures (issue #4, paper eq. 13): software filtering against hand-computed
values, wrap modes, sRGB decoding, loading, and textured weights in renders."""
import numpy as np
import pytest
from PIL import Image

import hybridgi as hg
from hybridgi import _core
from hybridgi.codecs.image import read_texture, srgb_to_linear
from hybridgi.scene.storage import MaterialStorage

TEX = np.array([[[0.0, 0, 0, 1], [1.0, 0, 0, 1]],
                [[0.0, 1, 0, 1], [0.0, 0, 1, 1]]], np.float32)  # 2x2, row 0 on top


def lookup(texels, uv, filter="bilinear", wrap="repeat"):
    t = hg.scene.graph.Texture(texels, filter=filter, wrap=wrap)
    m = hg.Material("m", type="bsdf", components=[hg.scene.graph.Component("lambert", 1.0, {}, t)])
    ms = MaterialStorage()
    ms.index_of(m)
    _, _, rec, texels_flat = ms.records()
    return _core.testing.texture_lookup(rec[0:1].view(np.uint8), texels_flat, np.asarray(uv, np.float32).reshape(-1, 2))


def test_nearest_picks_the_texel_under_uv():
    uv = [[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]]
    np.testing.assert_array_equal(lookup(TEX, uv, "nearest"), TEX.reshape(-1, 4))


def test_bilinear_matches_hand_values():
    # At the image centre all four texels weigh 1/4; halfway between the two
    # top texel centres (v = 0.25) only the top row counts, half each.
    got = lookup(TEX, [[0.5, 0.5], [0.5, 0.25], [0.25, 0.25]], "bilinear", "clamp")
    np.testing.assert_allclose(got[0], [0.25, 0.25, 0.25, 1], atol=1e-6)
    np.testing.assert_allclose(got[1], [0.5, 0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(got[2], TEX[0, 0], atol=1e-6)  # a texel centre: the texel itself
    # u = 0.4, v = 0.6: fx = 0.3, fy = 0.7 from texel centre (0, 0) -> weights by hand.
    tx, ty = 0.3, 0.7
    want = (TEX[0, 0] * (1 - tx) + TEX[0, 1] * tx) * (1 - ty) + (TEX[1, 0] * (1 - tx) + TEX[1, 1] * tx) * ty
    np.testing.assert_allclose(lookup(TEX, [[0.4, 0.6]], "bilinear")[0], want, atol=1e-6)


def test_wrap_modes():
    # Repeat: u + 1 is u; clamp: beyond the edge is the edge texel.
    a = lookup(TEX, [[0.25, 0.25], [1.25, 0.25], [-0.75, 2.25]], "nearest", "repeat")
    np.testing.assert_array_equal(a[0], a[1])
    np.testing.assert_array_equal(a[0], a[2])
    c = lookup(TEX, [[1.7, 0.25], [-3.0, 0.25]], "nearest", "clamp")
    np.testing.assert_array_equal(c[0], TEX[0, 1])
    np.testing.assert_array_equal(c[1], TEX[0, 0])
    # Bilinear across the repeat seam blends the last and first columns.
    s = lookup(TEX, [[0.0, 0.25]], "bilinear", "repeat")[0]
    np.testing.assert_allclose(s, 0.5 * (TEX[0, 0] + TEX[0, 1]), atol=1e-6)


def test_srgb_png_is_decoded_to_linear(tmp_path):
    px = np.array([[[0, 128, 255, 255], [64, 188, 10, 128]]], np.uint8)
    Image.fromarray(px, "RGBA").save(tmp_path / "t.png")
    t = read_texture(tmp_path / "t.png")
    np.testing.assert_allclose(t[..., :3], srgb_to_linear(px[..., :3] / 255.0), atol=1e-6)
    np.testing.assert_allclose(t[..., 3], px[..., 3] / 255.0, atol=1e-6)  # alpha stays linear
    np.testing.assert_allclose(srgb_to_linear(np.array([0.5]))[0], 0.21404114, rtol=1e-6)  # the sRGB curve
    raw = read_texture(tmp_path / "t.png", srgb=False)
    np.testing.assert_allclose(raw[..., :3], px[..., :3] / 255.0, atol=1e-6)
    Image.fromarray(px[..., :3], "RGB").save(tmp_path / "t.tga")
    np.testing.assert_allclose(read_texture(tmp_path / "t.tga")[..., :3], t[..., :3], atol=1e-6)


def test_bad_textures(tmp_path):
    with pytest.raises(hg.SceneError, match="not found"):
        read_texture(tmp_path / "none.png")
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(hg.SceneError, match="junk.png"):
        read_texture(tmp_path / "junk.png")
    with pytest.raises(hg.SceneError, match="filter"):
        hg.scene.graph.Texture(TEX, filter="cubic")
    with pytest.raises(hg.SceneError, match="above 1"):
        hg.Material("m", type="bsdf", components=[hg.scene.graph.Component("lambert", 1.0, {},
                                                                          hg.scene.graph.Texture(TEX * 2))])


def test_textured_weight_in_a_render_and_from_json(tmp_path, device):
    # A floor whose Lambert weight is a 2x2 texture (nearest), lit by a point
    # light straight above: each quadrant's radiance is T * I / (pi h^2).
    Image.fromarray((np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)),
                    "RGB").save(tmp_path / "checker.png")
    scene = hg.load_dict({
        "camera": {"fov": 1.0, "width": 2, "height": 2,
                   "to_world": [{"look_at": {"origin": [0, 0, 4], "target": [0, 0, 0], "up": [0, 1, 0]}}]},
        "integrator": {"max_depth": 2},
        "textures": {"checker": {"file": "checker.png", "filter": "nearest", "wrap": "clamp"}},
        "materials": {"floor": {"type": "bsdf", "components": [{"type": "lambert", "weight_texture": "checker"}]}},
        "kernels": {"rect": {"type": "rectangle"}, "lamp": {"type": "point", "intensity": 40}},
        "nodes": [{"name": "floor", "kernel": "rect", "material": "floor", "transform": [{"scale": 0.05}]},
                  {"name": "lamp", "kernel": "lamp", "transform": [{"translate": [0, 0, 2]}]}]}, base_dir=tmp_path)
    img = hg.render(scene, spp=16, device=device)
    # Camera x is image-left = world +x (look_at from +z), so image columns are mirrored u.
    base = 40 / np.pi / 4.0
    lit = img.reshape(-1, 3) / base
    assert sorted(tuple(np.round(r, 3)) for r in lit) == sorted([(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)])
    with pytest.raises(hg.SceneError, match="unknown texture"):
        hg.load_dict({"materials": {"m": {"type": "bsdf", "components": [{"type": "lambert", "weight_texture": "x"}]}}})


def _alpha_scene(alpha_texels):
    """A screen (alpha-masked rectangle at z = 1) above a floor (z = 0), a point light at z = 3."""
    screen_alpha = hg.scene.graph.Texture(alpha_texels, filter="nearest", wrap="clamp")
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=hg.scene.shapes.rectangle(), transform=np.diag([5, 5, 1, 1]),
                           material=hg.Material("f", reflectance=0.5)))
    m = np.diag([1.0, 1.0, 1.0, 1.0]); m[2, 3] = 1.0
    root.add_child(hg.Node("screen", kernel=hg.scene.shapes.rectangle(), transform=m,
                           material=hg.Material("s", reflectance=0.5, two_sided=True, alpha=screen_alpha)))
    lamp = np.eye(4); lamp[2, 3] = 3.0
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(10.0), transform=lamp))
    cam = hg.Camera.look_at([0, 0, 2.5], [0, 0, 0], [0, 1, 0], fov=30, width=16, height=16)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=2))


def test_alpha_cutouts_for_closest_hit_and_shadow_rays(device):
    # Left half of the screen (u < 0.5) fully transparent, right half opaque.
    tex = np.ones((1, 2, 4), np.float32)
    tex[0, 0, 3] = 0.0
    s = hg.Session(_alpha_scene(tex), device=device)
    o = np.array([[-0.5, 0.0, 2.0], [0.5, 0.0, 2.0]], np.float32)
    d = np.array([[0, 0, -1], [0, 0, -1]], np.float32)
    hit = s.ray_intersect(o, d)
    np.testing.assert_allclose(hit["t"], [2.0, 1.0], rtol=1e-5)  # through the hole to the floor; the screen
    # Shadow rays from the floor up to the lamp: blocked only under the opaque half.
    up = np.array([[-0.5, 0.0, 0.001], [0.5, 0.0, 0.001]], np.float32)
    np.testing.assert_array_equal(s.ray_test(up, np.array([[0, 0, 1]] * 2, np.float32), 2.9), [False, True])


def test_stochastic_alpha_passes_the_expected_fraction(device):
    tex = np.ones((1, 1, 4), np.float32)
    tex[0, 0, 3] = 0.3  # 30% opaque everywhere
    s = hg.Session(_alpha_scene(tex), device=device)
    rng = np.random.default_rng(0)
    o = np.concatenate([rng.uniform(-0.9, 0.9, (20000, 2)), np.full((20000, 1), 2.0)], axis=1).astype(np.float32)
    d = np.tile(np.array([[0, 0, -1]], np.float32), (20000, 1))
    t = s.ray_intersect(o, d)["t"]
    frac_screen = np.mean(np.isclose(t, 1.0, rtol=1e-4))
    assert abs(frac_screen - 0.3) < 0.015
    again = s.ray_intersect(o, d)["t"]
    np.testing.assert_array_equal(t, again)  # the same ray makes the same decision


def _lit_floor(material, device, h=2.0, I=10.0):
    """A floor rectangle (scale 5, so dp/du = (10, 0, 0)) under a point light at height h; centre radiance."""
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=hg.scene.shapes.rectangle(), transform=np.diag([5, 5, 1, 1]),
                           material=material))
    lamp = np.eye(4); lamp[2, 3] = h
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(I), transform=lamp))
    cam = hg.Camera.look_at([0, 0, 1], [0, 0, 0], [0, 1, 0], fov=0.5, width=4, height=4)
    img = hg.render(hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=2)), spp=4, device=device)
    return img.mean(axis=(0, 1)), 0.8 / np.pi * I / h ** 2


def test_normal_map_tilts_the_shading_normal(device):
    tilt = np.radians(35.0)
    rgb = np.array([0.5 + 0.5 * np.sin(tilt), 0.5, 0.5 + 0.5 * np.cos(tilt)], np.float32)
    nm = hg.scene.graph.Texture(np.tile(rgb, (4, 4, 1)), filter="nearest")
    got, flat = _lit_floor(hg.Material("f", reflectance=0.8, normal_map=nm), device)
    np.testing.assert_allclose(got, flat * np.cos(tilt), rtol=2e-3)


def test_bump_map_tilts_by_the_height_gradient(device):
    # h(u) = u across the texture: dh/du = 1, so n' ~ dp/du x dp/dv + ... tilts by atan(scale / |dp/du|).
    w = 64
    ramp = np.tile(((np.arange(w) + 0.5) / w)[None, :, None], (4, 1, 1)).astype(np.float32)
    bm = hg.scene.graph.Texture(ramp, filter="bilinear", wrap="clamp")
    scale = 4.0
    got, flat = _lit_floor(hg.Material("f", reflectance=0.8, bump_map=bm, bump_scale=scale), device)
    np.testing.assert_allclose(got, flat * np.cos(np.arctan(scale / 10.0)), rtol=2e-3)


def test_mtl_mapping(tmp_path):
    from hybridgi.io.obj import load_obj
    Image.fromarray(np.full((2, 2, 3), 128, np.uint8), "RGB").save(tmp_path / "kd.png")
    Image.fromarray(np.array([[0, 255], [255, 0]], np.uint8), "L").save(tmp_path / "mask.png")
    (tmp_path / "m.mtl").write_text(
        "newmtl plastic\nKd 0.6 0.3 0.1\nKs 0.6 0.6 0.6\nNs 80\nillum 2\n"
        "newmtl mirror\nKd 0 0 0\nKs 0.9 0.9 0.9\nillum 3\n"
        "newmtl glass\nNi 1.45\nillum 7\n"
        "newmtl textured\nmap_Kd kd.png\nmap_d mask.png\n"
        "newmtl faded\nKd 0.5 0.5 0.5\nd 0.25\n")
    faces = "".join(f"usemtl {n}\nf 1 2 3\n" for n in ("plastic", "mirror", "glass", "textured", "faded"))
    (tmp_path / "o.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n" + faces)
    m = load_obj(tmp_path / "o.obj").slot_materials
    p = m["plastic"].components
    assert [c.type for c in p] == ["lambert", "blinn"] and p[1].params["exponent"] == 80
    np.testing.assert_allclose(np.sum([c.weight for c in p], axis=0), [1.0, 0.9, 0.7], rtol=1e-6)  # red normalised
    assert [c.type for c in m["mirror"].components] == ["mirror"]
    g = m["glass"].components
    assert [c.type for c in g] == ["dielectric"] and g[0].params["eta"] == 1.45
    t = m["textured"]
    assert t.components[0].weight_texture is not None and t.alpha is not None
    np.testing.assert_allclose(t.alpha.texels[..., 3], [[0, 1], [1, 0]])
    np.testing.assert_allclose(t.components[0].weight_texture.texels[0, 0, :3], np.full(3, srgb_to_linear(np.array([128 / 255]))[0]), rtol=1e-5)
    np.testing.assert_allclose(m["faded"].alpha.texels[..., 3], 0.25)
    (tmp_path / "bad.mtl").write_text("newmtl x\nmap_Kd missing.png\n")
    (tmp_path / "bad.obj").write_text("mtllib bad.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl x\nf 1 2 3\n")
    with pytest.raises(hg.SceneError, match=r"bad.mtl: line 2: .*missing.png"):
        load_obj(tmp_path / "bad.obj")


def test_hdr_texture_round_trip(tmp_path):
    # A Radiance RGBE file written by hand (flat, uncompressed scanlines): RGBE keeps 8-bit
    # mantissas with a shared exponent, so each value comes back to within max(rgb) / 128.
    vals = np.array([[[1.0, 0.5, 0.25], [1000.0, 3.0, 0.01]]], np.float32)
    m, e = np.frexp(vals.max(axis=2))
    scale = m * 256.0 / vals.max(axis=2)
    rgbe = np.concatenate([(vals * scale[..., None]).astype(np.uint8), (e + 128).astype(np.uint8)[..., None]], axis=2)
    (tmp_path / "t.hdr").write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 2\n" + rgbe.tobytes())
    t = read_texture(tmp_path / "t.hdr")
    assert t.shape == (1, 2, 4)
    assert np.all(np.abs(t[..., :3] - vals) <= vals.max(axis=2, keepdims=True) / 128)
    np.testing.assert_allclose(t[0, 0, :3], vals[0, 0], rtol=1e-6)  # exactly representable
    (tmp_path / "bad.hdr").write_bytes(b"nope")
    with pytest.raises(hg.SceneError, match="bad.hdr"):
        read_texture(tmp_path / "bad.hdr")


def _records(t):
    m = hg.Material("m", type="bsdf", components=[hg.scene.graph.Component("lambert", 1.0, {}, t)])
    ms = MaterialStorage()
    ms.index_of(m)
    _, _, rec, texels_flat = ms.records()
    return rec[0:1].view(np.uint8), texels_flat


def test_uv_transform_is_applied_before_the_lookup():
    # uv' = M (u, v, 1): the lookup at uv equals the untransformed lookup at uv'.
    rng = np.random.default_rng(3)
    tex = rng.random((5, 7, 4)).astype(np.float32)
    M = np.array([[0.8, -0.6, 0.3], [0.6, 0.8, -0.2]]) * [[2.0], [3.0]]
    uv = rng.random((50, 2)).astype(np.float32)
    uv2 = (uv.astype(np.float64) @ M[:, :2].T + M[:, 2]).astype(np.float32)
    for filt in ("nearest", "bilinear"):
        rec, flat = _records(hg.scene.graph.Texture(tex, filter=filt, uv_transform=M))
        got = _core.testing.texture_lookup(rec, flat, uv)
        np.testing.assert_allclose(got, lookup(tex, uv2, filt), atol=2e-5)


def test_checkerboard_is_mitsubas():
    # Mitsuba 3's checkerboard: color0 where frac(u') and frac(v') are on the same side of 1/2.
    t = hg.scene.graph.Texture.checkerboard((0.4, 0.5, 0.6), (0.2, 0.1, 0.0), uv_transform=np.diag([8.0, 8.0, 1.0]))
    rec, flat = _records(t)
    uv = np.random.default_rng(4).random((2000, 2)).astype(np.float32)
    got = _core.testing.texture_lookup(rec, flat, uv)
    f = (uv.astype(np.float64) * 8) % 1.0
    away = np.all(np.abs(f - 0.5) > 1e-4, axis=1) & np.all(np.minimum(f, 1 - f) > 1e-4, axis=1)
    want = np.where(((f[:, 0] > 0.5) == (f[:, 1] > 0.5))[:, None], [0.4, 0.5, 0.6, 1.0], [0.2, 0.1, 0.0, 1.0])
    np.testing.assert_allclose(got[away], want[away], atol=1e-6)


@pytest.mark.parametrize("filt", ["bilinear", "nearest"])
def test_height_gradient_is_the_derivative_of_the_lookup(filt):
    # Bump maps use d/d(u, v) of the filtered first channel, through the uv transform (chain rule):
    # against central differences of the lookup itself (away from texel-centre lines, where the
    # bilinear interpolant has kinks); nearest filtering is piecewise constant: gradient 0.
    rng = np.random.default_rng(5)
    tex = rng.random((6, 9, 1)).astype(np.float32)
    M = np.array([[1.5, 0.4, 0.1], [-0.3, 2.0, 0.25]])
    rec, flat = _records(hg.scene.graph.Texture(tex, filter=filt, uv_transform=M, scale=0.5))
    uv = rng.random((400, 2))
    g = _core.testing.texture_gradient(rec, flat, uv.astype(np.float32))
    if filt == "nearest":
        assert np.all(g == 0)
        return
    h = 1e-4
    fd = np.stack([(_core.testing.texture_lookup(rec, flat, (uv + d).astype(np.float32))[:, 0] -
                    _core.testing.texture_lookup(rec, flat, (uv - d).astype(np.float32))[:, 0]) / (2 * h)
                   for d in ([h, 0], [0, h])], axis=1)
    p = uv @ M[:, :2].T + M[:, 2]
    cell = np.stack([p[:, 0] * 9 - 0.5, p[:, 1] * 6 - 0.5], axis=1) % 1.0
    smooth = np.all(np.minimum(cell, 1 - cell) > 0.02, axis=1)
    assert smooth.sum() > 200
    np.testing.assert_allclose(g[smooth], fd[smooth], rtol=2e-2, atol=2e-2)
