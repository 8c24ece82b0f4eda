"""The station delay zero points of the clock's fit and the bridged station delays read from
them (issue 26; seed 8.2: "Goldstone ... re-calibrated ... relative to Odenwald and Perth"),
numpy/scipy on arrays only: the stretches of uncertain delay that get a zero point
(:func:`delay_zero_points`), the rows whose level is tied (:func:`anchored_rows`), and each
zero point's value and error from a fit (:func:`bridge_zero_points`: the curve marginalised,
the gaps' steps, the smoothing bias and the clock's wander between the stretch and the tied
tags). The spline fit they read is :mod:`hipcal_ros.estimators.clock_spline`'s; the stage
that publishes them on ``/hipcal/clock/station_delays`` is
:class:`hipcal_ros.estimators.clock.ClockStage`.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.interpolate import BSpline

from .clock_spline import DEGREE, Fit, gap_steps


def delay_zero_points(format_counter: np.ndarray, station: np.ndarray,
                      uncalibrated: np.ndarray, delay_sigma_s: np.ndarray,
                      uncalibrated_sigma_s: float, max_gap_formats: int = 60
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The zero points of a fit (:func:`fit_spline`): one per stretch of tags whose station
    delay is uncertain — not calibrated (flag bit 2; prior ``uncalibrated_sigma_s``), or
    calibrated from a hand-over to within ``delay_sigma_s`` (that prior: the error the
    corrected times carry, common to the stretch). A stretch is a run of one station with one
    delay error, without another station's formats or a gap of more than
    ``max_gap_formats``. Returns (stretch id per tag, -1 where the delay is exact; prior per
    id, s)."""
    n = format_counter.size
    sigma = np.where(uncalibrated, uncalibrated_sigma_s, np.asarray(delay_sigma_s, float))
    uncertain = sigma > 0
    out = np.full(n, -1)
    if not uncertain.any():
        return out, np.zeros(0)
    new = np.ones(n, bool)
    new[1:] = ((station[1:] != station[:-1]) | (sigma[1:] != sigma[:-1])
               | (np.diff(format_counter) > max_gap_formats))
    run = np.cumsum(new) - 1
    ids, first = np.unique(run[uncertain], return_index=True)
    out[uncertain] = np.searchsorted(ids, run[uncertain])
    return out, sigma[uncertain][first]


#: a zero point whose prior is tighter than this ties the curve's level (a stretch calibrated at
#: a hand-over); looser (uncalibrated, 0.1 s) gives only the curve's shape
ANCHOR_SIGMA_S = 1e-3


