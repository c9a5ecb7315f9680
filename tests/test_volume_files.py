"""Volume file readers (codecs/volume_files.py, docs/media.md "Volume files"): every format round-trips
values and geometry (voxel centres under to_world against the library's own affine/transform), a
medium from a file equals the same medium from an array (bit-identical records and image), JSON paths
resolve against the scene file, and bad files are clear errors naming the file and the problem.
Files are written here with each library's own writer (pynrrd, nibabel, Warp's save_to_nvdb, OpenVDB's
write through Debian's python3-openvdb); the one shipped file is tests/data/volumes/torus.nvdb (Apache-2.0,
SOURCE.md there). Reading is host-only (no device), except the one render that uses the device fixture."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.codecs.mitsuba_vol import write_vol
from hybridgi.codecs.volume_files import OPENVDB_PYTHON, VolumeFile, openvdb_available, read_volume
from hybridgi.errors import SceneError
from hybridgi.math.transform import rotate, scale, translate
from hybridgi.scene import shapes
from hybridgi.scene.media import Medium, pack_media

TORUS = Path(__file__).parent / "data/volumes/torus.nvdb"
RNG = np.random.default_rng(17)
GRID = (RNG.random((5, 6, 7)) + 0.25).astype(np.float32)  # (z, y, x), all > 0 (all active in a VDB)
# an anisotropic, rotated, shifted index-to-world affine (voxel centres at integer indices)
INDEX_TO_WORLD = translate([1.0, -2.0, 0.5]) @ rotate([1, 2, 3], 30.0) @ scale([0.5, 0.25, 2.0])


def centres(vf: VolumeFile, idx_zyx) -> np.ndarray:
    """World positions of voxel centres (k, j, i) under vf.to_world: ((i, j, k) + 0.5) / n."""
    n = np.array(vf.values.shape[:3][::-1], np.float64)
    u = (np.asarray(idx_zyx, np.float64)[:, ::-1] + 0.5) / n
    return (vf.to_world @ np.c_[u, np.ones(len(u))].T).T[:, :3]


def some_voxels(shape):
    return np.stack([RNG.integers(0, n, 20) for n in shape[:3]], axis=1)


def apply(m, ijk):
    return (np.asarray(m) @ np.c_[np.asarray(ijk, np.float64), np.ones(len(ijk))].T).T[:, :3]


def test_centre_check_rejects_a_half_voxel_shift(tmp_path):
    # negative control of the geometry checks below: corner-based indexing (no -0.5) is caught
    vf = read_volume(_write_nrrd(tmp_path / "c.nrrd"))
    idx = some_voxels(vf.values.shape)
    good = apply(INDEX_TO_WORLD, idx[:, ::-1])
    np.testing.assert_allclose(centres(vf, idx), good, atol=1e-9)
    n = np.array(vf.values.shape[:3][::-1])
    wrong = vf.to_world @ translate(-0.5 / n)  # voxel corners instead of centres
    assert not np.allclose(apply(wrong, (idx[:, ::-1] + 0.5) / n), good, atol=1e-3)


# ---------------------------------------------------------------------------------------- NRRD
def _write_nrrd(path, data=GRID, m=INDEX_TO_WORLD, **header):
    import nrrd
    h = {"space": "right-anterior-superior", "space directions": m[:3, :3].T, "space origin": m[:3, 3]}
    h.update(header)
    nrrd.write(str(path), data, h, index_order="C")
    return path


def test_nrrd_round_trips_values_and_geometry(tmp_path):
    import nrrd
    p = _write_nrrd(tmp_path / "g.nrrd")
    vf = read_volume(p)
    assert vf.values.dtype == np.float32 and vf.values.shape == GRID.shape and vf.format == "nrrd"
    np.testing.assert_array_equal(vf.values, GRID)
    assert vf.value_range == (float(GRID.min()), float(GRID.max())) and vf.dtype == "float"
    h = nrrd.read_header(str(p))  # the library's own geometry: origin + sum of index * direction
    idx = some_voxels(GRID.shape)
    want = np.asarray(h["space origin"]) + idx[:, ::-1] @ np.asarray(h["space directions"])
    np.testing.assert_allclose(centres(vf, idx), want, atol=1e-9)
    nhdr = read_volume(_write_nrrd(tmp_path / "d.nhdr"))  # a detached header and its data file
    assert np.array_equal(nhdr.values, GRID) and np.array_equal(nhdr.to_world, vf.to_world)


def test_nrrd_channels_and_spacings(tmp_path):
    import nrrd
    rgb = RNG.random((4, 5, 6, 3)).astype(np.float32)  # file order: c fastest, then x, y, z
    nrrd.write(str(tmp_path / "c.nrrd"), rgb, {"kinds": ["domain", "domain", "domain", "vector"][::-1],
                                               "spacings": [np.nan, 2.0, 3.0, 4.0]}, index_order="C")
    vf = read_volume(tmp_path / "c.nrrd")
    np.testing.assert_array_equal(vf.values, rgb)
    np.testing.assert_allclose(np.diag(vf.to_world)[:3], np.array([2.0, 3.0, 4.0]) * [6, 5, 4])
    with pytest.raises(SceneError, match=r"c\.nrrd: 3 channel\(s\) per voxel .*expected 1"):
        read_volume(tmp_path / "c.nrrd", channels=(1,))


def test_nrrd_grid_gives_the_same_medium_as_the_array(tmp_path, device):
    """Bit-identical MediumRecords and grids, and the same image, from NRRD and from the array with the
    equivalent to_world; a file whose origin is 1% of a voxel off changes the record (negative control)."""
    user = translate([0.0, 0.0, -1.0])
    n = GRID.shape[::-1]
    a = Medium("heterogeneous", density=GRID, sigma_t=3.0,
               to_world=user @ INDEX_TO_WORLD @ translate([-0.5] * 3) @ scale(n))
    b = Medium("heterogeneous", density=str(_write_nrrd(tmp_path / "g.nrrd")), sigma_t=3.0, to_world=user)
    (ra, da), (rb, db) = pack_media([a]), pack_media([b])
    assert ra.tobytes() == rb.tobytes() and np.asarray(da).tobytes() == np.asarray(db).tobytes()
    shifted = INDEX_TO_WORLD @ translate([0.01, 0.0, 0.0])
    c = Medium("heterogeneous", density=str(_write_nrrd(tmp_path / "s.nrrd", m=shifted)), sigma_t=3.0, to_world=user)
    assert pack_media([c])[0].tobytes() != ra.tobytes()

    def image(m):
        root = hg.Node("root")
        root.add_child(hg.Node("box", kernel=shapes.cube(), transform=translate([1, -2, -1]) @ scale(4.0),
                               material=hg.Material("b", type="bsdf", components=[{"type": "null"}]), interior=m))
        root.add_child(hg.Node("env", kernel=hg.ConstantLightKernel(1.0)))
        cam = hg.Camera.look_at([1, -2, 12], [1, -2, 0], [0, 1, 0], fov=30, width=12, height=12)
        s = hg.Session(hg.Scene(root, camera=cam, integrator=hg.Integrator(type="volpath")), seed=3, device=device)
        s.render_pass(4)
        return s.image()
    ia = image(a)
    assert ia.tobytes() == image(b).tobytes() and ia.std() > 0


def test_json_scene_grid_paths_resolve_against_the_scene_file(tmp_path):
    (tmp_path / "vol").mkdir()
    _write_nrrd(tmp_path / "vol" / "g.nrrd")
    d = {"version": 1, "camera": {"width": 4, "height": 4}, "integrator": {"type": "volpath"},
         "media": {"smoke": {"type": "heterogeneous", "density": {"file": "vol/g.nrrd"}, "sigma_t": 2.0},
                   "smoke2": {"type": "heterogeneous", "density": "vol/g.nrrd"}},
         "materials": {"b": {"type": "bsdf", "components": [{"type": "null"}]}},
         "kernels": {"ball": {"type": "sphere", "radius": 2.0}},
         "nodes": [{"name": "ball", "kernel": "ball", "material": "b", "interior": "smoke"},
                   {"name": "ball2", "kernel": "ball", "material": "b", "interior": "smoke2"}]}
    (tmp_path / "s.json").write_text(json.dumps(d))
    sc = hg.load_file(tmp_path / "s.json")
    p = sc.find("ball").interior.params
    np.testing.assert_array_equal(p["density"][..., 0], GRID)
    np.testing.assert_allclose(p["to_world"], INDEX_TO_WORLD @ translate([-0.5] * 3) @ scale(GRID.shape[::-1]))
    d["media"]["smoke"]["density"] = {"file": "vol/nothere.nrrd"}
    (tmp_path / "s.json").write_text(json.dumps(d))
    with pytest.raises(SceneError, match=r"\$\.media\.smoke: .*density: .*nothere\.nrrd: volume file not found"):
        hg.load_file(tmp_path / "s.json")


# ---------------------------------------------------------------------------------------- NIfTI
def test_nifti_round_trips_values_and_geometry(tmp_path):
    import nibabel
    ijk = np.ascontiguousarray(np.transpose(GRID, (2, 1, 0)))  # NIfTI arrays are (i, j, k)
    img = nibabel.Nifti1Image(ijk, INDEX_TO_WORLD)
    nibabel.save(img, tmp_path / "g.nii.gz")
    vf = read_volume(tmp_path / "g.nii.gz")
    np.testing.assert_array_equal(vf.values, GRID)
    back = nibabel.load(tmp_path / "g.nii.gz")
    idx = some_voxels(GRID.shape)
    np.testing.assert_allclose(centres(vf, idx), nibabel.affines.apply_affine(back.affine, idx[:, ::-1]), atol=1e-5)
    assert vf.dtype == "float32" and vf.extra["sform_code"] > 0


# ---------------------------------------------------------------------------------------- NanoVDB
def test_nanovdb_fog_volume_round_trips_through_warp(tmp_path):
    pytest.importorskip("warp")
    from hybridgi.codecs._nanovdb_warp import from_dense
    lo = np.array([3, -4, 5])
    vol = from_dense(GRID, lo, INDEX_TO_WORLD)  # Warp's builder; then Warp's own writer
    vol.save_to_nvdb(str(tmp_path / "g.nvdb"), codec="zip")
    vf = read_volume(tmp_path / "g.nvdb")
    # Warp activates whole 8^3 leaves: the active box pads the array with the background (0)
    box = np.array(vf.extra["index_box"])
    o = lo - box[0]
    nz, ny, nx = GRID.shape
    np.testing.assert_array_equal(vf.values[o[2]:o[2] + nz, o[1]:o[1] + ny, o[0]:o[0] + nx], GRID)
    assert vf.values.sum() == GRID.sum(dtype=np.float32) and vf.dtype == "float"
    info = vol.get_grid_info()  # Warp's own transform (float32): world = M ijk + t
    m = np.eye(4)
    m[:3, :3] = np.array(info.transform_matrix, np.float64).reshape(3, 3)
    m[:3, 3] = np.array(info.translation, np.float64)
    idx = some_voxels(vf.values.shape)
    np.testing.assert_allclose(centres(vf, idx), apply(m, box[0] + idx[:, ::-1]), atol=1e-5)
    np.testing.assert_allclose(centres(vf, idx), apply(INDEX_TO_WORLD, box[0] + idx[:, ::-1]), atol=1e-5)


def test_nanovdb_level_set_is_refused_or_converted():
    pytest.importorskip("warp")
    with pytest.raises(SceneError, match=r"torus\.nvdb: grid 'surface' is a level set .*level_set='density'"):
        read_volume(TORUS)
    vf = read_volume(TORUS, level_set="density")
    assert vf.values.shape == (21, 11, 21) and vf.grid_class == "LevelSet" and vf.extra["index_box"] == [[-10, -5, -10], [10, 5, 10]]
    # SOURCE.md: voxel size 0.1, a rotated Map with translation (1, 2, 3); index (0, 0, 0) is the box centre
    np.testing.assert_allclose(centres(vf, [[10, 5, 10]]), [[1.0, 2.0, 3.0]], atol=1e-6)
    v = vf.values
    assert set(np.unique(v[(v > 0) & (v < 1)]).round(6)) and v.min() == 0 and v.max() == 1
    assert v[10, 5, 10] == 0.0  # the torus's hole
    assert np.all(v[[0, -1]] == 0) and np.all(v[:, [0, -1]] == 0) and np.all(v[:, :, [0, -1]] == 0)  # the band's edge
    m = Medium("heterogeneous", density={"file": str(TORUS), "level_set": "density"})
    np.testing.assert_array_equal(m.params["density"][..., 0], v)


def test_nanovdb_unsupported_grid_types(tmp_path):
    wp = pytest.importorskip("warp")
    tile = wp.array(np.zeros((1, 3), np.int32), dtype=wp.vec3i, device="cpu")
    for f, bg, t in (("vec.nvdb", wp.vec3f(0.0, 0.0, 0.0), "Vec3f"), ("int.nvdb", wp.int32(0), "Int32")):
        wp.Volume.allocate_by_tiles(tile, voxel_size=1.0, bg_value=bg, device="cpu").save_to_nvdb(str(tmp_path / f))
        with pytest.raises(SceneError, match=rf"{f}: grid '.*' has type {t} .*supported: Float"):
            read_volume(tmp_path / f)


# ---------------------------------------------------------------------------------------- OpenVDB
needs_openvdb = pytest.mark.skipif(not openvdb_available(), reason="OpenVDB's Python module (Debian python3-openvdb) "
                                   "is not installed")


def _openvdb(script: str, tmp_path, **arrays):
    """Run OpenVDB's own Python module (in-process if importable, else Debian's python3) on `script`,
    which sees numpy as np, the module as vdb, `arrays` loaded from an .npz and `tmp` (a str path)."""
    np.savez(tmp_path / "in.npz", **arrays)
    code = ("import numpy as np\ntry:\n import pyopenvdb as vdb\nexcept ImportError:\n import openvdb as vdb\n"
            f"tmp = {str(tmp_path)!r}\nA = dict(np.load(tmp + '/in.npz'))\n" + textwrap.dedent(script))
    try:
        import pyopenvdb  # noqa: F401
        exe = sys.executable
    except ImportError:
        exe = OPENVDB_PYTHON
    subprocess.run([exe, "-c", code], check=True)


@needs_openvdb
def test_openvdb_round_trips_values_and_geometry(tmp_path):
    _openvdb("""
        g = vdb.FloatGrid(background=0.0)
        g.copyFromArray(np.ascontiguousarray(np.transpose(A["grid"], (2, 1, 0))), ijk=(3, -4, 5), tolerance=0)
        g.name = "density"; g.gridClass = vdb.GridClass.FOG_VOLUME
        g.transform = vdb.createLinearTransform(A["m"].T)  # OpenVDB's matrices act on row vectors
        v = vdb.Vec3SGrid(); v.name = "velocity"; v.copyFromArray(np.ones((2, 2, 2, 3), np.float32))
        vdb.write(tmp + "/g.vdb", grids=[g, v])
        np.save(tmp + "/w.npy", np.array([g.transform.indexToWorld(tuple(float(x) for x in p)) for p in A["ijk"]]))
    """, tmp_path, grid=GRID, m=INDEX_TO_WORLD, ijk=np.array([3, -4, 5]) + some_voxels(GRID.shape)[:, ::-1])
    vf = read_volume(tmp_path / "g.vdb")  # two grids: 'density' is the default
    np.testing.assert_array_equal(vf.values, GRID)
    assert vf.name == "density" and vf.grid_class == "fog volume" and vf.extra["index_box"][0] == [3, -4, 5]
    ijk = np.load(tmp_path / "in.npz")["ijk"]
    np.testing.assert_allclose(centres(vf, (ijk - [3, -4, 5])[:, ::-1]), np.load(tmp_path / "w.npy"), atol=1e-9)
    with pytest.raises(SceneError, match=r"g\.vdb: grid 'velocity' has value type vec3s .*supported: float"):
        read_volume(tmp_path / "g.vdb", grid="velocity")
    with pytest.raises(SceneError, match=r"g\.vdb: no grid named 'smoke' .*'density' \(float"):
        read_volume(tmp_path / "g.vdb", grid="smoke")


@needs_openvdb
def test_openvdb_level_set_and_unsupported_grids(tmp_path):
    _openvdb("""
        s = vdb.createLevelSetSphere(radius=1.0, center=(0, 0, 0), voxelSize=0.1, halfWidth=3.0)
        s.name = "sphere"
        b = vdb.BoolGrid(); b.name = "mask"; b.copyFromArray(np.ones((2, 2, 2), bool))
        v = vdb.Vec3SGrid(); v.name = "vel"; v.copyFromArray(np.ones((2, 2, 2, 3), np.float32))
        vdb.write(tmp + "/s.vdb", grids=[s]); vdb.write(tmp + "/b.vdb", grids=[b]); vdb.write(tmp + "/two.vdb", grids=[b, v])
    """, tmp_path)
    with pytest.raises(SceneError, match=r"s\.vdb: grid 'sphere' is a level set .*level_set='density'"):
        read_volume(tmp_path / "s.vdb")
    vf = read_volume(tmp_path / "s.vdb", level_set="density")
    c = np.array(vf.values.shape) // 2
    assert vf.values[tuple(c)] == 1.0 and vf.values[0, 0, 0] == 0.0
    inside = vf.values.sum() * np.prod(np.linalg.norm(vf.to_world[:3, :3], axis=0) / vf.values.shape[::-1])
    assert abs(inside - 4 / 3 * np.pi) < 0.05 * 4 / 3 * np.pi  # the sphere's volume
    with pytest.raises(SceneError, match=r"b\.vdb: grid 'mask' has value type bool"):
        read_volume(tmp_path / "b.vdb")
    with pytest.raises(SceneError, match=r"two\.vdb: the OpenVDB file holds 2 grids \('mask' \(bool.*'vel' \(vec3s.*grid=NAME"):
        read_volume(tmp_path / "two.vdb")


REGRESSIONS = Path(__file__).resolve().parent / "fuzz" / "regressions"


@needs_openvdb
def test_openvdb_reader_runs_in_its_capped_process_even_where_it_imports(tmp_path):
    """Found by fuzzing (tests/fuzz, volume_vdb): this 5.5 KB file makes OpenVDB 10 allocate what its damaged
    sizes say. In process (as hybridgi read .vdb where the interpreter itself imports OpenVDB: Debian's python3)
    it grew past 8 GB in 10 minutes; the reader's own process caps its address space. Now the reader always runs
    in that process: under Debian's python3 (which imports OpenVDB), this process stays small and the file is a
    one-line error. The test caps the interpreter at 3 GiB, so before the fix it failed on its peak RSS (about
    3 GiB) instead of eating the machine."""
    f = REGRESSIONS / "volume_vdb-unbounded-alloc.vdb"
    code = textwrap.dedent(f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, resource.getrlimit(resource.RLIMIT_AS)[1]))
        from hybridgi.codecs.volume_files import read_volume
        from hybridgi.errors import SceneError
        try:
            read_volume({str(f)!r})
            print("READ")
        except SceneError as e:
            print("ERR", e)
        # this process's own peak RSS: VmHWM, not getrusage's ru_maxrss, which Linux carries over fork and
        # exec (the pytest worker's peak when it forked us: 1.4 GB after a large-image test in one run)
        print("RSS_KB", next(int(ln.split()[1]) for ln in open("/proc/self/status") if ln.startswith("VmHWM:")))
    """)
    src = str(Path(hg.__file__).resolve().parent.parent)
    r = subprocess.run([OPENVDB_PYTHON, "-c", code], capture_output=True, text=True, timeout=300,
                       env={"PYTHONPATH": src, "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"})
    lines = r.stdout.splitlines()
    assert r.returncode == 0 and len(lines) == 2, (r.returncode, r.stdout, r.stderr[-2000:])
    assert lines[0].startswith("ERR ") and "volume_vdb-unbounded-alloc.vdb: not a readable OpenVDB file" in lines[0]
    assert int(lines[1].split()[1]) < (1 << 20), lines  # KiB: under 1 GiB (about 100 MB: the interpreter)


