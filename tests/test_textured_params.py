"""Textured component parameters (issue #16; bsdfs/textured_params.h, scene/bxdfs/base.py): any
parameter a type declares `textured` is offset + scale * T(x).channel at the hit."""
import json

import numpy as np
import pytest

import hybridgi as hg
import hybridgi.scene.shapes  # noqa: F401
from hybridgi import _core
from hybridgi.scene.storage import MaterialStorage, record_dtypes


def _tex(texels, name="t", filter="nearest"):
    return hg.Texture(np.asarray(texels, np.float32), filter=filter, wrap="clamp", name=name)


def _halves(a, b):
    """A 1x2 texture: a where u < 0.5, b where u >= 0.5 (grey: r = g = b)."""
    return _tex([[[a] * 3, [b] * 3]], name="halves")


def _scene(material):
    """A glossy floor (uv 0..1 over x, y in [-5, 5]) under a point light, seen from above; the
    texture boundary u = 0.5 is x = 0, the edge between the two middle image columns."""
    root = hg.Node("root")
    root.add_child(hg.Node("floor", kernel=hg.scene.shapes.rectangle(), transform=np.diag([5, 5, 1, 1]),
                           material=material))
    lamp = np.eye(4); lamp[:3, 3] = (0.4, 0.3, 1.2)
    root.add_child(hg.Node("lamp", kernel=hg.PointLightKernel(10.0), transform=lamp))
    cam = hg.Camera.look_at([0, 0, 2], [0, 0, 0], [0, 1, 0], fov=40, width=8, height=8, filter="box",
                            filter_radius=0.5)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=3))


def _conductor(alpha_x, **kw):
    return hg.Material("m", type="bsdf", components=[
        hg.Component("rough_conductor", 0.9, {"alpha_x": alpha_x, **kw})])


def _render(material, device, spp=8):
    return hg.render(_scene(material), spp=spp, seed=3, device=device)


def _same(a, b):
    """The comparison the tests use: equal up to float32 rounding of the parameter."""
    return np.allclose(a, b, rtol=2e-5, atol=1e-7)


def test_constant_texture_renders_as_the_constant(device):
    plain = _render(_conductor(0.3), device)
    tex = _render(_conductor(_tex(np.full((3, 3, 3), 0.3))), device)
    np.testing.assert_array_equal(tex, plain)  # 0.3 as float32 either way: bit-identical
    # through a scale and offset, and on a channel (alpha 0.3 = 0.1 + 0.5 * 0.4 in g)
    t = np.zeros((2, 2, 3)); t[..., 1] = 0.4
    bound = _render(_conductor(hg.TexturedParam(_tex(t), "g", scale=0.5, offset=0.1)), device)
    assert _same(bound, plain)
    # negative controls: a 2% scale error, the wrong channel, the wrong parameter are all caught
    assert not _same(_render(_conductor(hg.TexturedParam(_tex(t), "g", scale=0.51, offset=0.1)), device), plain)
    assert not _same(_render(_conductor(hg.TexturedParam(_tex(t), "b", scale=0.5, offset=0.1)), device), plain)
    wrong = hg.Material("m", type="bsdf", components=[hg.Component(
        "rough_conductor", 0.9, {"alpha_x": 0.3, "eta": hg.TexturedParam(_tex(t), "g", scale=0.5, offset=0.1)})])
    assert not _same(_render(wrong, device), plain)


def test_two_valued_texture_gives_each_half_its_render(device):
    lo, hi = _render(_conductor(0.05), device), _render(_conductor(0.5), device)
    img = _render(_conductor(_halves(0.05, 0.5)), device)
    assert not _same(lo, hi)
    cols_lo = [c for c in range(8) if np.array_equal(img[:, c], lo[:, c])]
    cols_hi = [c for c in range(8) if np.array_equal(img[:, c], hi[:, c])]
    assert sorted(cols_lo + cols_hi) == list(range(8)), (cols_lo, cols_hi)
    assert sorted([cols_lo, cols_hi]) == [[0, 1, 2, 3], [4, 5, 6, 7]]


