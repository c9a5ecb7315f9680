"""Bidirectional path tracing: the pipeline's light and view stages, every strategy, MIS
(Veach 1997; cpp/include/hybridgi/integrators/bdpt.h)."""
from ...errors import SceneError
from .base import IntegratorType, register

MAX_DEPTH = 64  # the core's kBdptMaxDepth: BDPT stores every vertex of its paths


@register
class Bdpt(IntegratorType):
    name = "bdpt"
    doc = "bidirectional path tracing"

    def check_depth(self, max_depth):
        if not 1 <= max_depth <= MAX_DEPTH:
            raise SceneError(f"integrator bdpt needs a finite max_depth in 1..{MAX_DEPTH} "
                             f"(it stores every path vertex), got {max_depth}")
