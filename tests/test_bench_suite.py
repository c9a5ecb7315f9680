"""bench/suite.py's own parts that can be checked without timings or third-party scenes: the ray file
(bench/raysets.py) round-trips and rejects damaged files, the 4x2 tile order is a permutation of
neighbours, the secondary rays' cosine sampler passes a chi-square test (and a 2-degree-off normal
fails it), and the table code prints scenes that were not found. No timings (issue #19's rule)."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))

import raysets  # noqa: E402
import suite  # noqa: E402
from chi2 import ChiSquareTest, SphericalDomain  # noqa: E402


def _sets(rng):
    o = rng.normal(size=(37, 3)).astype(np.float32)
    d = rng.normal(size=(37, 3)).astype(np.float32)
    d /= np.linalg.norm(d, axis=1)[:, None]
    return [raysets.RaySet("primary", o, d, np.inf, raysets.FLAG_COHERENT),
            raysets.RaySet("shadow", o[:5], d[:5], rng.random(5).astype(np.float32),
                           raysets.FLAG_COHERENT | raysets.FLAG_ANY),
            raysets.RaySet("empty", np.zeros((0, 3)), np.zeros((0, 3)), np.inf)]


def test_ray_file_round_trip(tmp_path, rng):
    pos = rng.random((11, 3)).astype(np.float32)
    idx = rng.integers(0, 11, (7, 3)).astype(np.uint32)
    sets = _sets(rng)
    f = tmp_path / "rays.bin"
    raysets.write_rays(f, pos, idx, sets)
    back = raysets.read_rays(f)
    np.testing.assert_array_equal(back.positions, pos)
    np.testing.assert_array_equal(back.indices, idx)
    assert [s.name for s in back.sets] == ["primary", "shadow", "empty"]
    for a, b in zip(sets, back.sets):
        assert a.flags == b.flags and a.query == b.query
        np.testing.assert_array_equal(a.origins, b.origins)
        np.testing.assert_array_equal(a.directions, b.directions)
        np.testing.assert_array_equal(a.tmax, b.tmax)
    assert back.sets[1].query == "any" and np.isinf(back.sets[0].tmax).all()
    # the size is the documented layout's: header, geometry, per set its header and 28 bytes a ray
    assert f.stat().st_size == 32 + 12 * 11 + 12 * 7 + 3 * 32 + 28 * (37 + 5)


def test_ray_file_rejects_damage(tmp_path, rng):
    f = tmp_path / "rays.bin"
    raysets.write_rays(f, rng.random((4, 3)), np.array([[0, 1, 2]]), _sets(rng))
    data = f.read_bytes()
    (tmp_path / "short.bin").write_bytes(data[:-4])
    with pytest.raises(ValueError, match="short.bin: file ends early"):
        raysets.read_rays(tmp_path / "short.bin")
    (tmp_path / "magic.bin").write_bytes(b"HGRAYS02" + data[8:])
    with pytest.raises(ValueError, match="not a HGRAYS01 ray file"):
        raysets.read_rays(tmp_path / "magic.bin")
    (tmp_path / "long.bin").write_bytes(data + b"\0")
    with pytest.raises(ValueError, match="1 bytes after the last ray set"):
        raysets.read_rays(tmp_path / "long.bin")
    with pytest.raises(ValueError, match="out of range"):
        raysets.write_rays(tmp_path / "bad.bin", rng.random((3, 3)), np.array([[0, 1, 3]]), [])
    with pytest.raises(ValueError, match="at most 16"):
        raysets.RaySet("a-name-longer-than-16", np.zeros((1, 3)), np.zeros((1, 3)), 1.0)


def test_tile_order():
    assert sorted(raysets.tile_order(10, 5)) == list(range(50))  # partial tiles at the edges
    w, h = 12, 6  # full tiles only (make_ray_sets rounds its resolution to them)
    order = raysets.tile_order(w, h)
    assert sorted(order) == list(range(w * h))
    y, x = np.divmod(order, w)
    # every group of 8 consecutive rays inside full tiles is one 4x2 block of pixels
    full = [g for g in range(0, w * h - 7, 8) if len({(a // 4, b // 2) for a, b in zip(x[g:g + 8], y[g:g + 8])}) == 1]
    assert len(full) == (w // 4) * (h // 2)
    assert not np.array_equal(order, np.arange(w * h))  # not row-major: the check above can fail


@pytest.mark.parametrize("tilt_deg, passes", [(0.0, True), (2.0, False)])
def test_cosine_sampler_chi2(tilt_deg, passes):
    """The second-bounce directions have density cos(theta)/pi about n; the negative control claims
    a normal 2 degrees off and must be rejected."""
    n = np.array([0.3, -0.5, 0.81])
    n /= np.linalg.norm(n)
    a = np.radians(tilt_deg)
    t = np.cross(n, [0.0, 0.0, 1.0])
    t /= np.linalg.norm(t)
    claimed = np.cos(a) * n + np.sin(a) * t  # Rodrigues' rotation of n about t (t is orthogonal to n)
    test = ChiSquareTest(SphericalDomain(),
                         lambda u: raysets.cosine_around(np.broadcast_to(n, (len(u), 3)), u),
                         lambda w: np.maximum(w @ claimed, 0.0) / np.pi,
                         sample_dim=2, sample_count=400_000, res=(32, 64), seed=3)
    r = test.run(significance=0.01)
    assert r.passed == passes, r.summary()


def test_table_with_missing_scenes():
    rows = [suite.Row("sponza", "Sponza (Crytek)", note="not found"),
            suite.Row("sibenik", "Sibenik", note="not found: /x/sibenik/sibenik.obj not found"),
            suite.Row("cbox", "Cornell box", found=True, triangles=24, primitives=30, build_ms=1.5, mrays=5.0,
                      embree_build_ms=(0.0123, 1234.5),
                      msamples=1.25, bytes_per_tri=100.0,
                      traversal={"primary": {"ours": 4.0, "ours_packet": 6.0, "query": "closest", "rays": 8, "hits": 0.5,
                                             "embree": {"high": {"single_mrays": 8.0, "packet8_mrays": 10.0,
                                                                 "hit_fraction": 0.5}}}})]
    table = suite.format_table(rows).splitlines()
    assert len(table) == 2 + 3
    ncol = table[0].count("|")
    assert all(line.count("|") == ncol for line in table)
    assert table[2].startswith("| Sponza (Crytek) (not found) | - |") and table[2].endswith("| 28–38 |")
    assert "Sibenik (not found: /x/sibenik/sibenik.obj not found)" in table[3] and table[3].endswith("| 40 |")
    cells = [c.strip() for c in table[4].split("|")[1:-1]]
    assert cells[1] == "24 + 6 analytic" and cells[2] == "1.5" and cells[4] == "5.00"
    assert cells[3] == "0.0123 / 1,234"
    assert cells[8] == "0.50 / 0.60"  # ours / Embree 1-ray, our packets / Embree 8-packets (like with like)
    assert cells[9] == "-" and cells[-2] == "-" and cells[-1] == "-"  # no secondary set, no GPU, no paper figure
    detail = suite.format_traversal(rows)
    assert "| Cornell box | primary | closest | 8 | 4.00 / 6.00 | - / - | 8.00 / 10.00 | 0.5000 / 0.5000 |" in detail


def test_scene_not_found(tmp_path):
    spec = next(s for s in suite.SPECS if s.key == "conference")
    with pytest.raises(FileNotFoundError, match="conference_331179_derived.obj not found"):
        suite.scene_path(spec, tmp_path, tmp_path)


def test_ply_writer_round_trip(tmp_path, rng):
    """The suite's PLY files (torus, Conference from its zip) read back through hybridgi's PLY loader."""
    from hybridgi.io.ply import load_ply
    pos = rng.random((9, 3)).astype(np.float32)
    idx = rng.integers(0, 9, (5, 3)).astype(np.uint32)
    suite.write_ply(tmp_path / "m.ply", pos, idx)
    k = load_ply(tmp_path / "m.ply")
    np.testing.assert_array_equal(k.positions, pos)
    np.testing.assert_array_equal(k.indices, idx)
