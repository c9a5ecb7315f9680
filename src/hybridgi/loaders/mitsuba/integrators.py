"""Integrator translators: `fn(b, obj, u) -> Integrator`. Without an integrator (Mitsuba 3.9 then
refuses to render) the builder uses a path tracer with `path`'s defaults."""
from __future__ import annotations

from ...errors import SceneError
from ...scene.graph import Integrator
from .registry import UnsupportedError, translator


def _common(b, obj, u, **kw) -> Integrator:
    hide = u.bool("hide_emitters", False)
    u.ignore("samples_per_pass", "timeout")
    u.done()
    return b.guard(obj, Integrator, **kw, hide_emitters=hide)


@translator("integrator", "path")
def path(b, obj, u):
    max_depth, rr_depth = u.int("max_depth", -1), u.int("rr_depth", 5)
    return _common(b, obj, u, type="path", max_depth=max_depth, rr_depth=rr_depth)


@translator("integrator", "volpath", "volpathmis")
def volpath(b, obj, u):
    """Both map to hybridgi's volpath (spectral MIS over RGB as volpathmis; on surfaces the path tracer)."""
    max_depth, rr_depth = u.int("max_depth", -1), u.int("rr_depth", 5)
    u.ignore("use_spectral_mis")
    return _common(b, obj, u, type="volpath", max_depth=max_depth, rr_depth=rr_depth)


@translator("integrator", "direct")
def direct(b, obj, u):
    """Emitter and BSDF sampling at the first hit combined by MIS: hybridgi's path with max_depth 2, the
    same estimator (the per-strategy sample counts only change the noise)."""
    u.ignore("shading_samples", "emitter_samples", "bsdf_samples")
    return _common(b, obj, u, type="path", max_depth=2, rr_depth=5)


@translator("integrator", "bdpt")
def bdpt(b, obj, u):
    """Mitsuba 0.6's plugin; hybridgi's bdpt stores every vertex, so it needs a finite max_depth."""
    max_depth, rr_depth = u.int("max_depth", -1), u.int("rr_depth", 5)
    hide = u.bool("hide_emitters", False)
    u.ignore("samples_per_pass", "timeout")
    u.ignore("lightImage", "sampleDirect", "light_image", "sample_direct")  # 0.6 options hybridgi always has on
    if max_depth == -1:
        b.soft(UnsupportedError(f"{obj.loc}: {obj.what()}: bdpt needs a finite max_depth (it stores every "
                                f"path vertex): add <integer name=\"max_depth\" value=\"...\"/>"),
               f"using max_depth {Integrator.max_depth}")
        max_depth = Integrator.max_depth
    u.done()
    return b.guard(obj, Integrator, type="bdpt", max_depth=max_depth, rr_depth=rr_depth, hide_emitters=hide)


@translator("integrator", "moment")
def moment(b, obj, u):
    """The nested integrator, with the moments of its samples kept (Integrator.moment): the render
    command writes them as EXR channels m2.R/G/B and variance.R/G/B (Mitsuba writes XYZ channels
    <name>.X/Y/Z and m2_<name>.X/Y/Z)."""
    inner = u.objects("integrator")
    if not inner:
        raise SceneError(f"{obj.loc}: {obj.what()}: expected a nested integrator (e.g. <integrator type=\"path\"/>)")
    if len(inner) > 1:
        b.soft(UnsupportedError(f"{inner[1].loc}: {obj.what()}: more than one nested integrator is not supported "
                                f"(hybridgi renders one integrator per scene)"), "rendering the first")
    integ = b.translate(inner[0])
    integ.moment = True
    return integ
