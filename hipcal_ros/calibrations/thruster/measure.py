"""Velocity change of each firing on all three axes from the reconstructed rates (seed 8.4:
"Using the reconstructed attitude the changes in velocity on all three axes across a thruster
firing were measured"): local polynomial fits of the rates on short stretches before and after
the firing's frame, differenced at the firing time, vectorised over the firings."""
from __future__ import annotations

import dataclasses

import numpy as np

from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ
from .inputs import FLAG_NO_ATTITUDE, FiringEvents


@dataclasses.dataclass(frozen=True)
class MeasureParams:
    """How the rates around a firing are fitted.

    Attributes
    ----------
    degree : int
        Degree of the local polynomial on each side (1: the torques' acceleration over a
        minute; the rates' smooth terms have periods of 640 s and more).
    max_samples : int
        Longest stretch on each side, attitude samples (frames of 32/15 s).
    min_samples : int
        Fewest samples a side needs for a measurement.
    max_lead_ticks : int
        Farthest the nearest sample of a side may lie from the blocked stretch (more: the
        fit would extrapolate over a gap in the attitude).
    gap_ticks : int
        A larger step between consecutive samples is a gap the fits do not cross (firings in
        a telemetry gap are not recorded).
    """

    degree: int = 1
    max_samples: int = 30
    min_samples: int = 8
    max_lead_ticks: int = 2 * FRAME_TICKS
    gap_ticks: int = 3 * FRAME_TICKS // 2


@dataclasses.dataclass(frozen=True)
class VelocityChanges:
    """Measured change of the rates across each event (satellite axes).

    Attributes
    ----------
    dw_rad_s : (E, 3) float
        Rate after minus rate before, both fits evaluated at the event's eval_ticks; NaN
        where not measured.
    sigma_rad_s : (E, 3) float
        Formal error of each, from the two fits' residuals.
    n_before, n_after : (E,) int
        Samples in each fit.
    rms_before_rad_s, rms_after_rad_s : (E, 3) float
        Residual rms of each fit.
    flags : (E,) uint16
        The events' flags with FLAG_NO_ATTITUDE where a side had too few samples.
    """

    dw_rad_s: np.ndarray
    sigma_rad_s: np.ndarray
    n_before: np.ndarray
    n_after: np.ndarray
    rms_before_rad_s: np.ndarray
    rms_after_rad_s: np.ndarray
    flags: np.ndarray

    @property
    def measured(self) -> np.ndarray:
        return (self.flags & FLAG_NO_ATTITUDE) == 0


def _segments(ticks, blocked_starts, blocked_ends, gap_ticks):
    """Segment number of each sample (a new one after every gap and every boundary of a
    blocked stretch) and whether the sample is blocked; O(K log N) in the K boundaries."""
    n = len(ticks)
    cut = np.zeros(n + 1, dtype=np.int64)
    # a boundary point p lies between samples i-1 and i for i = first sample >= p ... a
    # sample at p itself is inside [p, end): the same cut
    np.add.at(cut, np.searchsorted(ticks, blocked_starts, side="left"), 1)
    np.add.at(cut, np.searchsorted(ticks, blocked_ends, side="left"), 1)
    cut[1:n][np.diff(ticks) > gap_ticks] += 1
    seg = np.cumsum(cut[:n] > 0)
    depth = np.zeros(n + 1, dtype=np.int64)
    np.add.at(depth, np.searchsorted(ticks, blocked_starts, side="left"), 1)
    np.add.at(depth, np.searchsorted(ticks, blocked_ends, side="left"), -1)
    inside = np.cumsum(depth[:n]) > 0
    return seg, inside


