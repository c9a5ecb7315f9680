"""A scene built around one scalar volume (`hybridgi render ct.nrrd --tf bone`; docs/media.md, "Direct
volume rendering"): the volume as a `dvr` medium inside a null-bounded box fitted to its grid (centred
at the origin, longest side 1), a camera framing it, and for lit DVR (`volpath`) a constant
environment and a directional light."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..codecs.volume_files import READERS
from ..math.transform import frame_matrix, scale as scale_matrix, translate
from ..scene.graph import Camera, Integrator, Material, Node, Scene
from ..scene.lights.constant import ConstantLightKernel
from ..scene.lights.directional import DirectionalLightKernel
from ..scene.media import Medium
from ..scene.media.dvr import read_scalar_volume
from ..scene.shapes import cube

VOLUME_EXTS = tuple(e for e in READERS if e not in (".raw", ".raw.gz", ".npz"))  # raw needs a shape; .npz: scene arrays


def is_volume_file(path) -> bool:
    name = str(path).lower()
    return any(name.endswith(e) for e in VOLUME_EXTS)


def _fit(m: np.ndarray) -> np.ndarray:
    """m (the grid's unit cube to world) moved and scaled uniformly so that the cube's world box is
    centred at the origin with its longest side 1."""
    corners = np.array([[x, y, z, 1.0] for x in (0, 1) for y in (0, 1) for z in (0, 1)]) @ m.T
    lo, hi = corners[:, :3].min(axis=0), corners[:, :3].max(axis=0)
    s = 1.0 / max(float((hi - lo).max()), 1e-30)
    return scale_matrix([s, s, s]) @ translate(-0.5 * (lo + hi)) @ m


def volume_scene(volume, transfer_function="grayscale", integrator: str = "dvr", width: int = 512,
                 height: int = 512, to_world=None, name: str = "volume", **medium_params) -> Scene:
    """The scene around `volume` (a file path, or a (z, y, x) array with `to_world` of its unit cube)."""
    if isinstance(volume, (str, Path)):
        values, m = read_scalar_volume(volume, f"{volume}")
        name = Path(volume).name
    else:
        values = np.asarray(volume)
        m = np.eye(4) if to_world is None else np.asarray(to_world, np.float64)
        if to_world is None and values.ndim == 3:
            m = scale_matrix(np.array(values.shape[::-1], np.float64))
    m = _fit(m)
    lit = integrator != "dvr"
    params = dict(emission_scale=0.0 if lit else 1.0)
    params.update(medium_params)
    med = Medium("dvr", name=name, scalars=values, transfer_function=transfer_function, to_world=m, **params)
    null = Material("volume boundary", type="bsdf", components=[{"type": "null"}])
    root = Node("root")
    # the cube [-1, 1]^3 onto the grid's unit cube: the box bounds exactly the medium
    root.add_child(Node("volume box", kernel=cube(), transform=m @ translate([0.5, 0.5, 0.5]) @ scale_matrix(0.5),
                        material=null, interior=med))
    if lit:
        root.add_child(Node("environment", kernel=ConstantLightKernel(0.3)))
        sun = Node("sun", kernel=DirectionalLightKernel(3.0),
                   transform=_towards(np.array([-0.4, 0.6, -0.7])))
        root.add_child(sun)
    cam = Camera.look_at([0.0, -2.6, 0.9], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], fov=30.0, width=width, height=height)
    return Scene(root, camera=cam, integrator=Integrator(type=integrator), name=name)


def _towards(d: np.ndarray) -> np.ndarray:
    """A rotation taking local +z (a directional light's direction of travel) to d."""
    return frame_matrix(np.zeros(3), np.asarray(d, np.float64), 1.0, 1.0)