@needs_openvdb
def test_openvdb_crashing_inside_its_reader_is_a_one_line_error():
    """Debian's OpenVDB 10 keeps its assertions: damaged files abort it (found by fuzzing). That ends only the
    reader's process, and the error names the signal (and the library's message, where it printed one). The
    second file corrupts the heap: glibc aborts, or the reader segfaults first, from run to run."""
    import re
    for name, signals in (("volume_vdb-abort-delayed-load-mask.vdb", "SIGABRT: .*DelayedLoadMetadata.*Assertion"),
                          ("volume_vdb-crash-leaf-buffer.vdb", "SIG(ABRT|SEGV)")):
        with pytest.raises(SceneError) as e:
            read_volume(REGRESSIONS / name)
        msg = str(e.value)
        assert "\n" not in msg and f"{name}: not a readable OpenVDB file (OpenVDB's reader, " in msg, msg
        assert re.search(f"was killed by signal {signals}", msg), msg


@needs_openvdb
def test_openvdb_reader_has_a_cpu_time_budget(monkeypatch):
    """Found by fuzzing: this 10.5 KB file keeps OpenVDB 10 busy for 19 s of CPU (42 s on the loaded machine)
    before it fails. The reader's process has a CPU-time budget for the file's size (5 s + 1 s per 16 MiB); past
    it, a one-line error saying so. Here the budget is cut to 1 s so the test is quick (and still far below what
    the file takes)."""
    import time
    import hybridgi.codecs.volume_files as vfm
    monkeypatch.setattr(vfm, "OPENVDB_CPU_BASE_S", 1.0)
    t0 = time.monotonic()
    with pytest.raises(SceneError) as e:
        read_volume(REGRESSIONS / "volume_vdb-cpu-spin.vdb")
    msg = str(e.value)
    assert "volume_vdb-cpu-spin.vdb: not a readable OpenVDB file (OpenVDB's reader, " in msg, msg
    assert "used up its 1 s of CPU time for a file of this size" in msg, msg
    assert time.monotonic() - t0 < 60
    assert vfm.openvdb_cpu_seconds(64 << 20) == 1.0 + 4.0  # the budget grows with the file (1 s per 16 MiB)
    # the control: a good file reads within the same 1 s
    vdb = Path(__file__).resolve().parent / "fuzz" / "corpus" / "volume_vdb" / "float.vdb"
    assert read_volume(vdb).values.shape == (4, 3, 2)  # (z, y, x) of the ramp written as (x, y, z) = (2, 3, 4)