def local_fit_at(ticks, rates, anchor, direction, eval_ticks, seg, blocked, p: MeasureParams):
    """Least-squares polynomial of the rates on the samples from ``anchor`` going
    ``direction`` (-1 back, +1 forward) within its segment, evaluated at ``eval_ticks``.

    Returns (value (E, 3), variance (E, 3), n (E,), rms (E, 3)); value NaN where fewer than
    ``min_samples``. Vectorised: one (E, L, degree+1) design, batched normal equations."""
    n_s = len(ticks)
    steps = np.arange(p.max_samples)
    idx = anchor[:, None] + direction * steps[None, :]
    inside = (idx >= 0) & (idx < n_s)
    idx_c = np.clip(idx, 0, n_s - 1)
    anchor_c = np.clip(anchor, 0, n_s - 1)
    mask = inside & (seg[idx_c] == seg[anchor_c][:, None]) & ~blocked[idx_c]
    mask &= ((anchor >= 0) & (anchor < n_s))[:, None]
    # stop at the first sample outside (a segment is contiguous, so this only trims the end)
    mask = np.cumprod(mask, axis=1).astype(bool)
    n = mask.sum(axis=1)
    scale_s = p.max_samples * FRAME_TICKS / OBT_TICK_HZ
    x = ((ticks[idx_c] - eval_ticks[:, None]).astype(np.float64) / OBT_TICK_HZ) / scale_s
    design = x[..., None] ** np.arange(p.degree + 1)          # (E, L, P)
    w = mask.astype(np.float64)
    y = rates[idx_c]                                          # (E, L, 3)
    dw = design * w[..., None]
    normal = np.matmul(dw.transpose(0, 2, 1), design)         # (E, P, P)
    rhs = np.matmul(dw.transpose(0, 2, 1), y)                 # (E, P, 3)
    ok = n >= max(p.min_samples, p.degree + 2)
    normal[~ok] = np.eye(p.degree + 1)
    inv = np.linalg.inv(normal)
    coef = inv @ rhs                                          # (E, P, 3)
    resid = (y - np.matmul(design, coef)) * w[..., None]
    dof = np.maximum(n - (p.degree + 1), 1)
    s2 = np.sum(resid**2, axis=1) / dof[:, None]
    value = np.where(ok[:, None], coef[:, 0, :], np.nan)      # x = 0 at eval_ticks
    var = np.where(ok[:, None], s2 * inv[:, 0, 0][:, None], np.nan)
    return value, var, np.where(ok, n, 0), np.sqrt(np.where(ok[:, None], s2, np.nan))


def measure_velocity_changes(rate_obt_ticks, rates_rad_s, events: FiringEvents,
                             excluded=np.zeros((0, 2)), params: MeasureParams = MeasureParams()
                             ) -> VelocityChanges:
    """Velocity change of each event on all three axes (seed 8.4: the changes in velocity
    across a thruster firing measured from the reconstructed attitude).

    On each side of the event's blocked stretch (the firing's frame, or a de-storage spin) a
    polynomial of ``params.degree`` is fitted to the rates over up to ``max_samples``
    samples, stopping at other events' blocked stretches, at ``excluded`` intervals
    (de-storage spins, unusable stretches) and at gaps in the attitude; the two are
    differenced at the event's eval_ticks. The formal error is the quadrature sum of the
    two fits' errors at that point from their residuals (white residuals assumed: the
    reconstructed rates' errors are correlated over tens of seconds, so this error is a
    lower bound; the calibration adds the scatter it finds, see ``model.fit_calibration``).

    Parameters
    ----------
    rate_obt_ticks : (N,) int
        OBT of the attitude samples (AttitudeBlock obt_ticks, frame middles), increasing.
    rates_rad_s : (N, 3) float
        Reconstructed inertial rates, satellite axes.
    events : FiringEvents
        From ``inputs.group_events``.
    excluded : (K, 2) int
        [start, end) OBT ticks the fits must not use.
    """
    ticks = np.asarray(rate_obt_ticks, dtype=np.int64)
    rates = np.asarray(rates_rad_s, dtype=np.float64)
    exc = np.asarray(excluded, dtype=np.int64).reshape(-1, 2)
    e = len(events)
    if e == 0 or len(ticks) == 0:
        nan3 = np.full((e, 3), np.nan)
        return VelocityChanges(nan3, nan3.copy(), np.zeros(e, int), np.zeros(e, int), nan3.copy(),
                               nan3.copy(), events.flags | np.uint16(FLAG_NO_ATTITUDE))
    starts = np.concatenate([events.start_ticks, exc[:, 0]])
    ends = np.concatenate([events.end_ticks, exc[:, 1]])
    seg, blocked = _segments(ticks, starts, ends, params.gap_ticks)
    before = np.searchsorted(ticks, events.start_ticks, side="left") - 1
    after = np.searchsorted(ticks, events.end_ticks, side="left")
    n_s = len(ticks)
    near_b = (before >= 0) & (events.start_ticks - ticks[np.clip(before, 0, n_s - 1)]
                              <= params.max_lead_ticks)
    near_a = (after < n_s) & (ticks[np.clip(after, 0, n_s - 1)] - events.end_ticks
                              <= params.max_lead_ticks)
    vb, varb, nb, rb = local_fit_at(ticks, rates, np.where(near_b, before, -1), -1,
                                    events.eval_ticks, seg, blocked, params)
    va, vara, na, ra = local_fit_at(ticks, rates, np.where(near_a, after, n_s), +1,
                                    events.eval_ticks, seg, blocked, params)
    dw = va - vb
    sigma = np.sqrt(vara + varb)
    missing = ~np.all(np.isfinite(dw), axis=1)
    flags = events.flags | np.where(missing, FLAG_NO_ATTITUDE, 0).astype(np.uint16)
    return VelocityChanges(dw, sigma, nb, na, rb, ra, flags)
