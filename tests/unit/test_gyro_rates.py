"""The calibrated rates' covariance (issue 20): noise bursts found in the readings themselves
and the drifts' wander since the calibration, on synthetic readings (tests/helpers/gyro_synth.py)."""
import numpy as np

from hipcal_ros.calibrations.gyro.calibrated import (
    GyroCalibrationTerms,
    burst_noise_scale,
    calibrated_rates,
    drift_walk_rate,
)
from hipcal_ros.mission.constants import ARCSEC_RAD, MAS_RAD, OBT_TICK_HZ
from tests.helpers.gyro_synth import SPIN, effective_noise, random_walk, rates, readings, ticks

RESPONSE = [np.array([0.8660, 0.5000, 0.0010]), np.array([-0.5000, 0.8660, -0.0008]),
            np.array([0.0, 0.5422, 0.8403])]
SIGMA_A = np.array([0.012, 0.004, 0.010]) * ARCSEC_RAD
DAY = 86400.0
ORBIT_S = 38340.0


def _terms(sigma, lag1, **kw):
    return [GyroCalibrationTerms(k + 1, r, 0.0, np.zeros((4, 4)), float(s), lag1=float(c), **kw)
            for k, (r, s, c) in enumerate(zip(RESPONSE, sigma, lag1))]


def _z(out, w):
    ok = np.isfinite(out.omega_rad_s[:, 0])
    return (out.omega_rad_s - w)[ok] / np.sqrt(out.cov_rad2_s2[ok, :3]), ok


def test_bursts_found_in_the_readings_enter_the_covariance():
    """A burst (readout noise x10 for 600 readings) in one of three gyros, firings every ~100
    frames:
    with the scale found from the readings' second differences the rates in the burst are
    within their covariance; without it they are far outside (the calibration's noise)."""
    rng = np.random.default_rng(11)
    n = 4000
    w = rates(n, rng)
    scale = np.ones(n)
    scale[1500:2100] = 10.0
    g = np.column_stack([readings(w, r, 0.0, s, rng, scale=scale if k == 1 else None)[0]
                         for k, (r, s) in enumerate(zip(RESPONSE, SIGMA_A))])
    sigma, lag1 = zip(*[effective_noise(s) for s in SIGMA_A])
    terms = _terms(sigma, lag1)
    usable = np.ones(g.shape, bool)
    found = burst_noise_scale(ticks(n), g, usable, terms)
    assert np.all(found[:, [0, 2]] == 1.0)
    # the readout and reset noise x10, not the quantisation: the readings' noise x6.5
    factor = effective_noise(10 * SIGMA_A[1])[0] / sigma[1]
    inside = found[1505:2095, 1] / factor
    assert np.all((inside > 0.8) & (inside < 1.25)), inside
    assert np.mean(found[:, 1] > 1.0) < 0.16                   # the burst (600) and its edges
    z, _ = _z(calibrated_rates(ticks(n), g, usable, terms, noise_scale=found), w)
    z_old, _ = _z(calibrated_rates(ticks(n), g, usable, terms), w)
    burst = slice(1500, 2100)
    rms = np.sqrt(np.mean(z[burst] ** 2, axis=0))
    assert np.all((rms > 0.8) & (rms < 1.2)), rms
    assert np.all(np.sqrt(np.mean(z ** 2, axis=0)) < 1.2)
    assert np.max(np.sqrt(np.mean(z_old[burst] ** 2, axis=0))) > 3.0


def _orbit_history(rng, q, n_orbits, sigma_cal):
    """Calibrations of consecutive orbits of one gyro whose drift random-walks at rate q:
    each the orbit's mean drift plus a draw of its formal error; and the walk itself."""
    t = np.arange(0.0, (n_orbits + 2) * ORBIT_S, 20.0)
    d = random_walk(t, q, rng)
    hist = []
    for o in range(n_orbits):
        sel = (t >= o * ORBIT_S) & (t < (o + 1) * ORBIT_S)
        cov = np.zeros((4, 4))
        cov[3, 3] = sigma_cal ** 2
        hist.append(GyroCalibrationTerms(
            1, RESPONSE[0], float(d[sel].mean() + rng.normal(0, sigma_cal)), cov, 1e-8,
            orbit=o, first_obt_ticks=int(o * ORBIT_S * OBT_TICK_HZ),
            last_obt_ticks=int(((o + 1) * ORBIT_S - 20.0) * OBT_TICK_HZ)))
    return hist, t, d


def test_drift_walk_rate_from_orbit_to_orbit_changes():
    """The wander rate from consecutive calibrations' changes, their formal errors taken off."""
    rng = np.random.default_rng(3)
    q = (10 * MAS_RAD) ** 2 / DAY
    hists = [_orbit_history(rng, q, 3, 3 * MAS_RAD)[0] for _ in range(300)]
    est = drift_walk_rate(hists, [0.0, 0.0, SPIN])
    assert abs(est / q - 1) < 0.15, est / q
    # formal errors not taken off would make it larger; no pair and no curve: nothing known
    assert drift_walk_rate([[h[0]] for h in hists], [0.0, 0.0, SPIN]) == 0.0


def test_drift_walk_rate_from_one_calibrations_drift_curve():
    """A single calibration (the first orbit of a run): the wander from its own knot curve."""
    rng = np.random.default_rng(4)
    q = (10 * MAS_RAD) ** 2 / DAY
    knots = (np.arange(11) * 3600.0 * OBT_TICK_HZ).astype(np.int64)
    hists = [[GyroCalibrationTerms(1, RESPONSE[0], 0.0, np.zeros((4, 4)), 1e-8, orbit=0,
                                   knot_obt_ticks=knots,
                                   knot_drift_rad_s=random_walk(knots / OBT_TICK_HZ, q, rng))]
             for _ in range(100)]
    assert abs(drift_walk_rate(hists, [0.0, 0.0, SPIN]) / q - 1) < 0.15