# ---------------------------------------------------------------------------------------- .vol, NumPy, raw
def test_vol_npy_npz_raw_round_trip(tmp_path):
    box = ((-1.0, 0.0, 2.0), (1.0, 0.5, 3.0))
    write_vol(tmp_path / "g.vol", GRID, box)
    vf = read_volume(tmp_path / "g.vol")
    np.testing.assert_array_equal(vf.values, GRID)
    np.testing.assert_array_equal(vf.to_world, translate(box[0]) @ scale(np.subtract(box[1], box[0])))
    np.save(tmp_path / "g.npy", GRID)
    assert np.array_equal(read_volume(tmp_path / "g.npy").values, GRID)
    np.savez(tmp_path / "g.npz", values=GRID, to_world=INDEX_TO_WORLD)
    vf = read_volume(tmp_path / "g.npz")
    assert np.array_equal(vf.values, GRID) and np.array_equal(vf.to_world, INDEX_TO_WORLD)
    u8 = (GRID * 100).astype(np.uint8)
    (tmp_path / "head").write_bytes(u8.tobytes())  # raw samples, x fastest (as the CT head of the DVR data)
    vf = read_volume(tmp_path / "head", shape=GRID.shape[::-1], dtype="uint8")
    assert np.array_equal(vf.values, u8) and vf.dtype == "uint8" and vf.value_range == (u8.min(), u8.max())
    (tmp_path / "b.raw").write_bytes(GRID.astype(">u2").tobytes())
    assert np.array_equal(read_volume(tmp_path / "b.raw", shape=GRID.shape[::-1], dtype="uint16", endian="big").values,
                          GRID.astype(np.uint16))


