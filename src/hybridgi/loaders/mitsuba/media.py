"""Participating-media translators (docs/media.md): `<medium type="homogeneous">` (sigma_t, albedo,
scale; Mitsuba's defaults 1, 0.75, 1) with its nested `<phase type="isotropic|hg">` (hg: g, default
0.8 as Mitsuba's), each `fn(b, obj, u) -> Medium` / `-> Phase`. A shape's `interior` / `exterior`
and a sensor's nested medium are read by shapes.py and sensors.py through `Builder.medium`."""
from __future__ import annotations

from ...errors import SceneError
from ...scene.media import Medium
from ...scene.phases import Phase
from .registry import translator


@translator("phase", "isotropic")
def isotropic(b, obj, u):
    return b.guard(obj, Phase, "isotropic")


@translator("phase", "hg")
def hg(b, obj, u):
    return b.guard(obj, Phase, "henyey_greenstein", g=u.float("g", 0.8))


@translator("medium", "homogeneous")
def homogeneous(b, obj, u):
    phases = u.objects("phase")
    if len(phases) > 1:
        raise SceneError(f"{phases[1].loc}: {obj.what()}: a medium takes one phase function")
    phase = b.cached(phases[0], b.translate) if phases else Phase("isotropic")  # Mitsuba's default
    sigma_t = u.color("sigma_t", (1.0, 1.0, 1.0))
    albedo = u.color("albedo", (0.75, 0.75, 0.75))
    scale = u.float("scale", 1.0)
    u.ignore("sample_emitters", "has_spectral_extinction")  # hybridgi always samples emitters
    return b.guard(obj, Medium, "homogeneous", phase=phase, name=obj.id or "", sigma_t=sigma_t, albedo=albedo,
                   scale=scale)
