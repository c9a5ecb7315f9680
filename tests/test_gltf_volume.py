"""glTF KHR_materials_volume with KHR_materials_transmission (issue #17; loaders/gltf_extensions.py and
gltf_materials.py, docs/scene-format.md "glTF 2.0"): a transmissive material with a volume is a dielectric
boundary whose interior is a homogeneous absorbing medium, sigma_a = -ln(attenuationColor) / attenuationDistance.

Rendered check: the camera looks through a slab of known thickness L (IOR 1: no refraction, no Fresnel) at an
emitter of radiance E; every pixel is E attenuationColor^(L / attenuationDistance) (Beer-Lambert, the glTF
spec's own formula), tested per pixel and summed, with the distance 2% off as the negative control."""

import json

import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from hybridgi.errors import SceneWarning
from hybridgi.scene import shapes

from test_gltf import QUAD_I, QUAD_P, G, load
from conftest import iid

E = 2.0  # the emitter's radiance
L = 0.8  # the slab's thickness (world z)
COLOR = [0.6, 0.4, 0.25]
DIST = 0.5


def _slab_gltf(tmp_path, volume=None, transmission=1.0, ior=1.0, extra=None, yfov=0.2):
    """A camera at z = 3 looking down -z through a 4 x 4 x L slab (centred at the origin) of a transmissive
    material with the given KHR_materials_volume object, at an emissive quad at z = -1.5."""
    g = G()
    cube = shapes.cube()
    exts = {"KHR_materials_transmission": {"transmissionFactor": transmission}, "KHR_materials_ior": {"ior": ior}}
    if volume is not None:
        exts["KHR_materials_volume"] = volume
    mat = {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0, "roughnessFactor": 0.0},
           "extensions": exts}
    mat.update(extra or {})
    m = g.add("materials", mat)
    g.node(name="slab", mesh=g.mesh(cube.positions.astype(np.float32), cube.indices.astype(np.uint16).ravel(),
                                     material=m), scale=[2.0, 2.0, L / 2])
    g.node(name="lamp", mesh=g.mesh(QUAD_P * 3, QUAD_I, material=g.emissive([1, 1, 1], strength=E)),
           translation=[0, 0, -1.5])
    g.camera(yfov, aspect=1.0, translation=[0, 0, 3])
    used = sorted({"KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_emissive_strength"}
                  | ({"KHR_materials_volume"} if volume is not None else set()))
    g.doc["extensionsUsed"] = used
    return g.write(tmp_path)


def _volume(**kw):
    v = {"thicknessFactor": 1.0, "attenuationDistance": DIST, "attenuationColor": COLOR}
    v.update(kw)
    return v


def _render(sc, device, spp=256):
    sc.integrator = hg.Integrator(type="volpath", max_depth=8)
    s = hg.Session(iid(sc), seed=4, device=device)  # i.i.d. samples: the statistic uses Session.variance()
    s.render_pass(spp)
    return s.image().astype(np.float64), s.variance().astype(np.float64)


def test_volume_becomes_an_absorbing_interior_behind_a_dielectric(tmp_path):
    sc = load(_slab_gltf(tmp_path, _volume()), width=16, height=16)
    slab = sc.find("slab")
    m = slab.interior
    assert m is not None and m.type == "homogeneous" and slab.exterior is None
    np.testing.assert_allclose(m.params["sigma_t"], -np.log(COLOR) / DIST, rtol=1e-12)
    assert np.all(np.asarray(m.params["albedo"]) == 0)
    comps = slab.material.components
    assert [c.type for c in comps] == ["dielectric"] and comps[0].params["eta"] == 1.0
    # roughness > 0: a rough dielectric; thicknessFactor 0 (thin-walled): a thin dielectric and no medium
    p = _slab_gltf(tmp_path, _volume(), extra=None)
    doc = json.loads(p.read_text())
    doc["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"] = 0.5
    p.write_text(json.dumps(doc))
    assert [c.type for c in load(p).find("slab").material.components] == ["rough_dielectric"]
    thin = load(_slab_gltf(tmp_path, _volume(thicknessFactor=0.0))).find("slab")
    assert thin.interior is None and [c.type for c in thin.material.components] == ["thin_dielectric"]
    # the glTF default distance is infinite: no attenuation, no medium
    assert load(_slab_gltf(tmp_path, {"thicknessFactor": 1.0, "attenuationColor": COLOR})).find("slab").interior is None


