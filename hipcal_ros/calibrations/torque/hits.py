"""Impulsive hits of the satellite (seed 8.6: "two fairly major ones, causing rotation rate
changes of the order of 2 arcsec/s, and 10 to 15 smaller ones"): found in the reconstructed
rates, each with its time, its jump (rate after - rate before, satellite axes) and an honest
formal error, so that the torque fit can leave them out.

What a hit looks like in the reconstructed rates. The attitude reconstruction (seed 8.3) fits
the attitude by a smoothing spline whose knots know of the firings but not of a hit: the true
attitude error gets a kink of slope J at the hit, the spline's derivative turns the rate step
J into a ramp over about one knot spacing (+-15 frames for 60 s knots), with an overshoot of
~12 % half a knot later and a ringing that decays over ~3 knots (the simulator's
reconstruction: 0.67"/s rate error at a 2"/s hit). A step detector of lines over +-10 frames
sees 2 % of it.

So the shape looked for is the reconstruction's own response to a step (:func:`step_response`:
the derivative of a least-squares cubic spline, knots every ``knot_s`` at a phase unknown to
the node, fitted to a unit kink), in three steps, each on whole arrays:

1. Scan (:func:`scan`): a matched filter, at each frame boundary the step's coefficient of a
   local least-squares fit of a degree-2 polynomial (the torque-driven rates) and the
   phase-averaged response over +-``half_width`` frames, per axis: one correlation over the
   orbit. Its window must lie in one derivative stretch (no firing, no gap, no de-storage
   spin: :func:`.accelerations.stretch_labels`) ``edge_frames`` clear of its ends, and in
   quiet frames (:func:`quiet_frames`: ``margin_s`` from a de-storage spin, a sun-pointing
   interval or a firing the thruster node could not measure, whose rate changes the spline
   smooths alike; no eclipse edge, where the solar torque switching is a kink). The filter's
   noise is measured on the data: per axis the robust scatter of its output over the
   boundaries scanned, apart by how near the window comes to its stretch's ends
   (:func:`binned_sigma`: the reconstruction's errors grow towards a firing, ~2x from 90 to
   20 frames), so its correlated errors are in it. A candidate is the largest within
   ``zone_frames`` whose root of the chi-square over the axes exceeds the chi-square-3
   threshold of ``false_alarms`` per orbit (over the independent windows scanned), and never
   less than ``min_sigma`` (the errors' tails are not Gaussian: on 10 simulated orbits
   without hits the scan reaches 25).
2. Measure (:func:`measure`): the rates over the widest window in the stretch (up to
   ``fit_frames`` a side, at least ``half_width``, else it is not measured) fitted by the polynomial and J times the response, for every knot
   phase and a sharp step (a reconstruction with a knot there), over hit times as far as the
   scan's window reaches (at some knot phases its side lobes outdo the main one) and then in
   quarter frames about the best; the least squares' best gives the time, J is that linear
   estimator's output. Its error: the same estimator applied where the same window fits
   elsewhere in the orbit, as near its stretch's ends, the robust scatter per axis (the
   reconstruction's correlated noise as it is in this orbit), times the window's misfit (its
   residual against the same fit's elsewhere) where the shape is not quite right, and in
   quadrature ``shape_error`` times |J| (where the star transits fell, which shapes the
   response, is not known: 16 synthetic hits of 0.1-2.5"/s, errors up to 12 % of |J|).
3. A candidate is a hit when its measured sqrt(sum (J / sigma)^2) exceeds the threshold too
   and |J| is at least ``min_jump_rad_s`` (0.1"/s: the reconstruction's own error steps next
   to firings reach 0.09"/s at up to 13 sigma on simulated days without hits); its zone (``zone_frames`` either side: the ringing) is then taken, and the accelerations
   leave it out of the fit (:func:`.accelerations.accelerations`).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_lsq_spline
from scipy.ndimage import correlate1d, maximum_filter1d, minimum_filter1d
from scipy.stats import chi2

from ...estimators.base import robust_sigma_columns
from ...mission.constants import ARCSEC_RAD


@dataclass
class HitScan:
    """Parameters of the search (defaults: the simulated reconstruction's 60 s knots)."""
    knot_s: float = 60.0            # the reconstruction's knot spacing, s
    half_width: int = 40            # the scan's window, frames a side (~1.4 knots)
    edge_frames: int = 20           # frames kept clear of a stretch's ends besides
    degree: int = 2                 # local polynomial of the torque-driven rates
    false_alarms: float = 0.01      # per orbit (a chi-square-3 threshold)
    min_sigma: float = 12.0         # and never below this many sigma (non-Gaussian tails)
    min_jump_rad_s: float = 0.1 * ARCSEC_RAD   # |J| of a hit at least
    zone_frames: int = 112          # a hit's zone: +-4 knots (its ringing), excluded from the fit
    fit_frames: int = 80            # the measurement's window, up to this many frames a side
    shape_error: float = 0.03       # the response's shape error, a share of |J| on each axis
    phases: int = 16                # knot phases tried per knot spacing
    shifts: int = 8                 # hit times tried: whole frames either side of the boundary
                                    # beyond the scan's window (then quarter frames about the best)
    distance_bins: tuple = (0, 30, 45, 60, 90)   # frames clear of the stretch's ends: noise bins
    quiet_margin_s: float = 480.0   # not searched this near a spin, sun-pointing, an unknown firing


#: resolution of the tabulated step response, s (linear interpolation between: its error is
#: below 1e-6 of the jump)
RESPONSE_STEP_S = 0.1


@functools.lru_cache(maxsize=8)
def _response_table(knot_s: float, phases: int, span: int = 8):
    """Per knot phase the derivative of the least-squares cubic spline (knots ``phase + n
    knot_s``) of the unit kink max(0, tau) sampled every second, tabulated every
    :data:`RESPONSE_STEP_S` over +-(span - 1) knots: (grid (G,), table (G, phases))."""
    x = np.arange(-span * knot_s, span * knot_s, 1.0) + 0.5
    grid = np.arange(-(span - 1) * knot_s, (span - 1) * knot_s + RESPONSE_STEP_S / 2,
                     RESPONSE_STEP_S)
    table = np.empty((phases, grid.size))
    for i, phase in enumerate(np.arange(phases) * knot_s / phases):
        inner = np.arange(-span + 1, span) * knot_s + phase
        knots = np.r_[[x[0]] * 4, inner, [x[-1]] * 4]
        table[i] = make_lsq_spline(x, np.maximum(x, 0.0), knots, k=3).derivative()(grid)
    table[:, grid < -(span - 2) * knot_s] = 0.0      # the far ends: no response, all of it
    table[:, grid > (span - 2) * knot_s] = 1.0
    return grid, np.ascontiguousarray(table.T)       # (G, phases): rows gathered below


def step_response(tau_s, knot_s: float = 60.0, phases: int = 16):
    """The reconstructed rates' response to a unit rate step at tau = 0 (seed 8.3's spline
    reconstruction, knots every ``knot_s`` unaware of the step), per knot phase (the knots at
    phase + n knot_s from the step): (phases, len(tau)); 0 well before, 1 well after (beyond
    6 knots exactly)."""
    grid, table = _response_table(float(knot_s), int(phases))
    tau = np.clip(np.asarray(tau_s, float).ravel(), grid[0], grid[-1])
    pos = (tau - grid[0]) / RESPONSE_STEP_S
    i = np.minimum(pos.astype(int), grid.size - 2)
    f = pos - i
    return (table[i] * (1 - f)[:, None] + table[i + 1] * f[:, None]).T


def _design(x_frames, degree, template):
    xs = x_frames / max(np.abs(x_frames).max(), 1.0)
    return np.column_stack([xs ** d for d in range(degree + 1)] + [template])


def quiet_frames(t_s, frame_s, sunlit=None, sun_pointing=None, loud_intervals=(),
                 margin_s=480.0, switch_frames=15):
    """Frames a hit may be looked for in: not within ``margin_s`` of a de-storage spin, a
    sun-pointing interval (its slews) or a firing the thruster node could not measure
    (``loud_intervals`` (m, 2): rate changes the reconstruction smooths like a hit, its
    ringing reaching ~4 knots), and not within ``switch_frames`` of a change of the sunlit
    fraction (the solar torque switching at an eclipse edge: a kink of the rates)."""
    t = np.asarray(t_s, float)
    n = t.size
    quiet = np.ones(n, bool)
    iv: np.ndarray = np.asarray(loud_intervals, float).reshape(-1, 2)
    if sun_pointing is not None and np.any(sun_pointing):
        sp = np.asarray(sun_pointing, bool)
        edges = np.flatnonzero(np.diff(np.r_[False, sp, False].astype(int)))
        iv = np.vstack([iv, np.column_stack([t[edges[::2]], t[np.minimum(edges[1::2], n) - 1]])])
    for lo, hi in iv:
        quiet &= ~((t >= lo - margin_s) & (t <= hi + margin_s))
    if sunlit is not None:
        f = np.asarray(sunlit, float)
        width = 2 * int(switch_frames) + 1
        quiet &= (maximum_filter1d(f, width) - minimum_filter1d(f, width)) < 1e-3
    return quiet


def edge_frames_of(labels, lo, hi):
    """For every boundary k: how many frames the window k+lo .. k+hi-1 stays clear of its
    stretch's ends (-1 where it is not inside one stretch)."""
    labels = np.asarray(labels)
    n = labels.size
    out = np.full(n, -1)
    if n == 0:
        return out
    new = np.r_[True, labels[1:] != labels[:-1]]
    starts = np.flatnonzero(new)
    run = np.cumsum(new) - 1
    first = starts[run]
    last = np.r_[starts[1:] - 1, n - 1][run]
    k = np.arange(n)
    a, b = k + lo, k + hi - 1
    inside = (a >= 0) & (b < n)
    aa, bb = np.clip(a, 0, n - 1), np.clip(b, 0, n - 1)
    ok = inside & (labels[aa] >= 0) & (run[aa] == run[bb])
    out[ok] = np.minimum(aa - first[aa], last[bb] - bb)[ok]
    return out


def _quiet_windows(quiet, lo, hi):
    """True for boundaries k whose frames k+lo .. k+hi-1 are all quiet."""
    q = np.asarray(quiet, bool)
    n = q.size
    k = np.arange(n)
    loud = np.concatenate([[0], np.cumsum(~q)])
    qa, qb = np.clip(k + lo, 0, n), np.clip(k + hi, 0, n)
    return (loud[qb] - loud[qa] == 0) & (k + lo >= 0) & (k + hi <= n)


def binned_sigma(values, ok, distance, edges, min_count=200):
    """Per boundary the robust scatter (3 axes) of ``values`` over the ok boundaries of its
    bin of ``distance`` (frames clear of the stretch's ends; the reconstruction's errors grow
    towards a firing, ~2x from 90 to 20 frames); a bin with fewer than ``min_count`` takes the
    scatter of the nearest bin nearer the ends that has them (the larger), else of all.
    Returns (sigma (n, 3), per bin (len(edges), 3))."""
    n = len(values)
    b = np.clip(np.searchsorted(np.asarray(edges), distance, side="right") - 1, 0, len(edges) - 1)
    table: np.ndarray = np.empty((len(edges), 3))
    last = None     # the scatter of all only where a bin nearer the ends has too few (its
    for j in range(len(edges)):     # medians cost as much as every bin's together)
        sel = ok & (b == j)
        if sel.sum() >= min_count:
            last = robust_sigma_columns(values[sel])
        elif last is None:
            last = robust_sigma_columns(values[ok]) if ok.any() else np.full(3, np.nan)
        table[j] = last
    table = np.asarray(np.where(table > 0, table, np.inf))
    return (table[b] if n else np.zeros((0, 3))), table


def _filter_output(w, weights, lo):
    """sum_j weights[j] w[k + lo + j] for every boundary k, (n, 3) (0 where the window leaves
    the array: such k are never ok)."""
    n, m = len(w), weights.size
    c = m // 2
    # correlate1d (centred): out[i] = sum_j weights[j] w[i + j - c]; wanted at i = k + lo + c
    # (the three axes in one call along axis 0: each column's sums the same to the bit)
    full = correlate1d(w, weights, axis=0, mode="constant")
    out = np.zeros_like(full)
    shift = lo + c
    # out[k] = full[k + shift] where 0 <= k + shift < n (a slice, not a gather)
    k0, k1 = max(-shift, 0), min(n - shift, n)
    if k1 > k0:
        out[k0:k1] = full[k0 + shift:k1 + shift]
    return out


def scan(t_s, w_rad_s, labels, quiet, frame_s, config: HitScan | None = None):
    """The matched filter of the module docstring over every boundary.

    Returns (jump estimate (n, 3) rad/s, ok (n,), sigma (n, 3) rad/s (its bin's scatter),
    z (n,): the root of the chi-square over the axes, 0 where not scanned, threshold)."""
    cfg = config or HitScan()
    w = np.where(np.isfinite(w_rad_s), w_rad_s, 0.0)
    n, h = len(w), cfg.half_width
    x = np.arange(-h, h) + 0.5
    template = step_response(x * frame_s, cfg.knot_s, cfg.phases).mean(axis=0)
    weights = np.linalg.pinv(_design(x, cfg.degree, template))[-1]
    distance = edge_frames_of(labels, -h, h)
    ok = (distance >= cfg.edge_frames) & _quiet_windows(quiet, -h, h)
    jumps = _filter_output(w, weights, -h)
    if ok.sum() < 20 * h:
        return jumps, ok, np.full((n, 3), np.nan), np.zeros(n), np.inf
    sigma, _ = binned_sigma(jumps, ok, distance, cfg.distance_bins)
    z = np.where(ok, np.sqrt(np.sum((jumps / sigma) ** 2, axis=1)), 0.0)
    trials = max(ok.sum() / h, 1.0)
    threshold = max(float(np.sqrt(chi2.isf(cfg.false_alarms / trials, 3))), cfg.min_sigma)
    return jumps, ok, sigma, z, threshold


@dataclass
class RateJump:
    """An impulsive change of the rates that no firing explains (seed 8.6: hits by external
    objects, ~2 arcsec/s for the two major ones, 10-15 smaller)."""
    utc_s: float               # the hit's instant (the best response's step), s
    frame: int                 # index of the first frame whose middle follows it
    jump_rad_s: np.ndarray     # (3,) rate after - rate before, satellite axes
    sigma_rad_s: np.ndarray    # (3,) formal error of the jump
    significance: float        # sqrt(sum over axes (jump / sigma)^2)
    misfit: float = 1.0        # the window's residual against the same fit elsewhere (ratio)
    phase_s: float = float("nan")   # knot phase of the best response (nan: a sharp step)


def _window_of(labels, quiet, taken, k0, cfg):
    """Frame indices of the measurement's window at boundary ``k0``: as far as ``fit_frames``
    a side within its stretch's quiet frames not taken by another hit, ``edge_frames`` clear
    of the stretch's ends; empty where that leaves less than the scan's ``half_width`` on a
    side (shorter windows next to a firing took its ringing for hits: 0.19"/s at 16 sigma,
    seed 6)."""
    n = labels.size
    if not 0 < k0 < n or labels[k0] < 0:
        return np.zeros(0, int)
    same = (labels == labels[k0]) & quiet & ~taken
    reach = cfg.fit_frames + cfg.edge_frames
    before = same[max(k0 - reach, 0):k0][::-1]
    after = same[k0:k0 + reach]
    a = int(np.argmin(before)) if not before.all() else before.size
    b = int(np.argmin(after)) if not after.all() else after.size
    a = min(a - cfg.edge_frames if a < reach else cfg.fit_frames, cfg.fit_frames)
    b = min(b - cfg.edge_frames if b < reach else cfg.fit_frames, cfg.fit_frames)
    if min(a, b) < cfg.half_width:
        return np.zeros(0, int)
    return np.arange(k0 - a, k0 + b)


def measure(t_s, w_rad_s, labels, quiet, frame_s, k0: int, taken, noise_sigma,
            config: HitScan | None = None):
    """Time, jump and error of the hit found at boundary ``k0`` (module docstring).
    ``taken``: (n,) frames no other measurement may use (other hits' zones); ``noise_sigma``
    (3,) the scan's scatter (weights of the axes in the choice of time and phase)."""
    cfg = config or HitScan()
    t = np.asarray(t_s, float)
    w = np.where(np.isfinite(w_rad_s), w_rad_s, 0.0)
    labels = np.asarray(labels)
    quiet = np.asarray(quiet, bool)
    wsig = np.where(np.isfinite(noise_sigma) & (noise_sigma > 0), noise_sigma, 1.0)

    def search(k, shifts, every=1):
        """Every response (knot phases and the sharp step) at every hit time boundary(k) +
        ``shifts``, fitted with the polynomial over the window at k: (rss (P+1, S): the
        residual sum of squares, axes weighted by their noise; window; boundary); ``every``
        other knot phase only."""
        idx = _window_of(labels, quiet, taken, k, cfg)
        boundary = 0.5 * (t[k - 1] + t[k])
        xs = (t[idx] - boundary) / (frame_s * idx.size)
        basis, _ = np.linalg.qr(np.stack([xs ** d for d in range(cfg.degree + 1)], axis=1))
        y_perp = w[idx] - basis @ (basis.T @ w[idx])                         # (m, 3)
        tau = (t[idx][None, :] - boundary) - shifts[:, None]                 # (S, m)
        resp = step_response(tau.ravel(), cfg.knot_s, cfg.phases)[::every].reshape(
            -1, *tau.shape)
        bank = np.concatenate([resp, (tau > 0).astype(float)[None]])         # (P+1, S, m)
        b_perp = bank - (bank @ basis) @ basis.T
        norm2 = np.sum(b_perp ** 2, axis=-1)
        norm2 = np.where(norm2 > 1e-12 * idx.size, norm2, np.inf)      # a step off the window
        jumps = (b_perp @ y_perp) / norm2[..., None]
        finite = np.isfinite(norm2)[..., None]
        jumps = np.where(finite, jumps, 0.0)
        explained = np.where(finite, jumps ** 2 * np.where(finite, norm2[..., None], 0.0), 0.0)
        rss = np.sum((np.sum(y_perp ** 2, axis=0) - explained) / wsig ** 2, axis=-1)
        return rss, idx, boundary
    # every other frame and knot phase as far as the scan's window reaches (its side lobes
    # can outdo the main one at some knot phases), in the window there; then quarter frames
    # about the best and every phase, in the window about it
    reach = cfg.half_width + cfg.shifts
    coarse = np.arange(-reach, reach + 1, 2)
    window = _window_of(labels, quiet, taken, k0, cfg)
    if window.size == 0:      # no room to measure it (the scan's window had it): no hit
        return RateJump(utc_s=float(0.5 * (t[k0 - 1] + t[k0])), frame=k0,
                        jump_rad_s=np.zeros(3), sigma_rad_s=np.full(3, np.nan),
                        significance=0.0, misfit=np.nan)
    rss, idx, boundary = search(k0, coarse * frame_s, every=2)
    inside = (k0 + coarse - idx[0] >= cfg.half_width // 2) & (idx[-1] - (k0 + coarse)
                                                              >= cfg.half_width // 2)
    score = np.where(inside, rss.min(axis=0), np.inf)
    k1 = int(np.clip(k0 + coarse[int(np.argmin(score))], 1, t.size - 1))
    shifts = np.arange(-6, 7) * 0.25 * frame_s
    # in the window about the best time (none: too near its stretch's end to be measured)
    if _window_of(labels, quiet, taken, k1, cfg).size == 0:
        return RateJump(utc_s=float(0.5 * (t[k1 - 1] + t[k1])), frame=k1,
                        jump_rad_s=np.zeros(3), sigma_rad_s=np.full(3, np.nan),
                        significance=0.0, misfit=np.nan)
    rss, idx, boundary = search(k1, shifts)
    p, s = np.unravel_index(int(np.argmin(rss)), rss.shape)
    t_hit = boundary + shifts[s]
    k0 = k1
    # J: that response and the polynomial fitted to the window's rates; the estimator linear
    tau = t[idx] - t_hit
    column = (step_response(tau, cfg.knot_s, cfg.phases)[p] if p < cfg.phases
              else (tau > 0).astype(float))
    xs = (t[idx] - boundary) / (frame_s * idx.size)
    basis, _ = np.linalg.qr(np.stack([xs ** d for d in range(cfg.degree + 1)], axis=1))
    c_perp = column - basis @ (basis.T @ column)
    weights = c_perp / np.sum(c_perp ** 2)
    y = w[idx]
    jump = weights @ y
    frame = int(np.searchsorted(t, t_hit, side="right"))
    phase_s = float(p * cfg.knot_s / cfg.phases) if p < cfg.phases else np.nan
    if np.linalg.norm(jump) < cfg.min_jump_rad_s:     # too small to be a hit: no error needed
        return RateJump(utc_s=float(t_hit), frame=frame, jump_rad_s=jump,
                        sigma_rad_s=np.full(3, np.nan), significance=0.0, misfit=np.nan,
                        phase_s=phase_s)

    def residual(values):
        """(m, N) values less that fit."""
        return values - basis @ (basis.T @ values) - np.outer(c_perp, weights @ values)
    # its noise where the same window fits elsewhere, as near the stretch's ends as here
    lo_w, hi_w = int(idx[0] - k0), int(idx[-1] + 1 - k0)
    distance = edge_frames_of(labels, lo_w, hi_w)
    ok = (distance >= cfg.edge_frames) & _quiet_windows(quiet & ~taken, lo_w, hi_w)
    ok[max(k0 - cfg.zone_frames, 0):k0 + cfg.zone_frames] = False
    edges = np.asarray(cfg.distance_bins)
    bins = np.searchsorted(edges, distance, side="right")
    mine = int(np.searchsorted(edges, max(int(distance[k0]), 0), side="right"))
    ok &= (bins == mine) if (ok & (bins == mine)).sum() >= 100 else (bins <= mine)
    places = np.flatnonzero(ok)
    places = places[::max(places.size // 300, 1)]
    if places.size >= 50:
        windows = w[places[:, None] + (idx - k0)[None, :]]               # (K, m, 3)
        est = np.einsum("m,kma->ka", weights, windows)
        sigma = robust_sigma_columns(est)
        # the fit's residual here against the same fit's elsewhere: the shape's misfit
        flat = windows.transpose(1, 0, 2).reshape(idx.size, -1)          # (m, K * 3)
        typical = np.sqrt(np.median(np.sum(residual(flat) ** 2, axis=0).reshape(-1, 3), axis=0))
        misfit = float(np.max(np.sqrt(np.sum(residual(y) ** 2, axis=0)) / typical))
    else:   # too few places to measure the noise: the scan's scatter, no misfit known
        sigma = np.asarray(noise_sigma, float).copy()
        misfit = 1.0
    # the response's own shape error (where the star transits fell is not known): a share of
    # the jump on each axis
    sigma = np.hypot(sigma * max(misfit, 1.0), cfg.shape_error * np.linalg.norm(jump))
    return RateJump(utc_s=float(t_hit), frame=frame, jump_rad_s=jump, sigma_rad_s=sigma,
                    significance=float(np.sqrt(np.sum((jump / sigma) ** 2))), misfit=misfit,
                    phase_s=phase_s)


def find_hits(t_s, w_rad_s, labels, frame_s, quiet=None, config: HitScan | None = None):
    """The hits of an orbit's rates (seed 8.6), in time order (module docstring).

    Parameters
    ----------
    t_s : (n,) frame middles, s; w_rad_s : (n, 3) reconstructed rates, rad/s
    labels : (n,) derivative stretches (-1 excluded: firings, spins, NaN)
    quiet : (n,) bool, optional: frames a hit may be looked for in (False: an eclipse edge,
        sun-pointing mode and its slews)

    Returns
    -------
    list of RateJump
    """
    cfg = config or HitScan()
    t = np.asarray(t_s, float)
    w = np.asarray(w_rad_s, float)
    n = t.size
    labels = np.asarray(labels)
    quiet = np.ones(n, bool) if quiet is None else np.asarray(quiet, bool)
    if n < 4 * cfg.half_width or labels.shape != (n,) or quiet.shape != (n,):
        return []
    # a frame with a NaN rate is excluded too, and cuts its stretch
    bad = (labels < 0) | ~np.all(np.isfinite(w), axis=1)
    new = np.r_[True, (labels[1:] != labels[:-1]) | bad[:-1]]
    labels = np.where(bad, -1, np.cumsum(new) - 1)
    jumps, ok, sigma, z, threshold = scan(t, w, labels, quiet, frame_s, cfg)
    if not np.isfinite(threshold):
        return []
    out: list[RateJump] = []
    taken = np.zeros(n, bool)
    zz = np.where(ok, z, 0.0)
    # candidates: above the threshold and the largest within a zone (the filter's side lobes
    # and a large hit's ringing are no hits of their own)
    peak = (zz > threshold) & (zz >= maximum_filter1d(zz, 2 * cfg.zone_frames + 1))
    # and not far too small (the scan's gain is 0.65-1.35 of the jump, by knot phase)
    peak &= np.linalg.norm(jumps, axis=1) >= 0.5 * cfg.min_jump_rad_s
    for k0 in np.flatnonzero(peak)[np.argsort(-zz[peak], kind="stable")]:
        if taken[k0]:
            continue
        hit = measure(t, w, labels, quiet, frame_s, int(k0), taken, sigma[k0], cfg)
        if hit.significance > threshold and np.linalg.norm(hit.jump_rad_s) >= cfg.min_jump_rad_s:
            out.append(hit)
            taken[max(hit.frame - cfg.zone_frames, 0):hit.frame + cfg.zone_frames] = True
    return sorted(out, key=lambda h: h.utc_s)
