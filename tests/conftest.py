"""Shared helpers for the test suite: small scenes built through the public API."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi.scene import shapes


def mesh_scene(positions, indices, width=8, height=8):
    """A scene with one mesh node (for ray-query tests)."""
    root = hg.Node("root")
    root.add_child(hg.Node("mesh", kernel=hg.MeshKernel(positions, indices)))
    return hg.Scene(root, camera=hg.Camera(width=width, height=height))


def inward_cube(albedo, radiance, size=1.0):
    """A closed cube whose faces point inwards (reversed winding and normals), diffuse and emitting."""
    c = shapes.cube()
    k = hg.MeshKernel(c.positions * size, c.indices[:, ::-1], normals=-c.normals, source="<inward cube>")
    root = hg.Node("root")
    root.add_child(hg.Node("box", kernel=k, material=hg.Material("wall", reflectance=albedo),
                           emitter=hg.AreaEmitter(radiance=radiance)))
    return root


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