def test_rgb_parameter_and_other_types(device):
    # a conductor's eta as an RGB texture (three slots, one lookup) = the constant eta
    eta = (0.2, 0.92, 1.1)
    plain = _render(_conductor(0.2, eta=eta), device)
    tex = _render(_conductor(0.2, eta=_tex(np.tile(np.array(eta, np.float32), (2, 2, 1)))), device)
    np.testing.assert_array_equal(tex, plain)
    # a degree-valued parameter goes through its record conversion (oren_nayar: radians)
    on = lambda s: hg.Material("o", type="bsdf", components=[hg.Component("oren_nayar", 0.8, {"sigma": s})])
    assert _same(_render(on(_tex(np.full((1, 1, 3), 30.0))), device), _render(on(30.0), device))
    # plastic's diffuse reflectance
    pl = lambda d: hg.Material("p", type="bsdf", components=[hg.Component("plastic", 1.0, {"diffuse_reflectance": d})])
    assert _same(_render(pl(_tex(np.full((1, 1, 3), 0.25))), device), _render(pl(0.25), device))


def _records(material):
    s = MaterialStorage()
    s.index_of(material)
    return s.records()


def test_material_at_resolves_the_record():
    # What the kernels see at uv (bsdf.h material_at): the untextured record with the texel in the slot.
    m = _conductor(_halves(0.05, 0.5), alpha_y=0.2)
    mats, comps, texs, texels = _records(m)
    plain = {u: _records(_conductor(a, alpha_y=0.2))[1][:1] for u, a in ((0.25, 0.05), (0.75, 0.5))}
    for u, ref in plain.items():
        rec, alpha = _core.testing.bxdf.material_at(mats.view(np.uint8), comps.view(np.uint8), texs.view(np.uint8),
                                                     texels, 0, np.array([u, 0.5], np.float32))
        got = np.frombuffer(rec.tobytes(), comps.dtype)[0]
        assert got["p"].tobytes() == ref[0]["p"].tobytes()
        assert got["flags"] == ref[0]["flags"] | record_dtypes()["constants"]["COMPONENT_TEXTURED_PARAMS"]
        # so sampling and evaluation go through a plain record: the BxDF hooks (and their chi-square
        # tests in test_bxdf.py) agree exactly with the untextured component's
        wo = np.array([0.3, 0.2, 0.93], np.float32); wo /= np.linalg.norm(wo)
        uu = np.random.default_rng(1).random((256, 3)).astype(np.float32)
        a, b = _core.testing.bxdf.sample(rec, wo, uu), _core.testing.bxdf.sample(ref.view(np.uint8), wo, uu)
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
    # untextured components are not copied: their record is the stored one
    rec, _ = _core.testing.bxdf.material_at(*(_records(_conductor(0.3))[i].view(np.uint8) for i in range(3)),
                                            _records(_conductor(0.3))[3], 0, np.array([0.5, 0.5], np.float32))
    assert rec.tobytes() == _records(_conductor(0.3))[1][:1].tobytes()


def test_chi2_of_a_resolved_record():
    # sampling through the resolved record (alpha 0.5 from the texture's right half) against its pdf
    from test_bxdf import chi2_run, direction
    mats, comps, texs, texels = _records(_conductor(_halves(0.05, 0.5)))
    rec, _ = _core.testing.bxdf.material_at(mats.view(np.uint8), comps.view(np.uint8), texs.view(np.uint8),
                                            texels, 0, np.array([0.75, 0.5], np.float32))
    r = chi2_run(rec, direction(55.0), False, seed=7)
    assert r.passed, r.summary()