def test_rates_two_orbits_after_the_calibration_within_their_covariance():
    """Rates of orbit N from the calibrations of N - 2 and before, the drifts random-walking
    (the simulator's 0.01"/s per sqrt(day)): with the wander rate the calibrations show, the
    errors are within their covariance; without it (the calibration's own errors alone) they
    are not."""
    rng = np.random.default_rng(5)
    q = (10 * MAS_RAD) ** 2 / DAY
    sigma, lag1 = zip(*[effective_noise(s) for s in SIGMA_A])
    zs, zs_old = [], []
    for _ in range(40):
        hists, walks = [], []
        for k in range(3):
            hist, t, d = _orbit_history(rng, q, 3, 0.3 * MAS_RAD)
            hist = [GyroCalibrationTerms(k + 1, RESPONSE[k], c.drift_rad_s, c.covariance,
                                         float(sigma[k]), lag1=float(lag1[k]), orbit=c.orbit,
                                         first_obt_ticks=c.first_obt_ticks,
                                         last_obt_ticks=c.last_obt_ticks) for c in hist]
            hists.append(hist)
            walks.append((t, d))
        qhat = drift_walk_rate(hists, [0.0, 0.0, SPIN])
        n = 200                                           # frames spread over orbit 4
        tk = ticks(n) + int(4 * ORBIT_S * OBT_TICK_HZ) + np.arange(n) * int(150 * OBT_TICK_HZ)
        w = rates(n, rng)
        g = np.column_stack([readings(w, RESPONSE[k], np.interp(tk / OBT_TICK_HZ, *walks[k]),
                                      SIGMA_A[k], rng)[0] for k in range(3)])
        latest = [h[-2] for h in hists]                   # orbit N - 2 = 2
        usable = np.ones(g.shape, bool)
        walk = [GyroCalibrationTerms(**{**c.__dict__, "drift_walk_rad2_s3": qhat}) for c in latest]
        zs.append(_z(calibrated_rates(tk, g, usable, walk), w)[0])
        zs_old.append(_z(calibrated_rates(tk, g, usable, latest), w)[0])
    rms = np.sqrt(np.mean(np.concatenate(zs) ** 2, axis=0))
    assert np.all((rms > 0.85) & (rms < 1.2)), rms
    assert np.max(np.sqrt(np.mean(np.concatenate(zs_old) ** 2, axis=0))) > 1.3


def test_a_periodic_residual_found_by_the_calibration_enters_the_covariance():
    """Gyro 3's 0.025"/s wave at 0.1488 Hz (seed 8.3) in one of three gyros: with its power
    (a^2 / 2) the rates are within their covariance, and its second differences are not taken
    for a burst; without it the errors exceed the covariance."""
    rng = np.random.default_rng(12)
    n = 6000
    w = rates(n, rng)
    sig_a = np.array([0.012, 0.004, 0.020]) * ARCSEC_RAD
    amp, f_hz = 0.025 * ARCSEC_RAD, 0.1488
    wave = amp * np.sin(2 * np.pi * f_hz * (ticks(n) - ticks(1)[0]) / OBT_TICK_HZ + 0.3)
    g = np.column_stack([readings(w, r, 0.0, s, rng, extra=wave if k == 2 else None)[0]
                         for k, (r, s) in enumerate(zip(RESPONSE, sig_a))])
    sigma, lag1 = zip(*[effective_noise(s) for s in sig_a])
    plain = _terms(sigma, lag1)
    with_wave = plain[:2] + [GyroCalibrationTerms(**{**plain[2].__dict__, "wave_rad_s": amp,
                                                     "wave_hz": f_hz})]
    usable = np.ones(g.shape, bool)
    assert np.all(burst_noise_scale(ticks(n), g, usable, with_wave) == 1.0)
    z, _ = _z(calibrated_rates(ticks(n), g, usable, with_wave), w)
    z_old, _ = _z(calibrated_rates(ticks(n), g, usable, plain), w)
    rms, rms_old = (np.sqrt(np.mean(v ** 2, axis=0)) for v in (z, z_old))
    assert np.all((rms > 0.9) & (rms < 1.1)), rms
    assert rms_old[2] > rms[2] + 0.12, (rms, rms_old)


def test_inverse_of_the_frames_normal_matrices_by_cofactors():
    """calibrated_rates' 3 x 3 inverses (by cofactors, all frames at once) are numpy's; a
    singular one is flagged by its zero determinant."""
    from hipcal_ros.calibrations.gyro.calibrated import _inverse_sym3
    rng = np.random.default_rng(2)
    a = rng.normal(size=(500, 4, 3)) * np.array([1e10, 1e11, 1e9])
    m = np.einsum("nki,nkj->nij", a, a)
    m[7] = np.outer([1.0, 2.0, 0.0], [1.0, 2.0, 0.0])
    inv, det = _inverse_sym3(m.reshape(-1, 9))
    ok = np.arange(500) != 7
    assert np.allclose(inv[ok], np.linalg.inv(m[ok]), rtol=1e-9, atol=0)
    assert np.allclose(det[ok], np.linalg.det(m[ok]), rtol=1e-9)
    assert det[7] == 0.0 and np.all(inv[7] == 0.0)
