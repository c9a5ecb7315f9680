"""Direct volume rendering, emission-absorption along primary rays (cpp/include/hybridgi/integrators/dvr.h;
Max 1995): front-to-back compositing through every medium a camera ray passes, jittered ray marching
in `Integrator.step` voxels, early termination at transmittance 1e-3, surfaces behind shaded by their
emission and direct light. Interactive DVR of `dvr` media (docs/integrators.md)."""
from .base import IntegratorType, register


@register
class Dvr(IntegratorType):
    name = "dvr"
    doc = "direct volume rendering (emission-absorption ray marching of media)"
