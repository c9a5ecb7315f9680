"""Ward's anisotropic glossy reflection (bsdfs/ward.h)."""
import numpy as np

from .base import register, ComponentType, Positive


@register
class Ward(ComponentType):
    name = "ward"
    params = {"alpha_x": Positive(0.1, "roughness along the tangent"),
              "alpha_y": Positive(None, "roughness along the bitangent (default: alpha_x)")}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0], r[1] = p["alpha_x"], p["alpha_y"]
        return r
