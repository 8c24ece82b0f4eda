"""Eq. 8.2 per gyro and orbit window: reading = response . w + drift, fitted by generalised least
squares with the MA(1) noise of the readings, iterated with robust reweighting; noise bursts
excluded and a periodic residual found on the way (seed 8.3)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ
from .noise import (
    MA1Noise,
    banded_covariance,
    consecutive,
    gls_solve_augmented,
    ma1_from_differences,
    ma1_noise,
    quantisation_noise,
    sandwich_covariance,
)
from .robust import Stretch, Wave, find_bursts, find_periodic, stretch_mask


@dataclass(frozen=True)
class GyroFit:
    """One gyro over one window.

    ``response`` (3,) and ``drift_rad_s`` are the physical terms of eq. 8.2 with their full
    ``covariance`` (4, 4) in the order (response x, y, z, drift). The fit itself is made with
    w_z - ``mean_scan_rate_rad_s`` (seed: "corrected for the mean scan velocity"), whose
    constant is ``predicted_rate_rad_s``: the rate the gyro reads at w = (0, 0, mean scan
    rate), the well-determined combination. ``drift_z_correlation`` is corr(drift, response z)
    of the physical terms, ``drift_z_correlation_centred`` that of the fit's own terms.
    ``drift_rad_s`` is the mean of the drift over the window's readings (a curve in time when
    the drift is given knots: ``drift_knot_obt_ticks``, ``drift_curve_rad_s``).
    ``error_inflation``: per fitted term, the sandwich error over the GLS error (the errors
    given are the larger of the two)."""
    response: np.ndarray
    drift_rad_s: float
    covariance: np.ndarray
    mean_scan_rate_rad_s: float
    predicted_rate_rad_s: float
    predicted_rate_err_rad_s: float
    drift_z_correlation: float
    drift_z_correlation_centred: float
    noise: MA1Noise
    residual_rms_rad_s: float
    bursts: tuple[Stretch, ...]
    wave: Wave | None
    n_readings: int
    n_used: int
    n_downweighted: int
    chi2_dof: float
    error_inflation: np.ndarray
    used: np.ndarray = field(repr=False)
    residual_rad_s: np.ndarray = field(repr=False)
    drift_knot_obt_ticks: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, np.int64))
    drift_curve_rad_s: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def errors(self) -> np.ndarray:
        """Formal errors of (response x, y, z, drift)."""
        return np.sqrt(np.diag(self.covariance))


def hat_basis(t_s, knots_s):
    """Linear B-splines ("hats") on ``knots_s`` at times t: (n, k), rows summing to one."""
    t = np.clip(np.asarray(t_s, float), knots_s[0], knots_s[-1])
    j = np.clip(np.searchsorted(knots_s, t, side="right") - 1, 0, len(knots_s) - 2)
    frac = (t - knots_s[j]) / (knots_s[j + 1] - knots_s[j])
    out = np.zeros((len(t), len(knots_s)), order="F")    # by columns, as the design
    rows = np.arange(len(t))
    out[rows, j] = 1 - frac
    out[rows, j + 1] = frac
    return out


def design_eq82(omega, mean_scan_rate, drift_basis):
    """Design matrix of eq. 8.2 (seed 8.3), g = A w + g_d, for one gyro (one row of A):
    columns w_x, w_y, w_z - mean scan rate, then the drift basis (a column of ones for a
    constant drift). The constant then carries the rate at the mean scan velocity."""
    w = np.asarray(omega, float)
    basis = np.asarray(drift_basis, float).reshape(len(w), -1)
    out = np.empty((len(w), 3 + basis.shape[1]), order="F")   # by columns: fit_window takes
    out[:, :2] = w[:, :2]                                      # the used rows of each
    out[:, 2] = w[:, 2] - mean_scan_rate
    out[:, 3:] = basis
    return out


def _with_columns(X, *columns):
    """X (Fortran order) with more columns, in Fortran order."""
    out = np.empty((X.shape[0], X.shape[1] + len(columns)), order="F")
    out[:, :X.shape[1]] = X
    for j, c in enumerate(columns):
        out[:, X.shape[1] + j] = c
    return out


def fit_window(read_obt_ticks, rate_rad_s, omega_rad_s, *, integration_s, quantum_rad,
               exclude=None, drift_knot_s: float | None = None, iterations: int = 2,
               huber_k: float = 3.0, bursts: bool = True, periodic: bool = True,
               step_ticks: int = FRAME_TICKS, tick_hz: float = OBT_TICK_HZ) -> GyroFit:
    """Solve eq. 8.2 (seed 8.3) for one gyro over one window.

    Parameters
    ----------
    read_obt_ticks : (n,) int
        OBT of the start of each reading (sorted).
    rate_rad_s : (n,)
        The readings as rates (``GyroBlock.rate_rad_s``).
    omega_rad_s : (n, 3)
        Reconstructed rate integrated over each reading (:func:`.integrate.integrated_rates`);
        NaN where there is no attitude.
    integration_s, quantum_rad : float
        Of the readings (``GyroBlock``); the quantum bounds the noise from below.
    exclude : (n,) bool, optional
        Readings not to use (de-storage spin intervals, ...).
    drift_knot_s : float, optional
        Model the drift as a piecewise-linear curve with knots this far apart (temperature
        changes in eclipses); None: a constant per window, as the seed.
    iterations : int
        Reweighting passes (noise model, bursts, Huber weights with ``huber_k`` sigmas).

    Returns
    -------
    GyroFit
    """
    ticks = np.asarray(read_obt_ticks, np.int64)
    y = np.asarray(rate_rad_s, float)
    omega = np.asarray(omega_rad_s, float)
    n = len(ticks)
    base = np.isfinite(y) & np.all(np.isfinite(omega), axis=1)
    if exclude is not None:
        base &= ~np.asarray(exclude, bool)
    if base.sum() < 50:
        raise ValueError(f"{int(base.sum())} usable readings: too few for eq. 8.2")
    q_var, q_cov = quantisation_noise(quantum_rad, integration_s)
    t_s = (ticks - ticks[0]) / tick_hz
    mean_scan = float(np.mean(omega[base, 2]))
    if drift_knot_s:
        span = t_s[-1] - t_s[0]
        m = max(1, int(round(span / drift_knot_s)))
        knots = np.linspace(t_s[0], t_s[-1] + 1e-9, m + 1)
        basis = hat_basis(t_s, knots)
    else:
        knots = np.zeros(0)
        basis = np.ones((n, 1))
    X0 = design_eq82(np.where(np.isfinite(omega), omega, 0.0), mean_scan, basis)
    used = base.copy()
    scale = np.ones(n)
    wave: Wave | None = None
    found: tuple[Stretch, ...] = ()
    cache: dict = {}

    def gathered(design):
        """[design y] of the used readings, in LAPACK's order (column by column: the design
        is in Fortran order)."""
        sel = np.flatnonzero(used)
        aug = np.empty((len(sel), design.shape[1] + 1), order="F")
        for j in range(design.shape[1]):
            np.take(design[:, j], sel, out=aug[:, j])
        aug[:, -1] = y[sel]
        return sel, aug
    # columns scaled to unit rms over the readings used so that the normal matrix is well
    # conditioned; the used rows of the scaled design are those gathered, scaled
    sel, aug = gathered(X0)
    col = np.sqrt(np.mean(aug[:, :-1] ** 2, axis=0))
    col[col == 0] = 1.0
    X = X0 / col
    aug[:, :-1] /= col
    cache.update(key=(id(X), used.tobytes()), sel=sel, aug=aug,
                 link=consecutive(ticks[sel], step_ticks))

    def augmented():
        key = (id(X), used.tobytes())
        if cache.get("key") != key:   # [X y] of the used readings once per design and set
            sel, aug = gathered(X)
            cache.update(key=key, sel=sel, aug=aug, link=consecutive(ticks[sel], step_ticks))
        return cache["sel"], cache["aug"]

    def solve(var, rho):
        sel, aug = augmented()
        ab = banded_covariance(var, rho, cache["link"], scale[sel])
        p, cov, whitened, z = gls_solve_augmented(aug, ab)
        return sel, p, cov, whitened, y - X @ p, z

    def noise_of(resid, quick=False):
        if quick:
            est = ma1_from_differences(resid, ticks, used, step_ticks=step_ticks)
        else:
            est = ma1_noise(resid, ticks, used, step_ticks=step_ticks, interval_s=integration_s)
        if not np.isfinite(est.sigma_rad_s) or est.var < q_var:
            # never below what quantisation alone gives
            est = MA1Noise(float(np.sqrt(q_var)), q_cov / q_var, np.nan, np.nan, est.n)
        return est
    def ordinary():
        """Residuals of ordinary least squares over the used readings (normal equations of
        the unit-rms columns)."""
        _, aug = augmented()
        normal = aug.T @ aug
        return y - X @ np.linalg.solve(normal[:-1, :-1], normal[:-1, -1])
    # pass 1: ordinary least squares; the bursts found in its residuals' differences (a quick
    # noise: find_bursts only checks there is one) and the fit made again without them
    resid = ordinary()
    noise = noise_of(resid, quick=True)
    if bursts:
        found = find_bursts(ticks, resid, noise, base, integration_s=integration_s,
                            step_ticks=step_ticks)
        if found:
            used = base & ~stretch_mask(ticks, found, pad_after_ticks=step_ticks)
            resid = ordinary()
    # then the MA(1) noise, a periodic term if one is significant, Huber weights; the first
    # time from those residuals (a GLS pass in between moved the terms by < 0.02 sigma,
    # their errors by < 0.2 % and the noise by < 1e-5, at 2 ms a fit), then from GLS passes
    for it in range(max(iterations - 1, 1)):
        if it:
            sel, p, cov, whitened, resid, _ = solve(noise.var, noise.lag1)
        noise = noise_of(resid)
        if it == 0 and periodic:
            wave = find_periodic(ticks, resid, used, noise, step_ticks=step_ticks, tick_hz=tick_hz)
            if wave is not None:
                arg = 2 * np.pi * wave.frequency_hz * t_s
                X = _with_columns(X, np.sin(arg), np.cos(arg))
                col = np.r_[col, 1.0, 1.0]
        scale = np.maximum(1.0, np.abs(resid) / (huber_k * noise.sigma_rad_s))
    sel, p, cov, whitened, resid, z = solve(noise.var, noise.lag1)
    noise = noise_of(resid)
    # honest errors: where the residuals hold more than the MA(1) noise (the reconstructed
    # rates' smooth errors, a drift wandering within the window), the sandwich covariance is
    # larger; each error is the larger of the two, the correlations those of the GLS
    sand = sandwich_covariance(cov, z, resid[sel])
    s_gls = np.sqrt(np.diag(cov))
    inflation = np.sqrt(np.maximum(np.diag(sand), 0.0)) / s_gls
    s_fin = s_gls * np.maximum(inflation, 1.0)
    cov = cov / np.outer(s_gls, s_gls) * np.outer(s_fin, s_fin)
    p = p / col
    cov = cov / np.outer(col, col)
    chi2 = float(resid[sel] @ whitened) / max(len(sel) - len(p), 1)
    nb = basis.shape[1]
    # the drift's mean over the window's readings, used or not (excluded stretches do not
    # bias it; a telemetry gap, where nothing says what the drift did, is not in it): the
    # mean of the basis rows (a constant drift: just the constant)
    a = np.zeros(len(p))
    a[3:3 + nb] = basis.mean(axis=0)
    centred = np.zeros((4, len(p)))
    centred[0, 0] = centred[1, 1] = centred[2, 2] = 1.0
    centred[3] = a
    cov_c = centred @ cov @ centred.T                  # (rx, ry, rz, d') with d' the mean constant
    d_c = float(a @ p)
    jac = np.eye(4)
    jac[3, 2] = -mean_scan                             # d = d' - r_z mean scan rate
    cov_phys = jac @ cov_c @ jac.T
    drift = d_c - p[2] * mean_scan

    def corr(c):
        return float(c[2, 3] / np.sqrt(c[2, 2] * c[3, 3]))
    if wave is not None:
        s, c = p[3 + nb], p[4 + nb]
        cs = cov[3 + nb:5 + nb, 3 + nb:5 + nb]
        amp = float(np.hypot(s, c))
        g = np.array([s, c]) / max(amp, 1e-300)
        wave = Wave(wave.frequency_hz, wave.frequency_err_hz, amp, float(np.sqrt(g @ cs @ g)),
                    float(np.arctan2(c, s)), wave.false_alarm)
    curve = (p[3:3 + nb] - p[2] * mean_scan) if nb > 1 else np.zeros(0)   # hats: values at knots
    knot_ticks = (ticks[0] + np.round(knots * tick_hz)).astype(np.int64) if nb > 1 else np.zeros(0, np.int64)
    return GyroFit(
        response=p[:3].copy(), drift_rad_s=float(drift), covariance=cov_phys,
        mean_scan_rate_rad_s=mean_scan, predicted_rate_rad_s=d_c,
        predicted_rate_err_rad_s=float(np.sqrt(cov_c[3, 3])),
        drift_z_correlation=corr(cov_phys), drift_z_correlation_centred=corr(cov_c),
        noise=noise, residual_rms_rad_s=float(np.sqrt(np.mean(resid[sel] ** 2))),
        bursts=found, wave=wave, n_readings=n, n_used=len(sel),
        n_downweighted=int(np.sum(scale[sel] > 1)), chi2_dof=chi2,
        error_inflation=inflation[:3 + nb], used=used,
        residual_rad_s=resid, drift_knot_obt_ticks=knot_ticks,
        drift_curve_rad_s=curve)