def test_bad_bindings():
    t = _tex(np.full((2, 2, 3), 0.3))
    with pytest.raises(hg.SceneError, match=r"rough_plastic component: parameter alpha cannot be textured \(its "
                                            r"coating table"):
        hg.Component("rough_plastic", 1.0, {"alpha": t})
    with pytest.raises(hg.SceneError, match=r"parameter distribution cannot be textured \(texturable: eta, k, "
                                            r"alpha_x, alpha_y\)"):
        hg.Component("rough_conductor", 1.0, {"distribution": t})
    with pytest.raises(hg.SceneError, match=r"alpha_x: channel must be one of r, g, b, a, luminance, got 'rgb'"):
        hg.Component("rough_conductor", 1.0, {"alpha_x": hg.TexturedParam(t, "rgb")})
    with pytest.raises(hg.SceneError, match=r"channel must be one of .*, got 'x'"):
        hg.Component("rough_conductor", 1.0, {"eta": hg.TexturedParam(t, "x")})
    # value range: offset + scale * [min, max] of the texture, against alpha's [1e-4, 4]
    t2 = _tex([[[0.1] * 3, [0.5] * 3]])
    with pytest.raises(hg.SceneError, match=r"alpha must be in \[1e-4, 4\].*alpha_x from texture 't' channel r: "
                                            r"offset \+ scale \* texel spans \[1, 5\]"):
        hg.Component("rough_conductor", 1.0, {"alpha_x": hg.TexturedParam(t2, scale=10.0)})
    with pytest.raises(hg.SceneError, match=r"must be positive.*spans \[-0.1, 0.3\]"):
        hg.Component("dielectric", 1.0, {"eta": hg.TexturedParam(t2, offset=-0.2)})
    with pytest.raises(hg.SceneError, match=r"must be in \[0, 1\] per channel.*spans \[0.3, 1.5\]"):
        hg.Component("plastic", 1.0, {"diffuse_reflectance": hg.TexturedParam(t2, scale=3.0)})
    with pytest.raises(hg.SceneError, match=r"texture scale must be a finite number"):
        hg.Component("rough_conductor", 1.0, {"alpha_x": hg.TexturedParam(t, scale=float("nan"))})
    with pytest.raises(hg.SceneError, match=r"expected a Texture"):
        hg.Component("rough_conductor", 1.0, {"alpha_x": hg.TexturedParam("t")})
    comps = [hg.Component("rough_conductor", 0.3, {"alpha_x": t}) for _ in range(3)]
    with pytest.raises(hg.SceneError, match=r"3 components have textured parameters; at most 2"):
        hg.Material("m", type="bsdf", components=comps)
    assert record_dtypes()["constants"]["MAX_TEXTURED_COMPONENTS"] == hg.scene.material.MAX_TEXTURED_COMPONENTS
    # anisotropy: alpha_y follows a textured alpha_x (isotropic), a different one is anisotropic
    iso = hg.Component("rough_conductor", 1.0, {"alpha_x": t})
    assert not iso.spec.anisotropic(iso.params)
    assert iso.spec.anisotropic(hg.Component("rough_conductor", 1.0, {"alpha_x": t, "alpha_y": 0.3}).params)


def _rough_plastic(d, s, **kw):
    return hg.Material("rp", type="bsdf", components=[hg.Component(
        "rough_plastic", 1.0, {"diffuse_reflectance": d, "specular_reflectance": s, "alpha": 0.2, **kw})])


def _const(v):
    return _tex(np.full((2, 2, 3), v))


def test_rough_plastic_textured_reflectances(device):
    # rough_plastic's reflectances from textures: the resolved copy still reaches the original's side
    # data (coating table, component.h side_data), so a constant texture renders as the constant
    plain = _render(_rough_plastic(0.25, 0.5), device)
    np.testing.assert_array_equal(_render(_rough_plastic(_const(0.25), 0.5), device), plain)
    np.testing.assert_array_equal(_render(_rough_plastic(0.25, _const(0.5)), device), plain)
    np.testing.assert_array_equal(_render(_rough_plastic(_const(0.25), _const(0.5), distribution="beckmann",
                                                         nonlinear=True), device),
                                  _render(_rough_plastic(0.25, 0.5, distribution="beckmann", nonlinear=True), device))
    # negative controls: either texture 2% off is caught
    assert not _same(_render(_rough_plastic(hg.TexturedParam(_const(0.25), scale=1.02), 0.5), device), plain)
    assert not _same(_render(_rough_plastic(0.25, hg.TexturedParam(_const(0.5), scale=0.98)), device), plain)


