"""Shape translators: `fn(b, obj, u, in_group) -> Node` (in_group: inside a shapegroup).

A surface (a mesh or an analytic shape) is written as `@surface("type") def f(b, obj, u, flip) ->
(kernel, base name)`: `surface` reads `to_world` and `flip_normals` before it and the shape's bsdf
and area emitter after it, and makes the node. Mitsuba's rules: uvs get v -> 1 - v when
`flip_tex_coords` (default true for OBJ, false for PLY); OBJ materials (mtllib/usemtl) are ignored;
`flip_normals` reverses the winding and the normals; meshes without normals get smooth ones unless
`face_normals`; a shape without a bsdf gets Mitsuba's default: diffuse, reflectance 0.5, or 0 (black)
when the shape emits (Mitsuba 3's Shape constructor).
"""
from __future__ import annotations

import warnings

import numpy as np

from ...errors import SceneError, SceneWarning
from ...scene.graph import MeshKernel, Node
from .registry import UnsupportedError, translator


def surface(type_: str):
    """Register a kernel function `f(b, obj, u, flip) -> (kernel, base name)` as the translator of the
    shape `type_`: the node gets the shape's to_world, bsdf and area emitter."""
    def register(kernel_fn):
        @translator("shape", type_)
        def shape(b, obj, u, in_group):
            to_world = b.checked_transform(obj, u.transform("to_world"))
            kernel, base = kernel_fn(b, obj, u, u.bool("flip_normals", False))
            material = b.default_material
            bsdfs = u.objects("bsdf")
            if len(bsdfs) > 1:
                raise SceneError(f"{bsdfs[1].loc}: {obj.what()}: a shape takes one bsdf (the first is at "
                                 f"{bsdfs[0].loc})")
            if bsdfs:
                try:
                    material = b.material(bsdfs[0])
                except UnsupportedError as e:
                    b.soft(e, "the shape gets the default material (diffuse, reflectance 0.5)")
            emitter = None
            ems = u.objects("emitter")
            if len(ems) > 1:
                raise SceneError(f"{ems[1].loc}: {obj.what()}: a shape takes one emitter (the first is at "
                                 f"{ems[0].loc})")
            if ems:
                e = ems[0]
                if e.type != "area":
                    raise SceneError(f"{e.loc}: {e.what()}: a shape can only carry an 'area' emitter")
                b.attached.add(id(e))
                try:
                    if in_group:
                        raise UnsupportedError(f"{e.loc}: {e.what()}: an emitter inside a shapegroup is not "
                                               f"supported (Mitsuba does not instance emitters either)")
                    emitter = b.area_emitter(e)
                except UnsupportedError as ex:
                    b.soft(ex, "the shape does not emit light")
            media = {}
            for side in ("interior", "exterior"):  # the shape's medium interface (docs/media.md)
                try:
                    media[side] = u.medium(side)
                except UnsupportedError as e:
                    u.used.add(side)
                    b.soft(e, f"the shape has no {side} medium")
            for o in u.objects("sensor"):
                b.soft(UnsupportedError(f"{o.loc}: {obj.what()}: a nested {o.what()} is not supported"), "ignored")
            u.done()
            if emitter is not None and not bsdfs:  # Mitsuba: an emitting shape's default diffuse is black
                material = b.emitter_material
            return b.guard(obj, Node, b.unique(base), kernel, to_world, material, emitter, **media)
        return kernel_fn
    return register


