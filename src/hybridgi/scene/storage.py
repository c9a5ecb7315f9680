"""Storages: the scene graph serialized into flat typed arrays (paper §3.1.1).

Every storage implements the paper's interface, keyed by node:

- ``add_node``    records the node; allocates nothing.
- ``delete_node`` removes the node, freeing its space if it had any.
- ``allocate``    reserves space for the node's kernel data; writes nothing.
- ``write``       fills that space, applying the node's attributes (world
                  transform, material, emitter).
- ``free``        releases the space but keeps the node.

Each node referencing a kernel gets its own space holding world-space data,
so one kernel instanced by several nodes is flattened once per node (pointer-
free data for the GPU). The arrays are NumPy and go to the core without copies.
"""
from __future__ import annotations

import warnings

import numpy as np

from ..errors import SceneError, SceneWarning
from ..math.transform import apply_linear
from .analytic import ShapeKernel
from .bxdfs.base import CHANNELS
from .graph import Material, MeshKernel, Node, Scene
from .lights import LightKernel, light_record, new_light_record
from .lights.envmap import EnvmapKernel

FREED = np.uint32(0xFFFFFFFF)  # tri_material of a freed triangle slot: the BVH skips it

_layouts = None


def _dtype(size: int, fields, base: int = 0) -> np.dtype:
    return np.dtype({"names": [f[0] for f in fields],
                     "formats": [f[2] if f[3] == 1 else (f[2], (f[3],)) for f in fields],
                     "offsets": [base + f[1] for f in fields], "itemsize": size})


def record_dtypes() -> dict:
    """NumPy dtypes of the core's records, built from the layouts the core reports. Lights have
    one dtype per type besides the generic LightRecord (header + raw payload words):
    "light_payloads"[name] is the type's payload (lights/<name>.h, offsets within the payload) and
    "light_records"[name] the whole record seen through it (header fields + payload fields)."""
    global _layouts
    if _layouts is None:
        from .._core import record_layouts  # not `from .. import _core`: import-linter reads that as the facade
        raw = record_layouts()
        # name -> tag of each closed set: generated from the C++ types' HG_REGISTER lines
        _layouts = {k: dict(raw[k]) for k in ("constants", "components", "shapes", "lights", "integrators")}
        for name in ("MaterialRecord", "ComponentRecord", "TextureRecord", "LightRecord", "ShapeRecord", "MediumRecord"):
            _layouts[name] = _dtype(*raw[name])
        size, head = raw["LightRecord"]
        at = {f[0]: f[1] for f in head}["payload"]
        head = [f for f in head if f[0] != "payload"]
        _layouts["light_payloads"] = {n: _dtype(*p) for n, p in raw["light_payloads"].items()}
        _layouts["light_records"] = {n: _dtype(size, head + [(f[0], at + f[1], f[2], f[3]) for f in p[1]])
                                     for n, p in raw["light_payloads"].items()}
    return _layouts


def light_view(records: np.ndarray, name: str) -> np.ndarray:
    """Light records (LightRecord dtype) seen through the payload of light type `name` (the
    core's name: "area", "sky", ...); only meaningful for the records of that type."""
    return records.view(record_dtypes()["light_records"][name])