def test_vol_medium_is_unchanged():
    """A .vol density fills its box exactly as before (translate(lo) scale(hi - lo), then the user's to_world)."""
    import tempfile
    d = Path(tempfile.mkdtemp())
    box = ((-1.0, 0.0, 2.0), (1.0, 0.5, 3.0))
    write_vol(d / "g.vol", GRID, box)
    user = rotate([0, 1, 0], 20.0)
    a = Medium("heterogeneous", density=str(d / "g.vol"), to_world=user)
    b = Medium("heterogeneous", density=GRID, to_world=user @ translate(box[0]) @ scale(np.subtract(box[1], box[0])))
    assert pack_media([a])[0].tobytes() == pack_media([b])[0].tobytes()


# ---------------------------------------------------------------------------------------- bad files
def _truncate(p: Path, keep=0.6):
    b = p.read_bytes()
    p.write_bytes(b[:int(len(b) * keep)])
    return p


def test_truncated_files_are_clear_errors(tmp_path):
    import nibabel
    import nrrd
    nrrd.write(str(tmp_path / "t.nrrd"), GRID, {"encoding": "raw"}, index_order="C")
    nibabel.save(nibabel.Nifti1Image(GRID, np.eye(4)), tmp_path / "t.nii")
    write_vol(tmp_path / "t.vol", GRID)
    np.save(tmp_path / "t.npy", GRID)
    cases = [("t.nrrd", "cannot read NRRD"), ("t.nii", "cannot read NIfTI"), ("t.vol", r"\.vol data: .*truncated"),
             ("t.npy", "not a readable .npy file")]
    try:
        from hybridgi.codecs._nanovdb_warp import from_dense
        from_dense(np.ones((4, 4, 4))).save_to_nvdb(str(tmp_path / "t.nvdb"))
        cases.append(("t.nvdb", r"not a readable NanoVDB file .*truncated"))
    except ImportError:
        pass
    for name, msg in cases:
        read_volume(tmp_path / name)  # whole: fine
        _truncate(tmp_path / name)
        with pytest.raises(SceneError, match=rf"t\.{name[2:]}: {msg}"):
            read_volume(tmp_path / name)
    (tmp_path / "h").write_bytes(bytes(100))
    with pytest.raises(SceneError, match=r"h: size mismatch: 5 x 5 x 5 uint8 samples need 125 bytes, the file has 100 \(truncated\?\)"):
        read_volume(tmp_path / "h", shape=(5, 5, 5), dtype="uint8")


