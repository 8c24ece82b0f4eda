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
x/y gyros ~0.02"/s, larger than the gyro noise). The noise level is therefore estimated from
the residuals' spectrum above 0.06 Hz, where the MA(1) noise is strong (rho < 0 puts its power
at high frequency) and a smooth error is not; a plain residual variance would take dw's
whole variance as gyro noise (measured in tests/unit/test_gyro_sim.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.fft import next_fast_len, rfft, rfftfreq
from scipy.linalg import solveh_banded

from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ

#: a correlation below this would make the tridiagonal covariance singular
RHO_MIN = -0.49
#: the noise spectrum is fitted above this frequency (the reconstructed rates' smooth errors
#: and a changing drift lie below; the readings' Nyquist frequency is 0.234 Hz)
F_MIN_HZ = 0.06
#: readings per block of the sandwich covariance (546 s)
SANDWICH_BLOCK = 256
#: periodogram ordinates beyond this many times the fitted spectrum are a line, left out
CLIP_POWER = 12.0


@dataclass(frozen=True)
class MA1Noise:
    """Noise of one gyro's readings over a window: standard deviation (rad/s) and lag-1
    correlation of successive readings, with formal errors; ``n`` second differences used."""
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


def ma1_noise(residual, ticks, used=None, *, step_ticks: int = FRAME_TICKS,
              interval_s: float = FRAME_TICKS / OBT_TICK_HZ, f_min_hz: float = F_MIN_HZ) -> MA1Noise:
    """MA(1) noise level and lag-1 correlation of gyro readings (seed 8.3) from fit residuals,
    by their periodogram above ``f_min_hz``: the MA(1) spectrum is V + 2C cos(2 pi f T), a
    straight line in cos(2 pi f T), fitted by least squares to the ordinates of the band
    (about independent, each scattered as much as its mean: the errors follow from the
    fit's own scatter). Below the band lie the smooth errors of the reconstructed rates and of
    a drift that changes within the orbit; a line (a periodic residual) is left out by
    clipping ordinates far above the fit. Readings not used are zeros on the regular grid.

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
    x[k[ok]] = e[ok]
    n_fft = next_fast_len(len(x), real=True)
    spec = rfft(x, n_fft)
    power = (spec.real ** 2 + spec.imag ** 2) / n_used
    freq = rfftfreq(n_fft, interval_s)
    band = (freq >= f_min_hz) & (freq < freq[-1])
    c = 2 * np.cos(2 * np.pi * freq[band] * interval_s)
    pw = power[band]

    def line(keep):
        """Least-squares straight line pw = V + C c over the kept ordinates (closed form)."""
        ck, pk = c[keep], pw[keep]
        cm, pm = ck.mean(), pk.mean()
        sxx = float(np.sum((ck - cm) ** 2))
        slope = float(np.sum((ck - cm) * (pk - pm))) / sxx
        return np.array([pm - slope * cm, slope]), ck, pk, sxx, cm
    keep = np.ones(len(pw), bool)
    for _ in range(2):
        sol, *_ = line(keep)
        keep = pw < CLIP_POWER * np.maximum(sol[0] + sol[1] * c, 1e-300)
    sol, ck, pk, sxx, cm = line(keep)
    resid = pk - (sol[0] + sol[1] * ck)
    m = len(ck)
    # ordinates of an oversampled transform are not independent: count per independent one
    factor = n_fft / len(x)
    s2 = float(resid @ resid) / max(m - 2, 1) * factor
    cov = s2 * np.array([[1.0 / m + cm * cm / sxx, -cm / sxx], [-cm / sxx, 1.0 / sxx]])
    var, cov1 = float(sol[0]), float(sol[1])
    if not var > 0:
        return MA1Noise(np.nan, np.nan, np.nan, np.nan, n_used)
    sigma = np.sqrt(var)
    rho = cov1 / var
    # delta method: sigma = sqrt(V), rho = C / V
    j_s = np.array([0.5 / sigma, 0.0])
    j_r = np.array([-cov1 / var ** 2, 1.0 / var])
    return MA1Noise(float(sigma), float(rho), float(np.sqrt(j_s @ cov @ j_s)),
                    float(np.sqrt(j_r @ cov @ j_r)), n_used)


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
