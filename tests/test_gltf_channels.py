"""glTF texture channels against their constant factors (issue #21, item 2): each channel is a two-valued
texture (texel 0 on the quad's left half, texel 1 on its right, nearest filtering), rendered against the same
quad cut in two halves whose materials hold the constant factors of each texel. The renders are independent
(different seeds, the i.i.d. sampler) and compared by test_render's block statistics; each case has a negative
control, the reference with one half's value 2% off, which the same statistics must reject. Files are written
here (tests/test_gltf.py's glTF writer)."""
import json

import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from conftest import iid
from hybridgi.codecs.image import srgb_to_linear
from test_gltf import QUAD_I, G, _png, load
from test_render import block_z

W = 64  # image side (pixels)
SPP = 16
# the left and right halves of the unit quad (z = 0, facing +z), with the uvs of the whole quad's texture
HALF_P = {0: np.array([[-1, -1, 0], [0, -1, 0], [0, 1, 0], [-1, 1, 0]], np.float32),
          1: np.array([[0, -1, 0], [1, -1, 0], [1, 1, 0], [0, 1, 0]], np.float32)}
QUAD_P = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
QUAD_UV = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
NEAREST = {"magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33071}


def _quad_file(d, mat, px, name="scene"):
    """The whole quad with material `mat` (texture 0 = the 2 x 1 PNG `px`, nearest, clamp)."""
    g = G()
    _png(d / "tex.png", np.asarray(px, np.uint8).reshape(1, 2, 3))
    g.add("images", {"uri": "tex.png"})
    g.add("samplers", NEAREST)
    g.add("textures", {"source": 0, "sampler": 0})
    mi = g.add("materials", mat)
    g.node(name="q", mesh=g.mesh(QUAD_P, QUAD_I, normals=[[0, 0, 1]] * 4, uvs=QUAD_UV, material=mi))
    return g.write(d, name=name)


def _halves_file(d, mats, name="halves"):
    """The two halves, each with its own constant material."""
    g = G()
    for k in (0, 1):
        mi = g.add("materials", mats[k])
        g.node(name=f"h{k}", mesh=g.mesh(HALF_P[k], QUAD_I, normals=[[0, 0, 1]] * 4, material=mi))
    return g.write(d, name=name)


def _render(path, seed, device, light=True):
    sc = iid(load(path))
    if light:  # a point light off to the side: diffuse, specular highlight and metal all show
        lamp = np.eye(4)
        lamp[:3, 3] = (0.5, 0.35, 1.2)
        sc.add_node(hg.Node("lamp", kernel=hg.PointLightKernel(6.0), transform=lamp))
    sc.camera = hg.Camera.look_at([0.0, 0.0, 2.6], [0, 0, 0], [0, 1, 0], fov=45, width=W, height=W)
    s = hg.Session(sc, seed=seed, max_depth=3, device=device)
    s.render_pass(SPP)
    return s.image().astype(np.float64), s.variance().astype(np.float64)


def _agreement(a, b):
    """(block chi-square per degree of freedom, its bound, min Bonferroni-scaled p) of two independent renders
    (test_render's statistics; a relative floor of 1e-4 for noiseless pixels, e.g. an emitter seen directly)."""
    (ia, va), (ib, vb) = a, b
    noise = va + vb + (1e-4 * np.maximum(ia, ib)) ** 2
    z = block_z(ia, ib, noise, b=8)
    chi2 = float(np.mean(z ** 2))
    return chi2, 1 + 4 * np.sqrt(2 / z.size), float((2 * stats.norm.sf(np.abs(z))).min() * z.size)


def _agrees_and_rejects(quad, ref, off):
    """The quad's render agrees with the reference and not with the one 2% off (the negative control)."""
    chi2, bound, p = _agreement(quad, ref)
    print(f"agreement: block chi2 {chi2:.3f} (bound {bound:.3f}), p {p:.3g}")
    assert chi2 < bound and p > 0.01, (chi2, bound, p)
    chi2, bound, p = _agreement(quad, off)
    print(f"control: block chi2 {chi2:.3f} (bound {bound:.3f}), p {p:.3g}")
    assert chi2 > bound or p < 0.01, f"the 2% control passed: {(chi2, bound, p)}"


def _check(tmp_path, device, mat, px, halves, halves_off, light=True):
    """The textured quad agrees with the halves and not with the halves 2% off."""
    for k in ("a", "b", "c"):
        (tmp_path / k).mkdir()
    quad = _render(_quad_file(tmp_path / "a", mat, px), 1, device, light)
    ref = _render(_halves_file(tmp_path / "b", halves), 2, device, light)
    off = _render(_halves_file(tmp_path / "c", halves_off), 2, device, light)
    assert quad[0].mean() > 1e-3, "nothing lit"
    _agrees_and_rejects(quad, ref, off)
    return quad, ref


def _lin(px):
    return srgb_to_linear(np.asarray(px, np.float64) / 255.0)


PX = [[230, 120, 40], [40, 200, 180]]  # texel 0 (left half), texel 1 (right half)


def _pbr(**pbr):
    return {"pbrMetallicRoughness": pbr}


def _off(x, f=1.02):
    return [min(float(v) * f, 1.0) for v in x]


def test_base_color_channel(tmp_path, device):
    c = _lin(PX)
    halves = [_pbr(baseColorFactor=[*c[k], 1], metallicFactor=0.0, roughnessFactor=0.5) for k in (0, 1)]
    off = [halves[0], _pbr(baseColorFactor=[*_off(c[1]), 1], metallicFactor=0.0, roughnessFactor=0.5)]
    mat = _pbr(baseColorTexture={"index": 0}, metallicFactor=0.0, roughnessFactor=0.5)
    _check(tmp_path, device, mat, PX, halves, off)


@pytest.mark.parametrize("with_base", [False, True], ids=["factor", "base-texture"])
def test_metallic_channel(tmp_path, with_base, device):
    # B = metallic (G = roughness); with a base-colour texture too (the same texture's RGB: one image for
    # both, as the two texels differ in all channels) the weights are products of two lookups (weight factor)
    mpx = [[0, 255, 255], [0, 255, 70]]
    px = [[PX[k][0], PX[k][1], mpx[k][2]] for k in (0, 1)] if with_base else mpx
    c = _lin(px) if with_base else np.array([[0.9, 0.6, 0.3]] * 2)
    m = [0.9 * px[k][2] / 255 for k in (0, 1)]
    r = [0.4 * px[k][1] / 255 for k in (0, 1)]
    mat = _pbr(metallicFactor=0.9, roughnessFactor=0.4, metallicRoughnessTexture={"index": 0},
               **({"baseColorTexture": {"index": 0}} if with_base else {"baseColorFactor": [0.9, 0.6, 0.3, 1]}))
    halves = [_pbr(baseColorFactor=[*c[k], 1], metallicFactor=m[k], roughnessFactor=r[k]) for k in (0, 1)]
    off = [halves[0], _pbr(baseColorFactor=[*c[1], 1], metallicFactor=m[1] * 1.02, roughnessFactor=r[1])]
    _check(tmp_path, device, mat, px, halves, off)  # (load() makes any SceneWarning an error: none is expected)


def test_roughness_channel(tmp_path, device):
    px = [[0, 255, 255], [0, 60, 255]]  # G = roughness (B = 1: metallic = its factor)
    r = [0.8 * px[k][1] / 255 for k in (0, 1)]
    base = [0.7, 0.7, 0.7, 1]
    halves = [_pbr(baseColorFactor=base, metallicFactor=0.5, roughnessFactor=r[k]) for k in (0, 1)]
    off = [halves[0], _pbr(baseColorFactor=base, metallicFactor=0.5, roughnessFactor=r[1] * 1.02)]
    _check(tmp_path, device, _pbr(baseColorFactor=base, metallicFactor=0.5, roughnessFactor=0.8,
                          metallicRoughnessTexture={"index": 0}), px, halves, off)


def test_emissive_channel(tmp_path, device):
    e = _lin(PX) * np.array([1.0, 0.8, 0.6])
    black = {"baseColorFactor": [0, 0, 0, 1]}
    halves = [{"pbrMetallicRoughness": black, "emissiveFactor": list(e[k])} for k in (0, 1)]
    off = [halves[0], {"pbrMetallicRoughness": black, "emissiveFactor": _off(e[1])}]
    mat = {"pbrMetallicRoughness": black, "emissiveFactor": [1.0, 0.8, 0.6], "emissiveTexture": {"index": 0}}
    _check(tmp_path, device, mat, PX, halves, off, light=False)


def _coat(factor, rough, **tex):
    return {"KHR_materials_clearcoat": {"clearcoatFactor": factor, "clearcoatRoughnessFactor": rough, **tex}}


@pytest.mark.parametrize("channel", ["clearcoat", "clearcoatRoughness"])
def test_clearcoat_channels(tmp_path, channel, device):
    # clearcoatTexture's R scales clearcoatFactor; clearcoatRoughnessTexture's G scales its roughness
    # (a dark rough base, so that the coat's highlight is most of what the light reflects)
    px = [[255, 40, 0], [90, 230, 0]]
    base = dict(baseColorFactor=[0.02, 0.03, 0.08, 1], metallicFactor=0.0, roughnessFactor=1.0)
    if channel == "clearcoat":
        v = [px[k][0] / 255 for k in (0, 1)]
        ext = lambda k, f=1.0: _coat(v[k] * f, 0.4)
        mat_ext = _coat(1.0, 0.4, clearcoatTexture={"index": 0})
    else:
        v = [0.5 * px[k][1] / 255 for k in (0, 1)]
        ext = lambda k, f=1.0: _coat(1.0, v[k] * f)
        mat_ext = _coat(1.0, 0.5, clearcoatRoughnessTexture={"index": 0})
    halves = [{**_pbr(**base), "extensions": ext(k)} for k in (0, 1)]
    off = [halves[0], {**_pbr(**base), "extensions": ext(1, 1.02)}]
    _check(tmp_path, device, {**_pbr(**base), "extensions": mat_ext}, px, halves, off)


def test_texture_transform_channel(tmp_path, device):
    # KHR_texture_transform scale [-1, 1], offset [1, 0]: u' = 1 - u, the texture mirrored: the left half
    # shows texel 1, the right half texel 0
    c = _lin(PX)
    tt = {"KHR_texture_transform": {"offset": [1, 0], "scale": [-1, 1]}}
    halves = [_pbr(baseColorFactor=[*c[1 - k], 1], metallicFactor=0.0) for k in (0, 1)]
    off = [halves[0], _pbr(baseColorFactor=[*_off(c[0]), 1], metallicFactor=0.0)]
    mat = _pbr(baseColorTexture={"index": 0, "extensions": tt}, metallicFactor=0.0)
    _check(tmp_path, device, mat, PX, halves, off)


# --------------------------------------------------------------------------- mappings, warnings, errors
def _components(tmp_path, mat, px=PX, **kw):
    return load(_quad_file(tmp_path, mat, px), **kw).find("q").material.components


def test_texture_transform_matrix_and_per_texture(tmp_path):
    # the spec's example (offset [0, 1], rotation pi/2, scale 0.5: "the lower left quadrant of the source image,
    # rotated clockwise 90 degrees"): uv' = (0.5 v, 1 - 0.5 u), so the quad's uv square lands in u' in [0, 0.5],
    # v' in [0.5, 1] (v down: the lower left); a transform on one textureInfo leaves the others untransformed
    tt = {"KHR_texture_transform": {"offset": [0, 1], "rotation": np.pi / 2, "scale": [0.5, 0.5]}}
    mat = {**_pbr(baseColorTexture={"index": 0, "extensions": tt}, metallicFactor=0.0),
           "emissiveFactor": [1, 1, 1], "emissiveTexture": {"index": 0}}
    sc = load(_quad_file(tmp_path, mat, PX))
    base = sc.find("q").material.components[0].weight_texture
    np.testing.assert_allclose(base.uv_transform, [[0, 0.5, 0], [-0.5, 0, 1]], atol=1e-15)
    for u, v in ((0, 0), (1, 0), (0, 1), (1, 1)):
        up, vp = base.uv_transform @ [u, v, 1]
        assert 0 <= up <= 0.5 and 0.5 <= vp <= 1
    np.testing.assert_array_equal(sc.find("q").emitter.texture.uv_transform, np.eye(3)[:2])
    assert sc.find("q").emitter.texture is not base  # one Texture per (image, sampler, transform)
    # its texCoord overrides the textureInfo's (only TEXCOORD_0 is loaded: a warning)
    rot = {"KHR_texture_transform": {"rotation": 0.5}}
    with pytest.warns(hg.SceneWarning, match=r"normalTexture\.extensions\.KHR_texture_transform: a rotated or "
                                             r"mirrored normal map: the tangent frame follows the untransformed"):
        hg.load_file(_quad_file(tmp_path, {**_pbr(), "normalTexture": {"index": 0, "extensions": rot}}, PX))
    load(_quad_file(tmp_path, {**_pbr(), "normalTexture": {"index": 0, "extensions": {  # scale and offset: fine
        "KHR_texture_transform": {"scale": [2, 3], "offset": [0.5, 0]}}}}, PX))
    tt1 = {"KHR_texture_transform": {"scale": [2, 2], "texCoord": 1}}
    with pytest.warns(hg.SceneWarning, match=r"baseColorTexture\.texCoord: only TEXCOORD_0 is loaded"):
        hg.load_file(_quad_file(tmp_path, _pbr(baseColorTexture={"index": 0, "extensions": tt1}), PX))


def test_specular_and_ior_set_the_dielectric_f0(tmp_path):
    c = np.array([0.8, 0.5, 0.3])
    def comps(ext):
        mat = {**_pbr(baseColorFactor=[*c, 1], metallicFactor=0.0), "extensions": ext}
        return load(_halves_file(tmp_path, [mat, mat])).find("h0").material.components
    # KHR_materials_specular: F0 = s min(F0_ior sc, 1), the diffuse reduced by max F0 (glTF's fresnel_mix)
    lam, spec = comps({"KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1, 0.5, 0.25]}})
    F0 = 0.5 * 0.04 * np.array([1, 0.5, 0.25])
    np.testing.assert_allclose(spec.weight, F0, rtol=1e-12)
    np.testing.assert_allclose(lam.weight, (1 - F0.max()) * c, rtol=1e-12)
    # KHR_materials_ior on an opaque material: F0 = ((ior - 1) / (ior + 1))^2; the colour factor may exceed 1,
    # F0 is clamped to 1
    lam, spec = comps({"KHR_materials_ior": {"ior": 2.0}})
    np.testing.assert_allclose(spec.weight, [1 / 9] * 3, rtol=1e-12)
    np.testing.assert_allclose(lam.weight, (1 - 1 / 9) * c, rtol=1e-12)
    lam, spec = comps({"KHR_materials_ior": {"ior": 2.0}, "KHR_materials_specular": {"specularColorFactor": [4, 1, 1]}})
    np.testing.assert_allclose(spec.weight, [4 / 9, 1 / 9, 1 / 9], rtol=1e-12)
    np.testing.assert_allclose(lam.weight, (1 - 4 / 9) * c, rtol=1e-12)
    (spec,) = comps({"KHR_materials_ior": {"ior": 2.0}, "KHR_materials_specular": {"specularColorFactor": [20, 1, 1]}})
    np.testing.assert_allclose(spec.weight, [1, 1 / 9, 1 / 9], rtol=1e-12)  # max F0 = 1: no diffuse left
    # specularFactor 0: the diffuse alone; ior 0 (the spec's infinite IOR): a white mirror-like layer only
    (lam,) = comps({"KHR_materials_specular": {"specularFactor": 0.0}})
    np.testing.assert_allclose(lam.weight, c, rtol=1e-12)
    (spec,) = comps({"KHR_materials_ior": {"ior": 0}})
    assert spec.type == "rough_conductor" and spec.weight == (1.0, 1.0, 1.0)


def test_specular_channel(tmp_path, device):
    # specularTexture's A scales specularFactor (a weight factor on the specular lobe, 1 - s(x) max F0 on the
    # diffuse); specularColorFactor and IOR 1.8 make F0 coloured and larger, so the channel shows
    from PIL import Image
    a = [255, 60]
    base = dict(baseColorFactor=[0.1, 0.15, 0.05, 1], metallicFactor=0.0, roughnessFactor=0.35)
    ext = lambda s: {"KHR_materials_specular": {"specularFactor": s, "specularColorFactor": [1.0, 0.7, 0.4]},
                     "KHR_materials_ior": {"ior": 2.2}}
    halves = [{**_pbr(**base), "extensions": ext(a[k] / 255)} for k in (0, 1)]
    off = [halves[0], {**_pbr(**base), "extensions": ext(1.02 * a[1] / 255)}]
    mat = {**_pbr(**base), "extensions": {**ext(1.0), "KHR_materials_specular": {
        **ext(1.0)["KHR_materials_specular"], "specularTexture": {"index": 0}}}}
    (tmp_path / "a").mkdir()
    quad = _quad_file(tmp_path / "a", mat, PX)
    rgba = np.zeros((1, 2, 4), np.uint8)
    rgba[0, :, 3] = a
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a" / "tex.png")  # A = specular
    lam, spec = load(quad).find("q").material.components
    assert (spec.weight_factor.channel, lam.weight_factor.channel) == ("a", "a")
    quad_img = _render(quad, 1, device)
    for k in ("b", "c"):
        (tmp_path / k).mkdir()
    ref = _render(_halves_file(tmp_path / "b", halves), 2, device)
    bad = _render(_halves_file(tmp_path / "c", off), 2, device)
    _agrees_and_rejects(quad_img, ref, bad)


def test_specular_textures_averaged_where_not_per_texel(tmp_path):
    px = [[255, 255, 255], [0, 0, 0]]
    ext = {"KHR_materials_specular": {"specularColorTexture": {"index": 0}}}
    with pytest.warns(hg.SceneWarning, match=r"\$\.materials\[0\]\.extensions\.KHR_materials_specular\."
                                             r"specularColorTexture: material 'materials\[0\]': a per-texel specular "
                                             r"colour is not supported: specularColorTexture is averaged into the "
                                             r"factor \(0\.5, 0\.5, 0\.5\)"):
        comps = hg.load_file(_quad_file(tmp_path, {**_pbr(metallicFactor=0.0), "extensions": ext}, px)
                             ).find("q").material.components
    np.testing.assert_allclose(comps[1].weight, [0.02] * 3, rtol=1e-6)
    # specularTexture with a per-texel metallic (the weights' factor is taken): averaged (A = 1 here: 8-bit RGB)
    from PIL import Image
    rgba = np.array([[[0, 255, 255, 255], [0, 255, 0, 51]]], np.uint8)  # B (metallic) 1 | 0, A 1 | 0.2
    p = _quad_file(tmp_path, {**_pbr(metallicRoughnessTexture={"index": 0}), "extensions": {
        "KHR_materials_specular": {"specularTexture": {"index": 0}}}}, px)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "tex.png")
    with pytest.warns(hg.SceneWarning, match=r"specularTexture: material 'materials\[0\]': a per-texel specular "
                                             r"together with a per-texel metallic or clearcoat is not supported: "
                                             r"specularTexture is averaged into 0\.6"):
        lam, spec, met = hg.load_file(p).find("q").material.components
    np.testing.assert_allclose(spec.weight, [0.6 * 0.04] * 3, rtol=1e-6)


def test_clearcoat_mapping(tmp_path):
    c = np.array([0.8, 0.5, 0.3])
    base = _pbr(baseColorFactor=[*c, 1], metallicFactor=0.25, roughnessFactor=0.6)
    lam, spec, met, coat = _components(tmp_path, {**base, "extensions": _coat(0.5, 0.3)})
    K = 1 - 0.04 * 0.5  # the base under the coat, attenuated by the coat's normal-incidence Fresnel
    np.testing.assert_allclose(lam.weight, K * 0.75 * 0.96 * c, rtol=1e-12)
    np.testing.assert_allclose(spec.weight, [K * 0.75 * 0.04] * 3, rtol=1e-12)
    np.testing.assert_allclose(met.weight, K * 0.25 * c, rtol=1e-12)
    assert coat.type == "rough_conductor" and coat.weight == pytest.approx((0.02,) * 3)
    assert coat.params["alpha_x"] == pytest.approx(0.09) and coat.params["eta"] == (1e-4,) * 3
    assert np.sum([x.weight for x in (lam, spec, met, coat)], axis=0).max() <= 1 + 1e-12
    # clearcoatFactor 0: no coat, the base as without the extension
    assert len(_components(tmp_path, {**base, "extensions": _coat(0.0, 0.3)})) == 3


def test_clearcoat_limits_are_warned(tmp_path):
    mr = {"metallicRoughnessTexture": {"index": 0}, "metallicFactor": 1.0, "roughnessFactor": 1.0}
    px = [[255, 40, 255], [90, 230, 0]]  # R: coat, G: roughness, B: metallic
    # a coat texture and a per-texel metallic: K uses the largest coat value
    with pytest.warns(hg.SceneWarning, match=r"KHR_materials_clearcoat\.clearcoatTexture: material 'materials\[0\]': "
                                             r"a clearcoat texture together with a per-texel metallic: the base under "
                                             r"the coat is attenuated by the coat's largest Fresnel, 1 - 0\.04 x 1"):
        comps = hg.load_file(_quad_file(tmp_path, {**_pbr(**mr), "extensions": _coat(
            1.0, 0.2, clearcoatTexture={"index": 0})}, px)).find("q").material.components
    assert comps[-1].weight_factor is not None and comps[0].weight[0] == pytest.approx(0.96 * 0.96)
    # the coat roughness texture with two textured base components already: averaged
    with pytest.warns(hg.SceneWarning, match=r"clearcoatRoughnessTexture: material 'materials\[0\]': the base already "
                                             r"has 2 components with a per-texel roughness"):
        hg.load_file(_quad_file(tmp_path, {**_pbr(**mr), "extensions": _coat(
            1.0, 1.0, clearcoatRoughnessTexture={"index": 0})}, px))
    with pytest.warns(hg.SceneWarning, match=r"clearcoatNormalTexture: material 'materials\[0\]': a clearcoat normal "
                                             r"map is not supported: ignored"):
        hg.load_file(_quad_file(tmp_path, {**_pbr(), "extensions": _coat(1.0, 0.2, clearcoatNormalTexture={
            "index": 0})}, px))
    with pytest.warns(hg.SceneWarning, match=r"\$\.materials\[0\]\.extensions\.KHR_materials_clearcoat: material "
                                             r"'materials\[0\]': KHR_materials_clearcoat on a transmissive material"):
        hg.load_file(_quad_file(tmp_path, {**_pbr(metallicFactor=0.0), "extensions": {
            **_coat(1.0, 0.2), "KHR_materials_transmission": {"transmissionFactor": 1.0}}}, px))


def test_required_extensions(tmp_path):
    # the extensions implemented here may be required; any other is a one-line error naming it
    p = _quad_file(tmp_path, {**_pbr(), "extensions": _coat(1.0, 0.2)}, PX)
    d = json.loads(p.read_text())
    d["extensionsRequired"] = d["extensionsUsed"] = ["KHR_materials_clearcoat", "KHR_materials_specular",
                                                     "KHR_texture_transform"]
    p.write_text(json.dumps(d))
    load(p)
    d["extensionsRequired"] = ["KHR_materials_clearcoat", "KHR_materials_sheen"]
    p.write_text(json.dumps(d))
    with pytest.raises(hg.SceneError) as e:
        load(p)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{p}: $.extensionsRequired[1]: required extension "
                                              "'KHR_materials_sheen' is not supported (supported: "), msg
    # bad values name their JSON path
    with pytest.raises(hg.SceneError, match=r"KHR_materials_clearcoat\.clearcoatFactor: expected a number in \[0, 1\]"):
        load(_quad_file(tmp_path, {**_pbr(), "extensions": _coat(1.5, 0.2)}, PX))
    with pytest.raises(hg.SceneError, match=r"KHR_texture_transform\.scale: expected a list of 2 numbers"):
        load(_quad_file(tmp_path, _pbr(baseColorTexture={"index": 0, "extensions": {
            "KHR_texture_transform": {"scale": [1, 2, 3]}}}), PX))
