"""Path tracing: the pipeline's light stage switched off; NEE, BSDF sampling, MIS, Russian
roulette (cpp/include/hybridgi/integrators/path.h)."""
from .base import IntegratorType, register


@register
class Path(IntegratorType):
    name = "path"
    doc = "unidirectional path tracing"