@needs_openvdb
def test_truncated_vdb_is_a_clear_error(tmp_path):
    _openvdb("""
        g = vdb.FloatGrid(); g.copyFromArray(np.ones((8, 8, 8), np.float32)); g.name = "d"
        vdb.write(tmp + "/t.vdb", grids=[g])
    """, tmp_path)
    _truncate(tmp_path / "t.vdb")
    with pytest.raises(SceneError, match=r"t\.vdb: not a readable OpenVDB file"):
        read_volume(tmp_path / "t.vdb")


def test_wrong_dimensions_are_clear_errors(tmp_path):
    import nibabel
    import nrrd
    np.save(tmp_path / "flat.npy", np.ones((4, 5)))
    nrrd.write(str(tmp_path / "flat.nrrd"), np.ones((4, 5), np.float32))
    np.save(tmp_path / "two.npy", np.ones((3, 3, 3, 2)))
    nibabel.save(nibabel.Nifti1Image(np.ones((3, 3, 3, 2), np.float32), np.eye(4)), tmp_path / "two.nii.gz")
    nibabel.save(nibabel.Nifti1Image(np.ones((3, 3, 3, 2, 2), np.float32), np.eye(4)), tmp_path / "five.nii.gz")
    for f, msg in [("flat.npy", r"expected a 3-D grid .*got 2-D data of shape \(4, 5\)"),
                   ("flat.nrrd", r"expected 3 spatial axes .*2-D data"),
                   ("two.npy", r"2 channel\(s\) per voxel \(shape \(3, 3, 3, 2\)\); expected 1 or 3"),
                   ("two.nii.gz", r"2 channel\(s\) per voxel"),
                   ("five.nii.gz", r"expected a 3-D NIfTI image .*shape \(3, 3, 3, 2, 2\)")]:
        with pytest.raises(SceneError, match=rf"{f}: {msg}"):
            read_volume(tmp_path / f)


