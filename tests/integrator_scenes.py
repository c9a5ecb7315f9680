"""Scenes for the integrator tests, benchmark and reference script (tests/test_integrators.py,
bench/bench_integrators.py, scripts/make_whitted_references.py): built through the public API
or written as Mitsuba XML, meshes generated here (no data files needed)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

import hybridgi as hg
from hybridgi.scene import shapes


def sphere_mesh(center=(0.0, 0.0, 0.0), radius=1.0, rings=48, segments=96):
    """A UV sphere: positions, indices (outward winding) and smooth normals (exact sphere normals)."""
    th = np.linspace(0.0, np.pi, rings + 1)
    ph = np.linspace(0.0, 2.0 * np.pi, segments + 1)[:-1]
    t, p = np.meshgrid(th, ph, indexing="ij")
    n = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    idx = []
    for r in range(rings):
        for s in range(segments):
            a, b = r * segments + s, r * segments + (s + 1) % segments
            c, d = a + segments, b + segments
            if r > 0:
                idx.append([a, b, c])
            if r < rings - 1:
                idx.append([b, d, c])
    idx = np.array(idx, dtype=np.int64)
    pos = np.asarray(center, float) + radius * n
    # drop the duplicated pole vertices' unused copies is not needed: unused vertices are harmless
    return pos.astype(np.float32), idx, n.astype(np.float32)


def sphere_kernel(center, radius, rings=48, segments=96) -> hg.MeshKernel:
    p, i, n = sphere_mesh(center, radius, rings, segments)
    return hg.MeshKernel(p, i, normals=n, source="<sphere>")


def write_obj(path, positions, indices, normals) -> None:
    lines = [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in positions]
    lines += [f"vn {x:.7g} {y:.7g} {z:.7g}" for x, y, z in normals]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in indices]
    Path(path).write_text("\n".join(lines) + "\n")


def _tr(x=0.0, y=0.0, z=0.0):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def _rot(axis, deg):
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    m = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def _scale(x, y=None, z=None):
    return np.diag([x, x if y is None else y, x if z is None else z, 1.0])


def quad(name, to_world, material, emitter=None) -> hg.Node:
    return hg.Node(name, kernel=shapes.rectangle(), transform=to_world, material=material, emitter=emitter)


def caustic_scene(width=32, height=32, max_depth=8) -> hg.Scene:
    """A glass sphere (eta 1.5, 48 x 96 UV sphere) over a diffuse floor under a small area light
    facing down: the caustic under the sphere (paths light -> glass -> glass -> floor -> camera)."""
    root = hg.Node("root")
    white = hg.Material("floor", reflectance=0.7)
    glass = hg.Material("glass", type="bsdf", components=[hg.Component("dielectric", params={"eta": 1.5})])
    black = hg.Material("lamp", reflectance=0.0)
    root.add_child(quad("floor", _rot("x", -90) @ _scale(2.5), white))
    root.add_child(hg.Node("sphere", kernel=sphere_kernel((0.0, 0.55, 0.0), 0.5), material=glass))
    root.add_child(quad("light", _tr(0.0, 2.0, 0.0) @ _rot("x", 90) @ _scale(0.25), black,
                        hg.AreaEmitter(radiance=(60.0, 60.0, 60.0))))
    cam = hg.Camera.look_at([0.0, 2.2, 2.8], [0.0, 0.3, 0.0], [0.0, 1.0, 0.0], fov=38, width=width, height=height)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=max_depth), name="caustic")


def light_up_room(width=32, height=32, max_depth=6) -> hg.Scene:
    """The paper's Fig. 8 set-up: a closed white room whose area light faces the ceiling, so
    everything else is lit only indirectly (through the ceiling), with two boxes on the floor."""
    root = hg.Node("root")
    c = shapes.cube()
    room = hg.MeshKernel(c.positions, c.indices[:, ::-1], normals=-c.normals, source="<room>")
    root.add_child(hg.Node("room", kernel=room, material=hg.Material("walls", reflectance=0.75)))
    root.add_child(hg.Node("box1", kernel=shapes.cube(), transform=_tr(-0.4, -0.75, -0.3) @ _rot("y", 20) @ _scale(0.25),
                           material=hg.Material("orange", reflectance=(0.8, 0.45, 0.15))))
    root.add_child(hg.Node("box2", kernel=shapes.cube(), transform=_tr(0.45, -0.6, -0.45) @ _rot("y", -15)
                           @ _scale(0.2, 0.4, 0.2), material=hg.Material("blue", reflectance=(0.2, 0.35, 0.8))))
    # one-sided emitter facing +y (the ceiling at y = 1); its back is black
    root.add_child(quad("light", _tr(0.0, 0.55, 0.0) @ _rot("x", -90) @ _scale(0.3),
                        hg.Material("lamp", reflectance=0.0), hg.AreaEmitter(radiance=(25.0, 25.0, 25.0))))
    cam = hg.Camera.look_at([0.0, 0.1, 0.95], [0.0, -0.35, -1.0], [0.0, 1.0, 0.0], fov=70, width=width, height=height)
    return hg.Scene(root, camera=cam, integrator=hg.Integrator(max_depth=max_depth), name="light_up_room")


def small_cornell_box(width=32, height=32, max_depth=5) -> hg.Scene:
    sc = hg.cornell_box()
    sc.camera.width, sc.camera.height = width, height
    sc.integrator.max_depth = max_depth
    return sc


# ---------------------------------------------------------------- Whitted scenes (Mitsuba XML)
# Both are built so that the path tracer and Whitted's model agree: the mirror scene's diffuse
# posters receive no indirect light (they see no lit surface; in the mirror they see the empty
# space behind the camera) and a point light's caustics exist for neither (nor for Mitsuba's
# path tracer); the glass scene has no lit diffuse surface at all. So Mitsuba's `path`
# integrator renders exactly what Whitted ray tracing should.
WHITTED_RES = 64
WHITTED_MAX_DEPTH = 8

_SENSOR = """  <sensor type="perspective">
    <float name="fov" value="{fov}"/>
    <transform name="to_world"><lookat origin="{origin}" target="{target}" up="0, 1, 0"/></transform>
    <sampler type="independent"/>
    <film type="hdrfilm"><integer name="width" value="{res}"/><integer name="height" value="{res}"/>
      <rfilter type="box"/></film>
  </sensor>"""

WHITTED_XML = {
    # a mirror at 45 degrees shows two lit posters beside it; what the posters see in the mirror
    # goes off to the empty space behind the camera
    "mirror": """<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="{depth}"/></integrator>
{sensor}
  <emitter type="point"><point name="position" x="1.5" y="1.2" z="1.1"/><rgb name="intensity" value="6, 6, 6"/></emitter>
  <shape type="rectangle">
    <transform name="to_world"><scale x="0.75" y="0.75" z="1"/><rotate y="1" angle="45"/></transform>
    <bsdf type="conductor"/>
  </shape>
  <shape type="rectangle">
    <transform name="to_world"><scale x="0.7" y="0.9" z="1"/><rotate y="1" angle="-90"/><translate x="2.4" z="-0.7"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.2"/></bsdf>
  </shape>
  <shape type="rectangle">
    <transform name="to_world"><scale x="0.7" y="0.9" z="1"/><rotate y="1" angle="-90"/><translate x="2.4" z="0.7"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.5, 0.8"/></bsdf>
  </shape>