def test_resolved_rough_plastic_reaches_its_side_data():
    # eval and pdf of the copy material_at makes (bsdf.h), read through MaterialView::comp as the kernels
    # do, equal the stored record's with the texel in its slots, evaluated in place (side data after it)
    mats, comps, texs, texels = _records(_rough_plastic(_halves(0.1, 0.7), 0.5))
    rng = np.random.default_rng(4)
    wi = rng.normal(size=(64, 3)); wi[:, 2] = np.abs(wi[:, 2]); wi = (wi / np.linalg.norm(wi, axis=1)[:, None])
    wi = wi.astype(np.float32)
    wo = np.array([0.3, 0.2, 0.93], np.float32); wo /= np.linalg.norm(wo)
    evals = {}
    for u, d in ((0.25, 0.1), (0.75, 0.7)):
        f, pdf = _core.testing.bxdf.material_at_eval_pdf(mats.view(np.uint8), comps.view(np.uint8),
                                                         texs.view(np.uint8), texels, 0, np.array([u, 0.5], np.float32),
                                                         wo, wi)
        ref = comps.copy()
        ref[0]["p"][:3] = d
        rf, rp = _core.testing.bxdf.eval_pdf(ref.view(np.uint8), wo, wi)
        np.testing.assert_array_equal(f[0], rf)
        np.testing.assert_array_equal(pdf[0], rp)
        # f is the untextured component's exactly (its pdf differs: the sampling weight is the texture's mean)
        pf, _ = _core.testing.bxdf.eval_pdf(_records(_rough_plastic(d, 0.5))[1].view(np.uint8), wo, wi)
        np.testing.assert_array_equal(f[0], pf)
        evals[u] = f[0]
    assert not np.allclose(evals[0.25], evals[0.75], rtol=1e-2)  # (the two halves do differ)


def test_plastic_sampling_weight_from_the_textures_means_as_mitsuba():
    # Mitsuba 3.9.1 (scalar_rgb) prints specular_sampling_weight = 0.740061 for a roughplastic whose
    # diffuse_reflectance is this raw 2x2 bitmap (its mean() is the mean luminance, 0.351239) and
    # 0.731707 for the constant (0.8, 0.2, 0.1) (a colour's mean() is its channel mean)
    t = np.array([[[0.1, 0.5, 0.9], [0.8, 0.2, 0.1]], [[0.8, 0.2, 0.1], [0.8, 0.2, 0.1]]], np.float32)
    side = lambda comps: comps[comps[0]["data"] + 8]["p"][1]  # float 65 of rough_plastic.h's side data
    for d, w in ((_tex(t), 0.740061), ((0.8, 0.2, 0.1), 0.731707)):
        assert side(_records(_rough_plastic(d, 1.0))[1]) == pytest.approx(w, rel=2e-6)
        plastic = hg.Material("p", type="bsdf", components=[hg.Component("plastic", 1.0, {"diffuse_reflectance": d})])
        assert _records(plastic)[1][0]["p"][7] == pytest.approx(w, rel=2e-6)
    assert 1.0 / (1.0 + t.mean()) != pytest.approx(0.740061, rel=1e-3)  # the channel mean would fail the check


def test_rough_plastic_bindings_are_checked():
    t = _tex(np.full((2, 2, 3), 0.3))
    for k in ("eta", "alpha"):
        with pytest.raises(hg.SceneError, match=rf"rough_plastic component: parameter {k} cannot be textured \(its "
                                                r"coating table is precomputed from alpha and eta, as Mitsuba's "
                                                r"roughplastic\) \(texturable: diffuse_reflectance, specular_reflectance\)"):
            hg.Component("rough_plastic", 1.0, {k: t})
    with pytest.raises(hg.SceneError, match=r"rough_plastic component: specular_reflectance must be in \[0, 1\] per "
                                            r"channel.*spans \[1.2, 1.2\]"):
        hg.Component("rough_plastic", 1.0, {"specular_reflectance": hg.TexturedParam(t, scale=4.0)})
    hg.Component("rough_plastic", 1.0, {"specular_reflectance": hg.TexturedParam(t, scale=3.0)})  # 0.9: fine
    # plastic keeps a textured eta (no table)
    hg.Component("plastic", 1.0, {"eta": _tex(np.full((1, 1, 3), 1.5))})