def test_nan_and_negative_densities_are_clear_errors(tmp_path):
    bad = GRID.copy()
    bad[1, 2, 3] = np.nan
    _write_nrrd(tmp_path / "nan.nrrd", bad)
    np.save(tmp_path / "inf.npy", np.where(GRID > 1.0, np.inf, GRID))
    with pytest.raises(SceneError, match=r"nan\.nrrd: 1 value\(s\) are NaN or infinite, the first at \(z, y, x\) = \(1, 2, 3\)"):
        read_volume(tmp_path / "nan.nrrd")
    with pytest.raises(SceneError, match=r"inf\.npy: \d+ value\(s\) are NaN or infinite"):
        Medium("heterogeneous", density=str(tmp_path / "inf.npy"))
    neg = GRID - 0.5  # a CT-like signed scan reads fine, but is no density
    _write_nrrd(tmp_path / "neg.nrrd", neg)
    assert read_volume(tmp_path / "neg.nrrd").value_range[0] < 0
    with pytest.raises(SceneError, match=r"heterogeneous medium 'm': density: .*neg\.nrrd: values must be >= 0, got "
                                         r"-0\.\d+ at \(z, y, x, c\) = .* negative value"):
        Medium("heterogeneous", name="m", density=str(tmp_path / "neg.nrrd"))
    _write_nrrd(tmp_path / "alb.nrrd", GRID * 4)
    with pytest.raises(SceneError, match=r"albedo grid values must be in \[0, 1\]"):
        Medium("heterogeneous", density=str(tmp_path / "alb.nrrd"), albedo=str(tmp_path / "alb.nrrd"))


