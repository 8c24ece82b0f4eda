"""What disturbs a gyro calibration (seed 8.3): noise bursts ("sudden and often dramatic
increases in the noise level on the readings of one gyro"), a periodic residual (gyro 3's
0.025"/s wave at 0.1488 Hz) and a noise level rising orbit after orbit (a failing gyro)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.fft import next_fast_len, rfft, rfftfreq

from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ

#: running window of the burst detector, readings
BURST_WINDOW = 16
#: a running median of squared standardised residuals above this is a burst (normal: ~0.45)
BURST_LEVEL = 6.0


@dataclass(frozen=True)
class Stretch:
    """Readings [first, last] (OBT of their starts) and the end of the last one, ticks;
    ``noise_factor``: the stretch's noise level over the normal level."""
    start_obt_ticks: int
    end_obt_ticks: int
    n_readings: int
    noise_factor: float


@dataclass(frozen=True)
class Wave:
    """A periodic residual: frequency and amplitude with formal errors, phase of
    A sin(2 pi f (t - t_window_start) + phase), false-alarm probability of the detection."""
    frequency_hz: float
    frequency_err_hz: float
    amplitude_rad_s: float
    amplitude_err_rad_s: float
    phase_rad: float
    false_alarm: float


@dataclass(frozen=True)
class NoiseTrend:
    """Relative change of the noise level per orbit with its error, its significance and the
    verdict (``failing``: rising significantly and by more than the threshold)."""
    slope_per_orbit: float
    slope_err: float
    z: float
    failing: bool


def stretch_mask(ticks, stretches, pad_after_ticks: int = 0):
    """Readings inside any stretch (and ``pad_after_ticks`` beyond: the reading after a
    burst still carries the burst's last reset error)."""
    ticks = np.asarray(ticks, np.int64)
    out = np.zeros(len(ticks), dtype=bool)
    for s in stretches:
        out |= (ticks >= s.start_obt_ticks) & (ticks < s.end_obt_ticks + pad_after_ticks)
    return out


def _refine_edge(z2, lo, hi, v_in, rising: bool):
    """Change point in [lo, hi] of squared standardised residuals between level 1 and v_in:
    the split that maximises the likelihood of the two Gaussian levels."""
    seg = z2[lo:hi]
    if len(seg) < 2:
        return lo
    c = np.concatenate([[0.0], np.cumsum(seg)])
    k = np.arange(len(seg) + 1)
    total = c[-1]
    before, after = c, total - c
    n_after = len(seg) - k
    if rising:   # level 1 before k, v_in from k on
        ll = -0.5 * (before + after / v_in + n_after * np.log(v_in))
    else:        # v_in before k, 1 from k on
        ll = -0.5 * (before / v_in + k * np.log(v_in) + after)
    return lo + int(np.argmax(ll))


def _local_z2(e, lo, hi, v0):
    """Squared residuals over [lo, hi) less their median there, over the normal level."""
    seg = e[lo:hi]
    return (seg - np.median(seg)) ** 2 / v0