def test_slab_transmittance_is_beer_lambert(tmp_path, device):
    sc = load(_slab_gltf(tmp_path, _volume()), width=16, height=16)
    img, var = _render(sc, device)

    def z_of(dist):
        want = E * np.asarray(COLOR) ** (L / dist)  # the glTF spec: T = attenuationColor^(x / distance)
        return (img - want) / np.sqrt(var + 1e-12)

    z = z_of(DIST).reshape(-1, 3)
    assert (2 * stats.norm.sf(np.abs(z))).min() > 0.01 / z.size, np.abs(z).max()
    assert np.all(np.abs(z.sum(axis=0) / np.sqrt(len(z))) < 4), z.sum(axis=0) / np.sqrt(len(z))
    # negative control: the distance 2% off
    zw = z_of(DIST * 1.02).reshape(-1, 3)
    assert np.abs(zw.sum(axis=0) / np.sqrt(len(zw))).max() > 5


def test_glass_slab_with_volume_is_fresnel_and_beer_lambert(tmp_path, device):
    # IOR 1.5 near normal incidence (yfov 0.05: paths within 0.1% of L): each face reflects R = ((n-1)/(n+1))^2
    # and the light bounces between them, so L = E (1 - R)^2 T / (1 - R^2 T^2), T = attenuationColor^(L/d)
    # (the n^2 radiance factors of entering and leaving cancel).
    sc = load(_slab_gltf(tmp_path, _volume(), ior=1.5, yfov=0.05), width=16, height=16)
    img, var = _render(sc, device, spp=512)
    r = (0.5 / 2.5) ** 2

    def zsum(dist):
        t = np.asarray(COLOR) ** (L / dist)
        want = E * (1 - r) ** 2 * t / (1 - r * r * t * t)
        z = ((img - want) / np.sqrt(var + 1e-12)).reshape(-1, 3)
        return z.sum(axis=0) / np.sqrt(len(z))

    assert np.all(np.abs(zsum(DIST)) < 4), zsum(DIST)
    assert np.abs(zsum(DIST * 1.02)).max() > 5, zsum(DIST * 1.02)  # negative control


def test_no_volume_is_a_clear_slab(tmp_path, device):
    # transmission without a volume (thin-walled by default) at IOR 1: the emitter seen unattenuated
    img, _ = _render(load(_slab_gltf(tmp_path, None), width=8, height=8), device, spp=16)
    np.testing.assert_allclose(img, E, rtol=1e-5)


@pytest.mark.parametrize("volume,where,msg", [
    (_volume(attenuationDistance=-1.0), "attenuationDistance", r"expected a distance > 0 .*got -1\.0"),
    (_volume(attenuationDistance=0), "attenuationDistance", r"expected a distance > 0 .*got 0"),
    (_volume(attenuationColor=[1.2, 0.5, 0.5]), "attenuationColor", r"expected 3 numbers in \[0, 1\]"),
    (_volume(attenuationColor=[0.5, 0.5]), "attenuationColor", r"expected a list of 3 numbers"),
    (_volume(thicknessFactor=-0.1), "thicknessFactor", r"expected a number >= 0"),
    (_volume(attenuationDistance="far"), "attenuationDistance", r"expected a number, got"),
])
def test_bad_volume_values_are_scene_errors(tmp_path, volume, where, msg):
    p = _slab_gltf(tmp_path, volume)
    with pytest.raises(hg.SceneError, match=rf"scene\.gltf: \$\.materials\[0\]\.extensions\.KHR_materials_volume\.{where}: {msg}"):
        hg.load_file(p)


def test_bad_transmission_and_opaque_volume(tmp_path):
    with pytest.raises(hg.SceneError, match=r"KHR_materials_transmission\.transmissionFactor: expected a number in \[0, 1\]"):
        hg.load_file(_slab_gltf(tmp_path, _volume(), transmission=1.5))
    with pytest.raises(hg.SceneError, match=r"KHR_materials_ior\.ior: expected an index of refraction >= 1 \(or 0, "
                                            r"glTF.s infinite IOR\), got 0\.5"):
        hg.load_file(_slab_gltf(tmp_path, _volume(), ior=0.5))
    # a volume behind an opaque surface (transmissionFactor 0) has no effect: a warning, no medium
    with pytest.warns(SceneWarning, match="KHR_materials_volume: a volume without KHR_materials_transmission"):
        sc = hg.load_file(_slab_gltf(tmp_path, _volume(), transmission=0.0))
    assert sc.find("slab").interior is None