def test_missing_and_unsupported_files_are_clear_errors(tmp_path):
    for ext in (".vol", ".nrrd", ".nhdr", ".nii", ".nii.gz", ".nvdb", ".vdb", ".npy", ".npz"):
        with pytest.raises(SceneError, match=rf"gone{ext.replace('.', '[.]')}: volume file not found"):
            read_volume(tmp_path / f"gone{ext}")
    with pytest.raises(SceneError, match=r"gone\.raw: volume file not found"):
        read_volume(tmp_path / "gone.raw", shape=(2, 2, 2), dtype="uint8")
    (tmp_path / "g.tiff").write_bytes(b"II*\0")
    with pytest.raises(SceneError, match=r"g\.tiff: unsupported volume file extension '\.tiff' \(expected one of \.vol, "):
        read_volume(tmp_path / "g.tiff")
    with pytest.raises(SceneError, match=r"g\.raw: raw samples need shape and dtype"):
        read_volume(tmp_path / "g.raw")
    with pytest.raises(SceneError, match=r"density: a grid file is given as \{'file': path\}"):
        Medium("heterogeneous", density={"path": "x.nrrd"})
    with pytest.raises(SceneError, match=r"level_set must be None .* or 'density', got 'sdf'"):
        read_volume(TORUS, level_set="sdf")


