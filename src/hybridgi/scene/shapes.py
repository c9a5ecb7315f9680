"""Built-in shapes, vertex for vertex identical to Mitsuba 3's `rectangle` and `cube`.

The arrays were read from Mitsuba 3.9.1 (`mi.load_dict({'type': 'cube'})`,
`vertex_positions_buffer()` etc.) so that a scene built from them renders the
same triangles, in the same order, with the same uv layout as Mitsuba.
"""
from __future__ import annotations


from .graph import MeshKernel


def rectangle() -> MeshKernel:
    """[-1,1]^2 in the z=0 plane, normal +z, uv in [0,1]^2 (u along x, v along y), 2 triangles."""
    p = [[-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0]]
    uv = [[0, 0], [1, 0], [0, 1], [1, 1]]
    return MeshKernel(p, [[1, 2, 0], [1, 3, 2]], normals=[[0, 0, 1]] * 4, uvs=uv, source="<rectangle>")


# One quad per face (4 vertices each, so normals stay flat), counter-clockwise
# seen from outside; Mitsuba's face order: -y, +y, +x, +z, -x, -z.
_CUBE_FACES = [
    ((0, -1, 0), [[1, -1, -1], [1, -1, 1], [-1, -1, 1], [-1, -1, -1]]),
    ((0, 1, 0), [[1, 1, -1], [-1, 1, -1], [-1, 1, 1], [1, 1, 1]]),
    ((1, 0, 0), [[1, -1, -1], [1, 1, -1], [1, 1, 1], [1, -1, 1]]),
    ((0, 0, 1), [[1, -1, 1], [1, 1, 1], [-1, 1, 1], [-1, -1, 1]]),
    ((-1, 0, 0), [[-1, -1, 1], [-1, 1, 1], [-1, 1, -1], [-1, -1, -1]]),
    ((0, 0, -1), [[1, 1, -1], [1, -1, -1], [-1, -1, -1], [-1, 1, -1]]),
]


def cube() -> MeshKernel:
    """[-1,1]^3, 24 vertices (4 per face, flat outward normals), 12 triangles."""
    p, n, uv, idx = [], [], [], []
    for f, (normal, quad) in enumerate(_CUBE_FACES):
        b = 4 * f
        p += quad
        n += [normal] * 4
        uv += [[0, 1], [1, 1], [1, 0], [0, 0]]
        idx += [[b, b + 1, b + 2], [b + 3, b, b + 2]]
    return MeshKernel(p, idx, normals=n, uvs=uv, source="<cube>")
