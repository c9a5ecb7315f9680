"""Bidirectional path tracing: the pipeline's light and view stages, every strategy, MIS
(Veach 1997; cpp/include/hybridgi/integrators/bdpt.h)."""
import numpy as np

from ...errors import SceneError
from ..registry import core_tables
from .base import IntegratorType, register

MAX_DEPTH = core_tables()["constants"]["BDPT_MAX_DEPTH"]  # the core's kBdptMaxDepth: BDPT stores every vertex


@register
class Bdpt(IntegratorType):
    name = "bdpt"
    doc = "bidirectional path tracing"
    absorption = True  # eq. 16 ends light and eye subpaths early: 1.7-2.2x Russian roulette alone's efficiency

    def check_depth(self, max_depth):
        if not 1 <= max_depth <= MAX_DEPTH:
            raise SceneError(f"integrator bdpt needs a finite max_depth in 1..{MAX_DEPTH} "
                             f"(it stores every path vertex), got {max_depth}")

    def check_camera(self, camera):
        # Light tracing maps points to pixels through the inverse camera rotation (the transpose), as
        # the core does in single precision; it keeps this check as a guard.
        m = np.asarray(camera.to_world, np.float32)[:3, :3]
        worst = float(np.max(np.abs(m.T @ m - np.eye(3, dtype=np.float32))))
        if not worst < 1e-3:
            raise SceneError(f"integrator bdpt needs a camera to_world without scale or shear (a rotation, "
                             f"possibly mirrored); its 3x3 part is off by {worst:.3g} from orthonormal")
