"""`hybridgi convert` and `hybridgi info`."""
from __future__ import annotations

import click

from . import common
from .common import PROG, UserError, _atomic_write, _check_output, _LENIENT_HELP, _load, _n


@click.command("convert")
@click.argument("input", metavar="IN")
@click.argument("output", metavar="OUT")
@click.option("--lenient", is_flag=True, help=_LENIENT_HELP)
def convert_cmd(input, output, lenient):
    """Convert scene IN to OUT.json (hybridgi's scene format) or OUT.npz (serialized scene arrays).

    Mesh files of IN are referenced from OUT.json by paths relative to OUT's folder; generated
    meshes (and meshes changed on loading, e.g. flipped normals) are written inline."""
    import hybridgi
    out = _check_output(output, (".json", ".npz"), "scene")
    sc = _load(common._load_scene, input, lenient)
    if out.suffix.lower() == ".json":
        from ..loaders.json_writer import write_file
        from ..render import SerializedScene
        if isinstance(sc, SerializedScene):
            raise UserError(f"{input}: scene arrays (.npz) have no scene graph left to write as JSON "
                            f"(convert the original scene file instead)")
        # the temporary file is in OUT's folder, so relative mesh paths come out right
        _atomic_write(out, lambda tmp: write_file(sc, tmp))
    else:
        _atomic_write(out, lambda tmp: hybridgi.save_scene_arrays(sc, tmp))
    click.echo(f"{PROG}: wrote {out}")


@click.command("info")
@click.argument("scene")
@click.option("--lenient", is_flag=True, help=_LENIENT_HELP)
def info_cmd(scene, lenient):
    """Print what SCENE contains: nodes, triangles, lights, camera."""
    import numpy as np

    from ..render import SerializedScene
    from ..scene.graph import MeshKernel
    from ..scene.storage import SceneStorages, light_view, record_dtypes

    sc = _load(common._load_scene, scene, lenient)
    rows = [("scene", f"{sc.name} ({scene})")]
    if isinstance(sc, SerializedScene):
        a = sc.arrays()
        rows.append(("nodes", "- (scene arrays have no graph)"))
    else:
        nodes = sc.nodes()[1:]  # without the root
        meshes = [n for n in nodes if isinstance(n.kernel, MeshKernel)]
        kernels = {id(n.kernel): n.kernel for n in meshes}
        from ..scene.analytic import ShapeKernel
        n_shapes = sum(isinstance(n.kernel, ShapeKernel) for n in nodes)
        rows.append(("nodes", f"{len(nodes)} ({_n(len(meshes), 'mesh node')} "
                              f"using {_n(len(kernels), 'mesh kernel')}, {_n(n_shapes, 'shape node')})"))
        rows.append(("kernel tris", f"{sum(k.num_triangles for k in kernels.values())} "
                     f"(before instancing; {sum(k.num_vertices for k in kernels.values())} vertices)"))
        tr = sc.time_range()
        if tr is not None:
            rows.append(("animation", f"{_n(len(sc.animated_nodes()), 'animated node')}, keys from {tr[0]:g} "
                                      f"to {tr[1]:g} s"))
        a = SceneStorages(sc).arrays()
    c = record_dtypes()["constants"]
    tri = a["tri_material"] != c["FREED_TRIANGLE"]
    lights = a["lights"]
    area = light_view(lights[lights["type"] == c["LIGHT_AREA"]], "area")
    point = int(np.count_nonzero(lights["type"] == c["LIGHT_POINT"]))
    spot = int(np.count_nonzero(lights["type"] == c["LIGHT_SPOT"]))
    directional = int(np.count_nonzero(lights["type"] == c["LIGHT_DIRECTIONAL"]))
    constant = int(np.count_nonzero(np.isin(lights["type"], [c["LIGHT_CONSTANT"], c["LIGHT_ENVMAP"], c["LIGHT_SKY"]])))
    shape_lights = int(np.count_nonzero(lights["type"] == c["LIGHT_SHAPE"]))
    shapes = a.get("shapes")
    shapes = shapes[shapes["material"] != c["FREED_TRIANGLE"]] if shapes is not None else []
    names = {v: k for k, v in record_dtypes()["shapes"].items()}
    kinds = {}
    for t in (shapes["type"] if len(shapes) else []):
        kinds[names[int(t)]] = kinds.get(names[int(t)], 0) + 1
    rows += [
        ("triangles", f"{int(np.count_nonzero(tri))}"),
        ("shapes", f"{len(shapes)}" + (f" ({', '.join(f'{v} {k}' for k, v in sorted(kinds.items()))})" if kinds else "")),
        ("vertices", f"{len(a['positions'])}"),
        ("lights", f"{len(lights)} ({_n(len(area), 'area light')} with {_n(int(area['tri_count'].sum()), 'triangle')}, "
                   f"{_n(shape_lights, 'shape light')}, "
                   f"{_n(point, 'point light')}, {_n(spot, 'spot light')}, "
                   f"{_n(directional, 'directional light')}, {_n(constant, 'environment')})"),
        ("materials", f"{len(a['materials'])}"),
        ("camera", f"{sc.camera.width}x{sc.camera.height}, fov {sc.camera.fov:g} ({sc.camera.fov_axis})"),
        ("integrator", f"{sc.integrator.type}, max_depth {sc.integrator.max_depth}, "
                       f"rr_depth {sc.integrator.rr_depth}, direct {sc.integrator.direct} "
                       f"({sc.integrator.light_selection} light selection), absorption {'on' if sc.integrator.absorbs else 'off'}"
                       + (f", light_length {sc.integrator.light_length}, eye_length {sc.integrator.eye_length}, "
                          f"mis {sc.integrator.mis}" if sc.integrator.type == "bdpt" else "")),
    ]
    click.echo("\n".join(f"{k:<12} {v}" for k, v in rows))