def find_bursts(ticks, residual, noise, usable, *, integration_s: float,
                step_ticks: int = FRAME_TICKS, window: int = BURST_WINDOW,
                level: float = BURST_LEVEL):
    """Noise bursts (seed 8.3) in one gyro's residuals: where the median over blocks of
    ``window`` readings of the squared successive differences of the residuals, over their
    normal level, exceeds ``level`` (normal data: ~0.45); each burst's start and end refined
    to the reading by a change-point likelihood (normal level vs the burst's own). The
    differences see the gyro's white noise rise but not the reconstructed attitude's smooth
    errors (which, where the fit cannot follow the rates, exceed a quiet gyro's noise and
    would pass for bursts in the residuals themselves). A median is blind to isolated spikes,
    which the robust weights handle. Returns a tuple of :class:`Stretch`.
    """
    ticks = np.asarray(ticks, np.int64)
    e = np.asarray(residual, float)
    ok = np.asarray(usable, bool) & np.isfinite(e)
    if ok.sum() < 2 * window or not np.isfinite(noise.sigma_rad_s):
        return ()
    idx = np.flatnonzero(ok)
    # d[j] = e[idx[j]] - e[idx[j - 1]] where the two follow each other; a burst starting at
    # reading j raises d from j on, and, its last reset error carried to the next reading, up
    # to one beyond its end (the stretch reported holds that reading too)
    d = np.full(len(idx), np.nan)
    follows = np.diff(ticks[idx]) == step_ticks
    d[1:][follows] = np.diff(e[idx])[follows]
    z2 = d * d
    # the normal level by the median (a burst inflates a mean-based noise estimate)
    z2 /= np.nanmedian(z2) / 0.455
    z2[np.isnan(z2)] = 0.455
    ev = e[idx]
    v0 = float(np.median((ev - np.median(ev)) ** 2) / 0.455)     # the residuals' normal level
    # medians over blocks of ``window`` readings (a running median costs 10x more)
    nb = len(z2) // window
    med = np.median(z2[:nb * window].reshape(nb, window), axis=1)
    hot = med > level
    if not hot.any():
        return ()
    edges = np.diff(np.r_[0, hot.astype(np.int8), 0])
    starts = np.flatnonzero(edges == 1) * window
    stops = np.flatnonzero(edges == -1) * window     # exclusive
    # merge runs closer than a window (a burst's quiet moments)
    runs: list[list[int]] = []
    for a, b in zip(starts, stops):
        if runs and a - runs[-1][1] <= 2 * window:
            runs[-1][1] = b
        else:
            runs.append([a, b])
    out = []
    for a, b in runs:
        inner = z2[a + window // 2: max(b - window // 2, a + window // 2 + 1)]
        v_in = max(float(np.median(inner) / 0.455), level)
        # a burst starting late in a block leaves that block's median low: look a block
        # further. The start from the residuals themselves, less their local level (the
        # attitude's smooth error is about constant over a few dozen readings): a reading is
        # in the burst from its own error on, where a difference blurs by one. The end from
        # the differences: the reading after the burst carries its last reset error, and the
        # stretch holds it
        s = _refine_edge(_local_z2(ev, max(a - 2 * window, 0), min(a + window, len(ev)), v0),
                         0, None, v_in, True) + max(a - 2 * window, 0)
        t = _refine_edge(z2, max(b - window, s + 1), min(b + 2 * window, len(z2)), v_in, False)
        first, last = idx[s], idx[max(t - 1, s)]
        factor = float(np.sqrt(np.mean(z2[s:t]))) if t > s else np.nan
        out.append(Stretch(int(ticks[first]), int(ticks[last]) + int(round(integration_s * OBT_TICK_HZ)),
                           int(t - s), factor))
    return tuple(out)


def find_periodic(ticks, residual, usable, noise, *, false_alarm: float = 1e-4,
                  f_min_hz: float = 0.03, oversample: int = 2, step_ticks: int = FRAME_TICKS,
                  tick_hz: float = OBT_TICK_HZ):
    """The strongest periodic residual (seed 8.3: gyro 3's wave, 0.025"/s at 0.1488 Hz), if
    significant.

    The residuals on the regular reading grid (zero where not used), FFT oversampled
    ``oversample`` x; each ordinate's power over a running median of its neighbours (the local
    noise spectrum: MA(1) noise and the smooth errors of the reconstructed rates colour it) is
    exponential under no signal, so the false-alarm probability of the highest of M independent
    frequencies above ``f_min_hz`` is 1 - (1 - exp(-z))^M (below 0.03 Hz the reconstructed
    rates' smooth errors make the background too steep for a local median). Frequency refined by a parabola
    through the peak; its error by the Cramer-Rao bound sqrt(6) / (pi T sqrt(N) A / sigma_f)
    with sigma_f the local noise. The amplitude is then fitted with the other terms.

    Returns
    -------
    Wave or None
    """
    ticks = np.asarray(ticks, np.int64)
    ok = np.asarray(usable, bool) & np.isfinite(residual)
    if ok.sum() < 256:
        return None
    k = ((ticks - ticks[0]) // step_ticks).astype(np.int64)
    n_grid = int(k[-1]) + 1
    x = np.zeros(n_grid)
    x[k[ok]] = residual[ok]
    n_used = int(ok.sum())
    n_fft = next_fast_len(n_grid * oversample, real=True)
    spec = rfft(x, n_fft)
    power = (spec.real ** 2 + spec.imag ** 2)
    dt = step_ticks / tick_hz
    freq = rfftfreq(n_fft, dt)
    band = (freq >= f_min_hz) & (freq < 0.98 * freq[-1])
    # local background: median in blocks of 64 independent frequencies, interpolated
    block = 64 * oversample
    nb = len(power) // block
    centres = (np.arange(nb) + 0.5) * block
    meds = np.median(power[:nb * block].reshape(nb, block), axis=1) / np.log(2.0)
    background = np.interp(np.arange(len(power)), centres, meds)
    z = np.where(band, power / np.maximum(background, 1e-300), 0.0)
    j = int(np.argmax(z))
    m_indep = band.sum() / oversample
    fap = float(-np.expm1(m_indep * np.log1p(-np.exp(-z[j])))) if z[j] > 0 else 1.0
    if fap > false_alarm:
        return None
    # parabola through log power around the peak
    if 0 < j < len(power) - 1:
        y0, y1, y2 = np.log(power[j - 1:j + 2])
        delta = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) if (y0 - 2 * y1 + y2) != 0 else 0.0
    else:
        delta = 0.0
    f = float(freq[j] + np.clip(delta, -1, 1) * (freq[1] - freq[0]))
    amp = 2 * np.sqrt(power[j]) / n_used
    sigma_f = np.sqrt(background[j] / n_used)          # noise level at f, per reading
    span = n_grid * dt
    f_err = float(np.sqrt(6.0) / (np.pi * span * np.sqrt(n_used) * amp / max(sigma_f, 1e-300)))
    return Wave(f, f_err, float(amp), np.nan, 0.0, fap)


def noise_trend(orbit, sigma, sigma_err, *, min_rise_per_orbit: float = 0.02,
                n_sigma: float = 3.0, min_orbits: int = 4) -> NoiseTrend:
    """Is the noise of a gyro rising orbit after orbit (seed 8.3: noise "related to the general
    deterioration of the gyro electronics"; gyro 1 "breaking up")? Weighted straight line
    through log(sigma) over the orbit numbers; failing when the slope exceeds
    ``min_rise_per_orbit`` (relative) at more than ``n_sigma``. The errors are inflated by the
    scatter about the line (sqrt of the reduced chi^2 when above 1), so that orbit-to-orbit
    wander does not count as a trend."""
    o = np.asarray(orbit, float)
    s = np.asarray(sigma, float)
    e = np.asarray(sigma_err, float)
    ok = np.isfinite(s) & (s > 0) & np.isfinite(e) & (e > 0)
    if ok.sum() < min_orbits:
        return NoiseTrend(np.nan, np.nan, np.nan, False)
    o, y, w = o[ok], np.log(s[ok]), (s[ok] / e[ok]) ** 2
    A = np.column_stack([np.ones_like(o), o - o.mean()])
    normal = A.T @ (A * w[:, None])
    cov = np.linalg.inv(normal)
    p = cov @ (A.T @ (w * y))
    chi2 = float(np.sum(w * (y - A @ p) ** 2)) / max(len(o) - 2, 1)
    err = float(np.sqrt(cov[1, 1] * max(chi2, 1.0)))
    z = float(p[1] / err)
    return NoiseTrend(float(p[1]), err, z, bool(z > n_sigma and p[1] > min_rise_per_orbit))
