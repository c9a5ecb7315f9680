"""glTF texture channels against their constant factors (issue #21, item 2): each channel is a two-valued
texture (texel 0 on the quad's left half, texel 1 on its right, nearest filtering), rendered against the same
quad cut in two halves whose materials hold the constant factors of each texel. The renders are independent
(different seeds, the i.i.d. sampler) and compared by test_render's block statistics; each case has a negative
control, the reference with one half's value 2% off, which the same statistics must reject. Files are written
here (tests/test_gltf.py's glTF writer)."""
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


def _render(path, seed, light=True):
    sc = iid(load(path))
    if light:  # a point light off to the side: diffuse, specular highlight and metal all show
        lamp = np.eye(4)
        lamp[:3, 3] = (0.5, 0.35, 1.2)
        sc.add_node(hg.Node("lamp", kernel=hg.PointLightKernel(6.0), transform=lamp))
    sc.camera = hg.Camera.look_at([0.0, 0.0, 2.6], [0, 0, 0], [0, 1, 0], fov=45, width=W, height=W)
    s = hg.Session(sc, seed=seed, max_depth=3)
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


def _check(tmp_path, mat, px, halves, halves_off, light=True):
    """The textured quad agrees with the halves and not with the halves 2% off."""
    for k in ("a", "b", "c"):
        (tmp_path / k).mkdir()
    quad = _render(_quad_file(tmp_path / "a", mat, px), seed=1, light=light)
    ref = _render(_halves_file(tmp_path / "b", halves), seed=2, light=light)
    off = _render(_halves_file(tmp_path / "c", halves_off), seed=2, light=light)
    assert quad[0].mean() > 1e-3, "nothing lit"
    chi2, bound, p = _agreement(quad, ref)
    print(f"agreement: block chi2 {chi2:.3f} (bound {bound:.3f}), p {p:.3g}")
    assert chi2 < bound and p > 0.01, (chi2, bound, p)
    chi2, bound, p = _agreement(quad, off)
    print(f"control: block chi2 {chi2:.3f} (bound {bound:.3f}), p {p:.3g}")
    assert chi2 > bound or p < 0.01, f"the 2% control passed: {(chi2, bound, p)}"
    return quad, ref


def _lin(px):
    return srgb_to_linear(np.asarray(px, np.float64) / 255.0)


PX = [[230, 120, 40], [40, 200, 180]]  # texel 0 (left half), texel 1 (right half)


def _pbr(**pbr):
    return {"pbrMetallicRoughness": pbr}


def _off(x, f=1.02):
    return [min(float(v) * f, 1.0) for v in x]


def test_base_color_channel(tmp_path):
    c = _lin(PX)
    halves = [_pbr(baseColorFactor=[*c[k], 1], metallicFactor=0.0, roughnessFactor=0.5) for k in (0, 1)]
    off = [halves[0], _pbr(baseColorFactor=[*_off(c[1]), 1], metallicFactor=0.0, roughnessFactor=0.5)]
    _check(tmp_path, _pbr(baseColorTexture={"index": 0}, metallicFactor=0.0, roughnessFactor=0.5), PX, halves, off)


@pytest.mark.parametrize("with_base", [False, True], ids=["factor", "base-texture"])
def test_metallic_channel(tmp_path, with_base):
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
    _check(tmp_path, mat, px, halves, off)  # (load() turns any SceneWarning into an error: none is expected)


def test_roughness_channel(tmp_path):
    px = [[0, 255, 255], [0, 60, 255]]  # G = roughness (B = 1: metallic = its factor)
    r = [0.8 * px[k][1] / 255 for k in (0, 1)]
    base = [0.7, 0.7, 0.7, 1]
    halves = [_pbr(baseColorFactor=base, metallicFactor=0.5, roughnessFactor=r[k]) for k in (0, 1)]
    off = [halves[0], _pbr(baseColorFactor=base, metallicFactor=0.5, roughnessFactor=r[1] * 1.02)]
    _check(tmp_path, _pbr(baseColorFactor=base, metallicFactor=0.5, roughnessFactor=0.8,
                          metallicRoughnessTexture={"index": 0}), px, halves, off)


def test_emissive_channel(tmp_path):
    e = _lin(PX) * np.array([1.0, 0.8, 0.6])
    black = {"baseColorFactor": [0, 0, 0, 1]}
    halves = [{"pbrMetallicRoughness": black, "emissiveFactor": list(e[k])} for k in (0, 1)]
    off = [halves[0], {"pbrMetallicRoughness": black, "emissiveFactor": _off(e[1])}]
    mat = {"pbrMetallicRoughness": black, "emissiveFactor": [1.0, 0.8, 0.6], "emissiveTexture": {"index": 0}}
    _check(tmp_path, mat, PX, halves, off, light=False)


def _coat(factor, rough, **tex):
    return {"KHR_materials_clearcoat": {"clearcoatFactor": factor, "clearcoatRoughnessFactor": rough, **tex}}


@pytest.mark.parametrize("channel", ["clearcoat", "clearcoatRoughness"])
def test_clearcoat_channels(tmp_path, channel):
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
    _check(tmp_path, {**_pbr(**base), "extensions": mat_ext}, px, halves, off)


def test_texture_transform_channel(tmp_path):
    # KHR_texture_transform scale [-1, 1], offset [1, 0]: u' = 1 - u, the texture mirrored: the left half
    # shows texel 1, the right half texel 0
    c = _lin(PX)
    tt = {"KHR_texture_transform": {"offset": [1, 0], "scale": [-1, 1]}}
    halves = [_pbr(baseColorFactor=[*c[1 - k], 1], metallicFactor=0.0) for k in (0, 1)]
    off = [halves[0], _pbr(baseColorFactor=[*_off(c[0]), 1], metallicFactor=0.0)]
    _check(tmp_path, _pbr(baseColorTexture={"index": 0, "extensions": tt}, metallicFactor=0.0), PX, halves, off)
