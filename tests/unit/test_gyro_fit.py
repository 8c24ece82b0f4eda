"""Eq. 8.2 per gyro and window (seed 8.3) on synthetic readings with the simulator's noise model:
terms within their formal errors, those errors honest, the noise model right, bursts and a
periodic residual found."""
import numpy as np
import pytest
from scipy.linalg import toeplitz

from hipcal_ros.calibrations.gyro.fit import fit_window
from hipcal_ros.calibrations.gyro.noise import (
    banded_covariance,
    consecutive,
    gls_solve,
    ma1_from_differences,
    ma1_noise,
    quantisation_noise,
)
from hipcal_ros.calibrations.gyro.robust import noise_trend
from hipcal_ros.mission.constants import ARCSEC_RAD, FRAME_TICKS
from tests.helpers.gyro_synth import QUANTUM, T, effective_noise, rates, readings, ticks

MAS = ARCSEC_RAD * 1e-3
GYROS = {   # response, drift "/s, readout noise "/s: like the scenario's gyros 1, 2 and 5
    1: (1.0002 * np.array([0.8660, 0.5000, 0.0010]), 0.21, 0.012),
    2: (0.99985 * np.array([-0.5000, 0.8660, -0.0008]), -0.15, 0.004),
    5: (1.0001 * np.array([0.0, 0.5422, 0.8403]) / np.linalg.norm([0.0, 0.5422, 0.8403]), 0.12, 0.010),
}


def window(gid, n, seed, **kw):
    rng = np.random.default_rng(seed)
    w = rates(n, rng)
    resp, drift, sigma = GYROS[gid]
    y, _ = readings(w, resp, drift * ARCSEC_RAD, sigma * ARCSEC_RAD, rng, **kw)
    return ticks(n), y, w, resp, drift * ARCSEC_RAD, sigma * ARCSEC_RAD


@pytest.mark.parametrize("gid", sorted(GYROS))
def test_orbit_terms_within_errors_and_noise_model(gid):
    tk, y, w, resp, drift, sigma = window(gid, 18000, 10 + gid)
    f = fit_window(tk, y, w, integration_s=T, quantum_rad=QUANTUM)
    err = f.errors
    assert np.all(np.abs(f.response - resp) < 3 * err[:3])
    assert abs(f.drift_rad_s - drift) < 3 * err[3]
    predicted = resp[2] * f.mean_scan_rate_rad_s + drift
    assert abs(f.predicted_rate_rad_s - predicted) < max(3 * f.predicted_rate_err_rad_s, 0)
    assert abs(f.predicted_rate_rad_s - predicted) < 0.5 * MAS
    # the seed's reason for correcting w_z: drift and z response nearly degenerate otherwise
    assert abs(f.drift_z_correlation) > 0.99
    assert abs(f.drift_z_correlation_centred) < 0.2
    s_true, r_true = effective_noise(sigma)
    assert abs(f.noise.sigma_rad_s / s_true - 1) < 0.05
    assert abs(f.noise.lag1 - r_true) < 0.03
    assert f.bursts == () and f.wave is None


def test_formal_errors_are_honest():
    """Normalised errors of every term over many windows: scatter ~1, not 0.5 or 2."""
    z = []
    for seed in range(24):
        tk, y, w, resp, drift, sigma = window(1 + seed % 2, 3000, 100 + seed)
        f = fit_window(tk, y, w, integration_s=T, quantum_rad=QUANTUM, periodic=False)
        z.append(np.r_[f.response - resp, f.drift_rad_s - drift] / f.errors)
    z = np.array(z)
    spread = np.sqrt(np.mean(z ** 2, axis=0))
    assert np.all(spread > 0.7) and np.all(spread < 1.35), spread


def test_banded_gls_equals_dense_with_gaps():
    rng = np.random.default_rng(3)
    n = 60
    tk = ticks(n + 5)[np.sort(rng.choice(n + 5, n, replace=False))]
    link = consecutive(tk, FRAME_TICKS)
    scale = rng.uniform(1, 3, n)
    ab = banded_covariance(2.0, -0.3, link, scale)
    dense = np.diag(ab[1]) + np.diag(ab[0, 1:], 1) + np.diag(ab[0, 1:], -1)
    X = rng.normal(size=(n, 4))
    yv = rng.normal(size=n)
    p, cov, _, _ = gls_solve(X, yv, ab)
    inv = np.linalg.inv(dense)
    cov_d = np.linalg.inv(X.T @ inv @ X)
    assert np.allclose(p, cov_d @ X.T @ inv @ yv) and np.allclose(cov, cov_d)
    # the tridiagonal really is the MA(1) covariance where readings follow each other
    full = toeplitz(np.r_[2.0, -0.6, np.zeros(3)])
    ab5 = banded_covariance(2.0, -0.3, np.ones(4, bool))
    assert np.allclose(np.diag(ab5[1]) + np.diag(ab5[0, 1:], 1) + np.diag(ab5[0, 1:], -1), full)


