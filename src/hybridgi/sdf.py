"""SDF expressions for the `sdf` shape kernel (see scene/analytic/sdf.py and docs/geometry.md)::

    from hybridgi import sdf
    shape = sdf.smooth_union(sdf.sphere(0.5), sdf.torus(0.6, 0.1), k=0.1) - sdf.box([0.2, 0.2, 1])
    node = hybridgi.Node("blob", kernel=sdf.SdfKernel(shape), material=...)
"""
from .scene.analytic.sdf import (Sdf, SdfKernel, box, capsule, cylinder, difference, from_json, intersection,  # noqa: F401
                                 round_box, smooth_difference, smooth_intersection, smooth_union, sphere, torus,
                                 union)

__all__ = ["Sdf", "SdfKernel", "box", "capsule", "cylinder", "difference", "from_json", "intersection", "round_box",
           "smooth_difference", "smooth_intersection", "smooth_union", "sphere", "torus", "union"]
