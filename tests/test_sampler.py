"""The sample generators (core/sampler.h): `independent` (PCG32) and `sobol` (padded,
Owen-scrambled Sobol points, Burley 2020). The Sobol points are checked for what makes them
worth having (every aligned block of 2^m samples of a pixel is a (0,m,2)-net in every 2-D
slot, stratified in 1-D slots), for being uniform and mutually independent where they must be
(chi-square), and renders with them for converging to the Mitsuba reference with less noise."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi import _core
from hybridgi.errors import SceneError

from chi2 import pearson_test
from test_render import assert_matches_reference

LD_SLOTS = 24  # kLdSlots in core/sampler.h


def points(kind, seed, pixel, first, count, pattern):
    return _core.testing.sampler_points(kind, seed, pixel, first, count, pattern)


@pytest.mark.parametrize("seed,pixel", [(0, 0), (3, 11), (12345, 987654)])
def test_sobol_blocks_are_nets_in_every_slot(seed, pixel):
    # Pattern 1 2 1 2 2: 1-D slots in columns 0, 3; 2-D slots in (1, 2), (4, 5), (6, 7).
    for m in range(0, 11):
        for first in (0, 1 << m, 7 << m):  # the first block, and later aligned blocks (progressive passes)
            p = points("sobol", seed, pixel, first, 1 << m, "12122")
            assert p.min() >= 0 and p.max() < 1
            for cx, cy in ((1, 2), (4, 5), (6, 7)):
                for a in range(m + 1):  # every elementary interval shape 2^-a x 2^-(m-a)
                    cell = (p[:, cx] * (1 << a)).astype(np.int64) * (1 << (m - a)) + \
                           (p[:, cy] * (1 << (m - a))).astype(np.int64)
                    assert np.unique(cell).size == 1 << m, f"slot ({cx},{cy}) m={m} first={first} a={a}"
            for c in (0, 3):
                assert np.unique((p[:, c] * (1 << m)).astype(np.int64)).size == 1 << m


def test_a_non_aligned_block_is_not_a_net_so_the_check_can_fail():
    # Samples 3..18 straddle two aligned blocks of 16: stratification is not promised, and the
    # net check above must be able to tell (here: some 4x4 cell is empty or doubled).
    bad = 0
    for pixel in range(20):
        p = points("sobol", 1, pixel, 3, 16, "2")
        cell = (p[:, 0] * 4).astype(int) * 4 + (p[:, 1] * 4).astype(int)
        bad += np.unique(cell).size < 16
    assert bad > 0
    q = points("independent", 1, 0, 0, 16, "2")
    assert np.unique((q[:, 0] * 4).astype(int) * 4 + (q[:, 1] * 4).astype(int)).size < 16


@pytest.mark.parametrize("index", [0, 1, 37])
def test_sobol_points_are_uniform_over_pixels(index):
    # One sample index, many pixels: each slot's points must be uniform (chi-square).
    n = 40000
    p = np.concatenate([points("sobol", 9, pix, index, 1, "122") for pix in range(n)])
    for cx, cy in ((1, 2), (3, 4)):
        h, _, _ = np.histogram2d(p[:, cx], p[:, cy], bins=16, range=[[0, 1], [0, 1]])
        _, _, pv = pearson_test(h, np.full(h.shape, n / 256))
        assert pv > 1e-3, f"slot ({cx},{cy}) not uniform, p = {pv:.2e}"
    h, _ = np.histogram(p[:, 0], bins=64, range=(0, 1))
    assert pearson_test(h, np.full(64, n / 64))[2] > 1e-3


def test_sobol_slots_and_pixels_are_independent():
    # Pairs of coordinates from different slots of the same samples (and of neighbouring
    # pixels) must be jointly uniform: the padding decorrelates them.
    pix, idx = 1500, 32
    p = np.stack([points("sobol", 4, q, 0, idx, "2212") for q in range(pix)])  # (pix, idx, 7)
    flat = p.reshape(-1, 7)
    pairs = [(0, 2), (1, 3), (0, 4), (3, 6), (2, 5)]
    for a, b in pairs:
        h, _, _ = np.histogram2d(flat[:, a], flat[:, b], bins=16, range=[[0, 1], [0, 1]])
        pv = pearson_test(h, np.full(h.shape, flat.shape[0] / 256))[2]
        assert pv > 1e-3 / len(pairs), f"columns {a}, {b} correlated, p = {pv:.2e}"
    nb = p[1:, :, 0].ravel(), p[:-1, :, 0].ravel()  # the same slot in neighbouring pixels
    h, _, _ = np.histogram2d(nb[0], nb[1], bins=16, range=[[0, 1], [0, 1]])
    assert pearson_test(h, np.full(h.shape, nb[0].size / 256))[2] > 1e-3


def test_draw_order_and_the_fallback_stream():
    # independent: next_2d is two next_float calls, in order.
    np.testing.assert_array_equal(points("independent", 5, 3, 0, 50, "2"), points("independent", 5, 3, 0, 50, "11"))
    # sobol: past kLdSlots slots the numbers are the pixel's PCG32 stream from its start.
    s = points("sobol", 5, 3, 0, 50, "1" * LD_SLOTS + "12")
    np.testing.assert_array_equal(s[:, LD_SLOTS:], points("independent", 5, 3, 0, 50, "111"))
    assert not np.array_equal(s[:, :3], points("independent", 5, 3, 0, 50, "111"))
    with pytest.raises(ValueError, match="sampler must be"):
        _core.testing.sampler_points("halton", 0, 0, 0, 1, "1")


def _seed_renders(sampler, depth, seeds, spp, device, integrator="path"):
    imgs = []
    for seed in range(seeds):
        sc = hg.cornell_box()
        sc.integrator.sampler, sc.integrator.type = sampler, integrator
        s = hg.Session(sc, seed=seed, max_depth=depth, device=device)
        s.render_pass(spp)
        imgs.append(s.image())
    return np.array(imgs, np.float64)


def test_sobol_renders_match_mitsuba_with_less_noise(device):
    # Owen-scrambled points are a randomised QMC estimator: unbiased, with the error of each
    # render measured by the spread over independent seeds (not by the per-sample variance,
    # which ignores the stratification). 8 seeds x 16 spp against the Mitsuba reference.
    seeds, spp = 8, 16
    sob = _seed_renders("sobol", 2, seeds, spp, device)
    var_mean = sob.var(axis=0, ddof=1) / seeds
    assert_matches_reference(sob.mean(0).astype(np.float32), var_mean, "cbox_d2.npz", seeds * spp)
    ind = _seed_renders("independent", 2, seeds, spp, device)
    ratio = sob.var(axis=0, ddof=1).mean() / ind.var(axis=0, ddof=1).mean()
    assert ratio < 0.5, f"sobol variance is {ratio:.2f}x independent's for direct lighting"  # measured 0.21


def test_sobol_bdpt_and_deep_paths_stay_unbiased(device):
    seeds, spp = 6, 8
    for integ in ("path", "bdpt"):
        sob = _seed_renders("sobol", 8, seeds, spp, device, integ)
        assert_matches_reference(sob.mean(0).astype(np.float32), sob.var(axis=0, ddof=1) / seeds,
                                 "cbox_d8.npz", seeds * spp)


def test_sampler_setting_in_files_and_api(tmp_path):
    sc = hg.cornell_box()
    with pytest.raises(SceneError, match="sampler must be one of independent, sobol, got 'halton'"):
        sc.integrator.sampler = "halton"
    sc.integrator.sampler = "sobol"
    from hybridgi.loaders.json_writer import write_file
    write_file(sc, tmp_path / "s.json")
    assert hg.load_file(tmp_path / "s.json").integrator.sampler == "sobol"
    hg.save_scene_arrays(sc, tmp_path / "s.npz")
    assert hg.load_scene_arrays(tmp_path / "s.npz").integrator.sampler == "sobol"
    for mitsuba, ours in (("independent", "independent"), ("stratified", "sobol"), ("ldsampler", "sobol"),
                          ("multijitter", "sobol")):
        p = tmp_path / "s.xml"
        p.write_text(f'''<scene version="3.0.0"><shape type="rectangle"/>
<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/>
<integer name="height" value="8"/><rfilter type="box"/></film>
<sampler type="{mitsuba}"><integer name="sample_count" value="16"/></sampler></sensor></scene>''')
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert hg.load_file(p).integrator.sampler == ours


# ---- the generator written out in Python (core/sampler.h, Burley 2020), bit for bit: the C++ side may take
# shortcuts (the bit reversal by one GF(2) affine instruction where the CPU has GFNI) but not change a point.
M32, M64 = 0xFFFFFFFF, 0xFFFFFFFFFFFFFFFF


def _rev(x):
    return int(f"{x:032b}"[::-1], 2)


def _lk(x, seed):  # laine_karras_permutation
    x = (x + seed) & M32
    for c in (0x6C50B47C, 0xB82F1E52, 0xC7AFE638, 0x8D22F6E6):
        x ^= (x * c) & M32
    return x


def _xorshift_multiply(x, shifts, factors, mask):  # hash32's and mix64's finaliser shape
    for s, f in zip(shifts, factors):
        x = ((x ^ (x >> s)) * f) & mask
    return x ^ (x >> shifts[-1])


def _hash32(x):
    return _xorshift_multiply(x, (16, 15, 16), (0x7FEB352D, 0x846CA68B), M32)


def _mix64(x):
    return _xorshift_multiply(x, (30, 27, 31), (0xBF58476D1CE4E5B9, 0x94D049BB133111EB), M64)


def _sobol1_rev(i):
    for s, m in ((1, 0x55555555), (2, 0x33333333), (4, 0x0F0F0F0F), (8, 0x00FF00FF), (16, 0x0000FFFF)):
        i ^= (i >> s) & m
    return i


def _sobol_points(seed, pixel, sample, pattern):
    key = _mix64((pixel * 0x9E3779B97F4A7C15 + (seed ^ 0x5BD1E995)) & M64) & M32
    index_rev, out = _rev(sample & M32), []
    for slot, c in enumerate(pattern):
        s = _hash32(key ^ ((slot * 0x9E3779B9) & M32))
        j = _rev(_lk(index_rev, s))  # the sample index, Owen-scrambled for this slot
        out.append((_rev(_lk(j, _hash32(s ^ 0x68BC21EB))) >> 8) * 2.0 ** -24)
        if c == "2":
            out.append((_rev(_lk(_sobol1_rev(j), _hash32(s ^ 0x02E5BE93))) >> 8) * 2.0 ** -24)
    return out


@pytest.mark.parametrize("seed,pixel,first", [(0, 0, 0), (7, 123456, 37), (2**40 + 5, 2**33 + 1, 2**31 - 3)])
def test_sobol_points_are_the_generator_bit_for_bit(seed, pixel, first):
    pattern = "2122112"
    got = points("sobol", seed, pixel, first, 9, pattern).astype(np.float64)
    want = np.array([_sobol_points(seed, pixel, first + i, pattern) for i in range(9)])
    np.testing.assert_array_equal(got, want)
    # negative control: one bit of the scrambling seed flipped changes the points
    key_off = [_sobol_points(seed ^ 1, pixel, first + i, pattern) for i in range(9)]
    assert not np.array_equal(got, np.array(key_off))
