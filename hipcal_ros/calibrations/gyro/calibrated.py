"""Calibrated inertial rates from the running gyros (the use the seed's calibration served: the
real-time attitude determination)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ
from .robust import BURST_LEVEL

#: readings in the running median of the burst detector (:func:`burst_noise_scale`)
BURST_WINDOW = 17
# A running median of the squared standardised second differences above robust.BURST_LEVEL
# is a burst: the fit's own level (normal: 0.455, the median of chi^2 with one degree of
# freedom; 6 is a noise 3.6x normal). Lower, a quantised gyro (gyro 2's noise is a third of a
# count: its second differences take a few values, 0.4, 1.6, 3.5, 6.3) passes for a burst by
# chance.
#: readings taken into a burst beyond each edge the median found (an edge is blurred by the
#: window; the reading after a burst still carries its last reset error)
BURST_PAD = 2
#: median of chi^2 with one degree of freedom
CHI2_1_MEDIAN = 0.4549364231195724


@dataclass(frozen=True)
class GyroCalibrationTerms:
    """What the rates need of one gyro's calibration: eq. 8.2's response (3,) and drift
    (rad/s), their covariance (4, 4) (response x, y, z, drift), and the noise (rad/s).

    For the drift's change since the calibration (:func:`calibrated_rates`): ``orbit``,
    the OBT span of the calibration's readings (``first_obt_ticks``, ``last_obt_ticks``), the
    drift curve at its knots (``knot_obt_ticks``, ``knot_drift_rad_s``; empty for a constant
    drift) and the wander rate ``drift_walk_rad2_s3`` (:func:`drift_walk_rate`; 0: none).
    ``lag1`` is the noise's lag-1 correlation, ``wave_rad_s`` and ``wave_hz`` the amplitude
    and frequency of a periodic residual the calibration found (0: none)."""
    gyro_id: int
    response: np.ndarray
    drift_rad_s: float
    covariance: np.ndarray
    noise_rad_s: float
    lag1: float = 0.0
    orbit: int = -1
    first_obt_ticks: int = 0
    last_obt_ticks: int = 0
    knot_obt_ticks: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    knot_drift_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    drift_walk_rad2_s3: float = 0.0
    wave_rad_s: float = 0.0
    wave_hz: float = 0.0


@dataclass(frozen=True)
class CalibratedRates:
    """Per frame: ``obt_ticks`` (start of the readings), ``omega_rad_s`` (n, 3), their
    covariance ``cov_rad2_s2`` (n, 6: xx, yy, zz, xy, xz, yz), ``n_gyros`` used per frame;
    frames with fewer than three gyros are NaN."""
    obt_ticks: np.ndarray
    omega_rad_s: np.ndarray
    cov_rad2_s2: np.ndarray
    n_gyros: np.ndarray

    def covariance(self) -> np.ndarray:
        """The (n, 3, 3) matrices."""
        c = self.cov_rad2_s2
        return np.stack([np.stack([c[:, 0], c[:, 3], c[:, 4]], -1),
                         np.stack([c[:, 3], c[:, 1], c[:, 5]], -1),
                         np.stack([c[:, 4], c[:, 5], c[:, 2]], -1)], -2)


def _walk_time_s(span_s, gap_s):
    """var(mean of a random walk over a span - its value ``gap_s`` after the span's end) over
    the walk's rate: the gap (none if negative) plus a third of the span; arrays or floats."""
    return np.maximum(gap_s, 0.0) + span_s / 3.0


def drift_walk_rate(histories, rate_ref_rad_s, *, tick_hz: float = OBT_TICK_HZ) -> float:
    """The rate q (rad^2/s^3) at which the drifts wander, var(d(t + s) - d(t)) = q s, from the
    published calibrations themselves (seed 8.3: "the background of the drift variations is
    unknown"; the calibrations see it).

    From the changes between the calibrations of consecutive orbits of each gyro, in the
    combination the rates use, (A w_ref + d): each change's square less its formal variance
    (both calibrations' covariances), over what a random walk gives for the difference of two
    span means, gap + (span_1 + span_2) / 3; pooled over the gyros (one rate for all, the
    estimate from a few orbits too noisy per gyro). With a single calibration (the first orbits
    of a run: nothing to difference), from the changes of its own drift curve between knots,
    squared, over the knot spacing (their formal errors are not kept: an overestimate by the
    curve's noise, a few per cent; a thermal change in an eclipse counts as wander too).

    Parameters
    ----------
    histories : sequence of sequences of :class:`GyroCalibrationTerms`
        Per gyro its calibrations, in orbit order.
    rate_ref_rad_s : (3,)
        The rate the changes are taken at (the scan rate about z).

    Returns
    -------
    float
        q >= 0; 0 when nothing tells.
    """
    ext = np.r_[np.asarray(rate_ref_rad_s, float), 1.0]
    num = den = 0.0
    for hist in histories:
        for a, b in zip(hist[:-1], hist[1:]):
            if b.orbit != a.orbit + 1:
                continue
            pa = np.r_[np.asarray(a.response, float), a.drift_rad_s]
            pb = np.r_[np.asarray(b.response, float), b.drift_rad_s]
            var = ext @ (np.asarray(a.covariance, float) + np.asarray(b.covariance, float)) @ ext
            span_a = (a.last_obt_ticks - a.first_obt_ticks) / tick_hz
            span_b = (b.last_obt_ticks - b.first_obt_ticks) / tick_hz
            gap = (b.first_obt_ticks - a.last_obt_ticks) / tick_hz
            num += float(ext @ (pb - pa)) ** 2 - var
            den += _walk_time_s(span_a + span_b, gap)
    if den > 0:
        return max(num, 0.0) / den
    for hist in histories:
        if not len(hist):
            continue
        last = hist[-1]
        if len(last.knot_obt_ticks) > 1:
            num += float(np.sum(np.diff(np.asarray(last.knot_drift_rad_s, float)) ** 2))
            den += float(np.sum(np.diff(np.asarray(last.knot_obt_ticks, np.int64)))) / tick_hz
    return max(num, 0.0) / den if den > 0 else 0.0


def _running_median_above(x, window: int, level: float) -> np.ndarray:
    """Per run of ``window`` consecutive rows of ``x`` (n, k), per column: is the median of
    its non-NaN values (``numpy.nanmedian``: sorted, the mean of the two middle ones) above
    ``level``? False where there are none. Such a median needs at least half of the values
    above ``level`` (the upper middle one and all beyond it), counted by running sums; only
    the windows that pass are sorted (normal noise: none; numpy.nanmedian over every window
    took most of the stage's time)."""
    fin = ~np.isnan(x)
    zero = np.zeros((1, x.shape[1]), np.int64)
    c_fin = np.concatenate([zero, np.cumsum(fin, axis=0)])
    c_up = np.concatenate([zero, np.cumsum(fin & (x > level), axis=0)])
    count = c_fin[window:] - c_fin[:-window]
    rows, cols = np.nonzero((count > 0) & (2 * (c_up[window:] - c_up[:-window]) >= count))
    hot = np.zeros(count.shape, bool)
    if len(rows):
        runs = np.sort(np.lib.stride_tricks.sliding_window_view(x, window, axis=0)[rows, cols],
                       axis=1)                                 # NaN sort last
        c = count[rows, cols]
        hi = c // 2
        lo = np.where(c % 2 == 1, hi, hi - 1)
        i = np.arange(len(rows))
        hot[rows, cols] = (runs[i, lo] + runs[i, hi]) / 2.0 > level
    return hot


def burst_noise_scale(obt_ticks, readings_rad_s, usable, terms, *, step_ticks: int = FRAME_TICKS,
                      window: int = BURST_WINDOW, level: float = BURST_LEVEL,
                      pad: int = BURST_PAD, tick_hz: float = OBT_TICK_HZ) -> np.ndarray:
    """Per reading, its noise over the calibration's (>= 1): noise bursts (seed 8.3: "sudden
    and often dramatic increases in the noise level on the readings of one gyro") found in
    the readings themselves, without the attitude.

    The second difference of three successive readings cancels the rates (smooth but for
    firings, which the median ignores) and leaves the noise, of variance
    sigma^2 (6 - 8 rho) for the calibration's MA(1) noise (sigma, rho), plus a periodic
    residual's power a^2 / 2 times the second difference's gain, (2 - 2 cos(2 pi f T))^2
    (gyro 3's 0.1488 Hz: 7.9, more than its noise). Its square over that
    is chi^2 with one degree of freedom; where its running median over ``window`` readings
    exceeds ``level`` the readings are in a burst (``pad`` readings more each side; runs less
    than a window apart are one), and each stretch's noise factor squared is the median there
    over the chi^2 median.

    Returns
    -------
    (n, k) array of factors, 1 outside bursts.
    """
    t = np.asarray(obt_ticks, np.int64)
    g = np.asarray(readings_rad_s, float)
    n, k = g.shape
    out = np.ones((n, k))
    if n < 3:
        return out
    ok = np.asarray(usable, bool) & np.isfinite(g)
    follows = np.r_[False, np.diff(t) == step_ticks]
    triple = np.zeros(n, bool)
    triple[2:] = follows[2:] & follows[1:-1]
    h = window // 2
    var = np.zeros(k)
    for j, term in enumerate(terms):
        rho = term.lag1 if np.isfinite(term.lag1) else 0.0
        gain = (2.0 - 2.0 * np.cos(2 * np.pi * term.wave_hz * step_ticks / tick_hz)) ** 2
        var[j] = term.noise_rad_s ** 2 * (6.0 - 8.0 * rho) + gain * term.wave_rad_s ** 2 / 2.0
    # all gyros at once: the second differences of three readings that follow each other
    sel = np.zeros((n, k), bool)
    sel[2:] = triple[2:, None] & ok[2:] & ok[1:-1] & ok[:-2] & (var > 0)
    z2_all = np.full((n, k), np.nan)
    z2_all[2:] = (g[2:] - 2 * g[1:-1] + g[:-2]) ** 2 / np.where(var > 0, var, 1.0)
    z2_all[~sel] = np.nan
    # reading m is in the second differences ending at m, m + 1, m + 2: centre on m + 1
    padded = np.concatenate([np.full((h - 1, k), np.nan), z2_all, np.full((h + 1, k), np.nan)])
    hot_all = _running_median_above(padded, window, level)    # no difference in it: cold
    enough = np.isfinite(z2_all).sum(axis=0) >= window
    for j in np.flatnonzero(enough & hot_all.any(axis=0)):
        z2, hot = z2_all[:, j], hot_all[:, j]
        edges = np.diff(np.r_[0, hot.astype(np.int8), 0])
        runs: list[list[int]] = []
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            if runs and a - runs[-1][1] <= window:     # a burst's quiet moment: one burst
                runs[-1][1] = b
            else:
                runs.append([a, b])
        for a, b in runs:
            a, b = max(a - pad, 0), min(b + pad, n)
            inside = z2[a:min(b + 2, n)]
            inside = inside[np.isfinite(inside)]
            if not inside.size:       # no difference of its own to size it (a short read)
                continue
            out[a:b, j] = np.sqrt(max(float(np.median(inside)) / CHI2_1_MEDIAN, 1.0))
    return out


def _inverse_sym3(m9):
    """Inverses (n, 3, 3) and determinants (n,) of symmetric 3 x 3 matrices given as rows of
    9, by their cofactors (one pass of array arithmetic; numpy.linalg.inv and det take a
    LAPACK call per matrix: most of the rates' time). Singular (det 0): zeros."""
    a, b, c, d, e, f = (m9[:, i] for i in (0, 1, 2, 4, 5, 8))
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    r = np.zeros(len(det))
    nz = det != 0
    r[nz] = 1.0 / det[nz]
    inv = np.empty((len(m9), 3, 3))
    inv[:, 0, 0], inv[:, 1, 1], inv[:, 2, 2] = c00 * r, c11 * r, c22 * r
    inv[:, 0, 1] = inv[:, 1, 0] = c01 * r
    inv[:, 0, 2] = inv[:, 2, 0] = c02 * r
    inv[:, 1, 2] = inv[:, 2, 1] = c12 * r
    return inv, det


def calibrated_rates(obt_ticks, readings_rad_s, usable, terms, *, with_calibration_error=True,
                     noise_scale=None, tick_hz: float = OBT_TICK_HZ):
    """Inertial rates per frame from the gyros' readings with a given calibration: eq. 8.2
    (seed 8.3), g_k = A_k w + d_k, inverted by weighted least squares over the gyros that read
    in the frame, w = (A' W A)^-1 A' W (g - d), W = diag(1 / s_k^2): s_k^2 the reading's
    noise, noise_k^2 ``noise_scale``^2 (a burst, :func:`burst_noise_scale`), plus the power
    of a periodic residual the calibration found (``wave_rad_s``^2 / 2: not removed from the
    readings, it is an error of each reading like the noise).

    The covariance holds the readings' noise, (A' W A)^-1, and (``with_calibration_error``)
    the calibration's errors carried through, dw = -(A' W A)^-1 A' W (dA w + dd), per gyro
    with variance [w, 1]' C_k [w, 1] + q (gap + span / 3): C_k the calibration's (response,
    drift) covariance, its error where it was made, and the drift's wander since then, a
    random walk of rate q = ``drift_walk_rad2_s3`` (:func:`drift_walk_rate`) from the
    calibration's span of readings (mean over ``span``) to the frame (``gap`` after its last
    reading). Both are common to frames close in time.

    Parameters
    ----------
    obt_ticks : (n,) int
        Frame (reading start) OBT, common to the gyros.
    readings_rad_s : (n, k)
        Each gyro's reading as a rate (NaN where it has none).
    usable : (n, k) bool
        Readings to use (not in bursts, de-storages, ...).
    terms : sequence of k :class:`GyroCalibrationTerms`
    noise_scale : (n, k), optional
        Each reading's noise over its calibration's (default 1).

    Returns
    -------
    CalibratedRates
    """
    g = np.asarray(readings_rad_s, float)
    ok = np.asarray(usable, bool) & np.isfinite(g)
    n, k = g.shape
    ticks = np.asarray(obt_ticks, np.int64)
    A = np.stack([np.asarray(t.response, float) for t in terms])            # (k, 3)
    d = np.array([t.drift_rad_s for t in terms])
    sigma2 = np.array([t.noise_rad_s ** 2 + t.wave_rad_s ** 2 / 2.0 for t in terms])
    scale2 = 1.0 if noise_scale is None else np.asarray(noise_scale, float) ** 2
    wts = np.where(ok, 1.0 / (sigma2 * scale2), 0.0)                          # (n, k)
    count = ok.sum(axis=1)
    outer = (A[:, :, None] * A[:, None, :]).reshape(k, 9)                    # A_k' A_k
    normal = wts[:, 0, None] * outer[0]
    for j in range(1, k):                # a sum over the few gyros: no BLAS call per block
        normal += wts[:, j, None] * outer[j]
    inv, det = _inverse_sym3(normal)
    good = (count >= 3) & (np.abs(det) > 0)
    inv[~good] = np.nan
    rhs = np.einsum("nk,ki,nk->ni", wts, A, np.where(ok, g - d, 0.0))
    omega = np.einsum("nij,nj->ni", inv, rhs)
    cov = inv.copy()
    if with_calibration_error:
        # per gyro: d w / d (A_k, d_k) = -inv A_k^T w_k [w, 1]
        ext = np.concatenate([np.where(np.isfinite(omega), omega, 0.0), np.ones((n, 1))], axis=1)
        for j, t in enumerate(terms):
            gain = -inv @ A[j] * wts[:, j][:, None]                        # (n, 3)
            var = np.einsum("ni,ij,nj->n", ext, np.asarray(t.covariance, float), ext)
            if t.drift_walk_rad2_s3 > 0:
                span = (t.last_obt_ticks - t.first_obt_ticks) / tick_hz
                gap = (ticks - t.last_obt_ticks) / tick_hz
                var = var + t.drift_walk_rad2_s3 * _walk_time_s(span, gap)
            cov = cov + gain[:, :, None] * gain[:, None, :] * var[:, None, None]
    six = np.stack([cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2], cov[:, 0, 1], cov[:, 0, 2],
                    cov[:, 1, 2]], axis=1)
    omega[~good] = np.nan
    six[~good] = np.nan
    return CalibratedRates(ticks, omega, six, count)