# ---- meshes
def _mesh(b, obj, u, flip_normals: bool, face_normals: bool):
    """An obj, ply or serialized file as a MeshKernel (one per file and options), and its base name."""
    t = obj.type
    fp = obj.props.get("filename")
    fn = u.string("filename", None)
    if fn is None:
        raise SceneError(f"{obj.loc}: {obj.what()}: missing <string name=\"filename\" value=\"...\"/>")
    index = u.int("shape_index", 0) if t == "serialized" else 0
    flip_tex = u.bool("flip_tex_coords", t == "obj") if t != "serialized" else False
    path = b.find_file(fn, fp.x)
    ext = {"obj": ".obj", "ply": ".ply", "serialized": ".serialized"}[t]
    if path.suffix.lower() != ext and t != "serialized":
        b.warn(f"{fp.x.loc}: {obj.what()}: file '{fn}' does not end in {ext}; reading it as {t.upper()}")
    key = (t, str(path), index, flip_normals, face_normals, flip_tex)
    base = obj.id or (path.stem if t != "serialized" else f"{path.stem}-{index}")
    if key in b.kernels:
        return b.kernels[key], base
    try:
        if t == "obj":
            from ...io.obj import load_obj
            with warnings.catch_warnings():  # Mitsuba ignores mtllib: a missing MTL is no news here
                warnings.simplefilter("ignore", SceneWarning)
                k = load_obj(path)
        elif t == "ply":
            from ...io.ply import load_ply
            k = load_ply(path)
        else:
            from ...io.serialized import load_serialized
            if index < 0:
                raise SceneError(f"shape_index must be >= 0, got {index}")
            k = load_serialized(path, index)
            face_normals = face_normals or k.face_normals
    except SceneError as e:
        msg = str(e)
    else:
        msg = None
    if msg is not None:
        raise SceneError(f"{obj.loc}: {obj.what()}: {msg}")
    if flip_tex != (t == "obj") and k.uvs is not None:  # io.obj already flips v, as Mitsuba's default
        k.uvs = np.ascontiguousarray(np.stack([k.uvs[:, 0], 1.0 - k.uvs[:, 1]], axis=1), dtype=np.float32)
    if face_normals:
        k.normals = None
    elif k.normals is None:
        k.compute_vertex_normals()
    if flip_normals:
        k.indices = np.ascontiguousarray(k.indices[:, ::-1])
        if k.normals is not None:
            k.normals = -k.normals
    b.kernels[key] = k
    return k, base


@surface("obj")
def obj_file(b, obj, u, flip):
    return _mesh(b, obj, u, flip, u.bool("face_normals", False))


@surface("ply")
def ply_file(b, obj, u, flip):
    return _mesh(b, obj, u, flip, u.bool("face_normals", False))


@surface("serialized")
def serialized_file(b, obj, u, flip):
    return _mesh(b, obj, u, flip, u.bool("face_normals", False))


@surface("cube")
def cube(b, obj, u, flip):
    """Mitsuba's cube mesh (scene/shapes.py), one kernel shared by all cubes."""
    u.bool("face_normals", False)
    key = ("cube", flip)
    if key not in b.kernels:
        from ...scene import shapes
        k = shapes.cube()
        if flip:
            k = MeshKernel(k.positions, k.indices[:, ::-1], normals=-k.normals, uvs=k.uvs,
                           source="<cube, flip_normals>")
        b.kernels[key] = k
    return b.kernels[key], obj.id or "cube"


# ---- analytic shapes (scene/analytic/): to_world stays on the node, as in Mitsuba
def _analytic(b, obj, flip, cls, *args):
    key = ("analytic", cls, *args, flip)
    if key not in b.kernels:
        b.kernels[key] = b.guard(obj, cls, *args, flip_normals=flip)
    return b.kernels[key], obj.id or obj.type


@surface("sphere")
def sphere(b, obj, u, flip):
    from ...scene.analytic.sphere import SphereKernel
    c = u.point("center")
    return _analytic(b, obj, flip, SphereKernel, tuple(c) if c is not None else (0.0, 0.0, 0.0),
                     u.float("radius", 1.0))


@surface("cylinder")
def cylinder(b, obj, u, flip):
    from ...scene.analytic.cylinder import CylinderKernel
    p0, p1 = u.point("p0"), u.point("p1")
    return _analytic(b, obj, flip, CylinderKernel, tuple(p0) if p0 is not None else (0.0, 0.0, 0.0),
                     tuple(p1) if p1 is not None else (0.0, 0.0, 1.0), u.float("radius", 1.0))


@surface("disk")
def disk(b, obj, u, flip):
    from ...scene.analytic.disk import DiskKernel
    return _analytic(b, obj, flip, DiskKernel)


@surface("rectangle")
def rectangle(b, obj, u, flip):
    from ...scene.analytic.rectangle import RectangleKernel
    return _analytic(b, obj, flip, RectangleKernel)