def anchored_rows(zeros: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The rows whose level is tied, from (zero point id per row, prior per id): no free
    zero point, or one whose prior is below ANCHOR_SIGMA_S. The clock's wander is counted
    between them (:func:`gap_wander`, :func:`bridge_wander_variance`)."""
    zero_id, zero_sigma = zeros
    anchored = zero_id < 0
    if zero_sigma.size:
        anchored |= (zero_id >= 0) & (zero_sigma[np.maximum(zero_id, 0)] < ANCHOR_SIGMA_S)
    return anchored


# -- issue 26: the zero points of uncalibrated stretches as bridged station delays -----------

def zero_point_values(fit: Fit, obt_s: np.ndarray, offset_s: np.ndarray,
                      zero_id: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The zero points :func:`fit_spline` solved for (it keeps only the curve): at each tag of
    stretch k, offset = curve + zero point + residual, so the zero point is the offset less
    the curve and the residual there (the same at every tag of the stretch, to rounding; the
    mean is taken). Returns (stretch ids, increasing; zero point per id, s)."""
    zid = np.asarray(zero_id)
    ids = np.unique(zid[zid >= 0])
    if ids.size == 0:
        return ids, np.zeros(0)
    curve = BSpline.design_matrix(obt_s, fit.knots, DEGREE) @ fit.coefficients
    has = zid >= 0
    z_tag = (offset_s - curve - fit.residuals)[has]
    k = np.searchsorted(ids, zid[has])
    return ids, np.bincount(k, z_tag, ids.size) / np.bincount(k, minlength=ids.size)


def zero_point_covariance(fit: Fit, steps: np.ndarray | None = None,
                          step_sigma: np.ndarray | None = None) -> np.ndarray:
    """(m, m) covariance of a fit's m zero points (stretch ids in increasing order): their
    block of the inverse of the fit's normal matrix (the curve marginalised, the residual
    variance scaled as the curve's), plus for each gap row of :func:`gap_steps` the zero
    points' response to a step of its sigma in the data there (the clock's rate changing
    somewhere in the gap moves a level bridged across it; the true delay does not move, so
    the whole response is error)."""
    p = fit.coefficients.size
    m = fit.normal.shape[0] - p
    if m <= 0:
        return np.zeros((0, 0))
    factor = scipy.linalg.cho_factor(fit.normal)
    unit = np.zeros((p + m, m))
    unit[p:] = np.eye(m)
    cov = scipy.linalg.cho_solve(factor, unit)[p:]
    if steps is not None and len(steps):
        rhs = fit.full_design.T @ np.asarray(steps, float)[:, fit.used].T / fit.variance_s2
        dz = scipy.linalg.cho_solve(factor, rhs)[p:]          # (m, k)
        cov = cov + (dz * np.asarray(step_sigma) ** 2) @ dz.T
    return 0.5 * (cov + cov.T)


def bridge_wander_variance(stretch_obt_s: np.ndarray, tied_obt_s: np.ndarray,
                           used_obt_s: np.ndarray, breaks_s, wander_per_s: float,
                           min_gap_s: float, spacing_s: float = 0.0) -> float:
    """The clock's wander between a bridged stretch and the tags of tied level that carry it
    (issue 23 item 2's integrated random walk of the rate, level ``wander_per_s`` from
    :func:`gap_wander_level`), as the variance it adds to the stretch's zero point. The
    stretch's own tags give its shape and rate, not its level: the level is carried from the
    tied tags across each gap (longer than ``min_gap_s``) between them and the stretch, and
    across a gap of length g whose rates are known at both ends the walk's integral has
    variance q g^3 / 12. The curve's rate at a gap's end is an average over about a knot
    interval (``spacing_s``), so the level is carried over g + spacing_s / 2 (on synthetic
    walks of 1e-18 and 1e-17 /s across 1800-3600 s gaps, tests/unit/test_clock_bridges.py,
    g alone gave a quarter of the variance seen). The sum over the gaps on one side; the two
    sides (where both hold tied tags inside the stretch's piece between ``breaks_s``)
    combined as independent."""
    x = np.asarray(stretch_obt_s, float)
    tied = np.asarray(tied_obt_s, float)
    if x.size == 0 or tied.size == 0 or not wander_per_s > 0:
        return 0.0
    lo, hi = float(x.min()), float(x.max())
    brk = np.asarray(breaks_s, float)
    piece_lo = float(brk[brk <= lo].max()) if (brk <= lo).any() else -np.inf
    piece_hi = float(brk[brk > hi].min()) if (brk > hi).any() else np.inf
    used = np.sort(np.asarray(used_obt_s, float))

    def side(a: float, b: float) -> float:
        tags = used[(used >= a) & (used <= b)]
        gaps = np.diff(tags)
        gaps = gaps[gaps > min_gap_s] + 0.5 * spacing_s
        return float(wander_per_s * np.sum(gaps ** 3) / 12.0)
    before = tied[(tied < lo) & (tied >= piece_lo)]
    after = tied[(tied > hi) & (tied < piece_hi)]
    sides = ([side(float(before.max()), lo)] if before.size else []) + \
        ([side(hi, float(after.min()))] if after.size else [])
    if not sides:
        return 0.0
    if min(sides) <= 0:
        return 0.0      # tied tags adjoin the stretch on one side: no gap carries its level
    return 1.0 / sum(1.0 / v for v in sides)


def bridge_zero_points(fit: Fit, obt_s: np.ndarray, offset_s: np.ndarray, used: np.ndarray,
                       zero_id: np.ndarray, breaks_s, min_gap_s: float, finer: Fit | None = None,
                       tied: np.ndarray | None = None, wander_per_s: float = 0.0
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Issue 26, seed 8.2 ("Goldstone ... re-calibrated ... relative to Odenwald and Perth"):
    the zero point a fit gave each stretch of uncertain delay is that station's delay error
    over the stretch relative to what ties the curve (the reference stations, hand-overs),
    bridged by the clock's continuity. Returns (stretch ids, zero points s, covariance s^2):
    :func:`zero_point_values`, :func:`zero_point_covariance` with the gaps' steps
    (:func:`gap_steps` of the tags ``used``) and, given the fit one spacing ``finer``, the
    smoothing bias as one systematic term (its zero points less these), as the curve's
    covariance takes it; given the tags of tied level ``tied`` and the wander's level, each
    zero point's :func:`bridge_wander_variance` (independent per stretch)."""
    ids, value = zero_point_values(fit, obt_s, offset_s, zero_id)
    if ids.size == 0:
        return ids, value, np.zeros((0, 0))
    steps, step_sigma = gap_steps(obt_s, used, fit, breaks_s, min_gap_s)
    cov = zero_point_covariance(fit, steps, step_sigma)
    if finer is not None:
        fine_ids, fine_value = zero_point_values(finer, obt_s, offset_s, zero_id)
        if np.array_equal(fine_ids, ids):
            bias = fine_value - value
            cov = cov + np.outer(bias, bias)
    if tied is not None and wander_per_s > 0:
        x = np.asarray(obt_s, float)
        anchors = x[np.asarray(tied, bool) & np.asarray(used, bool)]
        tags = x[np.asarray(used, bool)]
        cov = cov + np.diag([bridge_wander_variance(x[(zero_id == k) & used], anchors, tags,
                                                    breaks_s, wander_per_s, min_gap_s,
                                                    float(fit.spacing_s or 0.0))
                             for k in ids.tolist()])
    return ids, value, cov
