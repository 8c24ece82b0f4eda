"""The clock's spline fit (seed section 8.2, "On-Board Time Drifts"), numpy/scipy on arrays
only: the offset TT_emit - OBT of the tags against OBT by least squares with cubic B-splines
"over undisturbed intervals" (:func:`knot_vector`: a break is a knot of multiplicity
degree + 1, a perigee kink one of multiplicity degree; :func:`fit_spline`, the zero point of
each stretch of uncertain station delay solved with it), the step detection that finds the
breaks (:func:`step_statistic`, :func:`locate_step`, :func:`transition_window`), and the
terms of the formal errors the noise alone does not give: the rate's change at an unknown
time in each gap of the data (:func:`gap_steps`), the clock's wander where no tag is
(:func:`gap_wander`), the rate's step at a perigee passage (:func:`kink_cover`) and a heater
shift's transition (:func:`transition_cover`). The stage that fits one orbit with them is
:class:`hipcal_ros.estimators.clock.ClockStage`; the zero points read back as bridged station
delays are :mod:`hipcal_ros.estimators.clock_bridges`'.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse
from numpy.lib.stride_tricks import sliding_window_view
from scipy.interpolate import BSpline

from ..clock_model import slope
from .base import robust_sigma

DEGREE = 3
LEVEL_SIGMA_S = 1.0    # prior on each coefficient about the orbit's median offset, s


# -- seed 8.2: the spline fit over undisturbed intervals ----------------------------------

def knot_vector(lo_s: float, hi_s: float, breaks_s: np.ndarray, spacing_s: float | None,
                degree: int = DEGREE, kinks_s=()) -> np.ndarray:
    """Knots of the offset spline over [lo_s, hi_s]: uniform interior knots about
    ``spacing_s`` apart (None: none, the cubic model) within each undisturbed interval, and
    each break a knot of multiplicity degree + 1 (seed 8.2: "no solutions could be made
    across such data"). Each of ``kinks_s`` (perigee passages, :func:`perigee_kinks`) is a
    knot of multiplicity ``degree``: the curve stays continuous, its slope (the rate) may
    change there at once; a uniform knot closer to it than a quarter spacing is left out.

    Parameters
    ----------
    lo_s, hi_s : float
        The fit's domain, OBT s.
    breaks_s : (b,) array
        Discontinuities inside the domain, OBT s, increasing.
    spacing_s : float or None
        Target knot spacing, s.

    Returns
    -------
    (m,) array
        Full knot vector, OBT s.
    """
    edges = np.concatenate([[lo_s], np.asarray(breaks_s, float), [hi_s]])
    kinks = np.sort(np.asarray(kinks_s, float))
    knots: list[np.ndarray] = [np.full(degree + 1, lo_s)]
    for a, b in zip(edges[:-1], edges[1:]):
        n = 0 if spacing_s is None else max(0, int(round((b - a) / spacing_s)) - 1)
        uniform = np.linspace(a, b, n + 2)[1:-1] if n else np.zeros(0)
        here = kinks[(kinks > a + KINK_EDGE_S) & (kinks < b - KINK_EDGE_S)]
        if here.size:
            far = np.ones(uniform.size, bool)
            if uniform.size and spacing_s is not None:
                far = np.min(np.abs(uniform[:, None] - here[None, :]), axis=1) > 0.25 * spacing_s
            uniform = np.sort(np.concatenate([uniform[far], np.repeat(here, degree)]))
        if uniform.size:
            knots.append(uniform)
        knots.append(np.full(degree + 1, b))
    return np.concatenate(knots)


#: a perigee kink closer than this to a break or the fit's domain edge is left out, s
KINK_EDGE_S = 60.0


def too_many_knots(knots: np.ndarray, used: np.ndarray) -> bool:
    """More spline coefficients than the tags used can fix (a quarter of them, 4 at least)."""
    return knots.size - DEGREE - 1 > max(4, int(used.sum()) // 4)


def spline_normal_equations(obt_s: np.ndarray, offset_s: np.ndarray, knots: np.ndarray,
                            curvature_sigma_per_s: float, degree: int = DEGREE,
                            kink_sigma: float | None = None):
    """Seed 8.2, "fitting spline functions to the differences between ground-station and
    on-board time": the least-squares B-spline fit of offset(OBT) = TT_emit - OBT, with a weak
    prior on the second derivative (sigma ``curvature_sigma_per_s``) so that a knot interval
    without data is bridged with an honest, large error rather than left singular.

    Parameters
    ----------
    obt_s, offset_s : (n,) arrays
        OBT s and offset s of the tags used.
    knots : (m,) array
        Knot vector (:func:`knot_vector`).

    Returns
    -------
    design : (n, p) sparse matrix (CSR)
        B-spline basis at the tags.
    data_normal : (p, p) array
        design^T design (unit weights).
    prior : (p, p) array
        The curvature prior's information (s^-2, independent of the tag weights).
    rhs : (p,) array
        design^T offset.
    """
    design = BSpline.design_matrix(obt_s, knots, degree).tocsr()   # degree + 1 per row
    p = design.shape[1]
    # second differences of the coefficients ~ h^2 f''; none across a break (where a knot of
    # multiplicity degree + 1 separates the pieces); all rows at once
    j = np.arange(max(p - 2, 0))
    span = knots[j + degree + 2] - knots[j + 1]
    keep = ~(span <= 0) & ~_crosses_break(knots, j, j + 2, degree)
    # near a kink (multiplicity degree, :func:`knot_vector`) the coefficients' second divided
    # differences at their Greville abscissae: a kink's control polygon is two lines meeting at
    # the coefficient at the kink, so only the difference centred there (left out) would
    # see it; elsewhere the plain ones (the same where knots are uniform)
    near = keep & _crosses_break(knots, j, j + 2, degree, degree)
    g = np.convolve(knots[1:-1], np.ones(degree) / degree, mode="valid")[:p]   # Greville
    kinks = kinks_of(knots, degree)
    corner = near & np.isin(g[np.minimum(j + 1, p - 1)], kinks)
    keep = np.flatnonzero(keep & ~corner)
    h = span[keep] / (degree + 1)     # the knot spacing where knots are uniform
    d = np.zeros((keep.size, p))
    rows = np.arange(keep.size)
    denominator = h * h * curvature_sigma_per_s
    for i, w in enumerate((1.0, -2.0, 1.0)):
        d[rows, keep[rows] + i] = w / denominator
    divided = np.flatnonzero(near[keep])
    if divided.size:
        k = keep[divided]
        g0, g1, g2 = g[k], g[k + 1], g[k + 2]
        for i, w in enumerate((2.0 / ((g1 - g0) * (g2 - g0)), -2.0 / ((g1 - g0) * (g2 - g1)),
                               2.0 / ((g2 - g1) * (g2 - g0)))):
            d[divided, k + i] = w / curvature_sigma_per_s
    prior = d.T @ d
    if kink_sigma is not None and kinks.size:
        # each kink's slope jump (right less left derivative at it) with prior kink_sigma
        for c in np.flatnonzero(np.isin(g, kinks)):
            right = degree / (knots[c + degree + 1] - knots[c + 1])
            left = degree / (knots[c + degree] - knots[c])
            row = np.zeros(p)
            row[c - 1], row[c], row[c + 1] = left, -left - right, right
            prior += np.outer(row, row) / kink_sigma ** 2
    return design, (design.T @ design).toarray(), prior, design.T @ offset_s


def _crosses_break(knots: np.ndarray, j0: np.ndarray, j1: np.ndarray, degree: int,
                   multiplicity: int | None = None) -> np.ndarray:
    """Do coefficients j0..j1 belong to different pieces (a knot of multiplicity degree + 1,
    or ``multiplicity``, between their supports)? One answer per pair (j0, j1 arrays, j1 - j0
    the same for all): some knot of ``knots[j0 + 1:j1 + degree + 1]`` occurs there that many
    times or more."""
    least = degree + 1 if multiplicity is None else multiplicity
    j0 = np.asarray(j0)
    width = int(np.max(j1 - j0)) + degree if j0.size else 0
    if width <= 0:
        return np.zeros(j0.shape, bool)
    inner = knots[j0[:, None] + 1 + np.arange(width)[None, :]]
    counts = (inner[:, :, None] == inner[:, None, :]).sum(axis=2)
    if least <= degree:   # the domain's end knots (degree + 1 each) are no kink
        counts = np.where((inner > knots[0]) & (inner < knots[-1]), counts, 0)
    return np.any(counts >= least, axis=1)


def kinks_of(knots: np.ndarray, degree: int = DEGREE) -> np.ndarray:
    """The kinks of a knot vector (:func:`knot_vector`): interior knots of multiplicity
    ``degree`` exactly (a break's degree + 1 is a discontinuity, not a kink)."""
    values, counts = np.unique(np.asarray(knots, float), return_counts=True)
    inner = (values > knots[0]) & (values < knots[-1])
    return values[inner & (counts == degree)]


def kink_jumps(knots: np.ndarray, coefficients: np.ndarray, a: float, b: float,
               degree: int = DEGREE) -> tuple[float, np.ndarray]:
    """The slope's jumps at the kinks strictly inside (a, b), summed: (value, row on the
    coefficients, one-sided differences over 1 s). The slope's change across a gap that is
    not these jumps is what the gap's wander and step timing take (the kink's is fitted)."""
    t = np.asarray(knots, float)
    k = kinks_of(t, degree)
    k = k[(k > a) & (k < b)]
    row = np.zeros(t.size - degree - 1)
    if not k.size:
        return 0.0, row
    at = np.clip(np.concatenate([k - 1.0, k, k + 1.0]), t[degree],
                 np.nextafter(t[-degree - 1], -np.inf))
    rows = BSpline.design_matrix(at, t, degree).toarray().reshape(3, k.size, -1)
    row = ((rows[2] - rows[1]) - (rows[1] - rows[0])).sum(axis=0)
    right = slope(t, coefficients, degree, k)
    left = slope(t, coefficients, degree, np.nextafter(k, -np.inf))
    return float(np.sum(right - left)), row


@dataclasses.dataclass(frozen=True)
class Fit:
    knots: np.ndarray
    coefficients: np.ndarray        # of the offset less its reference
    information: np.ndarray         # (p, p), s^-2, scaled by the residual variance
    residuals: np.ndarray           # at every tag given (used or not)
    rms_s: float
    edf: float
    gcv: float
    spacing_s: float | None
    # the fit's final normal system, for :meth:`respond` (not part of the result)
    normal: Any = dataclasses.field(default=None, repr=False, compare=False)
    full_design: Any = dataclasses.field(default=None, repr=False, compare=False)
    variance_s2: float = dataclasses.field(default=0.0, repr=False, compare=False)
    used: Any = dataclasses.field(default=None, repr=False, compare=False)
    # the covariance a break's size takes (without the cover of the shift's transition)
    break_covariance: Any = dataclasses.field(default=None, repr=False, compare=False)

    def respond(self, rows: np.ndarray) -> np.ndarray:
        """(k, p): the curve's coefficients this fit makes of each data row (k, n: a value per
        tag given), with the same weights and priors, the estimator being linear in the data.
        In the fit's own basis (``information``'s), also after the published curve's knots
        were refined (:func:`gap_wander`)."""
        p = self.information.shape[0]
        rhs = self.full_design.T @ np.asarray(rows, float)[:, self.used].T
        return scipy.linalg.cho_solve(scipy.linalg.cho_factor(self.normal),
                                      rhs / self.variance_s2)[:p].T


def fit_spline(obt_s: np.ndarray, offset_s: np.ndarray, used: np.ndarray, knots: np.ndarray,
               curvature_sigma_per_s: float, spacing_s: float | None,
               zero_id: np.ndarray | None = None, zero_sigma_s: Any = 0.1,
               kink_sigma: float | None = None) -> Fit:
    """One least-squares spline fit (:func:`spline_normal_equations`, a kink's slope jump
    with prior ``kink_sigma``) on the tags ``used``.

    Tags whose station delay is uncertain (``zero_id`` >= 0: one stretch of one station
    each) get one zero point per stretch, as the seed's hand-over solutions do ("two zero
    points were used in the solution, one for each station"), with a prior ``zero_sigma_s``
    (one value, or one per stretch id): a stretch not calibrated gives the curve's shape, one
    calibrated to within its delay error adds its level with that error.

    Returns the residuals at every tag (zero points removed), the generalised
    cross-validation score n RSS / (n - edf)^2 and the coefficients' marginal information
    (zero points eliminated) scaled by the residual variance RSS / (n - edf), so that the
    errors are honest for the scatter the data show.
    """
    x, y = obt_s[used], offset_s[used]
    design, data_n, prior, _ = spline_normal_equations(x, y, knots, curvature_sigma_per_s,
                                                       kink_sigma=kink_sigma)
    # every tag used (9 fits in 10): the basis at all tags below is this one, the same bits
    mask = np.asarray(used)
    every = mask.dtype == bool and mask.shape == obt_s.shape and bool(mask.all())
    p = design.shape[1]
    zid = np.full(obt_s.size, -1) if zero_id is None else np.asarray(zero_id)
    stretches = np.unique(zid[zid >= 0])
    m = stretches.size
    if m:
        zu = zid[used]
        rows = np.flatnonzero(zu >= 0)
        zcols = scipy.sparse.csr_matrix(
            (np.ones(rows.size), (rows, np.searchsorted(stretches, zu[rows]))),
            shape=(x.size, m))
        full_design = scipy.sparse.hstack([design, zcols]).tocsr()
    else:
        full_design = design
    data_full = (full_design.T @ full_design).toarray()
    prior_full = np.zeros((p + m, p + m))
    # and a very weak prior (1 s) on each coefficient about the reference: a piece of the
    # curve without a single tag (between two breaks) stays defined, with an error to match
    prior_full[:p, :p] = prior + np.eye(p) / LEVEL_SIGMA_S ** 2
    zero_sigma = np.asarray(zero_sigma_s, float)
    zero_sigma = np.full(m, float(zero_sigma)) if zero_sigma.ndim == 0 else zero_sigma[stretches]
    prior_full[p:, p:] = np.diag(1.0 / zero_sigma ** 2)
    rhs = full_design.T @ y
    var = max(np.var(y - np.median(y)), 1e-14)
    n = x.size
    for _ in range(3):
        normal = data_full / var + prior_full
        factor = scipy.linalg.cho_factor(normal)
        c = scipy.linalg.cho_solve(factor, rhs / var)
        r_used = y - full_design @ c
        edf = float(np.trace(scipy.linalg.cho_solve(factor, data_full / var)))
        rss = float(r_used @ r_used)
        var = max(rss / max(n - edf, 1.0), 1e-16)
    normal = data_full / var + prior_full
    info = normal[:p, :p]
    if m:   # eliminate the zero points (their block is diagonal: the stretches are disjoint)
        czz = np.diag(normal[p:, p:])
        info = info - (normal[:p, p:] / czz) @ normal[p:, :p]
    fitted = (design if every else BSpline.design_matrix(obt_s, knots, DEGREE)) @ c[:p]
    if m:
        k = np.searchsorted(stretches, zid)
        has = zid >= 0
        fitted[has] += c[p:][k[has]]
    gcv = n * rss / max(n - edf, 1.0) ** 2
    return Fit(knots, c[:p], info, offset_s - fitted, float(np.sqrt(rss / max(n, 1))),
               edf, gcv, spacing_s, normal, full_design, var, np.asarray(used, bool))


def gap_steps(obt_s: np.ndarray, used: np.ndarray, fit: Fit, breaks_s, min_gap_s: float,
              degree: int = DEGREE) -> tuple[np.ndarray, np.ndarray]:
    """The unknown timing of the rate change inside each gap of the data: across a gap
    [a, b] of T = b - a s (no break in it) the fit knows the slope on either side, not when
    in the gap it changed (a perigee passage heats the spacecraft there, seed 8.2 and Figure
    8.7; the curve's smoothness prior takes it as spread over the gap). A change of the slope
    by d at a time uniform in the gap shifts the curve after it by d (T/2 - tau): sigma
    |d| T / sqrt(12). Returns (k, n) rows, one per gap longer than ``min_gap_s`` among the
    tags ``used`` with none of the fit's ``breaks_s`` in it, each 0 at the tags before the gap
    and 1 after, and those sigmas."""
    xs = np.sort(obt_s[used])
    k = np.flatnonzero(np.diff(xs) > min_gap_s)
    brk = np.asarray(breaks_s, float)
    rows, sigmas = [], []
    for i in k:
        a, b = xs[i], xs[i + 1]
        if np.any((brk > a) & (brk < b)):
            continue
        d = np.diff(slope(fit.knots, fit.coefficients, degree, [a, b]))[0]
        d -= kink_jumps(fit.knots, fit.coefficients, a, b, degree)[0]   # a perigee's: fitted
        sigma = abs(float(d)) * (b - a) / np.sqrt(12.0)
        if np.isfinite(sigma) and sigma > 0:
            rows.append((obt_s >= b).astype(float))
            sigmas.append(sigma)
    return np.array(rows).reshape(len(rows), obt_s.size), np.array(sigmas)


@dataclasses.dataclass(frozen=True)
class GapRegion:
    """One stretch of OBT (s) without data where the true clock wanders from the fitted
    curve (:func:`gap_regions`): ``kind`` "bridge" (data tie the curve on both sides: the
    wander vanishes at both ends), "right" (no level beyond ``b``: the wander grows from
    ``a`` and stays beyond ``b`` up to ``edge``) or "left" (mirrored: grows from ``b`` down to
    ``a`` and stays before ``a`` down to ``edge``)."""

    kind: str
    a: float
    b: float
    edge: float

    def unit_variance(self, obt_s: np.ndarray) -> np.ndarray:
        """The wander's variance at ``obt_s`` for a level q = 1 (s^2 per s^3): an integrated
        random walk of the rate, given value and slope at the ends it is tied at,
        u^3 v^3 / (3 T^3) across a bridge (u, v the distances to its ends), u^3 / 3 from a
        single end."""
        x = np.asarray(obt_s, float)
        a, b = self.a, self.b
        t = b - a
        if self.kind == "bridge":
            u, v = np.clip(x - a, 0.0, t), np.clip(b - x, 0.0, t)
            return u ** 3 * v ** 3 / (3.0 * t ** 3)
        if self.kind == "right":
            inside = (x > a) & (x <= self.edge)
            return np.where(inside, np.clip(x - a, 0.0, t) ** 3 / 3.0, 0.0)
        inside = (x < b) & (x >= self.edge)
        return np.where(inside, np.clip(b - x, 0.0, t) ** 3 / 3.0, 0.0)

    @property
    def support(self) -> tuple[float, float]:
        if self.kind == "right":
            return self.a, self.edge
        if self.kind == "left":
            return self.edge, self.b
        return self.a, self.b


def gap_regions(obt_s: np.ndarray, used: np.ndarray, anchored: np.ndarray, lo_s: float,
                hi_s: float, breaks_s, min_gap_s: float) -> list[GapRegion]:
    """The stretches of the fit's domain [lo_s, hi_s] without data (issue 23: the formal
    errors at untagged OBT, between passes and beyond the data, were 57 / 90 / 95 % within
    1 / 2 / 3 sigma): each gap longer than ``min_gap_s`` between tags ``used``, and the ends
    of each undisturbed piece (between ``breaks_s``) beyond its first and last tag. A gap
    with tags of tied level (``anchored``: calibrated delay) on both sides, or on neither, is
    a bridge; one with them on one side only grows from that side (a stretch of free zero
    point gives the curve's shape, not its level), as do a piece's ends."""
    x = np.asarray(obt_s, float)
    brk = np.sort(np.asarray(breaks_s, float))
    edges = np.concatenate([[lo_s], brk[(brk > lo_s) & (brk < hi_s)], [hi_s]])
    out: list[GapRegion] = []
    for p0, p1 in zip(edges[:-1], edges[1:]):
        last = p1 == hi_s
        inside = used & (x >= p0) & ((x <= p1) if last else (x < p1))
        xs, an = x[inside], np.asarray(anchored, bool)[inside]
        order = np.argsort(xs, kind="stable")
        xs, an = xs[order], an[order]
        if xs.size == 0:
            continue
        tied = xs[an]
        for i in np.flatnonzero(np.diff(xs) > min_gap_s):
            a, b = float(xs[i]), float(xs[i + 1])
            left, right = bool(np.any(tied <= a)), bool(np.any(tied >= b))
            if left == right:
                out.append(GapRegion("bridge", a, b, b))
            elif left:
                out.append(GapRegion("right", a, b, float(p1)))
            else:
                out.append(GapRegion("left", a, b, float(p0)))
        if xs[0] - p0 > min_gap_s:
            out.append(GapRegion("left", float(p0), float(xs[0]), float(p0)))
        if p1 - xs[-1] > min_gap_s:
            out.append(GapRegion("right", float(xs[-1]), float(p1), float(p1)))
    return out


def gap_wander_level(fit: "Fit", covariance: np.ndarray, regions: list[GapRegion],
                     prior_per_s: float, degree: int = DEGREE) -> float:
    """The level q (1/s: s^2 of offset per s^3) of the clock's wander in the gaps, from the
    data: the rate's change across each gap between tags, d (the fit's slope after less
    before), has variance q T for an integrated random walk over T, so each gap gives
    (d^2 + var d) / T (a perigee passage heats the spacecraft there, seed 8.2; var d, the
    fit's own error of d, keeps a gap whose far side hardly tells its slope from counting as
    calm), averaged with ``prior_per_s`` counted as one more gap (a window has 1-3 gaps: a
    single calm one had put the wander of the next, at the end of the data, at 1/2000 of
    what it was)."""
    values = [prior_per_s]
    t = fit.knots
    for g in regions:
        if (g.kind == "right" and g.edge == g.b) or (g.kind == "left" and g.edge == g.a):
            continue    # a piece's end: no slope beyond it
        d = np.diff(slope(t, fit.coefficients, degree, [g.a, g.b]))[0]
        # the slope's change as a row on the coefficients (central differences over 1 s)
        at = np.clip(np.array([g.a - 0.5, g.a + 0.5, g.b - 0.5, g.b + 0.5]), t[degree],
                     np.nextafter(t[-degree - 1], -np.inf))
        rows = BSpline.design_matrix(at, t, degree).toarray()
        row = (rows[3] - rows[2]) / (at[3] - at[2]) - (rows[1] - rows[0]) / (at[1] - at[0])
        # a perigee kink's jump is fitted, not wander: the change less it
        jump, jump_row = kink_jumps(t, fit.coefficients, g.a, g.b, degree)
        d = d - jump
        row = row - jump_row
        var_d = float(row @ covariance @ row)
        if np.isfinite(d):
            values.append((float(d) ** 2 + max(var_d, 0.0)) / (g.b - g.a))
    return float(np.mean(values))


def refine_knots(knots: np.ndarray, coefficients: np.ndarray, covariance: np.ndarray,
                 new_knots, degree: int = DEGREE
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knot insertion: the same curve on ``knots`` plus ``new_knots`` (simple knots strictly
    inside the domain, none at an existing knot), with its coefficients and covariance in the
    finer basis (:func:`insert_knots`: exact to rounding, and the same bits with one BLAS
    thread or two, which a least-squares map of the bases was not)."""
    t = np.asarray(knots, float)
    add = np.asarray(new_knots, float)
    if add.size == 0:
        return t, np.asarray(coefficients, float), np.asarray(covariance, float)
    fine, c = insert_knots(t, coefficients, add, degree)
    _, cov = insert_knots(t, covariance, add, degree)
    _, cov = insert_knots(t, cov.T, add, degree)
    return fine, c, cov


def local_variance(knots: np.ndarray, region_support: tuple[float, float], variance_fn,
                   degree: int = DEGREE, samples: int = 200) -> np.ndarray:
    """Coefficients w (one per basis function of ``knots``, 0 outside the support) with
    sum_j w_j B_j(x) ~ sqrt(variance_fn(x)) over ``region_support``: w w^T added to the
    covariance gives the curve that variance there and nothing outside it (only basis
    functions supported inside it are used)."""
    s0, s1 = region_support
    p = knots.size - degree - 1
    j = np.arange(p)
    local = (knots[j] >= s0 - 1e-9) & (knots[j + degree + 1] <= s1 + 1e-9)
    w = np.zeros(p)
    if not local.any():
        return w
    x = np.linspace(s0, s1, samples)
    x = np.clip(x, knots[degree], np.nextafter(knots[-degree - 1], -np.inf))
    basis = BSpline.design_matrix(x, knots, degree).toarray()[:, local]
    target = np.sqrt(np.maximum(variance_fn(x), 0.0))
    w[local], *_ = np.linalg.lstsq(basis, target, rcond=None)
    return w


def gap_knots(knots: np.ndarray, regions: list[GapRegion], breaks_s, per_gap: int = 7
              ) -> np.ndarray:
    """The knots to insert so that each region's wander has basis functions of its own: its
    ends (where inside the domain and not a break or existing knot) and ``per_gap`` more
    across each gap, spaced evenly."""
    lo, hi = knots[0], knots[-1]
    taken = list(np.unique(knots)) + list(np.asarray(breaks_s, float))
    add: list[float] = []
    for g in regions:
        cand = list(np.linspace(g.a, g.b, per_gap + 2))
        if g.kind == "right" and g.edge > g.b:
            cand.append(0.5 * (g.b + g.edge))
        if g.kind == "left" and g.edge < g.a:
            cand.append(0.5 * (g.a + g.edge))
        span = max(g.b - g.a, 1.0)
        for c in cand:
            if lo < c < hi and min(abs(np.asarray(taken + add) - c)) > 1e-3 * span:
                add.append(float(c))
    return np.array(sorted(add))


def gap_wander(fit: "Fit", covariance: np.ndarray, obt_s: np.ndarray, used: np.ndarray,
               anchored: np.ndarray, breaks_s, min_gap_s: float, prior_per_s: float,
               degree: int = DEGREE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The curve with knots inserted in its gaps (:func:`gap_knots`, the same curve) and its
    covariance with the clock's wander in each gap added (:func:`gap_regions`, level
    :func:`gap_wander_level` from the data): the formal error at an OBT no tag holds grows
    with its distance from the data. Returns (knots, coefficients, covariance)."""
    lo, hi = float(fit.knots[0]), float(fit.knots[-1])
    regions = gap_regions(obt_s, used, anchored, lo, hi, breaks_s, min_gap_s)
    q = gap_wander_level(fit, covariance, regions, prior_per_s, degree)
    if not regions or q <= 0:
        return fit.knots, fit.coefficients, covariance
    knots, coefficients, cov = refine_knots(fit.knots, fit.coefficients, covariance,
                                            gap_knots(fit.knots, regions, breaks_s), degree)
    for g in regions:
        w = local_variance(knots, g.support, g.unit_variance, degree)
        cov = cov + q * np.outer(w, w)
    return knots, coefficients, cov


def transition_window(obt_s: np.ndarray, residuals_s: np.ndarray, break_s: float, size_s: float,
                      max_s: float) -> tuple[float, float]:
    """A heater shift's transition (issue 23 item 3: the shift takes about a minute, and the
    formats inside it were up to 3.2 ms off a step): the linear ramp from ``t0`` to ``t1``
    (each between two tags, ``t0`` <= break <= ``t1``, at most ``max_s`` from the break) that
    best fits what the tags near the break show against the curve continued without the step
    (residual + size after the break), in least squares. A step as sharp as one tag comes out
    as a ramp between the two tags beside it.

    Parameters
    ----------
    obt_s, residuals_s : (n,) arrays
        OBT s (increasing) and the fit's residual, s, of every tag (those left out too).
    break_s, size_s : float
        The break's OBT s and its fitted size, s.

    Returns
    -------
    (t0, t1) : OBT s
    """
    x = np.asarray(obt_s, float)
    near = np.abs(x - break_s) <= 2.0 * max_s
    x, r = x[near], np.asarray(residuals_s, float)[near]
    seen = r + size_s * (x >= break_s)
    cuts = 0.5 * (x[1:] + x[:-1])
    starts = np.concatenate([cuts[(cuts <= break_s) & (cuts >= break_s - max_s)]])
    ends = np.concatenate([cuts[(cuts >= break_s) & (cuts <= break_s + max_s)]])
    if not starts.size or not ends.size:
        return float(break_s), float(break_s)
    t0 = starts[:, None, None]
    t1 = ends[None, :, None]
    ramp = size_s * np.clip((x[None, None, :] - t0) / np.maximum(t1 - t0, 1e-9), 0.0, 1.0)
    cost = np.sum((seen[None, None, :] - ramp) ** 2, axis=2)
    i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    return float(starts[i]), float(ends[j])


def insert_knots(knots: np.ndarray, rows: np.ndarray, new_knots, degree: int = DEGREE
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Boehm's knot insertion: ``rows`` (axis 0: one per basis function of ``knots``, e.g. a
    curve's coefficients or a covariance's rows) in the basis with ``new_knots`` inserted
    one by one (any may repeat one there), exact to rounding and elementwise (no BLAS: the
    same bits with one thread or two). Returns (knots, rows)."""
    t = np.asarray(knots, float)
    q = np.asarray(rows, float)
    for x in np.sort(np.asarray(new_knots, float)):
        r = int(np.searchsorted(t, x, side="right")) - 1      # t[r] <= x < t[r + 1]
        i = np.arange(r - degree + 1, r + 1)
        alpha = ((x - t[i]) / (t[i + degree] - t[i])).reshape((-1,) + (1,) * (q.ndim - 1))
        mid = alpha * q[i] + (1.0 - alpha) * q[i - 1]
        q = np.concatenate([q[:r - degree + 1], mid, q[r:]])
        t = np.insert(t, r + 1, x)
    return t, q


def kink_cover(fit: "Fit", knots: np.ndarray, coefficients: np.ndarray, covariance: np.ndarray,
               obt_s: np.ndarray, kinked: "Fit", degree: int = DEGREE
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The smooth curve's error where the rate steps at a perigee passage (issue 23 item 2:
    the spacecraft heats up within minutes there, seed 8.2 Figure 8.7, mostly in a gap of the
    data; a smooth spline spreads the step over a knot interval each side, up to 180 us off at
    z ~ 5.7 in the gap and z ~ 4 at the tags after it). For each kink of ``kinked`` (the same
    data fitted with a knot of multiplicity ``degree`` at each perigee, :func:`knot_vector`)
    its slope jump J and that jump's error give the step's size, s^2 = J^2 + var J (the
    data's own, as :func:`gap_wander_level` takes a gap's); a unit step (a hinge at the kink)
    fitted as the data are (:meth:`Fit.respond` of the hinge at the tags ``obt_s``) less the
    hinge is the curve's error per unit step, and s^2 e e^T is added to the covariance. The
    curve is the same, on ``knots`` (the published ones) with each kink inserted (where the
    hinge is exact; :func:`insert_knots`, elementwise: the same bits with one BLAS thread or
    two). Returns (knots, coefficients, covariance)."""
    kinks = kinks_of(kinked.knots, degree)
    if not kinks.size:
        return knots, coefficients, covariance
    t = np.asarray(knots, float)
    add = np.concatenate([np.full(max(degree - int(np.sum(t == k)), 0), k) for k in kinks])
    fine, coefficients = insert_knots(t, coefficients, add, degree)
    _, covariance = insert_knots(t, covariance, add, degree)
    _, covariance = insert_knots(t, covariance.T, add, degree)
    # the smooth fit's response to a unit step at each kink, on the fine knots (the published
    # ones are the fit's with gap knots inserted, gap_wander: insert those and the kinks)
    c_kinked = np.linalg.inv(kinked.information)
    hinges = np.maximum(obt_s[None, :] - kinks[:, None], 0.0)
    more = np.concatenate([np.full(int(np.sum(fine == v) - np.sum(fit.knots == v)), v)
                           for v in np.unique(fine)])
    _, response = insert_knots(fit.knots, fit.respond(hinges).T, more, degree)   # (p_fine, k)
    # a hinge at a knot of multiplicity degree is piecewise linear with its corner at a knot:
    # its coefficients are its values at the Greville abscissae
    greville = np.convolve(fine[1:-1], np.ones(degree) / degree, mode="valid")[:fine.size
                                                                               - degree - 1]
    exact = np.maximum(greville[:, None] - kinks[None, :], 0.0)
    for i, k in enumerate(kinks):
        jump, row = kink_jumps(kinked.knots, kinked.coefficients, k - 1.0, k + 1.0, degree)
        size2 = jump ** 2 + max(float(row @ c_kinked @ row), 0.0)
        e = response[:, i] - exact[:, i]
        covariance = covariance + size2 * np.outer(e, e)
    return fine, coefficients, covariance


def transition_cover(knots: np.ndarray, coefficients: np.ndarray, covariance: np.ndarray,
                     windows, degree: int = DEGREE
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The model is a step at each break; over its transition (``windows``: (break, t0, t1,
    size) each, :func:`transition_window`) the true offset ramps. A formal error that covers
    the shift there: the linear ramp's distance from the step, |size| (x - t0) / (t1 - t0)
    before the break and |size| (t1 - x) / (t1 - t0) after it (started a quarter of the
    window early, as a basis function rises from zero flat), added to the covariance on
    basis functions that live inside the window so widened (knots inserted, the same curve).
    Returns (knots, coefficients, covariance in the finer basis, the cover added to it)."""
    sides = []
    for b, t0, t1, size in windows:
        if t1 - t0 <= 0:
            continue
        span = t1 - t0
        # a basis function starts flat: its support begins a quarter of the window early
        # so that it is up to the ramp's distance at the window's first instants
        e = 0.25 * span
        mag = abs(size)
        if b - t0 > 1e-3:
            sides.append((t0 - e, b, lambda x, a=t0 - e, span=span, s=mag:
                          (s * np.clip((x - a) / span, 0.0, 1.0)) ** 2))
        if t1 - b > 1e-3:
            sides.append((b, t1 + e, lambda x, z=t1 + e, span=span, s=mag:
                          (s * np.clip((z - x) / span, 0.0, 1.0)) ** 2))
    if not sides:
        return knots, coefficients, covariance, np.zeros_like(covariance)
    lo, hi = knots[0], knots[-1]
    existing = np.unique(knots)
    add: list[float] = []
    for a, b, _ in sides:
        for c in np.linspace(a, b, 6):
            if lo < c < hi and np.min(np.abs(np.concatenate([existing, add]) - c)) > 1e-3:
                add.append(float(c))
    knots, coefficients, covariance = refine_knots(knots, coefficients, covariance,
                                                   np.sort(add), degree)
    cover = np.zeros_like(covariance)
    for a, b, fn in sides:
        w = local_variance(knots, (a, b), fn, degree)
        cover += np.outer(w, w)
    return knots, coefficients, covariance, cover


def step_statistic(residuals_s: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Step detection on the fit residuals: at each split i (between tag i-1 and i) the
    median of the ``window`` residuals after less the median of those before, and its
    significance against the robust scatter (median of w values: sigma 1.2533 s/sqrt(w)).
    Returns (step_s, z) for splits window..n-window (NaN elsewhere)."""
    n = residuals_s.size
    step = np.full(n, np.nan)
    z = np.full(n, np.nan)
    if n < 2 * window + 1:
        return step, z
    med = np.median(sliding_window_view(residuals_s, window), axis=1)   # med[k]: k..k+w-1
    i = np.arange(window, n - window + 1)
    step[i] = med[i] - med[i - window]
    sigma = robust_sigma(residuals_s)
    z[i] = step[i] / max(sigma * 1.2533 * np.sqrt(2.0 / window), 1e-15)
    return step, z


def locate_step(obt_s: np.ndarray, residuals_s: np.ndarray, guess: int, window: int
                ) -> tuple[int, float]:
    """The split (tag index: the first after the step) within ``window`` of ``guess`` where a
    line plus a step fits the residuals best, and that step's size, s."""
    lo, hi = max(1, guess - window), min(obt_s.size - 1, guess + window)
    a, b = max(0, lo - 3 * window), min(obt_s.size, hi + 3 * window)
    x = obt_s[a:b] - obt_s[guess]
    y = residuals_s[a:b]
    best = (np.inf, guess, 0.0)
    for split in range(lo, hi + 1):
        design = np.column_stack([np.ones_like(x), x, (np.arange(a, b) >= split).astype(float)])
        coef, *_ = np.linalg.lstsq(design, y, rcond=None)
        rss = float(np.sum((y - design @ coef) ** 2))
        if rss < best[0]:
            best = (rss, split, float(coef[2]))
    return best[1], best[2]
