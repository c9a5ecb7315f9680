"""Sobol is the default sample generator (issue #19): where a user gets a default, and the evidence that
images stay unbiased with it. Owen-scrambled Sobol points are randomised QMC: each seed is an independent
randomisation, so the error of a render is measured by the spread of the images of several seeds, never by
Session.variance() (the i.i.d. estimate, which over-estimates it: checked here too)."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import hybridgi as hg
from hybridgi.scene.media import Medium
from integrator_scenes import small_cornell_box
from test_render import block_z, load_reference

DATA = Path(__file__).parent / "data" / "mitsuba"
SEEDS = 8


def test_every_default_is_sobol(tmp_path):
    assert hg.Integrator().sampler == "sobol"
    assert hg.cornell_box().integrator.sampler == "sobol"
    # a JSON scene without the field gets the default
    from hybridgi.loaders.json_writer import write_file
    sc = hg.cornell_box()
    sc.integrator.sampler = "independent"
    write_file(sc, tmp_path / "s.json")
    d = json.loads((tmp_path / "s.json").read_text())
    assert d["integrator"].pop("sampler") == "independent"  # the writer writes every field
    (tmp_path / "s.json").write_text(json.dumps(d))
    assert hg.load_file(tmp_path / "s.json").integrator.sampler == "sobol"
    # the built-in scene files name no sampler: they render with the default
    for f in sorted((Path(hg.__file__).parent / "scenes").glob("*.json")):
        assert "sampler" not in json.loads(f.read_text()).get("integrator", {}), f.name
    # a Mitsuba file without <sampler> renders as Mitsuba would: with its default, independent
    x = tmp_path / "s.xml"
    x.write_text('<scene version="3.0.0"><shape type="rectangle"/><sensor type="perspective">'
                 '<film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>'
                 '<rfilter type="box"/></film></sensor></scene>')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert hg.load_file(x).integrator.sampler == "independent"
        x.write_text(x.read_text().replace("</film>", '</film><sampler type="orthogonal"/>'))
        assert hg.load_file(x).integrator.sampler == "sobol"


def _seed_images(make, spp, device, seeds=SEEDS):
    imgs = []
    for seed in range(seeds):
        s = hg.Session(make(), seed=100 + seed, device=device)
        s.render_pass(spp)
        imgs.append(s.image().astype(np.float64))
    return np.array(imgs)


def _compare(imgs, name):
    """(squared-error ratio, block-test p_min, image-mean p per channel) of the mean of independent seeds'
    renders against a Mitsuba reference, every noise from the spread over the seeds."""
    k = len(imgs)
    ref, ref_se, _ = load_reference(name)
    mean = imgs.mean(0)
    # the error of the mean over seeds (seeds are independent randomisations) and the reference's own;
    # a relative floor of 1e-4 where neither is noisy (emitters, environment seen directly)
    noise = imgs.var(0, ddof=1) / k + ref_se ** 2 + (1e-4 * ref) ** 2
    ratio = ((mean - ref) ** 2).sum() / noise.sum()
    z = block_z(mean, ref, noise, b=8)
    p_block = (2 * stats.norm.sf(np.abs(z))).min() * z.size  # Bonferroni over the blocks
    # the image mean per channel: one value per seed, a t-test with k - 1 degrees of freedom
    m = imgs.mean(axis=(1, 2))
    npix = ref.shape[0] * ref.shape[1]
    se = np.sqrt(m.var(0, ddof=1) / k + (ref_se ** 2).sum((0, 1)) / npix ** 2)
    t = (m.mean(0) - ref.mean((0, 1))) / se
    return ratio, p_block, 2 * stats.t.sf(np.abs(t), k - 1)


def _assert_matches(imgs, name):
    ratio, p_block, p_mean = _compare(imgs, name)
    assert ratio < 1.2, f"squared error is {ratio:.3f}x what the spread over seeds explains"
    assert p_block > 0.01, f"block z-test failed: Bonferroni p = {p_block:.2e}"
    assert p_mean.min() > 1e-3, f"image mean off the reference: p = {p_mean}"


def _assert_rejected(imgs, name):
    ratio, p_block, p_mean = _compare(imgs, name)
    assert ratio > 1.2 or p_block < 0.01 or p_mean.min() < 1e-3, (ratio, p_block, p_mean)


def _hg_sphere(sigma_scale=1.0):
    sc = hg.load_file(DATA / "media" / "hg_sphere.xml")
    assert sc.integrator.sampler == "independent"  # the file's (Mitsuba's) sampler ...
    sc.integrator.sampler = hg.Integrator().sampler  # ... replaced by hybridgi's default
    if sigma_scale != 1.0:
        m = sc.find("ball").interior
        sc.set_media("ball", interior=Medium("homogeneous", phase=m.phase, albedo=m.params["albedo"],
                                             sigma_t=tuple(np.array(m.params["sigma_t"]) * sigma_scale),
                                             scale=m.params["scale"]))
    return sc


# (reference, scene maker, spp per seed): path tracing at depth 8 (the deep slots fall back to PCG32)
# and volpath through a scattering medium (delta tracking draws a varying number of slots per path)
CASES = {"cbox_d8": ("cbox_d8.npz", lambda: _depth(hg.cornell_box(), 8), 16),
         "hg_sphere": ("media_hg_sphere.npz", _hg_sphere, 96)}


def _depth(sc, d):
    sc.integrator.max_depth = d
    return sc


@pytest.mark.parametrize("case", list(CASES))
def test_default_sampler_renders_match_mitsuba_over_seeds(case, device):
    name, make, spp = CASES[case]
    assert make().integrator.sampler == "sobol"
    imgs = _seed_images(make, spp, device)
    _assert_matches(imgs, name)
    # negative controls: the same renders 1% and 2% too dark or bright must be rejected
    for f in (0.99, 1.02):
        _assert_rejected(imgs * f, name)


def test_a_wrong_medium_is_rejected_over_seeds(device):
    # a model error, not a scale: sigma_t 2% too high
    _assert_rejected(_seed_images(lambda: _hg_sphere(1.02), 256, device), "media_hg_sphere.npz")


def test_session_variance_overestimates_the_error_with_sobol(device):
    # Session.variance() is the i.i.d. estimate (per-sample variance / spp). With sobol the spread over seeds
    # (the true error of a render) is smaller; with independent the two agree: the control.
    def ratio(sampler):
        iid, imgs = [], []
        for seed in range(16):
            sc = small_cornell_box(24, 24, max_depth=2)
            sc.integrator.sampler = sampler
            s = hg.Session(sc, seed=seed, device=device)
            s.render_pass(16)
            iid.append(s.variance().astype(np.float64))
            imgs.append(s.image().astype(np.float64))
        return np.mean(iid) / np.array(imgs).var(0, ddof=1).mean()
    r_sobol, r_ind = ratio("sobol"), ratio("independent")
    assert 0.85 < r_ind < 1.15, r_ind
    assert r_sobol > 1.5, r_sobol  # direct lighting: stratification pays most


def test_the_sample_index_range_is_checked_and_stratified_to_its_end():
    # Sobol indices are 32-bit: the last aligned block below 2^32 is still a (0,10,2)-net in a 2-D slot
    # (so every index there has its own point) ...
    from hybridgi import _core
    m = 10
    p = _core.testing.sampler_points("sobol", 7, 3, 2 ** 32 - 2 ** m, 2 ** m, "2")
    for a in range(m + 1):
        cell = (p[:, 0] * 2 ** a).astype(np.int64) * 2 ** (m - a) + (p[:, 1] * 2 ** (m - a)).astype(np.int64)
        assert np.unique(cell).size == 2 ** m
    # ... and a pass past it is refused with a clear error, never wrapped round to sample 0
    s = hg.Session(small_cornell_box(4, 4), device="cpu")  # host-side check: CPU only
    with pytest.raises(hg.SceneError, match="sample_offset"):
        s.render_pass(2, sample_offset=2 ** 32 - 2)
    s.render_pass(1, sample_offset=2 ** 32 - 2)  # the last index, 2^32 - 2, still renders
    assert np.all(np.isfinite(s.image()))