</scene>""",
    # a glass sphere (the 48 x 96 UV sphere, sphere.obj) in front of a backdrop of two emitting
    # quads (black otherwise): every path is camera -> glass* -> emitter. (A diffuse backdrop lit
    # by a point light is not comparable: it sees its own light reflected by the sphere, 0.1% of
    # its direct light, which the path tracer adds and Whitted's model does not.)
    "glass": """<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="{depth}"/></integrator>
{sensor}
  <shape type="obj">
    <string name="filename" value="sphere.obj"/>
    <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
  </shape>
  <shape type="rectangle">
    <transform name="to_world"><scale x="1.5" y="3" z="1"/><translate x="-1.5" z="-3"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    <emitter type="area"><rgb name="radiance" value="0.9, 0.3, 0.2"/></emitter>
  </shape>
  <shape type="rectangle">
    <transform name="to_world"><scale x="0.75" y="3" z="1"/><translate x="0.75" z="-3"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    <emitter type="area"><rgb name="radiance" value="0.2, 0.7, 0.3"/></emitter>
  </shape>
  <shape type="rectangle">
    <transform name="to_world"><scale x="0.75" y="3" z="1"/><translate x="2.25" z="-3"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    <emitter type="area"><rgb name="radiance" value="0.2, 0.3, 0.9"/></emitter>
  </shape>
</scene>""",
}
_CAMERAS = {"mirror": dict(fov=40, origin="0, 0.25, 4", target="0, 0, 0"),
            "glass": dict(fov=35, origin="0, 0.3, 4", target="0, 0, 0")}


def write_whitted_scene(kind: str, folder, res: int = WHITTED_RES, depth: int = WHITTED_MAX_DEPTH) -> Path:
    """Write the Mitsuba XML of a Whitted test scene (and its sphere.obj) into folder; returns the XML path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if kind == "glass":
        p, i, n = sphere_mesh((0.0, 0.0, 0.0), 0.6)
        write_obj(folder / "sphere.obj", p, i, n)
    sensor = _SENSOR.format(res=res, **_CAMERAS[kind])
    path = folder / f"whitted_{kind}.xml"
    path.write_text(WHITTED_XML[kind].format(depth=depth, sensor=sensor))
    return path