class RangePool:
    """Growable array columns with first-fit allocation of contiguous ranges.

    Rows written since the last `take_dirty` are recorded per column, so a device copy
    of the arrays can be updated by copying just those rows (render_cuda.cu)."""

    def __init__(self, columns: dict[str, tuple]):
        self._spec = columns  # name -> (dtype, trailing shape, fill value)
        self.capacity = 0
        self.cols = {k: np.zeros((0, *shape), dtype) for k, (dtype, shape, _) in columns.items()}
        self._free: list[tuple[int, int]] = []  # sorted (offset, count)
        self.end = 0  # high-water mark: everything beyond is unused
        self._dirty: dict[str, list[tuple[int, int]]] = {k: [] for k in columns}

    def mark(self, off: int, n: int, columns=None) -> None:
        """Rows [off, off + n) of `columns` (default: all) were written."""
        if n > 0:
            for k in (self._spec if columns is None else columns):
                self._dirty[k].append((off, off + n))

    def take_dirty(self) -> dict[str, np.ndarray]:
        """Per column, the merged [begin, end) row ranges written since the last call, as an
        (K, 2) uint64 array, clipped to `end`; then forgets them."""
        out = {}
        for k, rs in self._dirty.items():
            merged: list[list[int]] = []
            for b, e in sorted(rs):
                e = min(e, self.end)
                if b >= e:
                    continue
                if merged and b <= merged[-1][1]:
                    merged[-1][1] = max(merged[-1][1], e)
                else:
                    merged.append([b, e])
            out[k] = np.array(merged, np.uint64).reshape(-1, 2)
            self._dirty[k] = []
        return out

    def allocate(self, n: int) -> int:
        for i, (off, cnt) in enumerate(self._free):
            if cnt >= n:
                if cnt == n:
                    self._free.pop(i)
                else:
                    self._free[i] = (off + n, cnt - n)
                return off
        off = self.end
        if off + n > self.capacity:
            self._grow(max(off + n, 2 * self.capacity, 64))
        self.end = off + n
        return off

    def free(self, off: int, n: int) -> None:
        for k, (_, _, fill) in self._spec.items():
            self.cols[k][off:off + n] = fill
        self.mark(off, n)
        self._free.append((off, n))
        self._free.sort()
        merged: list[tuple[int, int]] = []
        for o, c in self._free:  # coalesce neighbours
            if merged and merged[-1][0] + merged[-1][1] == o:
                merged[-1] = (merged[-1][0], merged[-1][1] + c)
            else:
                merged.append((o, c))
        if merged and merged[-1][0] + merged[-1][1] == self.end:  # shrink the tail
            self.end = merged.pop()[0]
        self._free = merged

    def _grow(self, cap: int) -> None:
        for k, (dtype, shape, fill) in self._spec.items():
            a = np.full((cap, *shape), fill, dtype)
            a[:self.capacity] = self.cols[k]
            self.cols[k] = a
        self.capacity = cap

    def view(self, name: str) -> np.ndarray:
        return self.cols[name][:self.end]


class Storage:
    """The paper's storage interface (§3.1.1)."""

    def add_node(self, node: Node) -> None: raise NotImplementedError
    def delete_node(self, node: Node) -> None: raise NotImplementedError
    def allocate(self, node: Node) -> None: raise NotImplementedError
    def write(self, node: Node) -> None: raise NotImplementedError
    def free(self, node: Node) -> None: raise NotImplementedError