def test_stored_records_cannot_claim_to_be_resolved_copies():
    # CPU only (a host check of set_scene): kComponentResolved marks material_at's copies, whose side
    # data is reached through a pointer; a stored record carrying it is refused
    s = hg.Session(_scene(_rough_plastic(_const(0.25), 0.5)))
    a = dict(s._storages.arrays())
    s._set_scene(a)  # as stored: accepted
    a["components"] = a["components"].copy()
    a["components"][0]["flags"] |= record_dtypes()["constants"]["COMPONENT_RESOLVED"]
    with pytest.raises(ValueError, match="component 0: flag kComponentResolved is for material_at's copies only"):
        s._set_scene(a)


def test_json_round_trip(tmp_path, device):
    from hybridgi.loaders.json_writer import write_file
    sc = _scene(_conductor(hg.TexturedParam(_halves(0.05, 0.5), "r", scale=1.0, offset=0.0)))
    write_file(sc, tmp_path / "scene.json")
    d = json.loads((tmp_path / "scene.json").read_text())
    comp = d["materials"]["m"]["components"][0]
    assert comp["alpha_x"] == {"texture": "halves", "channel": "r", "scale": 1.0, "offset": 0.0}
    assert d["textures"]["halves"]["file"] == "halves.exr"
    back = hg.load_file(tmp_path / "scene.json")
    b = back.find("floor").material.components[0].params["alpha_x"]
    a = sc.find("floor").material.components[0].params["alpha_x"]
    assert (b.channel, b.scale, b.offset, b.square) == (a.channel, a.scale, a.offset, a.square)
    np.testing.assert_array_equal(b.texture.texels, a.texture.texels)
    assert (b.texture.filter, b.texture.wrap) == (a.texture.filter, a.texture.wrap)
    # (a JSON round trip of this scene is not bit-identical even with a constant alpha: 2.7e-6 at most,
    # measured; not looked into here)
    np.testing.assert_allclose(hg.render(back, spp=4, seed=3, device=device),
                               hg.render(sc, spp=4, seed=3, device=device), rtol=1e-3, atol=1e-6)
    # the JSON form by hand, and its errors
    base = json.loads((tmp_path / "scene.json").read_text())
    base["materials"]["m"]["components"][0]["alpha_x"] = {"texture": "nope"}
    with pytest.raises(hg.SceneError, match=r"components\[0\]\.alpha_x\.texture: unknown texture 'nope'"):
        hg.load_dict(base, base_dir=tmp_path)
    base["materials"]["m"]["components"][0]["alpha_x"] = {"texture": "halves", "channel": "q"}
    with pytest.raises(hg.SceneError):
        hg.load_dict(base, base_dir=tmp_path)


def _xml(tmp_path, bsdf):
    (tmp_path / "scene.xml").write_text(f'''<scene version="3.0.0">
<shape type="rectangle">{bsdf}</shape>
<sensor type="perspective"><float name="fov" value="40"/><film type="hdrfilm"><integer name="width" value="8"/>
<integer name="height" value="8"/><rfilter type="box"/></film></sensor><integrator type="path"/>
</scene>''')
    return tmp_path / "scene.xml"