def test_quantisation_pulls_lag1_to_minus_half():
    """Readout 0.002"/s under a 0.015"/s quantum: the lag-1 correlation goes from the reset's
    -0.2 towards -0.5 (seed 8.3), and the estimate follows it."""
    rng = np.random.default_rng(4)
    n = 40000
    w = rates(n, rng)
    resp = np.array([1.0, 0.0, 0.0])
    for sigma_a, lag_range in ((0.002, (-0.47, -0.42)), (0.05, (-0.21, -0.19))):
        y, true = readings(w, resp, 0.0, sigma_a * ARCSEC_RAD, rng)
        e = y - true
        est = ma1_noise(e, ticks(n))
        # the realised errors' own statistics (with so little readout noise the remainders are
        # not quite independent from reading to reading: the q^2/6 formula is 2 % off)
        lag1 = np.mean(e[1:] * e[:-1]) / np.mean(e * e)
        assert lag_range[0] < lag1 < lag_range[1]
        assert abs(est.lag1 - lag1) < 0.02
        assert abs(est.sigma_rad_s / np.std(e) - 1) < 0.02
        assert abs(est.sigma_rad_s / effective_noise(sigma_a * ARCSEC_RAD)[0] - 1) < 0.05
    var, cov = quantisation_noise(QUANTUM, T)
    assert abs(cov / var + 0.5) < 1e-12
    with pytest.raises(ValueError):
        quantisation_noise(0.0, T)


