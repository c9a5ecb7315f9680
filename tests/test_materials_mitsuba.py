"""hybridgi's specular and glossy BxDF components against Mitsuba 3 renders of the
same models: the Cornell box with its two boxes made of Mitsuba's `dielectric`,
`conductor`, `roughconductor` (isotropic and anisotropic GGX) and
`roughdielectric` (references: scripts/make_material_references.py, see
tests/data/references/README.md). Same statistics as test_render's
test_cornell_box_matches_mitsuba, with two changes that keep them honest for
these noisier scenes (measured over 24 seeds x 3 variants, see
tests/data/references/README.md):

- the squared-error ratio leaves out the pixels that see the light (reference
  above 1): their pixel-coverage noise (samples of ~18 or below 1) is 25-75% of the
  noise sum, so the ratio was a chi-square with ~100 degrees of freedom and
  exceeded 1.15 by chance in 11 of 72 renders; without them it stays in
  0.86-1.02;
- the block z-test uses 16x16 blocks: paths through glass, mirrors and
  glossy metal are heavy-tailed, and with 8x8 blocks hybridgi's sample
  variance at 1024 spp missed about half of the true variance in a few wall
  blocks, which failed the Bonferroni bound (|z| up to 5.2, all with hybridgi
  low) in 3 of 72 renders whose pooled images match the references.
"""
import json

import numpy as np
import pytest

import hybridgi as hg

from test_render import REF, assert_block_chi2, compare_to_reference
from conftest import iid

RES = 128
SPP = 1024  # ~4-5 s per variant on 2 cores
LIFT = 1e-3  # the references raise the small box off the floor (see the README)
ETA = [0.2, 0.92, 1.1]
K = [3.9, 2.45, 2.14]


def _bsdf(name, *components):
    return hg.Material(name, type="bsdf", components=list(components))


# Both renderers orient anisotropic lobes by dp/du. The references give the
# anisotropic box uvs whose dp/du is the tangent s of Duff et al.'s frame
# (scripts/make_material_references.py); _scene gives hybridgi's box the same uvs.
VARIANTS = {
    "materials_smooth": {
        "small-box": _bsdf("glass", {"type": "dielectric", "eta": 1.5}),
        "large-box": _bsdf("metal", {"type": "conductor", "eta": ETA, "k": K}),
    },
    "materials_rough_conductor": {
        "large-box": _bsdf("rough-metal", {"type": "rough_conductor", "eta": ETA, "k": K, "alpha_x": 0.2}),
        "small-box": _bsdf("brushed-metal", {"type": "rough_conductor", "eta": ETA, "k": K,
                                             "alpha_x": 0.3, "alpha_y": 0.08}),
    },
    "materials_textured": {
        "back": hg.Material("patches", type="bsdf", components=[hg.Component(
            "lambert", 1.0, {}, hg.Texture(file=REF.parent / "textures" / "patches.png", filter="bilinear"))]),
    },
    "materials_rough_dielectric": {
        "small-box": _bsdf("rough-glass", {"type": "rough_dielectric", "eta": 1.5, "alpha_x": 0.25}),
    },
}


def _duff_frame(n):
    sign = np.copysign(1.0, n[2])
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    return (np.array([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]]),
            np.array([b, sign + n[1] * n[1] * a, -n[1]]))


def _aligned_uvs(node):
    """uv = (p_world . s, p_world . t) per face, (s, t) Duff's frame of the face normal:
    the same uvs the reference gives Mitsuba's box, so dp/du agrees."""
    k = node.kernel
    m = node.world_transform()
    pw = k.positions.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    nw = k.normals.astype(np.float64) @ np.linalg.inv(m[:3, :3])
    uv = np.zeros((len(pw), 2))
    for f in range(len(pw) // 4):  # the cube: 4 vertices per flat face
        n = nw[4 * f] / np.linalg.norm(nw[4 * f])
        s, t = _duff_frame(n)
        q = pw[4 * f:4 * f + 4]
        uv[4 * f:4 * f + 4] = np.stack([q @ s, q @ t], axis=1)
    return hg.MeshKernel(k.positions, k.indices, normals=k.normals, uvs=uv, source="<aligned cube>")


def _scene(materials):
    scene = hg.cornell_box()
    scene.camera.width = scene.camera.height = RES
    box = scene.find("small-box")
    lift = np.eye(4)
    lift[1, 3] = LIFT
    scene.set_transform(box, lift @ box.transform)
    box.kernel = _aligned_uvs(box)
    for node, material in materials.items():
        scene.set_material(node, material)
    return scene


def _compare(name, materials, seed, device):
    meta = json.loads(str(np.load(REF / f"{name}.npz")["metadata"]))
    assert meta["small_box_lift"] == LIFT and meta["width"] == RES and meta["max_depth"] == 8
    # i.i.d. samples: the statistic uses Session.variance()
    s = hg.Session(iid(_scene(materials)), seed=seed, max_depth=8, device=device)
    s.render_pass(SPP)
    img = s.image()
    return (img, *compare_to_reference(img, s.variance(), f"{name}.npz", SPP, block=16, unlit_only=True))


@pytest.mark.parametrize("name", list(VARIANTS))
def test_materials_match_mitsuba(name, device):
    img, ref_mean, ratio, z, p_min = _compare(name, VARIANTS[name], 31 + list(VARIANTS).index(name), device)
    # 1. Squared error against the reference, bounded by what the noise alone explains.
    assert ratio < 1.15, f"squared error is {ratio:.3f}x what the noise explains"
    assert_block_chi2(z)  # (issue #20: measured 0.66-1.11 against a bound of 1.41 at two seeds each)
    # 2. Block z-test with a Bonferroni bound over all blocks.
    assert p_min > 0.01 / z.size, f"block z-test failed: max |z| = {np.abs(z).max():.2f}"
    # 3. The image mean (per channel) agrees to well within a percent.
    np.testing.assert_allclose(img.mean(axis=(0, 1)), ref_mean.mean(axis=(0, 1)), rtol=0.01)


def test_anisotropy_direction_is_resolved(device):
    # The comparison sees which way the anisotropic highlight runs: the same
    # brushed metal with alpha_x and alpha_y swapped (the highlights turned by
    # 90 degrees) fails it.
    swapped = dict(VARIANTS["materials_rough_conductor"])
    swapped["small-box"] = _bsdf("brushed-metal-90", {"type": "rough_conductor", "eta": ETA, "k": K,
                                                      "alpha_x": 0.08, "alpha_y": 0.3})
    _img, _ref, ratio, z, p_min = _compare("materials_rough_conductor", swapped, 41, device)
    assert p_min < 0.01 / z.size, f"a 90-degree turned anisotropy went unnoticed (max |z| {np.abs(z).max():.2f})"