class MaterialStorage:
    """One MaterialRecord per distinct (Material object, medium interface) in use, and its
    components (weighted BxDF terms) in a second flat array. The medium interface (the node's
    interior and exterior media, docs/media.md) lives in the material record, so one Material
    shared by nodes with different media is split into one record per interface; the media in
    use are numbered in `media` (MediumRecords, packed by `pack_media`)."""

    def __init__(self):
        self._index: dict[tuple, int] = {}
        self._materials: list[Material | None] = []  # None: a freed record (no node uses it), reused first
        self._interfaces: list[tuple | None] = []  # per record: (interior, exterior) media indices, or None
        # Which records each node's last write used: records no node uses any more are freed by collect()
        # (SceneStorages.sync), so a long editing session that keeps assigning new Material objects does
        # not grow the arrays (and keep every old texture alive) forever.
        self._uses: dict[int, set[int]] = {}
        self._free: list[int] = []
        self.media: list = []  # Medium objects in index order
        self._media_index: dict[int, int] = {}
        self.default = Material("default", reflectance=(0.5, 0.5, 0.5))  # Mitsuba's default BSDF

    def medium_index(self, medium) -> int:
        """Index of a Medium in `media` (-1 for None: vacuum)."""
        if medium is None:
            return -1
        i = self._media_index.get(id(medium))
        if i is None:
            i = self._media_index[id(medium)] = len(self.media)
            self.media.append(medium)
        return i

    def index_of(self, m: Material | None, node: Node | None = None) -> int:
        """The record of material m on `node`'s surface: its own record when the node is a medium
        boundary (interior or exterior set), shared otherwise."""
        m = m if m is not None else self.default
        iface = None
        if node is not None and (node.interior is not None or node.exterior is not None):
            iface = (self.medium_index(node.interior), self.medium_index(node.exterior))
        key = (id(m), iface)
        i = self._index.get(key)
        if i is None:
            if self._free:
                i = self._free.pop()
                self._materials[i], self._interfaces[i] = m, iface
            else:
                i = len(self._materials)
                self._materials.append(m)
                self._interfaces.append(iface)
            self._index[key] = i
        if node is not None:
            self._uses.setdefault(id(node), set()).add(i)
        return i

    def release(self, node: Node) -> set[int]:
        """Forget the records `node` used (before it is rewritten or deleted); returns them."""
        return self._uses.pop(id(node), set())

    def restore(self, node: Node, used: set[int]) -> None:
        """Undo release() after a failed write: the node keeps its old records (and any new ones)."""
        self._uses.setdefault(id(node), set()).update(used)

    def collect(self, camera_medium=None) -> None:
        """Free the records that no node uses (their slots are reused by the next new materials; until
        then they hold the default material, which no triangle or shape references), then drop the media
        that no remaining record's interface (nor the camera) uses."""
        live = set().union(*self._uses.values())
        dead = [i for i, m in enumerate(self._materials) if m is not None and i not in live]
        if dead:
            gone = set(dead)
            for i in dead:
                self._materials[i], self._interfaces[i] = None, None
            self._index = {k: v for k, v in self._index.items() if v not in gone}
            self._free = sorted(set(self._free) | gone, reverse=True)  # lowest index reused first
        self._collect_media(camera_medium)

    def _collect_media(self, camera_medium) -> None:
        """Media indices live only in the interfaces (rebuilt into the records on every sync) and the
        camera's index (looked up on every sync), so unused media are dropped by renumbering the rest."""
        used = {j for f in self._interfaces if f is not None for j in f if j >= 0}
        cam = self._media_index.get(id(camera_medium)) if camera_medium is not None else None
        if cam is not None:
            used.add(cam)
        if len(used) == len(self.media):
            return
        order = [i for i in range(len(self.media)) if i in used]
        new = {old: k for k, old in enumerate(order)}
        remap = lambda f: None if f is None else tuple(new[j] if j >= 0 else -1 for j in f)
        self.media = [self.media[i] for i in order]
        self._media_index = {id(m): k for k, m in enumerate(self.media)}
        self._interfaces = [remap(f) for f in self._interfaces]
        self._index = {(mid, remap(f)): v for (mid, f), v in self._index.items()}

    def records(self, extra_textures=()) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(material records, component records, texture records, texels). Textures
        of lights (`extra_textures`) join the same array; their indices are left in
        `self.texture_index` (id(texture) -> index)."""
        lay = record_dtypes()
        c = lay["constants"]
        types = lay["components"]
        mats = [self.default if m is None else m for m in self._materials] or [self.default]
        rec = np.zeros(len(mats), lay["MaterialRecord"])
        n_comps = sum(len(m.components) for m in mats)
        flat = [cp for m in mats for cp in m.components]
        consts = [cp.spec.constants(cp.params) for cp in flat]  # textured parameters at their means
        side = [cp.spec.side_data(q, c) for cp, q in zip(flat, consts)]  # side data records (rough_plastic)
        # textured parameters (textured_params.h), then the weight factor's binding (slot 0, code bit BINDING_WEIGHT)
        binds = [[(slot + 8 * ch + (64 if sq else 0), tex, scale, off)
                  for slot, ch, sq, tex, scale, off in cp.spec.bindings(cp.params)] for cp in flat]
        for b, cp in zip(binds, flat):
            f = cp.weight_factor
            if f is not None:
                b.append((c["BINDING_WEIGHT"] + 8 * CHANNELS[f.channel] + (64 if f.square else 0), f.texture,
                          f.scale, f.offset))
        per = c["BINDINGS_PER_RECORD"]
        n_bind = sum(-(-len(b) // per) for b in binds)
        comps = np.zeros(n_comps + sum(len(d) for d in side) + n_bind, lay["ComponentRecord"])
        next_side = n_comps
        tex_index: dict[int, int] = {}
        textures: list = []

        def texture_id(t) -> int:
            if t is None:
                return -1
            if id(t) not in tex_index:
                tex_index[id(t)] = len(textures)
                textures.append(t)
            return tex_index[id(t)]

        k = 0
        for i, m in enumerate(mats):
            rec[i]["first_component"], rec[i]["num_components"] = k, len(m.components)
            aniso = any(cp.spec.anisotropic(cp.params) for cp in m.components)  # (a textured alpha_y of its own too)
            rec[i]["flags"] = (c["MATERIAL_TWO_SIDED"] if m.two_sided else 0) | \
                (c["MATERIAL_SELECT_BY_WEIGHT"] if m.selection == "weight" else 0) | \
                (c["MATERIAL_ANISOTROPIC"] if aniso else 0) | \
                (c["MATERIAL_FLIP_INVALID_NORMALS"] if getattr(m, "flip_invalid_normals", False) else 0) | \
                (c["MATERIAL_SHADOW_TERMINATOR"] if getattr(m, "shadow_terminator", False) else 0) | \
                (c["MATERIAL_NULL"] if all(cp.type == "null" for cp in m.components) else 0)
            iface = self._interfaces[i] if i < len(self._interfaces) else None
            rec[i]["medium_interior"], rec[i]["medium_exterior"] = iface if iface is not None else (-1, -1)
            if iface is not None:
                rec[i]["flags"] |= np.uint32(c["MATERIAL_MEDIUM_INTERFACE"])
            rec[i]["normal_map"] = texture_id(m.normal_map)
            rec[i]["bump_map"] = texture_id(m.bump_map)
            rec[i]["bump_scale"] = m.bump_scale
            rec[i]["alpha_map"] = texture_id(m.alpha)
            for comp in m.components:
                comps[k]["type"] = types[comp.type]
                comps[k]["weight"] = comp.weight
                comps[k]["p"] = comp.spec.pack(consts[k])
                comps[k]["flags"] = comp.spec.flags(consts[k], c)
                comps[k]["weight_texture"] = texture_id(comp.weight_texture)
                d = side[k]
                if len(d):  # after every material's components, in no material's range
                    comps[k]["data"] = next_side - k
                    for j, block in enumerate(d):
                        r = comps[next_side + j]
                        r["type"], r["flags"], r["p"], r["weight_texture"] = \
                            types[comp.type], c["COMPONENT_SIDE_DATA"], block, -1
                    next_side += len(d)
                if binds[k]:  # (code, texture, scale, offset) records, also in no material's range
                    nb = len(binds[k])
                    if nb - (comp.weight_factor is not None) > 0:  # parameter bindings: material_at's local copy
                        comps[k]["flags"] |= np.uint32(c["COMPONENT_TEXTURED_PARAMS"])
                    if comp.weight_factor is not None:
                        comps[k]["flags"] |= np.uint32(c["COMPONENT_WEIGHT_FACTOR"])
                    comps[k]["bindings"] = (next_side - k) | (nb << 16)
                    block = np.zeros(-(-nb // per) * 8, np.float32)
                    for j, (code, tex, scale, off) in enumerate(binds[k]):
                        block[4 * j:4 * j + 4] = (code, texture_id(tex), scale, off)
                    for j, rec8 in enumerate(block.reshape(-1, 8)):
                        r = comps[next_side + j]
                        r["type"], r["flags"], r["p"], r["weight_texture"] = \
                            types[comp.type], c["COMPONENT_SIDE_DATA"], rec8, -1
                    next_side += len(block) // 8
                k += 1
        for t in extra_textures:
            texture_id(t)
        self.texture_index = dict(tex_index)
        trec = np.zeros(len(textures), lay["TextureRecord"])
        offset = 0
        for j, t in enumerate(textures):
            h, w = t.texels.shape[:2]
            trec[j]["offset"], trec[j]["width"], trec[j]["height"] = offset, w, h
            trec[j]["filter"] = c["FILTER_BILINEAR"] if t.filter == "bilinear" else c["FILTER_NEAREST"]
            trec[j]["wrap"] = c["WRAP_REPEAT"] if t.wrap == "repeat" else c["WRAP_CLAMP"]
            trec[j]["scale"] = (*t.scale, 1.0)
            m = getattr(t, "uv_transform", None)
            if m is not None:  # stored minus the identity (textures/texture.h)
                trec[j]["uv_m"] = (m[0, 0] - 1.0, m[0, 1], m[0, 2], m[1, 0], m[1, 1] - 1.0, m[1, 2])
            offset += t.texels.size
        texels = np.concatenate([t.texels.ravel() for t in textures]) if textures else np.zeros(4, np.float32)
        return rec, comps, trec, texels


class MeshStorage(Storage):
    """World-space triangles of every mesh node: vertex and triangle ranges per node."""

    def __init__(self, materials: MaterialStorage):
        self.materials = materials
        self.vertices = RangePool({"positions": (np.float32, (3,), 0.0), "normals": (np.float32, (3,), 0.0),
                                   "uvs": (np.float32, (2,), 0.0)})
        self.triangles = RangePool({"indices": (np.uint32, (3,), 0), "material": (np.uint32, (), FREED),
                                    "light": (np.int32, (), -1)})
        self.ranges: dict[int, list | None] = {}  # id(node) -> [v_off, v_cnt, t_off, t_cnt] or None
        self.nodes: dict[int, Node] = {}
        self.any_normals = False
        self.any_uvs = False
        self.version = 0  # bumps on every change (the core rebuilds the BVH)

    def add_node(self, node):
        if not isinstance(node.kernel, MeshKernel):
            raise SceneError(f"node '{node.name}': MeshStorage takes mesh kernels only")
        if id(node) in self.ranges:
            raise SceneError(f"node '{node.name}' is already in the storage")
        self.ranges[id(node)] = None
        self.nodes[id(node)] = node

    def delete_node(self, node):
        if self.ranges.get(id(node)) is not None:
            self.free(node)
        self.ranges.pop(id(node), None)
        self.nodes.pop(id(node), None)

    def allocate(self, node):
        if self.ranges.get(id(node)) is not None:
            return
        k: MeshKernel = node.kernel
        v = self.vertices.allocate(k.num_vertices)
        t = self.triangles.allocate(k.num_triangles)
        self.ranges[id(node)] = [v, k.num_vertices, t, k.num_triangles]
        self.version += 1

    def free(self, node):
        r = self.ranges.get(id(node))
        if r is None:
            return
        self.vertices.free(r[0], r[1])
        self.triangles.free(r[2], r[3])
        self.ranges[id(node)] = None
        self.version += 1

    def write(self, node, tri_light: np.ndarray | None = None):
        r = self.ranges.get(id(node))
        if r is None:
            raise SceneError(f"node '{node.name}': write before allocate")
        k: MeshKernel = node.kernel
        v0, nv, t0, nt = r
        m = node.world_transform()
        p = apply_linear(m[:3, :3], k.positions) + m[:3, 3]
        self.vertices.cols["positions"][v0:v0 + nv] = p
        self.vertices.mark(v0, nv)
        self.triangles.mark(t0, nt)
        if k.normals is not None:
            # Normals transform by the inverse transpose; a zero row means "none".
            try:
                nm = np.linalg.inv(m[:3, :3]).T
            except np.linalg.LinAlgError:
                raise SceneError(f"node '{node.name}': transform is singular") from None
            n = apply_linear(nm, k.normals)
            ln = np.linalg.norm(n, axis=1, keepdims=True)
            self.vertices.cols["normals"][v0:v0 + nv] = np.where(ln > 0, n / np.maximum(ln, 1e-30), 0.0)
            self.any_normals = True
        if k.uvs is not None:
            self.vertices.cols["uvs"][v0:v0 + nv] = k.uvs
            self.any_uvs = True
        self.triangles.cols["indices"][t0:t0 + nt] = k.indices + np.uint32(v0)
        self.triangles.cols["material"][t0:t0 + nt] = self._face_materials(node)
        self.triangles.cols["light"][t0:t0 + nt] = -1 if tri_light is None else tri_light
        self.version += 1

    def _face_materials(self, node: Node) -> np.ndarray:
        k: MeshKernel = node.kernel
        node_mat = self.materials.index_of(node.effective_material(), node)
        if k.face_slots is None or node.material is not None or not k.slot_materials:
            return np.full(k.num_triangles, node_mat, np.uint32)
        # Faces keep the mesh file's own materials (OBJ usemtl) unless the node sets one.
        slot_ids = np.array([self.materials.index_of(k.slot_materials.get(name), node) if name in k.slot_materials
                             else node_mat for name in k.slot_names] + [node_mat], np.uint32)
        return slot_ids[np.where(k.face_slots >= 0, k.face_slots, len(k.slot_names))]

    def triangle_range(self, node: Node) -> tuple[int, int]:
        r = self.ranges[id(node)]
        return r[2], r[3]


class ShapeStorage(Storage):
    """One ShapeRecord per node with a non-triangle kernel (shapes/ in the core):
    the node's world transform composed with the kernel's object matrix, its
    material, and the kernel's parameters and float data."""

    def __init__(self, materials: MaterialStorage):
        self.materials = materials
        dt = record_dtypes()["ShapeRecord"]
        freed = np.zeros((), dt)
        freed["material"] = FREED
        self.records = RangePool({"rec": (dt, (), freed)})
        self.data = RangePool({"data": (np.float32, (), 0.0)})
        self.slots: dict[int, list | None] = {}  # id(node) -> [record slot, data offset, data count]
        self.nodes: dict[int, Node] = {}
        self.version = 0

    def add_node(self, node):
        if not isinstance(node.kernel, ShapeKernel):
            raise SceneError(f"node '{node.name}': ShapeStorage takes shape kernels only")
        self.slots[id(node)] = None
        self.nodes[id(node)] = node

    def delete_node(self, node):
        if self.slots.get(id(node)) is not None:
            self.free(node)
        self.slots.pop(id(node), None)
        self.nodes.pop(id(node), None)

    def allocate(self, node):
        if self.slots.get(id(node)) is not None:
            return
        n = len(node.kernel.data())
        self.slots[id(node)] = [self.records.allocate(1), self.data.allocate(n) if n else 0, n]
        self.version += 1

    def free(self, node):
        r = self.slots.get(id(node))
        if r is None:
            return
        self.records.free(r[0], 1)
        if r[2]:
            self.data.free(r[1], r[2])
        self.slots[id(node)] = None
        self.version += 1

    def write(self, node):
        r = self.slots.get(id(node))
        if r is None:
            raise SceneError(f"node '{node.name}': write before allocate")
        k: ShapeKernel = node.kernel
        data = np.asarray(k.data(), np.float32).reshape(-1)
        if len(data) != r[2]:  # the kernel's data changed size: move it
            if r[2]:
                self.data.free(r[1], r[2])
            r[1], r[2] = (self.data.allocate(len(data)) if len(data) else 0), len(data)
        m = node.world_transform() @ k.object_matrix()
        try:
            inv = np.linalg.inv(m)
        except np.linalg.LinAlgError:
            raise SceneError(f"node '{node.name}': transform of its {k.type_name} is singular") from None
        if not (np.all(np.isfinite(inv)) and abs(np.linalg.det(m[:3, :3])) > 1e-30):
            raise SceneError(f"node '{node.name}': transform of its {k.type_name} is singular")
        lay = record_dtypes()
        rec = np.zeros((), lay["ShapeRecord"])
        rec["type"] = lay["shapes"][k.core_type]
        rec["material"] = self.materials.index_of(node.effective_material(), node)
        rec["light"] = -1
        rec["flags"] = lay["constants"]["SHAPE_FLIP_NORMALS"] if k.flip_normals else 0
        rec["to_world"] = m[:3, :4].ravel()
        rec["to_object"] = inv[:3, :4].ravel()
        rec["p"] = np.asarray(k.params(), np.float32)
        rec["data_offset"], rec["data_count"] = r[1], r[2]
        self.records.cols["rec"][r[0]] = rec
        if r[2]:
            self.data.cols["data"][r[1]:r[1] + r[2]] = data
        self.version += 1

    def slot(self, node: Node) -> int:
        return self.slots[id(node)][0]