def test_mitsuba_textured_alpha(tmp_path):
    from PIL import Image
    px = np.zeros((2, 2, 3), np.uint8); px[..., :] = [[[40] * 3, [200] * 3], [[0] * 3, [90] * 3]]
    Image.fromarray(px, "RGB").save(tmp_path / "rough.png")
    tex = '<texture type="bitmap" name="{}"><string name="filename" value="rough.png"/><boolean name="raw" value="true"/></texture>'
    p = _xml(tmp_path, f'<bsdf type="roughconductor"><string name="distribution" value="ggx"/>{tex.format("alpha")}</bsdf>')
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("error")
        m = hg.load_file(p).root.children[0].material
    a = m.components[0].params["alpha_x"]
    assert isinstance(a, hg.TexturedParam) and a.channel == "r" and m.components[0].params["alpha_y"] == a
    # Mitsuba's eval_1 (luminance; grey here), alpha clamped to >= 1e-4 (the black texel)
    np.testing.assert_allclose(np.sort(a.texture.texels[..., 0].ravel()), [1e-4, 40 / 255, 90 / 255, 200 / 255],
                               rtol=1e-6)
    p = _xml(tmp_path, f'<bsdf type="roughdielectric">{tex.format("alpha_u")}<float name="alpha_v" value="0.3"/></bsdf>')
    c = hg.load_file(p).root.children[0].material.components[0]
    assert isinstance(c.params["alpha_x"], hg.TexturedParam) and c.params["alpha_y"] == pytest.approx(0.3)
    assert c.spec.anisotropic(c.params)
    # a smooth plastic's reflectance from a texture: its RGB slots
    p = _xml(tmp_path, f'<bsdf type="plastic">{tex.format("diffuse_reflectance")}</bsdf>')
    c = hg.load_file(p).root.children[0].material.components[0]
    d = c.params["diffuse_reflectance"]
    assert c.type == "plastic" and isinstance(d, hg.TexturedParam) and d.channel == "rgb"
    # and a rough plastic's (Mitsuba's roughplastic takes textures for both; alpha and the IORs are floats)
    p = _xml(tmp_path, f'<bsdf type="roughplastic">{tex.format("diffuse_reflectance")}'
                       f'{tex.format("specular_reflectance")}</bsdf>')
    c = hg.load_file(p).root.children[0].material.components[0]
    assert c.type == "rough_plastic" and all(isinstance(c.params[k], hg.TexturedParam) and c.params[k].channel == "rgb"
                                             for k in ("diffuse_reflectance", "specular_reflectance"))
    from hybridgi.loaders.mitsuba.registry import UnsupportedError
    p = _xml(tmp_path, f'<bsdf type="roughplastic">{tex.format("alpha")}</bsdf>')
    with pytest.raises(UnsupportedError, match=r"alpha from a texture: Mitsuba's roughplastic takes a <float> alpha"):
        hg.load_file(p)
    p = _xml(tmp_path, f'<bsdf type="roughplastic">{tex.format("int_ior")}</bsdf>')
    with pytest.raises(hg.SceneError, match=r"roughplastic': parameter 'int_ior' must be a <float>, got texture"):
        hg.load_file(p)


def test_weight_textures_on_one_grid_are_bounded_per_texel():
    # eq. 12 per texel (material.py _texel_sum_bounded): complementary weight textures pass ...
    m = np.array([[0.2, 0.9]], np.float32)
    t1, t2 = (_tex(np.repeat(v[..., None], 3, axis=2)) for v in (m, 1 - m))
    hg.Material("m", type="bsdf", components=[hg.Component("lambert", 1.0, weight_texture=t1),
                                              hg.Component("rough_conductor", 1.0, weight_texture=t2)])
    # ... textures that do not sum to <= 1, or lie on different grids, do not
    t3 = _tex(np.repeat(np.array([[0.3, 0.2]], np.float32)[..., None], 3, axis=2))
    with pytest.raises(hg.SceneError, match="component weights sum to"):
        hg.Material("m", type="bsdf", components=[hg.Component("lambert", 1.0, weight_texture=t1),
                                                  hg.Component("rough_conductor", 1.0, weight_texture=t3)])
    t4 = hg.Texture(np.repeat((1 - m)[..., None], 3, axis=2), filter="bilinear", wrap="clamp")
    with pytest.raises(hg.SceneError, match="component weights sum to"):
        hg.Material("m", type="bsdf", components=[hg.Component("lambert", 1.0, weight_texture=t1),
                                                  hg.Component("rough_conductor", 1.0, weight_texture=t4)])


def test_bdpt_reads_the_resolved_records(device):
    # BDPT's vertex sampling and pdfs go through MaterialView::comp as well (integrators/bdpt.h)
    def bd(m):
        sc = _scene(m)
        sc.integrator = hg.Integrator(type="bdpt", max_depth=3)
        return hg.render(sc, spp=8, seed=3, device=device)
    plain, tex = bd(_conductor(0.3)), bd(_conductor(_tex(np.full((2, 2, 3), 0.3))))
    np.testing.assert_allclose(tex, plain, rtol=1e-5, atol=1e-7)  # (the splat film's sums may round differently)
    assert not np.allclose(bd(_conductor(0.05)), plain, rtol=1e-3)


# --------------------------------------------------------------------------- weight factors
def _weighted(factor, tex=None, comps=None):
    return hg.Material("m", type="bsdf", components=comps or [
        hg.Component("lambert", (0.8, 0.6, 0.4), weight_texture=tex, weight_factor=factor)])


