"""Chi-square goodness-of-fit harness for sampling routines.

A sampling routine maps uniform random numbers to points of some domain (the
unit disk, the sphere of directions, an interval, a finite set) and claims a
density for them.  This module checks the claim statistically, the way
Mitsuba 3's ``chi2.py`` popularised for renderers (the code here is written
from scratch):

1. draw ``sample_count`` points with a fixed seed and histogram them on a
   regular grid over the domain's *parameter space* (for the sphere: cos(theta)
   and phi, which is an equal-area parametrisation);
2. integrate the claimed density over every grid cell (adaptive Gauss-Legendre
   quadrature, vectorised with NumPy) to get the expected counts;
3. pool the cells whose expected count is below ``min_expected`` (5 by the
   usual rule of thumb) so the Pearson statistic is chi-square distributed;
4. compute Pearson's statistic and its p-value with ``scipy.stats.chi2``;
5. separately check that the density integrates to the documented mass over
   the domain (1 for a proper sampler, less for one that may fail, e.g. a
   light sample that points at the back of a one-sided emitter).

Samples a sampler reports as invalid (``valid == False``) are not placed in
the grid; they go to one extra "missing" cell whose expected count is
``N * (1 - expected_mass)`` (``N * (1 - integral)`` if no mass is documented),
so a sub-probability density is tested together with its failure rate and the
total count stays ``N`` (dof = cells - 1).

A valid sample outside the domain's bounds is always a failure (the domain
must contain the support of the density).

Typical use::

    test = ChiSquareTest(SphericalDomain(), sample_func, pdf_func, sample_dim=2)
    result = test.run(significance=0.01 / number_of_tests)
    assert result.passed, result.summary()

The sample function receives a float32 array ``u`` of shape
``(sample_count, sample_dim)`` uniform in [0, 1) and returns either the points
or a tuple ``(points, valid)`` with a boolean mask.  The pdf function receives
points in the domain's point format (float64) and returns the density with
respect to the domain's natural measure (length, area, solid angle, counting
measure).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional, Sequence

import numpy as np
from scipy import stats

__all__ = [
    "Domain", "IntervalDomain", "PlanarDomain", "SphericalDomain", "DiscreteDomain",
    "ChiSquareTest", "ChiSquareResult", "pool_cells", "pearson_test",
]


# --------------------------------------------------------------------------- domains
class Domain:
    """Maps the points of a domain to a box ``bounds`` of parameters and back.

    ``jacobian(params)`` is d(measure)/d(params), so that
    ``integral over a cell of pdf(from_param(p)) * jacobian(p) dp`` is the
    probability of that cell.
    """

    ndim: int  # dimension of the parameter space
    bounds: np.ndarray  # (ndim, 2): [lo, hi] per parameter
    discrete = False

    def to_param(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def from_param(self, params: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def jacobian(self, params: np.ndarray) -> np.ndarray:
        return np.ones(params.shape[0])

    def point_valid(self, points: np.ndarray) -> np.ndarray:
        """Points that are well formed for this domain (finite, right norm...)."""
        p = points.reshape(points.shape[0], -1)
        return np.all(np.isfinite(p), axis=1)

    def measure(self) -> float:
        """Total measure of the domain (for reference pdfs and messages)."""
        return float(np.prod(self.bounds[:, 1] - self.bounds[:, 0]))

    def default_res(self) -> tuple:
        raise NotImplementedError


class IntervalDomain(Domain):
    """A 1-D interval [lo, hi]; points are an (N,) or (N, 1) array."""

    ndim = 1

    def __init__(self, lo: float = 0.0, hi: float = 1.0):
        self.bounds = np.array([[lo, hi]], dtype=np.float64)

    def to_param(self, points):
        return np.asarray(points, dtype=np.float64).reshape(-1, 1)

    def from_param(self, params):
        return params[:, 0]

    def default_res(self):
        return (100,)


class PlanarDomain(Domain):
    """A rectangle in the plane, e.g. [-1, 1]^2 for the unit disk or [0, 1]^2
    for barycentric coordinates; points are (N, 2)."""

    ndim = 2

    def __init__(self, bounds: Sequence[Sequence[float]] = ((-1.0, 1.0), (-1.0, 1.0))):
        self.bounds = np.array(bounds, dtype=np.float64).reshape(2, 2)

    def to_param(self, points):
        return np.asarray(points, dtype=np.float64).reshape(-1, 2)

    def from_param(self, params):
        return params

    def default_res(self):
        return (100, 100)


class SphericalDomain(Domain):
    """Unit vectors (N, 3), parametrised by (cos theta, phi) with theta measured
    from +z and phi = atan2(y, x) in [-pi, pi].  d(solid angle) =
    d(cos theta) d(phi), so the Jacobian is 1 and equal-size cells have equal
    solid angle.  ``cos_range`` restricts the domain, e.g. (0, 1) for the upper
    hemisphere (samples below are then reported as outside the domain)."""

    ndim = 2

    def __init__(self, cos_range: Sequence[float] = (-1.0, 1.0), norm_tol: float = 1e-3):
        self.bounds = np.array([list(cos_range), [-math.pi, math.pi]], dtype=np.float64)
        self.norm_tol = norm_tol

    def point_valid(self, points):
        v = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ok = np.all(np.isfinite(v), axis=1)
        n = np.linalg.norm(np.where(ok[:, None], v, 0.0), axis=1)
        return ok & (np.abs(n - 1.0) <= self.norm_tol)

    def to_param(self, points):
        v = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = np.linalg.norm(v, axis=1)
        n = np.where(n > 0, n, 1.0)
        z = np.clip(v[:, 2] / n, -1.0, 1.0)
        return np.stack([z, np.arctan2(v[:, 1], v[:, 0])], axis=1)

    def from_param(self, params):
        z = np.clip(params[:, 0], -1.0, 1.0)
        s = np.sqrt(np.maximum(0.0, 1.0 - z * z))
        return np.stack([s * np.cos(params[:, 1]), s * np.sin(params[:, 1]), z], axis=1)

    def default_res(self):
        return (64, 128)


class DiscreteDomain(Domain):
    """The finite set {0, ..., count-1}; points are integer indices and the
    "pdf" is a pmf.  No quadrature: expected counts are N * pmf."""

    ndim = 1
    discrete = True

    def __init__(self, count: int):
        self.count = int(count)
        self.bounds = np.array([[0, self.count]], dtype=np.float64)

    def to_param(self, points):
        return np.asarray(points).reshape(-1, 1)

    def from_param(self, params):
        return params[:, 0].astype(np.int64)

    def measure(self):
        return float(self.count)

    def default_res(self):
        return (self.count,)


# --------------------------------------------------------------------------- statistics
def pool_cells(observed: np.ndarray, expected: np.ndarray, min_expected: float = 5.0):
    """Merge cells with expected count < ``min_expected``.

    The small cells are sorted by expected count and greedily grouped, in that
    order, into pools of at least ``min_expected``; a remainder that is still
    too small joins the last pool (or, if there is none, the smallest regular
    cell).  Cells that already meet the threshold are kept as they are.
    Returns the pooled (observed, expected) arrays.
    """
    o = np.asarray(observed, dtype=np.float64).ravel()
    e = np.asarray(expected, dtype=np.float64).ravel()
    big = e >= min_expected
    ob, eb = o[big], e[big]
    small = np.flatnonzero(~big)
    if small.size == 0:
        return ob, eb
    order = small[np.argsort(e[small], kind="stable")]
    po, pe = [], []
    acc_o = acc_e = 0.0
    for oi, ei in zip(o[order].tolist(), e[order].tolist()):
        acc_o += oi; acc_e += ei
        if acc_e >= min_expected:
            po.append(acc_o); pe.append(acc_e)
            acc_o = acc_e = 0.0
    po, pe = np.array(po), np.array(pe)
    if acc_e > 0 or acc_o > 0:  # remainder below the threshold
        if pe.size:
            po[-1] += acc_o; pe[-1] += acc_e
        elif eb.size:
            k = int(np.argmin(eb))
            ob = ob.copy(); eb = eb.copy()
            ob[k] += acc_o; eb[k] += acc_e
        else:
            po, pe = np.array([acc_o]), np.array([acc_e])
    return np.concatenate([ob, po]), np.concatenate([eb, pe])


def pearson_test(observed, expected, min_expected: float = 5.0, ddof: int = 0):
    """Pearson's chi-square test of ``observed`` counts against ``expected``
    counts (any shapes, flattened), with pooling of small cells.

    Returns (statistic, dof, p_value).  A pool with zero expected but nonzero
    observed count gives an infinite statistic (p = 0).
    """
    o, e = pool_cells(observed, expected, min_expected)
    dof = o.size - 1 - ddof
    if dof < 1:
        raise ValueError("chi-square test needs at least two cells after pooling; use more samples or cells")
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(e > 0, (o - e) ** 2 / np.where(e > 0, e, 1.0), np.where(o > 0, np.inf, 0.0))
    stat = float(np.sum(terms))
    p = float(stats.chi2.sf(stat, dof)) if np.isfinite(stat) else 0.0
    return stat, dof, p


# --------------------------------------------------------------------------- quadrature
def _gauss_legendre_nodes(ires: int, ndim: int):
    x, w = np.polynomial.legendre.leggauss(ires)
    x = 0.5 * (x + 1.0)
    w = 0.5 * w
    if ndim == 1:
        return x[:, None], w
    X, Y = np.meshgrid(x, x, indexing="ij")
    W = np.outer(w, w)
    return np.stack([X.ravel(), Y.ravel()], axis=1), W.ravel()


def _child_offsets(ndim: int):
    if ndim == 1:
        return np.array([[0.0], [0.5]])
    return np.array([[0.0, 0.0], [0.0, 0.5], [0.5, 0.0], [0.5, 0.5]])


# --------------------------------------------------------------------------- the test
@dataclasses.dataclass
class ChiSquareResult:
    statistic: float
    dof: int
    p_value: float
    significance: float
    integral: float  # integral of the pdf over the domain
    expected_mass: Optional[float]
    mass_tol: float
    sample_count: int
    invalid: int  # samples the sampler reported invalid or that were malformed
    outside: int  # valid samples outside the domain bounds (always a failure)
    observed: np.ndarray  # histogram over the grid
    expected: np.ndarray  # expected counts over the grid
    messages: list

    @property
    def mass_ok(self) -> bool:
        if self.expected_mass is None:
            return self.integral <= 1.0 + self.mass_tol
        return abs(self.integral - self.expected_mass) <= self.mass_tol

    @property
    def passed(self) -> bool:
        return self.p_value >= self.significance and self.outside == 0 and self.mass_ok

    def summary(self) -> str:
        lines = [
            f"chi2 = {self.statistic:.1f}, dof = {self.dof}, p = {self.p_value:.3g} (significance {self.significance:.3g})",
            f"pdf integral = {self.integral:.6f} (expected {self.expected_mass if self.expected_mass is not None else '<= 1'}"
            f" +- {self.mass_tol:g})",
            f"samples: {self.sample_count}, invalid: {self.invalid}, outside the domain: {self.outside}",
        ]
        if self.observed.size:
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(self.expected > 0, (self.observed - self.expected) / np.sqrt(np.where(self.expected > 0, self.expected, 1)), 0)
            k = np.unravel_index(int(np.argmax(np.abs(r))), r.shape)
            lines.append(f"worst cell {tuple(int(i) for i in k)}: observed {self.observed[k]:.0f}, expected {self.expected[k]:.1f}")
        return "\n".join(lines + list(self.messages))


class ChiSquareTest:
    """Histogram samples, integrate the pdf per cell, compare.

    Parameters
    ----------
    domain: a Domain.
    sample_func: u (N, sample_dim) float32 -> points, or (points, valid mask).
    pdf_func: points (float64, the domain's format) -> density (N,).
    sample_dim: number of uniform numbers per sample.
    sample_count: number of samples.
    res: grid resolution per parameter (default: the domain's).
    ires: Gauss-Legendre nodes per dimension per (sub)cell.
    seed: seed of the NumPy generator that draws ``u``.
    expected_mass: documented integral of the pdf over the domain (None: <= 1).
    mass_tol: tolerance of the integral check.
    refine_tol, max_depth: adaptive quadrature. A (sub)cell is bisected along
        every axis while the change of its estimate, in samples, exceeds
        ``refine_tol * sqrt(expected count + 1)`` (i.e. while the quadrature
        error could shift Pearson's statistic by more than ~refine_tol**2 per
        cell) up to ``max_depth`` times.  Discontinuities of the pdf (the edge
        of a disk, of a light source) are resolved this way.
    band_depth: cells near the edge of the pdf's support (zero and nonzero
        quadrature nodes in the cell or a neighbour) are bisected at least
        this many times whatever the error estimate says, so that a thin
        sliver of support that all nodes of a cell miss (the corner of a light
        clipping a cell) still gets its expected count.
    min_expected: pooling threshold.
    """

    def __init__(self, domain: Domain, sample_func: Callable, pdf_func: Callable, sample_dim: int,
                 sample_count: int = 1_000_000, res: Optional[Sequence[int]] = None, ires: int = 4,
                 seed: int = 0, expected_mass: Optional[float] = 1.0, mass_tol: float = 1e-3,
                 refine_tol: float = 0.1, max_depth: int = 7, band_depth: int = 2,
                 min_expected: float = 5.0, chunk: int = 1 << 20):
        self.domain = domain
        self.sample_func = sample_func
        self.pdf_func = pdf_func
        self.sample_dim = int(sample_dim)
        self.sample_count = int(sample_count)
        self.res = tuple(int(r) for r in (res if res is not None else domain.default_res()))
        if len(self.res) != domain.ndim:
            raise ValueError(f"res needs {domain.ndim} entries")
        self.ires = int(ires)
        self.seed = seed
        self.expected_mass = expected_mass
        self.mass_tol = mass_tol
        self.refine_tol = refine_tol
        self.max_depth = max_depth
        self.band_depth = min(band_depth, max_depth)
        self.min_expected = min_expected
        self.chunk = chunk
        self.messages: list = []
        self.invalid = 0
        self.outside = 0
        self.histogram: Optional[np.ndarray] = None
        self.pdf_table: Optional[np.ndarray] = None

    # ---- samples
    def draw(self):
        rng = np.random.default_rng(self.seed)
        u = rng.random((self.sample_count, self.sample_dim), dtype=np.float32)
        out = self.sample_func(u)
        if isinstance(out, tuple):
            points, valid = out
            valid = np.asarray(valid, dtype=bool).ravel()
        else:
            points, valid = out, None
        points = np.asarray(points)
        if points.shape[0] != self.sample_count:
            raise ValueError(f"sample_func returned {points.shape[0]} points for {self.sample_count} inputs")
        ok = self.domain.point_valid(points)
        if valid is not None:
            ok &= valid
        return points, ok

    def tabulate_histogram(self) -> np.ndarray:
        points, ok = self.draw()
        self.invalid = int(np.count_nonzero(~ok))
        params = self.domain.to_param(points[ok])
        if self.domain.discrete:
            idx = params[:, 0]
            inside = (idx >= 0) & (idx < self.domain.count)
            self.outside = int(np.count_nonzero(~inside))
            hist = np.bincount(idx[inside].astype(np.int64), minlength=self.domain.count).astype(np.float64)
        else:
            lo, hi = self.domain.bounds[:, 0], self.domain.bounds[:, 1]
            span = hi - lo
            eps = 1e-9 * span
            inside = np.all((params >= lo - eps) & (params <= hi + eps), axis=1)
            self.outside = int(np.count_nonzero(~inside))
            res = np.array(self.res)
            cell = np.floor((params[inside] - lo) / span * res).astype(np.int64)
            cell = np.clip(cell, 0, res - 1)
            flat = np.ravel_multi_index(tuple(cell.T), self.res)
            hist = np.bincount(flat, minlength=int(np.prod(self.res))).astype(np.float64).reshape(self.res)
        if self.outside:
            self.messages.append(f"{self.outside} valid samples fell outside the domain bounds {self.domain.bounds.tolist()}")
        self.histogram = hist
        return hist

    # ---- expected counts
    def _integrand(self, params: np.ndarray) -> np.ndarray:
        out = np.empty(params.shape[0])
        for s in range(0, params.shape[0], self.chunk):
            p = params[s:s + self.chunk]
            v = np.asarray(self.pdf_func(self.domain.from_param(p)), dtype=np.float64).ravel()
            if v.shape[0] != p.shape[0]:
                raise ValueError("pdf_func must return one value per point")
            out[s:s + self.chunk] = v * self.domain.jacobian(p)
        if not np.all(np.isfinite(out)):
            raise ValueError("pdf_func returned non-finite values")
        if np.any(out < 0):
            raise ValueError("pdf_func returned negative values")
        return out

    def _integrate_boxes(self, lo: np.ndarray, size: np.ndarray, with_support: bool = False):
        nodes, weights = self._nodes
        pts = lo[:, None, :] + size[:, None, :] * nodes[None, :, :]
        vals = self._integrand(pts.reshape(-1, self.domain.ndim)).reshape(lo.shape[0], -1)
        est = (vals @ weights) * np.prod(size, axis=1)
        if with_support:
            return est, np.any(vals > 0, axis=1), np.any(vals == 0, axis=1)
        return est

    def _support_band(self, has_pos: np.ndarray, has_zero: np.ndarray) -> np.ndarray:
        """Cells whose neighbourhood (the cell and its 3^d - 1 neighbours)
        holds both zero and nonzero quadrature nodes: the band around the edge
        of the pdf's support, where thin slivers of support can hide between
        the nodes of a cell."""
        def dilate(m):
            m = m.reshape(self.res)
            padded = np.pad(m, 1)
            out = np.zeros_like(m)
            for shift in np.ndindex(*([3] * m.ndim)):
                out |= padded[tuple(slice(k, k + n) for k, n in zip(shift, m.shape))]
            return out.ravel()
        return dilate(has_pos) & dilate(has_zero)

    def tabulate_pdf(self) -> np.ndarray:
        d = self.domain
        if d.discrete:
            pmf = np.asarray(self.pdf_func(np.arange(d.count)), dtype=np.float64).ravel()
            if pmf.shape[0] != d.count or not np.all(np.isfinite(pmf)) or np.any(pmf < 0):
                raise ValueError("pmf must be finite, non-negative, one value per element")
            self.integral = float(pmf.sum())
            self.pdf_table = pmf * self.sample_count
            return self.pdf_table
        self._nodes = _gauss_legendre_nodes(self.ires, d.ndim)
        res = np.array(self.res)
        lo0, span = d.bounds[:, 0], d.bounds[:, 1] - d.bounds[:, 0]
        size0 = span / res
        grids = np.meshgrid(*[np.arange(r) for r in self.res], indexing="ij")
        idx = np.stack([g.ravel() for g in grids], axis=1)
        lo = lo0 + idx * size0
        size = np.broadcast_to(size0, lo.shape).copy()
        owner = np.arange(lo.shape[0])
        est, has_pos, has_zero = self._integrate_boxes(lo, size, with_support=True)
        band = self._support_band(has_pos, has_zero)
        total = np.zeros(lo.shape[0])
        offsets = _child_offsets(d.ndim)
        nchild = offsets.shape[0]
        n = float(self.sample_count)
        self.evaluations = est.size * self._nodes[1].size
        for depth in range(self.max_depth + 1):
            if owner.size == 0:
                break
            if depth == self.max_depth:
                np.add.at(total, owner, est)
                break
            clo = (lo[:, None, :] + size[:, None, :] * offsets[None, :, :]).reshape(-1, d.ndim)
            csize = np.repeat(size * 0.5, nchild, axis=0)
            cest = self._integrate_boxes(clo, csize).reshape(-1, nchild)
            self.evaluations += cest.size * self._nodes[1].size
            refined = cest.sum(axis=1)
            err = np.abs(refined - est) * n
            done = err <= self.refine_tol * np.sqrt(refined * n + 1.0)
            if depth < self.band_depth:
                done &= ~band
            np.add.at(total, owner[done], refined[done])
            keep = ~done
            lo = clo.reshape(-1, nchild, d.ndim)[keep].reshape(-1, d.ndim)
            size = csize.reshape(-1, nchild, d.ndim)[keep].reshape(-1, d.ndim)
            est = cest[keep].ravel()
            owner = np.repeat(owner[keep], nchild)
            band = np.repeat(band[keep], nchild)
        self.integral = float(total.sum())
        self.pdf_table = (total * n).reshape(self.res)
        return self.pdf_table

    # ---- the test
    def run(self, significance: float = 0.01) -> ChiSquareResult:
        self.messages = []
        hist = self.tabulate_histogram()
        table = self.tabulate_pdf()
        n = self.sample_count
        observed_missing = n - float(hist.sum())
        # The missing cell's expectation comes from the documented mass where
        # there is one: N * (1 - integral) would turn the quadrature error of
        # the whole integral (spread thinly over all cells) into one cell's
        # error.  The mass itself is checked against the integral separately.
        mass = self.expected_mass if self.expected_mass is not None else min(self.integral, 1.0)
        expected_missing = max(0.0, n * (1.0 - mass))
        obs = np.concatenate([hist.ravel(), [observed_missing]])
        exp = np.concatenate([table.ravel(), [expected_missing]])
        stat, dof, p = pearson_test(obs, exp, self.min_expected)
        res = ChiSquareResult(stat, dof, p, significance, self.integral, self.expected_mass, self.mass_tol, n,
                              self.invalid, self.outside, hist, table, list(self.messages))
        if not res.mass_ok:
            res.messages.append("the pdf does not integrate to the documented mass")
        res.messages.append(f"missing samples (invalid or outside): observed {observed_missing:.0f}, expected {expected_missing:.1f}")
        return res