class LightStorage(Storage):
    """Light records: an area light per emitting mesh node (or per emitting MTL
    slot) or shape node, and a point light per point-light node."""

    def __init__(self, meshes: MeshStorage, shapes: "ShapeStorage | None" = None):
        self.meshes = meshes
        self.shapes = shapes
        self.nodes: dict[int, Node] = {}
        self.version = 0
        self.textured: list = []  # (record index, core light name, texture) of textured emitters (build())

    def add_node(self, node):
        self.nodes[id(node)] = node
        self.version += 1

    def delete_node(self, node):
        self.nodes.pop(id(node), None)
        self.version += 1

    # Lights are derived from node attributes and the mesh ranges; the records
    # are small, so allocate/write/free only mark the table for rebuilding.
    def allocate(self, node): self.version += 1
    def write(self, node): self.version += 1
    def free(self, node): self.version += 1

    def emission_groups(self, node: Node) -> list[tuple[np.ndarray, tuple, bool, object]]:
        """(face mask, radiance, two_sided, radiance texture or None) for each emitting part of a mesh node."""
        k = node.kernel
        if node.emitter is not None:
            e = node.emitter
            return [(np.ones(k.num_triangles, bool), e.radiance, e.two_sided, e.texture)]
        groups = []
        emis = getattr(k, "slot_emission", None) or {}
        if k.face_slots is not None and node.material is None:
            for si, name in enumerate(k.slot_names):
                rad = emis.get(name)
                if rad is not None and max(rad) > 0:
                    groups.append((k.face_slots == si, tuple(float(x) for x in rad), False, None))
        return groups

    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """Light records and the light_tris index array; also writes tri_light."""
        lay = record_dtypes()
        c = lay["constants"]
        recs, tris = [], []
        self.textured = []  # (record index, core light name, texture): radiance_texture is set by arrays()
        ntris = 0
        light_col = self.meshes.triangles.cols["light"]
        before = light_col[:self.meshes.triangles.end].copy()
        light_col[:self.meshes.triangles.end][light_col[:self.meshes.triangles.end] >= 0] = -1
        if self.shapes is not None:
            self.shapes.records.view("rec")["light"] = -1
        envs = [n.name for n in self.nodes.values() if getattr(n.kernel, "environment", False)]
        if len(envs) > 1:  # escaping rays see one environment (SceneView::env_light)
            raise SceneError(f"only one environment light (constant, envmap or sunsky) is supported; nodes "
                             f"{', '.join(repr(e) for e in envs)} are all environments")
        for node in self.nodes.values():
            if isinstance(node.kernel, LightKernel):
                recs.append(light_record(node, lay))
                continue
            if isinstance(node.kernel, ShapeKernel):
                if node.emitter is not None:
                    rec, r = new_light_record("shape", lay)
                    r["flags"] = c["LIGHT_TWO_SIDED"] if node.emitter.two_sided else 0
                    r["radiance"], r["radiance_texture"] = node.emitter.radiance, -1
                    if node.emitter.texture is not None:
                        self.textured.append((len(recs), "shape", node.emitter.texture))
                    slot = self.shapes.slot(node)
                    r["shape"] = slot
                    self.shapes.records.cols["rec"][slot]["light"] = len(recs)
                    recs.append(rec)
                continue
            t0, nt = self.meshes.triangle_range(node)
            for mask, rad, two_sided, tex in self.emission_groups(node):
                ids = (t0 + np.nonzero(mask)[0]).astype(np.uint32)
                if len(ids) == 0:
                    continue
                rec, r = new_light_record("area", lay)
                r["flags"] = c["LIGHT_TWO_SIDED"] if two_sided else 0
                r["tri_offset"], r["tri_count"] = ntris, len(ids)
                r["radiance"], r["radiance_texture"] = rad, -1
                if tex is not None:
                    self.textured.append((len(recs), "area", tex))
                light_col[ids] = len(recs)
                recs.append(rec)
                tris.append(ids)
                ntris += len(ids)
        rec = np.array(recs, lay["LightRecord"]) if recs else np.zeros(0, lay["LightRecord"])
        lt = np.concatenate(tris) if tris else np.zeros(0, np.uint32)
        changed = np.nonzero(before != light_col[:len(before)])[0]  # tri_light rows that now differ
        if len(changed):
            self.meshes.triangles.mark(int(changed[0]), int(changed[-1]) + 1 - int(changed[0]), ["light"])
        return rec, lt


