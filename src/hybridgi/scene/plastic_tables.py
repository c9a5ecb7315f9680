"""Precomputed coating terms of the `rough_plastic` component (cpp/include/hybridgi/bsdfs/rough_plastic.h),
the quantities Mitsuba 3's `roughplastic` computes when it is created:

- T(mu) at mu_k = max(1e-6, k / 63), k = 0..63: the rough coating's transmittance from outside, i.e. the
  transmission albedo of a rough dielectric interface with relative IOR eta,
  E over visible normals m of (1 - F(wi.m)) G1(wt, m) (wt the refracted direction);
- R_int = 2 * mean_k(mu_k R(mu_k)): the cosine-weighted reflectance of the coating seen from inside, R the
  reflection albedo E over visible normals of F(wi.m, 1 / eta) G1(wr, m) (wr the reflected direction).

Both are integrals over the microfacet normal. They are computed here by Gauss-Legendre quadrature over
Walter et al.'s (2007) parametrisation of m by D(m) cos(theta_m) (closed form for GGX and Beckmann), with
the visible-normal density G1(wi, m) max(0, wi.m) D(m) / cos(theta_i) as the weight; the azimuth range is
cut exactly where wi.m changes sign, so each integrand is continuous (its only kinks are where the
outgoing direction crosses the horizon, where G1 goes to 0). Accuracy: ~1e-5 (checked in tests/test_bxdf.py
against Monte Carlo estimates with the rough_dielectric component's own sampling).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

TABLE_SIZE = 64  # rough_plastic.h kRoughPlasticTableSize, Mitsuba's MI_ROUGH_TRANSMITTANCE_RES


def _erfc(x: np.ndarray) -> np.ndarray:
    """erfc for x >= 0 to 1.2e-7 relative (the Chebyshev fit of Press et al., Numerical Recipes, 6.2)."""
    t = 1.0 / (1.0 + 0.5 * x)
    p = -1.26551223 + t * (1.00002368 + t * (0.37409196 + t * (0.09678418 + t * (-0.18628806 + t * (
        0.27886807 + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))))
    return t * np.exp(-x * x + p)


def _lambda(dist: str, alpha: float, cos_t: np.ndarray) -> np.ndarray:
    """Smith Lambda of an isotropic distribution for directions with cos theta = cos_t (the C++ formulas)."""
    c2 = np.minimum(cos_t * cos_t, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        a2 = alpha * alpha * (1.0 - c2) / c2  # (alpha tan theta)^2
        if dist == "ggx":
            return 0.5 * (np.sqrt(1.0 + a2) - 1.0)
        a = 1.0 / np.sqrt(a2)
        lam = 0.5 * (np.exp(-a * a) / (a * math.sqrt(math.pi)) - _erfc(a))
    return np.where(a2 > 0, lam, 0.0)


def _g1(dist, alpha, w_z, w_dot_m):
    ok = (w_dot_m * w_z > 0) & (w_z != 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        g = 1.0 / (1.0 + _lambda(dist, alpha, np.abs(w_z)))
    return np.where(ok, g, 0.0)


def _fresnel(cos_i: np.ndarray, eta: float):
    """Unpolarised dielectric Fresnel (cos_i > 0: from the side eta is relative to) and cos of the refracted
    direction (0 on total internal reflection)."""
    s2 = (1.0 - cos_i * cos_i) / (eta * eta)
    tir = s2 >= 1.0
    ct = np.sqrt(np.maximum(0.0, 1.0 - s2))
    rs = (cos_i - eta * ct) / (cos_i + eta * ct)
    rp = (eta * cos_i - ct) / (eta * cos_i + ct)
    return np.where(tir, 1.0, 0.5 * (rs * rs + rp * rp)), ct


def albedo(dist: str, alpha: float, eta: float, mu: np.ndarray, transmit: bool, n: int = 64) -> np.ndarray:
    """Rough-dielectric transmission (transmit) or reflection albedo with Smith masking for incident
    cosines mu, relative IOR eta (transmitted side / incident side)."""
    mu = np.asarray(mu, np.float64)
    x, w = np.polynomial.legendre.leggauss(n)
    u, wu = 0.5 * (x + 1.0), 0.5 * w  # nodes on (0, 1)
    c_crit = math.sqrt(1.0 - eta * eta) if eta < 1.0 else 0.0  # total internal reflection for wi.m < c_crit

    def v_of_cos(cm):
        """The quadrature variable v of a microfacet normal with cos theta_m = cm (see theta_nodes)."""
        t2 = 1.0 / (cm * cm) - 1.0
        return alpha / math.sqrt(alpha * alpha + t2) if dist == "ggx" else math.exp(-t2 / (2 * alpha * alpha))

    def theta_nodes(v_breaks):
        """Nodes over m by D(m) cos theta_m: q -> tan^2 theta_m (Walter et al. 2007, eqs. 28 and 35) with
        q = 1 - v^2 (dq = 2 v dv) so that the 1 / cos theta_m ~ 1 / sqrt(1 - q) of the weight below is
        smooth in v; (0, 1) split at v_breaks."""
        ends = [0.0, *sorted(b for b in v_breaks if 0.0 < b < 1.0), 1.0]
        v = np.concatenate([a + (b - a) * u for a, b in zip(ends[:-1], ends[1:])])
        wv = np.concatenate([(b - a) * wu for a, b in zip(ends[:-1], ends[1:])]) * 2.0 * v
        tan2 = alpha * alpha * ((1.0 - v * v) / (v * v) if dist == "ggx" else -2.0 * np.log(v))
        cos_m = 1.0 / np.sqrt(1.0 + tan2)
        return wv, cos_m, np.sqrt(tan2) * cos_m

    out = np.empty(len(mu))
    for k, c_i in enumerate(mu):
        s_i = math.sqrt(max(0.0, 1.0 - c_i * c_i))
        # At normal incidence wi.m = cos theta_m: the kinks (onset of total internal reflection, the
        # reflected direction reaching the horizon at cos theta_m = 1 / sqrt 2) lie at fixed theta_m.
        breaks = [v_of_cos(c) for c in (c_crit, math.sqrt(0.5)) if c > 0] if s_i == 0.0 else []
        wv, cos_m, sin_m = theta_nodes(breaks)

        def phi_where(cval):
            """Per theta_m node, the azimuth where wi.m = s_i sin_m cos(phi) + c_i cos_m equals cval."""
            with np.errstate(divide="ignore", invalid="ignore"):
                b = np.where(sin_m * s_i > 0, (cval - c_i * cos_m) / (sin_m * s_i), -np.inf)
            return np.arccos(np.clip(b, -1.0, 1.0))

        g1_i = float(1.0 / (1.0 + _lambda(dist, alpha, np.array([c_i]))[0]))  # G1(wi, m) where wi.m > 0
        phi_c = phi_where(0.0)  # wi.m > 0 for |phi| < phi_c
        # Split the azimuth range where total internal reflection sets in (a square-root edge of F).
        edges = [np.zeros_like(phi_c), phi_c] if c_crit == 0.0 else [np.zeros_like(phi_c), phi_where(c_crit), phi_c]
        total = 0.0
        for a, b in zip(edges[:-1], edges[1:]):
            phi = a[:, None] + (b - a)[:, None] * u[None, :]              # (theta node, phi node)
            mx = sin_m[:, None] * np.cos(phi)
            mz = np.broadcast_to(cos_m[:, None], phi.shape)
            c = s_i * mx + c_i * mz                                        # wi.m
            g_i = np.where(c > 0, g1_i, 0.0)
            F, ct = _fresnel(np.maximum(c, 0.0), eta)
            if transmit:
                wt_z = -c_i / eta + mz * (c / eta - ct)                    # wt = -wi / eta + m (c / eta - ct)
                h = np.where(F < 1.0, (1.0 - F) * _g1(dist, alpha, wt_z, -ct) * (wt_z < 0), 0.0)
            else:
                wr_z = 2.0 * c * mz - c_i
                h = F * _g1(dist, alpha, wr_z, c) * (wr_z > 0)
            f = g_i * np.maximum(c, 0.0) / (max(c_i, 1e-300) * mz) * h
            # dq over (0, 1), dphi / (2 pi) over +-(a, b): 2 (b - a) / (2 pi) du_phi
            total += np.sum(wv[:, None] * wu[None, :] * f * ((b - a)[:, None] / math.pi))
        out[k] = total
    return out


@lru_cache(maxsize=256)
def rough_plastic_tables(dist: str, alpha: float, eta: float) -> tuple[np.ndarray, float]:
    """(T at the 64 table cosines, R_int) for a rough plastic coating; see the module docstring."""
    mu = np.maximum(1e-6, np.linspace(0.0, 1.0, TABLE_SIZE))
    t = albedo(dist, alpha, eta, mu, transmit=True)
    r = albedo(dist, alpha, 1.0 / eta, mu, transmit=False)
    t.setflags(write=False)
    return t, float(2.0 * np.mean(r * mu))