@surface("sdfgrid")
def sdfgrid(b, obj, u, flip):
    """Mitsuba's SDF grid: the level set 0 of the trilinear interpolant of a one-channel .vol grid whose
    sample (i, j, k) sits at (i, j, k) / (res - 1), so the grid spans [0, 1]^3 before to_world (the
    file's bounding box is ignored, as in Mitsuba), as an IsosurfaceKernel (per-cell exact cubic, as
    Mitsuba's). Negative inside: the normal points towards positive values."""
    from ...codecs.mitsuba_vol import load_vol
    from ...scene.analytic.isosurface import IsosurfaceKernel
    fp = obj.props.get("filename")
    fn = u.string("filename", None)
    if fn is None:
        raise SceneError(f"{obj.loc}: {obj.what()}: missing <string name=\"filename\" value=\"...\"/> (a .vol grid)")
    normals = u.string("normals", "smooth")
    if normals not in ("smooth", "analytic"):
        raise SceneError(f"{obj.props['normals'].x.loc}: {obj.what()}: normals must be 'smooth' or 'analytic', "
                         f"got '{normals}'")
    u.bool("watertight", True)  # Mitsuba's hint for its own bounding boxes; the surface is the same
    if normals == "smooth":
        b.warn(f"{obj.loc}: {obj.what()}: hybridgi shades an sdfgrid with the interpolant's gradient (Mitsuba's "
               f"'analytic' normals); Mitsuba's default 'smooth' normals blend the neighbouring cells' gradients, "
               f"which differs slightly across cells")
    path = b.find_file(fn, fp.x)
    key = ("sdfgrid", str(path), flip)
    if key not in b.kernels:
        grid, _ = b.guard(obj, load_vol, path)
        nz, ny, nx, ch = grid.shape
        if ch != 1:
            raise SceneError(f"{obj.loc}: {obj.what()}: {path}: the grid has {ch} channels; an sdfgrid takes 1")
        if min(nx, ny, nz) < 2:
            raise SceneError(f"{obj.loc}: {obj.what()}: {path}: the grid is {nx} x {ny} x {nz}; expected at least "
                             f"2 samples along each axis")
        spacing = (1.0 / (nx - 1), 1.0 / (ny - 1), 1.0 / (nz - 1))
        b.kernels[key] = b.guard(obj, IsosurfaceKernel, grid[..., 0], 0.0, spacing=spacing, flip_normals=not flip,
                                 source=str(path))
    return b.kernels[key], obj.id or path.stem

# ---- instancing
@translator("shape", "shapegroup")
def shapegroup(b, obj, u):
    """The template nodes of a shapegroup (b.shapegroup caches them; never a node of its own)."""
    templates = []
    for name, p in obj.props.items():
        if p.kind in ("object", "ref") and b.resolve(p).tag == "shape":
            u.used.add(name)
            n = b.shape_node(b.resolve(p), in_group=True)
            if n is not None:
                templates.append(n)
    return templates


@translator("shape", "instance")
def instance(b, obj, u, in_group):
    """A node with its own transform whose children are new nodes on the shapegroup's kernels."""
    if in_group:
        raise UnsupportedError(f"{obj.loc}: {obj.what()}: an instance inside a shapegroup (nested "
                               f"instancing) is not supported")
    to_world = b.checked_transform(obj, u.transform("to_world"))
    groups = u.objects("shape")
    if len(groups) != 1 or groups[0].type != "shapegroup":
        raise SceneError(f"{obj.loc}: {obj.what()}: expected exactly one <ref id=\"...\"/> to a shapegroup, "
                         f"got {', '.join(g.what() for g in groups) or 'none'}")
    u.done()
    g = groups[0]
    try:
        templates = b.shapegroup(g)
    except UnsupportedError as e:
        b.soft(e, "the instance is empty")
        templates = []
    name = b.unique(obj.id or f"instance-{g.id}")
    children = [Node(f"{name}/{t.name}", t.kernel, t.transform, t.material) for t in templates]
    return b.guard(obj, Node, name, None, to_world, None, None, children)
