"""Mitsuba 3's roughplastic: a microfacet coating over a diffuse base (bsdfs/rough_plastic.h),
with its coating transmittance table as side data (computed on the host by
scene/plastic_tables.py)."""
import numpy as np

from .base import register, ComponentType, Positive, distribution
from .plastic import PLASTIC_PARAMS, specular_sampling_weight


@register
class RoughPlastic(ComponentType):
    name = "rough_plastic"
    params = {**PLASTIC_PARAMS, "alpha": Positive(0.1, "coating roughness"), "distribution": distribution()}

    def pack(self, p):
        r = np.zeros(8, np.float32)
        r[0:3], r[3:6], r[6] = p["diffuse_reflectance"], p["specular_reflectance"], p["eta"]
        r[7] = p["alpha"]
        return r

    def side_data(self, p, consts):
        """The table T(mu_k), R_int and the specular sampling weight (rough_plastic.h)."""
        from ..plastic_tables import rough_plastic_tables
        t, r_int = rough_plastic_tables(p["distribution"], float(p["alpha"]), float(p["eta"]))
        n = consts["ROUGH_PLASTIC_DATA_RECORDS"]
        flat = np.zeros(8 * n, np.float32)
        flat[:len(t)], flat[len(t)], flat[len(t) + 1] = t, r_int, specular_sampling_weight(p)
        return flat.reshape(n, 8)
