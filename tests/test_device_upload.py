"""Device copies are updated by copying only what changed: the storages record the rows they
write, the core turns them into byte ranges (the UploadPlan the CUDA upload follows). Runs on
every build: the plan is computed on the host; `mark_uploaded` stands in for a CUDA upload (on the
cuda backend the session's own uploads happen too, and the plans must be the same)."""
import numpy as np

import hybridgi as hg
from hybridgi._core import testing
from hybridgi.scene import shapes


def _session(scene, device):
    s = hg.Session(scene, device=device)
    testing.mark_uploaded(s._core)  # as after a successful upload: the device copy is current
    return s


def _covered(ranges, rows, row_bytes):
    """Every byte of `rows` lies in one of the copies."""
    for r in rows:
        b, e = r * row_bytes, (r + 1) * row_bytes
        if not any(o <= b and e <= o + n for o, n in ranges):
            return False
    return True


def test_a_moved_node_uploads_only_its_rows(device):
    scene = hg.cornell_box()
    s = _session(scene, device)
    box = scene.find("small-box")
    v0, nv, t0, nt = s._storages.meshes.ranges[id(box)]
    m = box.transform.copy()
    m[0, 3] += 0.1
    scene.set_transform(box, m)
    plan = s.upload_plan()
    assert plan["positions"] == [(12 * v0, 12 * nv)] and plan["normals"] == [(12 * v0, 12 * nv)]
    assert plan["indices"] == [(12 * t0, 12 * nt)] and plan["tri_material"] == [(4 * t0, 4 * nt)]
    for k in ("materials", "components", "textures", "texels", "lights", "light_tris"):
        assert plan[k] == [], k  # unchanged records are not sent again
    assert plan["bvh_nodes"][0] == "full" and plan["bvh_blocks"][0] == "full"  # rebuilt or refit: whole


def test_material_change_sends_the_records_and_the_nodes_rows(device):
    scene = hg.cornell_box()
    s = _session(scene, device)
    box = scene.find("large-box")
    _, _, t0, nt = s._storages.meshes.ranges[id(box)]
    scene.set_material(box, hg.Material("blue", reflectance=(0.1, 0.1, 0.8)))
    plan = s.upload_plan()
    assert plan["materials"][0] == "full" and plan["components"][0] == "full"
    assert plan["tri_material"] == [(4 * t0, 4 * nt)]


def test_growing_the_arrays_sends_them_whole_and_freed_rows_are_sent(device):
    scene = hg.cornell_box()
    s = _session(scene, device)
    scene.add_node(hg.Node("extra", kernel=shapes.cube(), transform=np.diag([0.1, 0.1, 0.1, 1.0])))
    plan = s.upload_plan()
    assert plan["positions"][0] == "full" and plan["indices"][0] == "full"
    testing.mark_uploaded(s._core)
    first = scene.find("small-box")
    _, _, t0, nt = s._storages.meshes.ranges[id(first)]
    scene.remove_node(first)  # not the last range: the arrays keep their size, the slots are freed
    plan = s.upload_plan()
    assert (4 * t0, 4 * nt) in plan["tri_material"]


def test_reported_rows_cover_every_changed_row(rng, device):
    """Random edits; every row whose bytes changed must be in the storages' ranges."""
    scene = hg.cornell_box()
    s = _session(scene, device)
    names = [n.name for n in scene.nodes() if n.kernel is not None and isinstance(n.kernel, hg.MeshKernel)]
    for step in range(6):
        before = {k: np.array(v, copy=True) for k, v in s._storages.arrays().items()
                  if k in ("positions", "normals", "indices", "tri_material", "tri_light")}
        node = scene.find(names[rng.integers(len(names))])
        m = node.transform.copy()
        m[:3, 3] += rng.normal(scale=0.01, size=3)
        scene.set_transform(node, m)
        if step % 2:
            scene.set_emitter(node, hg.AreaEmitter(radiance=(1, 1, 1)) if node.emitter is None else None)
        plan = s.upload_plan()
        after = s._storages.arrays()
        for k, row_bytes in (("positions", 12), ("normals", 12), ("indices", 12), ("tri_material", 4),
                             ("tri_light", 4)):
            if plan[k] and plan[k][0] == "full":
                continue
            a, b = before[k], after[k]
            assert a.shape == b.shape
            changed = np.nonzero(np.any((a != b).reshape(len(a), -1), axis=1))[0]
            assert _covered(plan[k], changed, row_bytes), (k, changed, plan[k])
        testing.mark_uploaded(s._core)


def test_device_failures_become_user_errors():
    from hybridgi.errors import DeviceMemoryError, HybridGIError
    from hybridgi.render import _device_error
    e = _device_error(RuntimeError("CUDA: cudaMalloc(positions, 12.0 MiB): out of memory (the GPU has 3.0 MiB free "
                                   "of 80000.0 MiB)"))
    assert isinstance(e, DeviceMemoryError) and isinstance(e, MemoryError) and "cudaMalloc(positions" in str(e)
    e = _device_error(RuntimeError("CUDA: cudaMemcpy(indices, 1.0 MiB to the device): an illegal memory access"))
    assert type(e) is HybridGIError