def test_noise_estimate_ignores_a_smooth_error_of_the_rates():
    """A smooth error in the reconstructed rates (here 0.02"/s over ~60 s, twice the gyro
    noise) inflates the residual rms but not the MA(1) noise estimate."""
    rng = np.random.default_rng(6)
    tk, y, w, resp, drift, sigma = window(1, 18000, 6)
    t = np.arange(len(tk)) * T
    smooth = np.zeros_like(w)
    for a in range(2):
        knots = rng.normal(0, 0.02 * ARCSEC_RAD, len(t) // 28 + 2)
        smooth[:, a] = np.interp(t, np.arange(len(knots)) * 60.0, knots)
    f = fit_window(tk, y, w + smooth, integration_s=T, quantum_rad=QUANTUM)
    s_true, r_true = effective_noise(sigma)
    assert f.residual_rms_rad_s > 1.3 * s_true                 # the plain rms is fooled
    assert abs(f.noise.sigma_rad_s / s_true - 1) < 0.05
    assert abs(f.noise.lag1 - r_true) < 0.05


def test_burst_found_to_the_reading_and_excluded():
    n = 18000
    rng = np.random.default_rng(8)
    w = rates(n, rng)
    resp, drift, sigma = GYROS[1]
    scale = np.ones(n)
    scale[5000:5400] = 10.0
    y, _ = readings(w, resp, drift * ARCSEC_RAD, sigma * ARCSEC_RAD, rng, scale=scale)
    tk = ticks(n)
    f = fit_window(tk, y, w, integration_s=T, quantum_rad=QUANTUM)
    assert len(f.bursts) == 1
    b = f.bursts[0]
    assert abs((b.start_obt_ticks - tk[5000]) / FRAME_TICKS) <= 1
    assert abs((b.end_obt_ticks - FRAME_TICKS - tk[5399]) / FRAME_TICKS) <= 1
    assert 7 < b.noise_factor < 13
    assert not f.used[5000:5400].any()
    err = f.errors
    assert np.all(np.abs(f.response - resp) < 3 * err[:3])
    s_true, _ = effective_noise(sigma * ARCSEC_RAD)
    assert abs(f.noise.sigma_rad_s / s_true - 1) < 0.05


def test_no_bursts_in_normal_data():
    flagged = total = 0
    for seed in range(6):
        tk, y, w, *_ = window(1 + seed % 2, 18000, 200 + seed)
        f = fit_window(tk, y, w, integration_s=T, quantum_rad=QUANTUM, periodic=False)
        flagged += sum(b.n_readings for b in f.bursts)
        total += len(tk)
    assert flagged / total < 1e-3


def test_periodic_residual_found_with_frequency_and_amplitude():
    """The seed's gyro 3: a 0.025"/s wave at 0.1488 Hz on 0.02"/s readout noise."""
    n = 18000
    rng = np.random.default_rng(9)
    w = rates(n, rng)
    t = np.arange(n) * T
    resp = 1.0003 * np.array([-0.4695, -0.2711, 0.8403])
    wave = 0.025 * ARCSEC_RAD * np.sin(2 * np.pi * 0.1488 * t + 0.4)
    y, _ = readings(w, resp, 0.38 * ARCSEC_RAD, 0.020 * ARCSEC_RAD, rng, extra=wave)
    f = fit_window(ticks(n), y, w, integration_s=T, quantum_rad=QUANTUM)
    assert f.wave is not None and f.wave.false_alarm < 1e-6
    assert abs(f.wave.frequency_hz - 0.1488) < max(3 * f.wave.frequency_err_hz, 1e-6)
    assert abs(f.wave.amplitude_rad_s - 0.025 * ARCSEC_RAD) < 3 * f.wave.amplitude_err_rad_s
    s_true, _ = effective_noise(0.020 * ARCSEC_RAD)
    assert abs(f.noise.sigma_rad_s / s_true - 1) < 0.05      # the wave is not taken for noise
    assert np.all(np.abs(f.response - resp) < 3 * f.errors[:3])


def test_noise_rising_orbit_after_orbit_is_flagged():
    orbits = np.arange(100, 110)
    rng = np.random.default_rng(1)
    flat = 1e-7 * (1 + rng.normal(0, 0.01, 10))
    rising = 1e-7 * 1.10 ** np.arange(10) * (1 + rng.normal(0, 0.01, 10))
    err = 0.01 * flat
    assert not noise_trend(orbits, flat, err).failing
    r = noise_trend(orbits, rising, err)
    assert r.failing and abs(r.slope_per_orbit - np.log(1.1)) < 3 * r.slope_err
    assert not noise_trend(orbits[:3], rising[:3], err[:3]).failing   # too few orbits to say


def test_too_few_readings_is_a_clear_error():
    tk, y, w, *_ = window(1, 40, 1)
    with pytest.raises(ValueError, match="too few"):
        fit_window(tk, y, w, integration_s=T, quantum_rad=QUANTUM)


def _gyro2_errors(seed, sigma_arcsec_s=0.004, n=17000):
    """The readings' errors of a quantisation-dominated gyro (the scenario's gyro 2)."""
    rng = np.random.default_rng(seed)
    w = rates(n, rng)
    y, true = readings(w, GYROS[2][0], 0.0, sigma_arcsec_s * ARCSEC_RAD, rng)
    return rng, y - true, effective_noise(sigma_arcsec_s * ARCSEC_RAD)


@pytest.mark.parametrize("seed", range(5))
def test_noise_estimate_blind_to_holes_in_a_slow_error(seed):
    """A slow error of the rates (0.05"/s, nothing above 0.01 Hz) and 40 holes of 30 readings:
    a bare cut's sidelobes carry the slow power into the band (without the ramps of
    gap_taper: lag-1 +0.03 to +0.12 off, noise +4 to +7 %)."""
    from scipy.ndimage import gaussian_filter1d
    rng, e, (s_true, r_true) = _gyro2_errors(seed)
    n = len(e)
    slow = gaussian_filter1d(rng.normal(0, 1, n), 60 / T)
    e = e + slow * 0.05 * ARCSEC_RAD / np.std(slow)
    used = np.ones(n, bool)
    for a in rng.choice(n - 40, 40, replace=False):
        used[a:a + 30] = False
    est = ma1_noise(e, ticks(n), used)
    assert abs(est.lag1 - r_true) < 0.03
    assert abs(est.sigma_rad_s / s_true - 1) < 0.02
    assert est.n == used.sum()


@pytest.mark.parametrize("seed", range(3))
def test_a_transient_of_the_rates_is_left_out_of_the_noise(seed):
    """A 1.2"/s error ringing for 5 minutes (one seen in a simulated orbit's residuals): its
    f^-2 spectrum took the noise +10 % and the lag-1 +0.1 over the whole band; the block
    screening leaves it out."""
    rng, e, (s_true, r_true) = _gyro2_errors(seed, 0.012)
    k = np.arange(150)
    a0 = int(rng.integers(1000, len(e) - 1000))
    e[a0:a0 + 150] += -1.2 * ARCSEC_RAD * np.exp(-k / 40) * np.cos(2 * np.pi * k / 60)
    est = ma1_noise(e, ticks(len(e)))
    assert abs(est.lag1 - r_true) < 0.03
    assert abs(est.sigma_rad_s / s_true - 1) < 0.02
    assert len(e) - 400 < est.n < len(e)          # a block or three of 128 readings


@pytest.mark.parametrize("seed", range(3))
def test_quick_noise_of_an_intermediate_pass_from_differences(seed):
    """The quick MA(1) estimate of fit_window's first pass: the noise and lag-1 (within
    0.05) of the readings through 40 holes (readings not used must not count); a slow error
    of the rates 6x the noise (0.05"/s) moves its lag-1 by < 0.1 and its level by < 5 % (a
    first look only: the published noise is ma1_noise's)."""
    from scipy.ndimage import gaussian_filter1d
    rng, e, (s_true, r_true) = _gyro2_errors(seed)
    n = len(e)
    used = np.ones(n, bool)
    for a in rng.choice(n - 40, 40, replace=False):
        used[a:a + 30] = False
    e[~used] = 1.0
    est = ma1_from_differences(e, ticks(n), used)
    assert abs(est.lag1 - r_true) < 0.05          # scatter ~0.015 (ma1_noise's: ~0.005)
    assert abs(est.sigma_rad_s / s_true - 1) < 0.02
    assert est.n == used.sum()
    slow = gaussian_filter1d(rng.normal(0, 1, n), 60 / T)
    est = ma1_from_differences(e + slow * 0.05 * ARCSEC_RAD / np.std(slow), ticks(n), used)
    assert abs(est.lag1 - r_true) < 0.1
    assert abs(est.sigma_rad_s / s_true - 1) < 0.05
    assert np.isnan(ma1_from_differences(e[:50], ticks(50)).sigma_rad_s)