def test_weight_factor_multiplies_the_weight_at_uv():
    # alpha_i(x) = alpha_i T(x) F(x) (bsdf.h material_at, textured_params.h weight_factor): two textures, each
    # looked up at uv on its own (bilinear here: the product of the filtered values, not the filtered product);
    # CPU only: a host hook (_core.testing), as test_material_at_resolves_the_record
    c = hg.Texture(np.array([[[1.0, 0.5, 0.25], [0.2, 0.4, 0.8]]], np.float32), filter="bilinear", wrap="clamp")
    f = hg.Texture(np.array([[[0, 0, 0.1], [0, 0, 0.9]]], np.float32), filter="bilinear", wrap="clamp")
    m = _weighted(hg.TexturedParam(f, "b", scale=-1.0, offset=1.0), tex=c)
    mats, comps, texs, texels = _records(m)
    k = record_dtypes()["constants"]
    assert comps[0]["flags"] & k["COMPONENT_WEIGHT_FACTOR"] and not comps[0]["flags"] & k["COMPONENT_TEXTURED_PARAMS"]
    for u in (0.1, 0.25, 0.5, 0.6, 0.9):
        _, alpha = _core.testing.bxdf.material_at(mats.view(np.uint8), comps.view(np.uint8), texs.view(np.uint8),
                                                  texels, 0, np.array([u, 0.5], np.float32))
        t = np.clip((u * 2 - 0.5), 0, 1)  # bilinear weight of texel 1 (texel centres at u = 0.25, 0.75)
        cu = (1 - t) * c.texels[0, 0, :3] + t * c.texels[0, 1, :3]
        fu = 1 - ((1 - t) * 0.1 + t * 0.9)
        np.testing.assert_allclose(np.asarray(alpha).reshape(-1, 3)[0], np.array([0.8, 0.6, 0.4]) * cu * fu,
                                   rtol=1e-5)
    # a component with a textured parameter and a weight factor: both resolved, from one binding list
    g = _tex([[[0.2] * 3, [0.6] * 3]])
    m2 = hg.Material("m", type="bsdf", components=[
        hg.Component("rough_conductor", 0.5, {"alpha_x": hg.TexturedParam(g, "r")}, weight_factor=hg.TexturedParam(
            f, "b"))])
    mats, comps, texs, texels = _records(m2)
    assert comps[0]["flags"] & k["COMPONENT_WEIGHT_FACTOR"] and comps[0]["flags"] & k["COMPONENT_TEXTURED_PARAMS"]
    rec, alpha = _core.testing.bxdf.material_at(mats.view(np.uint8), comps.view(np.uint8), texs.view(np.uint8),
                                                texels, 0, np.array([0.9, 0.5], np.float32))
    got = np.frombuffer(rec.tobytes(), comps.dtype)[0]
    assert got["p"][6] == pytest.approx(0.6) and got["p"][7] == pytest.approx(0.6)  # alpha from g's right texel
    np.testing.assert_allclose(np.asarray(alpha).reshape(-1, 3)[0], 0.5 * 0.9, rtol=1e-6)  # f's B at u = 0.9


def test_weight_factor_renders_as_its_halves(device):
    # the floor's halves: factor 0.3 | 0.8 against the constant weights 0.3 w | 0.8 w (nearest: exact up to
    # float rounding), each half the columns of one of them; the controls 2% off match no column
    f = _tex([[[0.3] * 3, [0.8] * 3]], name="f")
    w = np.array([0.9, 0.5, 0.2])
    lam = lambda w, fac=None: hg.Material("m", type="bsdf", components=[
        hg.Component("lambert", tuple(w), weight_factor=fac), hg.Component("rough_conductor", 0.1, {"alpha_x": 0.2})])
    img = _render(lam(w, hg.TexturedParam(f)), device)
    cols = {}
    for v in (0.3, 0.8):
        ref, bad = _render(lam(v * w), device), _render(lam(1.02 * v * w), device)
        cols[v] = [c for c in range(8) if _same(img[:, c], ref[:, c])]
        assert not any(_same(img[:, c], bad[:, c]) for c in range(8))
    assert sorted([cols[0.3], cols[0.8]]) == [[0, 1, 2, 3], [4, 5, 6, 7]], cols


