"""Mitsuba's envmap: a lat-long image at infinity (cpp/include/hybridgi/lights/envmap.h)."""
import numpy as np

from ...errors import SceneError
from .base import LightKernel, register, rotation


@register
class EnvmapKernel(LightKernel):
    """Mitsuba's `envmap`: radiance from a latitude-longitude image (HDR: .exr, .hdr;
    or any texture file) at infinity, times `scale`. The node's rotation orients it
    (local +y is the map's pole, as in Mitsuba). At most one environment per scene."""

    type_name, core_type, environment = "envmap", "LIGHT_ENVMAP", True
    schema = {"properties": {"file": {"type": "string", "x-expected": "a lat-long image file (.exr, .hdr, .png, ...)"},
                             "scale": {"type": "number", "minimum": 0, "x-expected": "a non-negative number"}},
              "required": ["file"]}

    def __init__(self, texture, scale: float = 1.0):
        from ..material import Texture
        if not isinstance(texture, Texture):
            raise SceneError("envmap: expected a Texture (e.g. Texture(file='sky.hdr'))")
        if not np.isfinite(scale) or scale < 0:
            raise SceneError(f"envmap: scale must be a non-negative number, got {scale!r}")
        self.texture, self.scale = texture, float(scale)

    def fill(self, r, m, c):
        # the texture index is set by the light storage, which lays out the textures
        r["scale"] = (self.scale,) * 3
        r["to_world"] = rotation(m).ravel()

    @classmethod
    def from_spec(cls, spec, ctx):
        from ..material import Texture
        tex = ctx.guard(f"{ctx.path}.file", Texture, file=ctx.base / spec["file"], name=spec["file"])
        return ctx.guard(ctx.path, cls, tex, spec.get("scale", 1.0))
