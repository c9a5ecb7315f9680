"""OpenVDB (.vdb) grids read through OpenVDB's own Python module (`pyopenvdb`, or `openvdb` from
OpenVDB 11 on). Standalone on purpose: `volume_files` always runs this file in a process of its own
(`python3 _openvdb_read.py IN.vdb OUT.npz [GRID]`), with Debian's python3 (its python3-openvdb is built
for NumPy 1.x, which a NumPy 2 environment cannot import), under an address-space cap (`limit_memory`) and a
CPU-time budget (`limit_cpu`), so a damaged file that makes OpenVDB allocate without bound, spin, or crash,
ends only that process. It
imports nothing from hybridgi and only needs numpy and the OpenVDB module.

`read(path, grid)` returns a dict: the file's grids (name, value type, class), and for the chosen
grid (by name; else the only grid; else one named 'density') its float32 values (x, y, z) over the
active voxel box, the box, the index-to-world affine (from Transform.indexToWorld of the origin and
the unit vectors; refused unless the transform is linear), the background and the class. Value
types other than float/double are reported, not read (the caller names them in its error)."""
import json
import os
import sys

if sys.path and os.path.abspath(sys.path[0] or ".") == os.path.dirname(os.path.abspath(__file__)):
    del sys.path[0]  # run as a script: this folder's modules (image.py, files.py) must shadow nothing

import numpy as np  # noqa: E402

try:  # noqa: E402
    import pyopenvdb as vdb
except ImportError:  # OpenVDB >= 11 names its module openvdb
    import openvdb as vdb

READABLE = ("float", "double")


def read(path, grid=None):
    metas = vdb.readAllGridMetadata(str(path))
    listed = [{"name": m.name, "type": m.valueTypeName, "class": str(m.gridClass)} for m in metas]
    out = {"grids": listed}
    names = [g["name"] for g in listed]
    if grid is None:
        grid = names[0] if len(names) == 1 else ("density" if "density" in names else None)
        if grid is None:
            out["error"] = "choose"
            return out
    if grid not in names:
        out["error"] = "missing"
        out["wanted"] = grid
        return out
    info = listed[names.index(grid)]
    out["chosen"] = info
    if info["type"] not in READABLE:
        out["error"] = "type"
        return out
    g = vdb.read(str(path), grid)
    t = g.transform
    if not t.isLinear:
        out["error"] = "transform"
        out["transform"] = t.typeName
        return out
    lo, hi = g.evalActiveVoxelBoundingBox()
    if g.activeVoxelCount() == 0:
        out["error"] = "empty"
        return out
    lo, hi = np.array(lo, np.int64), np.array(hi, np.int64)
    a = np.zeros(tuple(int(n) for n in hi - lo + 1), np.float32)
    g.copyToArray(a, ijk=tuple(int(x) for x in lo))  # a[i, j, k] = value at lo + (i, j, k)
    o = np.array(t.indexToWorld((0.0, 0.0, 0.0)), np.float64)
    m = np.eye(4)
    m[:3, 3] = o
    for axis in range(3):
        e = [0.0, 0.0, 0.0]
        e[axis] = 1.0
        m[:3, axis] = np.array(t.indexToWorld(tuple(e)), np.float64) - o
    out.update(values=a, box=np.stack([lo, hi]), index_to_world=m, background=float(g.background),
               vclass=str(g.gridClass))
    return out


def limit_memory(path):
    """A cut or corrupt file makes OpenVDB 10 allocate what its garbage sizes say, for minutes: an
    address-space budget of 2 GiB + 64 x the file (at most half the RAM) makes that a quick MemoryError."""
    import resource
    ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    lim = int(min(ram // 2, (2 << 30) + 64 * os.path.getsize(path)))
    resource.setrlimit(resource.RLIMIT_AS, (lim, lim))


def limit_cpu(seconds):
    """Some damaged files keep OpenVDB 10 busy in its C++ for long (fuzzing found a 10.5 KB one that took 19 s of
    CPU, 42 s on a loaded machine, to fail): past `seconds` of CPU time (the caller's budget for the file's size)
    the kernel ends this process with SIGXCPU, which the caller reports. CPU time, not wall time, so a busy
    machine does not cut a good read short."""
    import resource
    resource.setrlimit(resource.RLIMIT_CPU, (int(seconds), int(seconds) + 5))  # then SIGKILL


def read_reported(path, grid=None):
    """read(), with a failure as {"error": "read", "message": ...}, which the caller names the file in."""
    try:
        return read(path, grid)
    except BaseException as e:  # MemoryError under limit_memory's cap, RuntimeError/KeyError/... from OpenVDB
        return {"error": "read", "message": f"{type(e).__name__}: {e}"}


def save(r, dst):
    """What the caller reads back (volume_files._vdb_output): DST.error holding the message of a failed
    read (plain text only: a bad file can leave OpenVDB's module in a broken state), else DST (.npz) with
    the arrays and the rest of `r` as JSON."""
    if r.get("error") == "read":
        with open(dst + ".error", "w") as f:
            f.write(r["message"])
        return
    arrays = {k: r.pop(k) for k in ("values", "box", "index_to_world") if k in r}
    np.savez(dst, meta=np.array(json.dumps(r)), **arrays)


def main(argv):
    src, dst = argv[1], argv[2]
    grid = argv[3] if len(argv) > 3 else None
    limit_memory(src)
    limit_cpu(float(os.environ.get("HYBRIDGI_OPENVDB_CPU_S", "60")))  # volume_files sets it per file
    save(read_reported(src, grid), dst)


if __name__ == "__main__":
    main(sys.argv)
