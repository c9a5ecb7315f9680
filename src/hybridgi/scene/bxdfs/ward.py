"""Ward's anisotropic glossy reflection (bsdfs/ward.h)."""
from .base import register, ComponentType, Positive


@register
class Ward(ComponentType):
    name = "ward"
    params = {"alpha_x": Positive(0.1, "roughness along the tangent", textured=True),
              "alpha_y": Positive(None, "roughness along the bitangent (default: alpha_x)", textured=True)}
    slots = {"alpha_x": 0, "alpha_y": 1}