class SceneStorages:
    """All storages of one scene, kept in sync with its graph.

    ``sync()`` adds and allocates new nodes, deletes removed ones and rewrites
    only the ranges of nodes whose transform or material changed.
    """

    def __init__(self, scene: Scene):
        self.scene = scene
        self.materials = MaterialStorage()
        self.meshes = MeshStorage(self.materials)
        self.shapes = ShapeStorage(self.materials)
        self.lights = LightStorage(self.meshes, self.shapes)
        self._members: dict[int, Node] = {}
        self.rewritten = 0  # nodes written by the last sync (for tests/stats)
        self._lights_built = -1
        self.sync()

    def _storages_for(self, node: Node) -> list[Storage]:
        out: list[Storage] = []
        if isinstance(node.kernel, MeshKernel):
            out.append(self.meshes)
            out.append(self.lights)  # may emit; LightStorage decides in build()
        elif isinstance(node.kernel, ShapeKernel):
            if node.emitter is not None and not node.kernel.area_sampling:
                # Unbiased, but found only by BSDF-sampled rays (no next-event estimation): say so once.
                warnings.warn(SceneWarning(
                    f"node '{node.name}': a {node.kernel.type_name} has no area sampling, so its light is found "
                    f"only by rays that hit it (no light sampling): expect more noise than from a mesh or "
                    f"sphere/disk/rectangle/cylinder emitter"), stacklevel=2)
            out.append(self.shapes)
            out.append(self.lights)
        elif isinstance(node.kernel, LightKernel):
            out.append(self.lights)
        elif node.kernel is not None:
            raise SceneError(f"node '{node.name}': unsupported kernel {type(node.kernel).__name__}")
        return out

    def sync(self) -> None:
        scene = self.scene
        scene.check()
        now = {id(n): n for n in scene.root.walk() if n.kernel is not None}
        dirty = scene.take_dirty()
        written = removed = 0
        for key in list(self._members):
            if key not in now:
                removed += 1
                for s in self._storages_for(self._members[key]):
                    s.delete_node(self._members[key])
                self.materials.release(self._members[key])
                del self._members[key]
        for key, node in now.items():
            fresh = key not in self._members
            if fresh:
                for s in self._storages_for(node):
                    s.add_node(node)
                    s.allocate(node)
                self._members[key] = node
            if fresh or key in dirty:
                used = self.materials.release(node)  # the write below names the materials it uses now
                try:
                    for s in self._storages_for(node):
                        s.write(node)
                except Exception:
                    self.materials.restore(node, used)
                    raise
                written += 1
        if written or removed:
            self.materials.collect(getattr(scene.camera, "medium", None))
        self.rewritten = written
        if self.lights.version != self._lights_built:  # light records derive from the written ranges
            self._light_recs, self._light_tris = self.lights.build()
            self._lights_built = self.lights.version

    @property
    def version(self) -> tuple:
        # (the camera's medium is in set_scene's arrays: changing it re-uploads them)
        return (self.meshes.version, self.shapes.version, self.lights.version,
                id(getattr(self.scene.camera, "medium", None)))

    def take_dirty_rows(self) -> dict[str, np.ndarray]:
        """Rows of the per-vertex and per-triangle arrays written since the last call, by the
        names of `arrays()`: (K, 2) uint64 [begin, end) ranges each."""
        v, t = self.meshes.vertices.take_dirty(), self.meshes.triangles.take_dirty()
        return {"positions": v["positions"], "normals": v["normals"], "uvs": v["uvs"], "indices": t["indices"],
                "tri_material": t["material"], "tri_light": t["light"]}

    def arrays(self) -> dict[str, np.ndarray]:
        """The flat arrays the core renders from (views, no copies)."""
        v, t = self.meshes.vertices, self.meshes.triangles
        env = [n.kernel.texture for n in self.lights.nodes.values() if isinstance(n.kernel, EnvmapKernel)]
        emit = [t for _, _, t in self.lights.textured]
        mats, comps, texs, texels = self.materials.records(extra_textures=env + emit)
        lights = self._light_recs
        if env or emit:  # envmaps and textured emitters point into the shared texture array
            lights = lights.copy()
            c = record_dtypes()["constants"]
            index = self.materials.texture_index
            for i in np.nonzero(lights["type"] == c["LIGHT_ENVMAP"])[0]:
                light_view(lights[i:i + 1], "envmap")["texture"] = index[id(env[0])]
            for i, name, tex in self.lights.textured:
                light_view(lights[i:i + 1], name)["radiance_texture"] = index[id(tex)]
        return {
            "positions": v.view("positions"),
            "normals": v.view("normals") if self.meshes.any_normals else None,
            "uvs": v.view("uvs") if self.meshes.any_uvs else None,
            "indices": t.view("indices"),
            "tri_material": t.view("material"),
            "tri_light": t.view("light"),
            "materials": mats,
            "components": comps,
            "textures": texs,
            "texels": texels,
            "lights": lights,
            "light_tris": self._light_tris,
            "shapes": self.shapes.records.view("rec"),
            "shape_data": self.shapes.data.view("data"),
            **self.media_arrays(),
        }

    def media_arrays(self) -> dict[str, np.ndarray]:
        """The media in use (on nodes and the camera): MediumRecords, their grids and the camera's
        medium index (-1: vacuum), as set_scene takes them (docs/media.md)."""
        from .media import pack_media
        cam = self.materials.medium_index(getattr(self.scene.camera, "medium", None))
        media = self.materials.media
        key = tuple(id(m) for m in media)
        if getattr(self, "_media_key", None) != key:  # packing grids is not free: once per set of media
            self._media_packed, self._media_key = pack_media(media), key
        recs, data = self._media_packed
        return {"media": recs, "media_data": data, "camera_medium": np.int32(cam)}


def emitters(arrays: dict) -> dict[str, int]:
    """What emits light in a scene's flat arrays (the ones `Session` renders from): the light records counted
    by the core's light type name (area, shape, point, spot, directional, constant, envmap, sky: the core's
    own table, so a new light type is counted without a change here), and 'medium' for the emissive media
    (MEDIUM_EMISSIVE). An empty dict: nothing emits, the image is black."""
    lay = record_dtypes()
    names = {v: k for k, v in lay["lights"].items()}
    out: dict[str, int] = {}
    lights = arrays.get("lights")
    if lights is not None and len(lights):
        for t in np.asarray(lights["type"]).tolist():
            out[names.get(t, str(t))] = out.get(names.get(t, str(t)), 0) + 1
    media = arrays.get("media")
    if media is not None and len(media):
        n = int(np.count_nonzero(np.asarray(media["flags"]) & lay["constants"]["MEDIUM_EMISSIVE"]))
        if n:
            out["medium"] = n
    return out


def scene_emitters(scene) -> dict[str, int]:
    """`emitters` of a Scene (through its storages, as a render builds them) or of a SerializedScene."""
    return emitters(SceneStorages(scene).arrays() if isinstance(scene, Scene) else scene.arrays())