def test_weight_factor_bounds_and_errors():
    t = _tex([[[0.2] * 3, [0.9] * 3]])
    with pytest.raises(hg.SceneError, match=r"lambert component: weight_factor from texture 't' channel r spans "
                                            r"\[0\.4, 1\.8\]; a weight factor must lie in \[0, 1\]"):
        hg.Component("lambert", 0.5, weight_factor=hg.TexturedParam(t, scale=2.0))
    with pytest.raises(hg.SceneError, match=r"weight_factor: channel must be one of r, g, b, a, luminance, got 'rgb'"):
        hg.Component("lambert", 0.5, weight_factor=hg.TexturedParam(t, "rgb"))
    with pytest.raises(hg.SceneError, match=r"weight_factor: scale must be a finite number"):
        hg.Component("lambert", 0.5, weight_factor=hg.TexturedParam(t, scale=float("inf")))
    with pytest.raises(hg.SceneError, match=r"weight_factor must be a TexturedParam of a Texture, got str"):
        hg.Component("lambert", 0.5, weight_factor="t")
    # eq. 12 with factors (material.py _corners_bounded): glTF's (1 - m)(0.96 c + 0.04) + m c passes for any
    # texel ranges of c and m ...
    c = _tex([[[1.0, 0.0, 0.5], [0.0, 1.0, 1.0]]], filter="bilinear")
    m = _tex([[[0, 0, 0.0], [0, 0, 1.0]]], filter="bilinear")
    one_minus, metal = hg.TexturedParam(m, "b", scale=-1.0, offset=1.0), hg.TexturedParam(m, "b")
    gltf = lambda w_metal: [hg.Component("lambert", 0.96, weight_texture=c, weight_factor=one_minus),
                            hg.Component("rough_conductor", 0.04, {"alpha_x": 0.3}, weight_factor=one_minus),
                            hg.Component("rough_conductor", w_metal, {"alpha_x": 0.3}, weight_texture=c,
                                         weight_factor=metal)]
    hg.Material("m", type="bsdf", components=gltf(1.0))
    # ... and a metal weight 2% too high does not (c = 1 at m = 1 sums to 1.02)
    with pytest.raises(hg.SceneError, match="component weights sum to"):
        hg.Material("m", type="bsdf", components=gltf(1.02))


def test_weight_factor_json_round_trip(tmp_path, device):
    from hybridgi.loaders.json_writer import write_file
    f = _tex([[[0.3] * 3, [0.8] * 3]], name="f")
    sc = _scene(_weighted(hg.TexturedParam(f, "g", scale=-0.5, offset=1.0)))
    write_file(sc, tmp_path / "scene.json")
    d = json.loads((tmp_path / "scene.json").read_text())
    assert d["materials"]["m"]["components"][0]["weight_factor"] == {"texture": "f", "channel": "g", "scale": -0.5,
                                                                     "offset": 1.0}
    back = hg.load_file(tmp_path / "scene.json")
    b = back.find("floor").material.components[0].weight_factor
    assert (b.channel, b.scale, b.offset, b.square) == ("g", -0.5, 1.0, False)
    np.testing.assert_allclose(hg.render(back, spp=4, seed=3, device=device),
                               hg.render(sc, spp=4, seed=3, device=device), rtol=1e-3, atol=1e-6)
    # errors name the JSON path or the component
    d["materials"]["m"]["components"][0]["weight_factor"] = {"texture": "nope"}
    with pytest.raises(hg.SceneError, match=r"components\[0\]\.weight_factor\.texture: unknown texture 'nope'"):
        hg.load_dict(d, base_dir=tmp_path)
    d["materials"]["m"]["components"][0]["weight_factor"] = {"texture": "f", "scale": 3.0}
    with pytest.raises(hg.SceneError, match=r"weight_factor from texture 'f' channel r spans \[0\.9, 2\.4\]"):
        hg.load_dict(d, base_dir=tmp_path)
    # a weight texture still cannot be written (the writer's limit, as before)
    with pytest.raises(hg.SceneError, match=r"material 'm': a lambert component with a weight texture cannot be "
                                            r"written to JSON yet"):
        write_file(_scene(_weighted(None, tex=f)), tmp_path / "s2.json")