def test_albedo_grid_must_share_the_density_files_placement(tmp_path):
    _write_nrrd(tmp_path / "d.nrrd")
    _write_nrrd(tmp_path / "a.nrrd", GRID / GRID.max())
    _write_nrrd(tmp_path / "off.nrrd", GRID / GRID.max(), m=INDEX_TO_WORLD @ translate([1.0, 0, 0]))
    m = Medium("heterogeneous", density=str(tmp_path / "d.nrrd"), albedo=str(tmp_path / "a.nrrd"))
    assert m.params["albedo_grid"].shape == GRID.shape + (3,)
    with pytest.raises(SceneError, match=r"albedo: .*off\.nrrd: the grid's placement .* differs from the density's"):
        Medium("heterogeneous", density=str(tmp_path / "d.nrrd"), albedo=str(tmp_path / "off.nrrd"))


def test_missing_readers_name_what_to_install(tmp_path, monkeypatch):
    import hybridgi.codecs.volume_files as vfm
    import hybridgi.codecs
    monkeypatch.setitem(sys.modules, "hybridgi.codecs._nanovdb_warp", None)  # as if Warp were not installed
    monkeypatch.delattr(hybridgi.codecs, "_nanovdb_warp", raising=False)
    with pytest.raises(SceneError, match=r"torus\.nvdb: reading NanoVDB \.nvdb files needs NVIDIA Warp \(pip install warp-lang"):
        read_volume(TORUS)
    (tmp_path / "g.vdb").write_bytes(b"\x20BD\x0b")
    monkeypatch.setattr(vfm, "OPENVDB_PYTHON", str(tmp_path / "no-python"))
    vfm._openvdb_interpreter.cache_clear()
    try:
        with pytest.raises(SceneError, match=r"g\.vdb: reading OpenVDB \.vdb files needs OpenVDB's Python module: on "
                                             r"Debian 12 'apt install python3-openvdb'"):
            read_volume(tmp_path / "g.vdb")
    finally:
        vfm._openvdb_interpreter.cache_clear()
