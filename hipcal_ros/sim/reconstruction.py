"""The reconstructed attitude as the ground made it (seed 8.3 and chapter 7; issue 9):
star-mapper-like angle measurements with noise, fitted by a smoothing B-spline, the rates
being its derivative.

Per chunk and axis, the attitude relative to the nominal scanning law e(t) (a small rotation
vector, satellite axes) is measured at star transits: along scan (z) at the vertical slits'
rate, across scan (x, y) at the inclined slits' (seed 8.3: one transit every 8 s for the
vertical and every 16 s for the inclined slits in each of the two fields of view), each with
0.05 arcsec noise (seed). The transit rate follows the star density, which varies twice per
rotation as the scan circle crosses the galactic plane (modulation: assumption).

Firings: the rate jumps at each firing frame. As the seed's reconstruction did ("boundary
conditions ... that allowed for attitude modelling across thruster firings", 8.4), the fit
removes from the measurements each firing's velocity change as the thruster calibration
predicts it — the true change plus a calibration error of ``reconstruction_firing_rate_error
_arcsec_s`` per axis (seed 8.4: 0.01-0.02 arcsec/s after a firing) — as a ramp from the firing
on, fits the rest with a cubic least-squares B-spline with knots every
``reconstruction_knot_spacing_s``, and adds the predicted ramps back. The reconstructed
attitude is nominal * exp(fit); its rates are the true rates plus the fit's derivative error.
Errors are correlated over a knot interval, step at firings by the calibration error, and are
larger where stars are fewer. Each chunk (6 h) is fitted on its own.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import make_lsq_spline

from ..mission.constants import ARCSEC_RAD
from ..mission.geometry import quat_from_rotvec, quat_mul


def transit_times(t0, t1, rate_per_s, spin_phase_at, modulation, rng):
    """Star transit instants in [t0, t1): a Poisson process whose rate follows the star
    density, 1 + modulation cos(2 psi) with psi the spin phase (thinning)."""
    peak = rate_per_s * (1 + abs(modulation))
    n = rng.poisson(peak * (t1 - t0))
    t = np.sort(rng.uniform(t0, t1, n))
    density = rate_per_s * (1 + modulation * np.cos(2 * spin_phase_at(t)))
    return t[rng.uniform(0.0, peak, n) < density]


def spline_knots(t0, t1, spacing_s, degree=3):
    """Clamped knot vector with regular interior knots."""
    interior = np.arange(t0 + spacing_s, t1 - 0.5 * spacing_s, spacing_s)
    return np.concatenate([[t0] * (degree + 1), interior, [t1] * (degree + 1)])


def firing_kinks(grid_utc_s, grid_error_rad, firing_utc_s):
    """(times, rate jumps (m, 3)) of de/dt at the firing frames, from the quarter-frame grid
    on which each firing falls on a point."""
    times = np.unique(np.asarray(firing_utc_s, dtype=float))
    k = np.searchsorted(grid_utc_s, times)
    k = k[(k >= 1) & (k < len(grid_utc_s) - 1)]
    t, e = grid_utc_s, grid_error_rad
    after = (e[k + 1] - e[k]) / (t[k + 1] - t[k])[:, None]
    before = (e[k] - e[k - 1]) / (t[k] - t[k - 1])[:, None]
    return t[k], after - before


def ramps(t, kink_times, kink_rates):
    """Sum over firings (sorted times) of rate jump x (t - t_firing) after it, and its
    derivative (the jumps summed so far): ((n, 3), (n, 3)). By cumulative sums: sum over
    t_f < t of dw_f (t - t_f) = t C1 - C2 with C1 = sum dw_f, C2 = sum t_f dw_f."""
    t = np.asarray(t, dtype=float)
    n_before = np.searchsorted(kink_times, t, side="left")
    ref = float(kink_times[0]) if len(kink_times) else 0.0   # small numbers: no cancellation
    t, kink_times = t - ref, np.asarray(kink_times, float) - ref
    c1 = np.vstack([np.zeros((1, 3)), np.cumsum(kink_rates, axis=0)])
    c2 = np.vstack([np.zeros((1, 3)), np.cumsum(kink_rates * kink_times[:, None], axis=0)])
    slope = c1[n_before]
    return t[:, None] * slope - c2[n_before], slope


def usable_knots(t_meas, knots, degree=3, min_points=2):
    """Drop interior knots until every knot span holds ``min_points`` measurements (the
    Schoenberg-Whitney condition with a margin; a triple firing knot goes as a whole)."""
    interior = list(knots[degree + 1:-(degree + 1)])
    lo, hi = knots[0], knots[-1]
    while interior:
        edges = np.concatenate([[lo], np.unique(interior), [hi]])
        counts = np.histogram(t_meas, edges)[0]
        bad = np.flatnonzero(counts < min_points)
        if bad.size == 0:
            break
        k = int(bad[0])
        drop = edges[k + 1] if k + 1 < len(edges) - 1 else edges[k]   # a span's inner edge
        interior = [x for x in interior if x != drop]
    return np.concatenate([knots[:degree + 1], interior, knots[-(degree + 1):]])


def fit_axis(t_meas, y_meas, knots, degree=3):
    """Least-squares spline through measurements on usable knots."""
    spline = make_lsq_spline(t_meas, y_meas, usable_knots(t_meas, knots, degree), k=degree)
    if not np.all(np.isfinite(spline.c)):   # ill-conditioned all the same: regular knots only
        regular = np.unique(knots[degree + 1:-(degree + 1)])[::2]
        spline = make_lsq_spline(t_meas, y_meas, usable_knots(
            t_meas, np.concatenate([knots[:degree + 1], regular, knots[-(degree + 1):]]), degree),
            k=degree)
    return spline


def reconstruct(chunk, cfg: dict, rng):
    """Reconstructed attitude and rates at the chunk's frame middles: (q (N, 4), w (N, 3))."""
    t = chunk.grid_utc_s
    t0, t1 = float(t[0]), float(t[-1])
    sigma = cfg["reconstruction_transit_noise_arcsec"] * ARCSEC_RAD
    mod = cfg["reconstruction_star_density_modulation"]
    spin_rate = cfg["spin_rate_arcsec_s"] * ARCSEC_RAD
    phase0 = float(chunk.spin_phase[0]) - spin_rate * (float(chunk.mid_utc_s[0]) - t0)

    def spin_phase_at(x):
        return phase0 + spin_rate * (x - t0)
    knots = spline_knots(t0, t1, cfg["reconstruction_knot_spacing_s"])
    kink_t, kink_true = firing_kinks(t, chunk.grid_error_rad, [f.utc_s for f in chunk.firings])
    kink_pred = kink_true + rng.normal(0.0, cfg["reconstruction_firing_rate_error_arcsec_s"]
                                       * ARCSEC_RAD, kink_true.shape)
    mid = chunk.mid_utc_s
    # the true error's derivative at frame middles (their quarter-frame neighbours lie inside
    # the frame: no firing between them)
    k = np.searchsorted(t, mid)
    de_true = (chunk.grid_error_rad[k + 1] - chunk.grid_error_rad[k - 1]) / (t[k + 1] - t[k - 1])[:, None]
    ramp_mid, slope_mid = ramps(mid, kink_t, kink_pred)
    e_fit = np.empty((len(mid), 3))
    de_fit = np.empty((len(mid), 3))
    rates = cfg["reconstruction_transits_per_s"]
    for axis in range(3):
        tm = transit_times(t0, t1, rates[axis], spin_phase_at, mod, rng)
        y = np.interp(tm, t, chunk.grid_error_rad[:, axis]) + rng.normal(0.0, sigma, tm.size)
        y = y - ramps(tm, kink_t, kink_pred)[0][:, axis]
        spline = fit_axis(tm, y, knots)
        e_fit[:, axis] = spline(mid) + ramp_mid[:, axis]
        de_fit[:, axis] = spline.derivative()(mid) + slope_mid[:, axis]
    q = quat_mul(chunk.q_nom_mid, quat_from_rotvec(e_fit))
    q = np.where(q[:, 3:] < 0, -q, q)
    # first order in the fit error (1e-7 rad): the rate error is the error's derivative
    w = chunk.w_mid + (de_fit - de_true)
    return q, w
