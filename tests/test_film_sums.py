"""Exact film sums (hybridgi.film, cpp/include/hybridgi/film/exact_sum.h): any split of a render's samples
into passes, tiles or batches rendered out of order merges to the film of one pass, bit for bit; the
NumPy merge and readout reproduce the core's; the squared sums merge to rounding."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi.errors import HybridGIError, SceneError
from hybridgi.film import FilmSums
from integrator_scenes import small_cornell_box

SPP = 12
SPLITS = {"one pass": [(0, 12)], "three passes": [(0, 5), (5, 4), (9, 3)],
          "out of order": [(9, 3), (0, 2), (5, 4), (2, 3)], "one by one": [(i, 1) for i in range(12)]}


def _scene(kind, res=16, sampler="sobol"):
    sc = small_cornell_box(res, res, max_depth=4)
    sc.integrator.type, sc.integrator.sampler = kind, sampler
    if kind == "raycast":
        sc.integrator.max_depth = 1
    return sc


def _film(scene, device, passes, crop=None, seed=3):
    s = hg.Session(scene, seed=seed, device=device)
    for off, n in passes:
        s.render_pass(n, sample_offset=off, crop=crop)
    return s


# both samplers: sobol (the default) keys its points by the absolute sample index, as PCG32 its streams
@pytest.mark.parametrize("sampler", ["independent", "sobol"])
@pytest.mark.parametrize("kind", ["raycast", "whitted", "path", "volpath"])
def test_any_split_of_the_samples_gives_the_same_film(device, kind, sampler):
    sc = _scene(kind, sampler=sampler)
    ref = _film(sc, device, SPLITS["one pass"])
    ref_sums, ref_img = ref.film_sums(), ref.image()
    assert ref_sums.spp == SPP and np.all(np.isfinite(ref_img)) and ref_img.max() > 0
    for name, passes in SPLITS.items():
        s = _film(sc, device, passes)
        assert s.film_sums().digest() == ref_sums.digest(), name
        assert s.image().tobytes() == ref_img.tobytes(), name
        # squared sums: doubles, so a split rounds differently in the last bits only
        np.testing.assert_allclose(s.film_sums().sumsq, ref_sums.sumsq, rtol=1e-12, atol=0)
    # the merge of separate sessions' films (what cluster workers return), in any order
    merged = FilmSums.zeros(sc.camera.width, sc.camera.height)
    for off, n in reversed(SPLITS["three passes"]):
        merged.add(_film(sc, device, [(off, n)]).film_sums())
    assert merged.digest() == ref_sums.digest()
    assert merged.image().tobytes() == ref_img.tobytes()
    # negative controls: a shifted sample range or another seed is a different film
    assert _film(sc, device, [(1, 12)]).film_sums().digest() != ref_sums.digest()
    assert _film(sc, device, [(0, 12)], seed=4).film_sums().digest() != ref_sums.digest()


@pytest.mark.parametrize("sampler", ["independent", "sobol"])
@pytest.mark.parametrize("kind", ["whitted", "path"])
def test_tiles_merge_to_the_whole_image(device, kind, sampler):
    sc = _scene(kind, res=20, sampler=sampler)
    ref = _film(sc, device, [(0, 6)])
    merged = FilmSums.zeros(20, 20)
    tiles = [(0, 0, 7, 20), (7, 0, 13, 9), (7, 9, 13, 11)]  # uneven tiles covering the film once
    for i, (x, y, w, h) in enumerate(tiles):
        # each tile split into sample batches differently
        passes = [(0, 6)] if i == 0 else [(3, 3), (0, 3)]
        s = _film(sc, device, passes, crop=(x, y, w, h))
        full = s.film_sums()
        outside = np.ones((20, 20), bool)
        outside[y:y + h, x:x + w] = False
        assert np.all(full.count[outside] == 0) and np.all(full.sum_hi[outside] == 0) and np.all(full.sum_lo[outside] == 0)
        merged.add(full.crop(x, y, w, h), x, y)
    assert merged.digest() == ref.film_sums().digest()
    assert merged.image().tobytes() == ref.image().tobytes()


@pytest.mark.parametrize("sampler", ["independent", "sobol"])
def test_bdpt_splits_agree_to_rounding(device, sampler):
    sc = _scene("bdpt", sampler=sampler)
    ref = _film(sc, device, [(0, 8)])
    s = _film(sc, device, [(4, 4), (0, 4)])
    np.testing.assert_allclose(s.image(), ref.image(), rtol=1e-6, atol=1e-7)
    assert s.film_sums().spp == 8
    with pytest.raises(SceneError, match="bdpt renders the whole film"):
        hg.Session(sc, device=device).render_pass(1, crop=(0, 0, 4, 4))


# --- the NumPy side against the core (host hooks: CPU only)
def _random_sums(rng, h=5, w=7, span=2**40):
    hi = rng.integers(-span, span, (h, w, 3), dtype=np.int64)
    lo = rng.integers(0, 2**64, (h, w, 3), dtype=np.uint64, endpoint=False)
    # tiny and extreme values too: the readout's two roundings
    hi[0, 0] = [0, -1, 2**62]
    lo[0, 0] = [1, 2**64 - 1, 2**63]
    sumsq = rng.random((h, w, 3)) * 10
    count = rng.integers(0, 50, (h, w), dtype=np.uint32)
    return FilmSums(hi, lo, sumsq, count)


def test_numpy_readout_is_the_cores():
    rng = np.random.default_rng(7)
    sc = small_cornell_box(7, 5)
    s = hg.Session(sc)
    for _ in range(5):
        f = _random_sums(rng)
        s.set_film_sums(f, spp=0)
        assert f.image().tobytes() == s.image().tobytes()
        assert f.variance().tobytes() == s.variance().tobytes()
        back = s.film_sums()
        assert back.digest() == f.digest() and np.array_equal(back.sumsq, f.sumsq)
    # negative control: 2^-24 more in one sum changes the image the comparison sees
    f.count[0, 0] = 1
    s.set_film_sums(f, spp=0)
    g = f.copy()
    g.sum_lo[0, 0, 0] += np.uint64(1 << 40)
    assert f.image().tobytes() == s.image().tobytes() and g.image().tobytes() != s.image().tobytes()


def test_numpy_add_is_exact_128_bit_arithmetic():
    rng = np.random.default_rng(11)
    a, b = _random_sums(rng, span=2**62), _random_sums(rng, span=2**62)

    def as_int(f):
        return [int(h) * 2**64 + int(l) for h, l in zip(f.sum_hi.ravel(), f.sum_lo.ravel())]

    want = [x + y for x, y in zip(as_int(a), as_int(b))]
    lim = 2**127
    want = [min(max(v, -lim), lim - 1) for v in want]  # saturation at the ends of the range
    c = a.copy()
    c.add(b)
    assert as_int(c) == want
    assert np.array_equal(c.count, a.count + b.count)
    # the add is associative: (a + b) + d == a + (b + d) bit for bit, unlike doubles
    d = _random_sums(rng, span=2**30)
    x, y = a.copy(), b.copy()
    x.add(b); x.add(d)
    y.add(d); a2 = a.copy(); a2.add(y)
    assert x.digest() == a2.digest()


def test_film_sums_errors():
    sc = small_cornell_box(8, 8)
    s = hg.Session(sc)
    with pytest.raises(SceneError, match="film sums are 4x4"):
        s.set_film_sums(FilmSums.zeros(4, 4))
    bad = FilmSums.zeros(8, 8)
    bad.sum_lo = bad.sum_lo.astype(np.int64)
    with pytest.raises(HybridGIError, match="'sum_lo' must be uint64"):
        s.set_film_sums(bad)
    mixed = FilmSums.zeros(8, 8)
    mixed.count[0, 0] = 3
    with pytest.raises(SceneError, match="different sample counts"):
        s.set_film_sums(mixed)
    with pytest.raises(HybridGIError, match="does not fit"):
        FilmSums.zeros(8, 8).add(FilmSums.zeros(4, 4), 6, 0)
    for crop in [(0, 0, 9, 8), (-1, 0, 2, 2), (0, 0, 0, 3), "tile", (0.5, 0, 2, 2)]:
        with pytest.raises(SceneError, match="crop must be"):
            s.render_pass(1, crop=crop)
    with pytest.raises(SceneError, match="sample_offset"):
        s.render_pass(4, sample_offset=2**32 - 2)
