"""Mitsuba 3's roughplastic: a microfacet coating over a diffuse base (bsdfs/rough_plastic.h),
with its coating transmittance table as side data (computed on the host by
scene/plastic_tables.py). The reflectances can be textured as plastic's (Mitsuba takes textures
for both); alpha and eta cannot: the table is made from them (Mitsuba's are floats too)."""
import numpy as np

from .base import register, Positive, distribution
from .plastic import PLASTIC_PARAMS, PlasticBase

_TABLE = "its coating table is precomputed from alpha and eta, as Mitsuba's roughplastic"


@register
class RoughPlastic(PlasticBase):
    name = "rough_plastic"
    params = {**PLASTIC_PARAMS, "alpha": Positive(0.1, "coating roughness"), "distribution": distribution()}
    slots = {"diffuse_reflectance": (0, 3), "specular_reflectance": (3, 6), "eta": 6, "alpha": 7}
    untexturable = {"alpha": _TABLE, "eta": _TABLE}

    def side_data(self, p, consts):
        """The table T(mu_k), R_int and the specular sampling weight (rough_plastic.h)."""
        from ..plastic_tables import rough_plastic_tables
        t, r_int = rough_plastic_tables(p["distribution"], float(p["alpha"]), float(p["eta"]))
        n = consts["ROUGH_PLASTIC_DATA_RECORDS"]
        flat = np.zeros(8 * n, np.float32)
        flat[:len(t)], flat[len(t)], flat[len(t) + 1] = t, r_int, p["specular_sampling_weight"]
        return flat.reshape(n, 8)
