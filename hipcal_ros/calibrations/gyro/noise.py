"""The noise of gyro readings (seed 8.3) and the generalised least-squares solve it implies.

The reset mechanism: each reading carries its own readout error a_n and the error of the
previous reset, b_n - b_{n-1}; quantisation with the remainder carried to the next reading
adds (r_{n-1} - r_n) q. Both are moving averages of order one: the error covariance is
tridiagonal, var V on the diagonal and C = rho V between successive readings (rho ~ -0.2 from
the reset, towards -0.5 where quantisation dominates), zero beyond. The fit uses it as a
banded matrix (never dense N x N).

How the reconstructed rates' own errors enter: eq. 8.2 is fitted with w the reconstructed
rate, w_true + dw, so the residual holds -A dw besides the gyro noise. dw is smooth (a
spline's derivative, correlated over a knot interval, stepping at firings by the calibration
error of the firing) and is the derivative of an attitude error, so its mean over an orbit is
tiny and it barely biases the solution; but it adds low-frequency power to the residuals (for
x/y gyros ~0.02"/s, larger than the gyro noise), and a plain residual variance would take it
all as gyro noise (tests/unit/test_gyro_sim.py). The noise is therefore fitted to the
residuals' periodogram in a band, where the MA(1) noise is strong (rho < 0 puts its power at
high frequency). What dw does there, measured on the simulator's orbits (bench_gyro_mc_stage,
50 seeds, residual power over the true MA(1) spectrum): x156 at 0.005-0.01 Hz and x3.8 at
0.02-0.03 Hz for gyro 2 (the smallest noise, 0.008"/s, in the xy plane), falling about as f^-3
to +4 % at 0.06 Hz and +1 % by 0.1 Hz (gyros 1 and 5: a third of that). Fitted as MA(1) alone
above 0.06 Hz, that tail took gyro 2's lag-1 +0.016 towards zero on average; where de-storage
holes cut an orbit the bare cuts' sidelobes carried the power below 0.02 Hz into the band as
well (+14 % at 0.06 Hz, lag-1 +0.03 and more); one transient of dw (a 1.2"/s step ringing for
4 minutes) took one orbit's noise +11 % and its lag-1 +0.12. Hence (:func:`ma1_noise`): ramps
at the edges of every run of readings (:func:`gap_taper`), the tail fitted as a third term
A f^-3 beside the MA(1) spectrum above 0.02 Hz (which also gives the lag-1 the lever of the
lower band: its scatter over an orbit fell from 0.017 to 0.010), Whittle's weighting, and
blocks far above the noise left out (:func:`screen_blocks`).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.fft import next_fast_len, rfft, rfftfreq
from scipy.linalg import solveh_banded

from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ

#: a correlation below this would make the tridiagonal covariance singular
RHO_MIN = -0.49
#: the noise spectrum is fitted above this frequency (the reconstructed rates' smooth errors,
#: knots every 60 s: 0.017 Hz, and a changing drift lie below, their tail is modelled;
#: Nyquist is 0.234 Hz)
F_MIN_HZ = 0.02
#: the reconstructed rates' errors in the band, A (f / EXCESS_REF_HZ)^-EXCESS_INDEX: between the
#: firing steps' f^-2 and the cubic spline's f^-4 (module docstring)
EXCESS_INDEX = 3.0
EXCESS_REF_HZ = 0.05
#: readings of the cosine ramps at the edges of each run of readings (68 s)
TAPER_READINGS = 32
#: Whittle reweighting passes after the unweighted start (rho then moves by < 2e-5 a pass)
WHITTLE_ITERATIONS = 3
#: readings per block screened for transients, and the factor over the noise that leaves one out
SCREEN_BLOCK = 128
SCREEN_FACTOR = 2.0
#: readings per block of the sandwich covariance (546 s)
SANDWICH_BLOCK = 256
#: periodogram ordinates beyond this many times the fitted spectrum are a line, left out
CLIP_POWER = 12.0


@dataclass(frozen=True)
class MA1Noise:
    """Noise of one gyro's readings over a window: standard deviation (rad/s) and lag-1
    correlation of successive readings, with formal errors; ``n`` readings used."""
    sigma_rad_s: float
    lag1: float
    sigma_err_rad_s: float
    lag1_err: float
    n: int

    @property
    def var(self) -> float:
        return self.sigma_rad_s ** 2

    @property
    def cov1(self) -> float:
        return self.lag1 * self.sigma_rad_s ** 2

    def spectrum(self, f_hz, interval_s):
        """Power spectral level (variance per unit normalised bandwidth) at f: V + 2C cos 2pi f T."""
        return self.var + 2 * self.cov1 * np.cos(2 * np.pi * np.asarray(f_hz) * interval_s)


def quantisation_noise(quantum_rad: float, integration_s: float):
    """Variance and lag-1 covariance (rad^2/s^2) that quantisation with carried remainder adds
    to a reading (seed 8.3: 9e-6 deg per 32/15 s, ~0.007"/s on a pair of readouts): the
    remainder r_n ~ U(0, 1) count enters as (r_{n-1} - r_n) q, q = quantum / integration,
    giving q^2/6 and -q^2/12 (DESIGN.md, subtleties)."""
    if not quantum_rad > 0 or not integration_s > 0:
        raise ValueError(f"quantum {quantum_rad} rad and integration {integration_s} s must be > 0")
    q2 = (quantum_rad / integration_s) ** 2
    return q2 / 6.0, -q2 / 12.0


def consecutive(ticks, step_ticks):
    """link[i]: reading i + 1 directly follows reading i (no gap): where the MA(1) holds."""
    return np.diff(np.asarray(ticks, np.int64)) == int(step_ticks)


def gap_taper(used, length: int = TAPER_READINGS):
    """Data window of a gapped series on its regular grid: zero where there is no reading, a
    split-cosine ramp over ``length`` readings (at most half the run) at both ends of every
    run of readings, one inside. The periodogram of a zero-filled series is the true spectrum
    convolved with the window's; a bare cut's sidelobes fall only as f^-2 and carry the
    reconstructed rates' large power below 0.02 Hz into the band (orbits with four de-storage
    holes: +14 % at 0.06 Hz for gyro 2, against +4 % without holes); the ramps take that
    leakage away. What the window does to the MA(1) part is exact (:func:`ma1_noise`)."""
    m = np.asarray(used, bool)
    edges = np.flatnonzero(np.diff(np.r_[0, m.astype(np.int8), 0]))
    starts, ends = edges[::2], edges[1::2]
    h = m.astype(float)
    if not len(starts) or length < 1:
        return h
    ramp = np.minimum(length, (ends - starts) // 2)          # per run
    run = np.repeat(np.arange(len(starts)), ends - starts)
    idx = np.flatnonzero(m)
    lr = ramp[run]
    k = np.minimum(idx - starts[run], ends[run] - 1 - idx)    # readings from the nearer end
    inside = k < lr
    h[idx[inside]] = 0.5 * (1 - np.cos(np.pi * (k[inside] + 0.5) / lr[inside]))
    return h


def whittle_band(power, cos2, link, extra, factor):
    """Fit of S = V + C link 2cos(2 pi f T) + A extra to periodogram ordinates (Whittle's
    likelihood, as iteratively reweighted least squares: each ordinate scatters as much as
    its mean, weight 1/S^2), ordinates beyond ``CLIP_POWER`` S (a line) left out. Returns
    (V, C, A) and their covariance from the fit's own scatter (``factor``: ordinates per
    independent one of an oversampled transform)."""
    X = np.array([np.ones_like(cos2), link * cos2, extra])
    # the normal matrix's six distinct terms X_i X_j, (0,0) (0,1) (0,2) (1,1) (1,2) (2,2)
    pairs = np.array([X[0] * X[0], X[0] * X[1], X[0] * X[2], X[1] * X[1], X[1] * X[2],
                      X[2] * X[2]])
    upper = np.triu_indices(3)

    def normal_of(w):
        out = np.empty((3, 3))
        out[upper] = np.sum(pairs * w, axis=1)
        out.T[upper] = out[upper]
        return out
    w = np.ones_like(power)                               # start: unweighted
    floor = 1e-3 * float(np.mean(power))                  # guards the weights only
    # sums as plain reductions: no BLAS threads for a 3 x m product
    for _ in range(WHITTLE_ITERATIONS + 1):
        sol = np.linalg.solve(normal_of(w), np.sum(X * (w * power), axis=1))
        s = np.maximum(sol @ X, floor)
        w = np.where(power < CLIP_POWER * s, 1.0 / s ** 2, 0.0)
    r = power - sol @ X
    kept = int(np.count_nonzero(w))
    s2 = float(np.sum(w * r * r)) / max(kept - len(X), 1) * factor
    return sol, s2 * np.linalg.inv(normal_of(w))


def screen_blocks(x, m, var, cov1, block: int = SCREEN_BLOCK, factor: float = SCREEN_FACTOR):
    """Readings of blocks whose successive differences hold more than ``factor`` times what
    the MA(1) noise gives (2 (V - C) per linked pair) left out: a transient of the
    reconstructed rates (one seen: a 1.2"/s step ringing for 4 minutes) is not gyro noise,
    and its f^-2 spectrum would bias V and C over the whole band. The differences are blind
    to the smooth errors; for noise alone a block's mean of 128 pairs scatters by 0.17 of its
    expectation (rho = -0.25), so factor 2 is 6 sd. Returns (mask, blocks left out)."""
    linked = m[1:] & m[:-1]
    d2 = np.where(linked, np.diff(x) ** 2, 0.0)
    b = np.arange(len(d2)) // block
    nb = int(b[-1]) + 1 if len(b) else 0
    total = np.bincount(b, d2, nb)
    pairs = np.bincount(b, linked, nb)
    bad = np.flatnonzero((pairs >= block // 4) & (total > factor * 2 * (var - cov1) * pairs))
    out = m.copy()
    for k in bad:
        out[k * block:(k + 1) * block + 1] = False
    return out, len(bad)


@functools.lru_cache(maxsize=32)
def _band_terms(n_fft: int, interval_s: float, f_min_hz: float):
    """The fitted band of an ``n_fft`` transform and its terms 2 cos(2 pi f T) and
    (f / EXCESS_REF_HZ)^-EXCESS_INDEX (:func:`ma1_noise`; a fit's passes share them)."""
    freq = rfftfreq(n_fft, interval_s)
    band = (freq >= f_min_hz) & (freq < freq[-1])
    cos2 = 2 * np.cos(2 * np.pi * freq[band] * interval_s)
    extra = (freq[band] / EXCESS_REF_HZ) ** -EXCESS_INDEX
    for a in (band, cos2, extra):
        a.flags.writeable = False            # shared between calls
    return band, cos2, extra


def ma1_noise(residual, ticks, used=None, *, step_ticks: int = FRAME_TICKS,
              interval_s: float = FRAME_TICKS / OBT_TICK_HZ, f_min_hz: float = F_MIN_HZ) -> MA1Noise:
    """MA(1) noise level and lag-1 correlation of gyro readings (seed 8.3) from fit residuals,
    by their periodogram above ``f_min_hz``. With data window h (:func:`gap_taper`: zeros in
    the gaps, ramps at their edges) the MA(1) part's expected periodogram is exactly
    (V sum h^2 + 2C cos(2 pi f T) sum h_n h_n+1) / sum h^2, so a gap or a ramp only scales the
    cos term by the known link = sum h_n h_n+1 / sum h^2; the reconstructed rates' errors
    leaking into the band are taken by A (f / 0.05 Hz)^-3 (module docstring). V, C and A are
    fitted by :func:`whittle_band`, the formal errors from the fit's own scatter; blocks far
    above the noise are left out (:func:`screen_blocks`) and the fit made again.

    Parameters
    ----------
    residual : (n,) rad/s
    ticks : (n,) int
        OBT of the readings (a regular grid of ``step_ticks`` with gaps).
    used : (n,) bool, optional
    """
    e = np.asarray(residual, float)
    tk = np.asarray(ticks, np.int64)
    ok = np.isfinite(e) if used is None else (np.asarray(used, bool) & np.isfinite(e))
    n_used = int(ok.sum())
    if n_used < 64:
        return MA1Noise(np.nan, np.nan, np.nan, np.nan, n_used)
    k = (tk - tk[0]) // step_ticks
    x = np.zeros(int(k[-1]) + 1)
    m = np.zeros(len(x), bool)
    x[k[ok]] = e[ok]
    m[k[ok]] = True
    n_fft = next_fast_len(len(x), real=True)
    band, cos2, extra = _band_terms(n_fft, float(interval_s), float(f_min_hz))
    # ordinates of an oversampled transform are not independent: count per independent one
    factor = n_fft / len(x)

    def estimate(mask):
        h = gap_taper(mask)
        hh = float(np.sum(h * h))
        spec = rfft(x * h, n_fft)[band]
        power = (spec.real ** 2 + spec.imag ** 2) / hh
        return whittle_band(power, cos2, float(np.sum(h[1:] * h[:-1])) / hh, extra, factor)
    sol, cov = estimate(m)
    if sol[0] > 0:
        m, n_out = screen_blocks(x, m, float(sol[0]), float(sol[1]))
        if n_out and m.sum() >= 64:
            sol, cov = estimate(m)
            n_used = int(m.sum())
    var, cov1 = float(sol[0]), float(sol[1])
    if not var > 0:
        return MA1Noise(np.nan, np.nan, np.nan, np.nan, n_used)
    sigma = np.sqrt(var)
    rho = cov1 / var
    cov = cov[:2, :2]
    # delta method: sigma = sqrt(V), rho = C / V
    j_s = np.array([0.5 / sigma, 0.0])
    j_r = np.array([-cov1 / var ** 2, 1.0 / var])
    return MA1Noise(float(sigma), float(rho), float(np.sqrt(j_s @ cov @ j_s)),
                    float(np.sqrt(j_r @ cov @ j_r)), n_used)


def ma1_from_differences(residual, ticks, used=None, *,
                         step_ticks: int = FRAME_TICKS) -> MA1Noise:
    """A quick MA(1) level and lag-1 correlation of fit residuals, for a first look
    (:func:`.fit.fit_window`'s first pass, before the bursts are known; the noise published
    is :func:`ma1_noise`'s): from the first differences d of successive used readings, whose
    lag-0 and lag-1 moments are 2 (V - C) and 2C - V for MA(1) noise (V, C), so
    V = m0 + m1 and C = m1 + m0 / 2. Differencing takes most of the reconstructed rates'
    smooth errors away, not all (one 6x the noise below 0.01 Hz: lag-1 +0.05..0.08, level
    +2 %), and a burst or a transient counts. Formal errors: NaN."""
    e = np.asarray(residual, float)
    tk = np.asarray(ticks, np.int64)
    ok = np.isfinite(e) if used is None else (np.asarray(used, bool) & np.isfinite(e))
    linked = ok[1:] & ok[:-1] & (np.diff(tk) == int(step_ticks))
    d = np.where(linked, np.diff(np.where(ok, e, 0.0)), 0.0)
    both = linked[1:] & linked[:-1]
    n0, n1 = int(linked.sum()), int(both.sum())
    if n0 < 64 or n1 < 32:
        return MA1Noise(np.nan, np.nan, np.nan, np.nan, int(ok.sum()))
    m0 = float(d @ d) / n0
    m1 = float(d[1:] @ d[:-1]) / n1              # zero where a pair is not linked
    var, cov1 = m0 + m1, m1 + m0 / 2.0
    if not var > 0:
        return MA1Noise(np.nan, np.nan, np.nan, np.nan, int(ok.sum()))
    return MA1Noise(float(np.sqrt(var)), float(np.clip(cov1 / var, -0.5, 0.5)), np.nan, np.nan,
                    int(ok.sum()))


def banded_covariance(var, rho, link, scale=None):
    """Upper banded form (2, n) of the MA(1) covariance S T S: T has ``var`` on the diagonal
    and rho var between linked successive readings; S = diag(sqrt(scale)) (robust weights as
    variance factors >= 1)."""
    n = len(link) + 1
    s = np.ones(n) if scale is None else np.sqrt(np.asarray(scale, float))
    rho = max(float(rho), RHO_MIN)
    ab = np.zeros((2, n))
    ab[1] = var * s * s
    ab[0, 1:] = rho * var * np.asarray(link, float) * s[:-1] * s[1:]
    return ab


def gls_solve(design, y, ab):
    """Generalised least squares with a banded covariance (seed eq. 8.2's weighting):
    returns (parameters, covariance (X' S^-1 X)^-1, S^-1 (y - X p), S^-1 X) in O(n) by one
    banded Cholesky solve for all columns."""
    X = np.asarray(design, float)
    aug = np.empty((X.shape[0], X.shape[1] + 1), order="F")   # LAPACK's order: no copy
    aug[:, :-1] = X
    aug[:, -1] = y
    return gls_solve_augmented(aug, ab)


def gls_solve_augmented(aug, ab):
    """:func:`gls_solve` on [X y] given as one Fortran-ordered array (kept by the caller
    across iterations: only the covariance changes)."""
    z = solveh_banded(ab, aug, check_finite=False)
    X = aug[:, :-1]
    zx = z[:, :-1]
    normal = zx.T @ X
    b = zx.T @ aug[:, -1]
    cov = np.linalg.inv(normal)
    p = cov @ b
    whitened = z[:, -1] - zx @ p
    return p, cov, whitened, zx


def sandwich_covariance(cov, weighted_design, residual, block: int = SANDWICH_BLOCK):
    """Covariance of a GLS solution whatever the residuals' true covariance W:
    (X' S^-1 X)^-1 (X' S^-1 W S^-1 X) (X' S^-1 X)^-1, the middle from sums of the scores
    (S^-1 X)_t r_t over blocks of ``block`` readings (longer than the residuals' correlation:
    the reconstructed rates' errors over a knot interval, a drift that wanders). Equal to the
    GLS covariance when the MA(1) model holds; larger where the residuals hold more at low
    frequency than it says."""
    u = np.asarray(weighted_design) * np.asarray(residual)[:, None]
    nb = len(u) // block
    if nb < 8:
        return cov
    sums = u[:nb * block].reshape(nb, block, -1).sum(axis=1)
    rest = u[nb * block:].sum(axis=0)
    middle = sums.T @ sums + np.outer(rest, rest)
    return cov @ middle @ cov
