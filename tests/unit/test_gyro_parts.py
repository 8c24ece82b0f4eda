"""The gyro core's other parts on synthetic arrays (seed 8.3): rates integrated over each
reading, de-storage times, W_n and the gyro's information share, calibrated rates."""
import numpy as np
import pytest

from hipcal_ros.calibrations.gyro.calibrated import GyroCalibrationTerms, calibrated_rates
from hipcal_ros.calibrations.gyro.destorage import (
    RampChi2,
    find_destorage,
    fit_ramp,
    ramp_regressors,
)
from hipcal_ros.calibrations.gyro.information import gyro_information_share, information_volume
from hipcal_ros.calibrations.gyro.integrate import integrated_rates, smooth_pieces
from hipcal_ros.mission.constants import ARCSEC_RAD, FRAME_TICKS, OBT_TICK_HZ
from tests.helpers.gyro_synth import SPIN, TICK0, T, readings, ticks

MAS = ARCSEC_RAD * 1e-3


def test_rates_integrated_over_each_reading_not_sampled():
    """Rates with curvature (the fastest torque harmonic: 640 s) and firing steps at frame
    starts: the mean over each reading [obt, obt + T] to 2e-3 mas/s, next to the steps too
    (a stencil across a step would be off by 1/24 of it: 80 mas/s here), where sampling at the
    middle is off by the curvature."""
    n = 400
    tk = ticks(n)
    t0 = TICK0 / OBT_TICK_HZ
    mid = (tk + FRAME_TICKS // 2) / OBT_TICK_HZ - t0
    steps = np.array([100, 101, 250])                  # firings at these frames' starts
    jumps = np.array([[2.0, -1.0, 0.5], [-1.5, 0.3, 0.0], [0.7, 0.7, -0.2]]) * ARCSEC_RAD
    amp, period = 3.0 * ARCSEC_RAD, 640.0

    def antiderivative(x):
        """Integral of the rate from 0 to x (s): a fast sinusoid, the steps, the spin."""
        out = np.zeros((len(x), 3))
        out += (-amp * period / (2 * np.pi) * np.cos(2 * np.pi * x / period))[:, None]
        out[:, 2] += SPIN * x
        for k, j in zip(steps, jumps):
            start = (tk[k] - TICK0) / OBT_TICK_HZ
            out += np.maximum(x - start, 0.0)[:, None] * j
        return out

    def rate(x):
        out = np.zeros((len(x), 3))
        out += (amp * np.sin(2 * np.pi * x / period))[:, None]
        out[:, 2] += SPIN
        for k, j in zip(steps, jumps):
            out += (x >= (tk[k] - TICK0) / OBT_TICK_HZ)[:, None] * j
        return out
    a = (tk - TICK0) / OBT_TICK_HZ
    exact = (antiderivative(a + T) - antiderivative(a)) / T
    omega, valid = integrated_rates(tk + FRAME_TICKS // 2, rate(mid), tk, T)
    assert valid.all()
    err = np.max(np.abs(omega - exact), axis=1)
    # frame 100 lies alone between two firings: one sample, off by its curvature only
    # readings at the end of a piece reach half a frame beyond its last sample
    assert np.max(np.delete(err, 100)) < 2e-3 * MAS and np.median(err) < 1e-5 * MAS
    assert err[100] < 0.1 * MAS
    sampled = rate(mid)
    assert np.max(np.abs(sampled - exact)) > 0.03 * MAS
    # a gap in the attitude: readings there have none, the others are still exact
    keep = np.ones(n, bool)
    keep[200:210] = False
    omega, valid = integrated_rates(tk[keep] + FRAME_TICKS // 2, rate(mid[keep]), tk, T)
    assert not valid[200:210].any() and valid[:200].all() and valid[210:].all()
    assert np.max(np.delete(np.abs(omega - exact), 100, axis=0)[np.delete(valid, 100)]) < 2e-3 * MAS
    # the pieces end at the steps (the firings) and at the gap
    pieces = smooth_pieces(mid[keep], rate(mid[keep]))
    assert len(np.unique(pieces)) == 5


def test_destorage_four_times_within_a_frame_with_honest_errors():
    """An idle gyro spun up for a minute, run for an hour, spun down: the running gyros' rate
    ramps by I^-1 h; a firing in the middle of the spin-up. The four times to a fraction of a
    frame, within 3 sigma."""
    rng = np.random.default_rng(5)
    n = 6000
    t = np.arange(n) * T
    w = np.zeros((n, 3))
    w[:, 2] = SPIN
    t_up, spin, run = 3000.3, 60.0, 3600.0
    dw = np.array([6.8, -4.1, 0.0]) * ARCSEC_RAD
    r1, _ = ramp_regressors(t, t + T, t_up, t_up + spin)
    r2, _ = ramp_regressors(t, t + T, t_up + spin + run, t_up + 2 * spin + run)
    w += (r1 - r2)[:, None] * dw
    w[np.searchsorted(t, t_up + 31.0):, 0] -= 2.0 * ARCSEC_RAD       # a firing
    resp = [np.array([0.866, 0.5, 0.001]), np.array([-0.5, 0.866, -0.0008]),
            np.array([0.0, 0.5422, 0.8403])]
    noise = (0.012, 0.004, 0.010)
    ys = [readings(w, r, 0.2 * ARCSEC_RAD, s * ARCSEC_RAD, rng)[0] for r, s in zip(resp, noise)]
    sig = [0.015 * ARCSEC_RAD, 0.008 * ARCSEC_RAD, 0.013 * ARCSEC_RAD]
    tk = ticks(n)
    found = find_destorage(4, tk, ys, sig, T, gyro_ids=(1, 2, 5))
    assert found is not None and found.gyro_id == 4
    truth = [t_up, t_up + spin, t_up + spin + run, t_up + 2 * spin + run]
    got = [found.spin_up.start_obt_ticks, found.spin_up.end_obt_ticks,
           found.spin_down.start_obt_ticks, found.spin_down.end_obt_ticks]
    errs = [found.spin_up.start_err_s, found.spin_up.end_err_s, found.spin_down.start_err_s,
            found.spin_down.end_err_s]
    for g, tr, e in zip(got, truth, errs):
        dt = (g - TICK0) / OBT_TICK_HZ - tr
        assert abs(dt) < T and abs(dt) < 3 * e and 0 < e < 0.5
    # the rate change each gyro saw: its response times the spin-up's dw
    assert abs(found.spin_up.rate_change_rad_s[2] - resp[1] @ dw) < 0.01 * ARCSEC_RAD
    lo, hi = found.intervals_obt_ticks()[0]
    assert lo <= TICK0 + t_up * OBT_TICK_HZ and hi >= TICK0 + (t_up + spin) * OBT_TICK_HZ
    # no de-storage in quiet data
    quiet = [readings(np.tile([0.0, 0.0, SPIN], (n, 1)), r, 0.0, s * ARCSEC_RAD, rng)[0]
             for r, s in zip(resp, noise)]
    assert find_destorage(4, tk, quiet, sig, T) is None


def test_w_n_and_gyro_information_share():
    """W_n of seed 8.3 by its definition, and the share of gyro information: larger for low
    noise and short stretches, zero information from gyros on degree 0."""
    ts = np.array([-1.0, 0.5, 2.0])
    tg = np.array([-1.0, 1.0])
    star, gyro = information_volume(2, ts, 0.1, tg, 0.2)
    assert star == pytest.approx(np.sum(ts ** 4) / 0.01)
    assert gyro == pytest.approx(np.sum(4 * tg ** 2) / 0.04)
    assert information_volume(0, ts, 0.1, tg, 0.2)[1] == 0.0
    low = gyro_information_share(0.008 * ARCSEC_RAD)
    high = gyro_information_share(0.1 * ARCSEC_RAD)
    assert set(low) == {1, 2, 3}
    for n in (1, 2, 3):
        assert 0 < high[n] < low[n] < 1
    # the seed: at 0.008"/s the gyros contribute significantly, for z in particular
    assert low[1] > 0.1
    longer = gyro_information_share(0.008 * ARCSEC_RAD, stretch_s=600.0)
    assert longer[1] < low[1]
    assert gyro_information_share(0.008 * ARCSEC_RAD, axis="x")[1] > low[1]   # fewer transits


def test_calibrated_rates_within_their_covariance():
    rng = np.random.default_rng(7)
    n = 5000
    w = np.column_stack([rng.normal(0, 2, n), rng.normal(0, 2, n), 168.75 + rng.normal(0, 1, n)]) * ARCSEC_RAD
    resp = [np.array([0.866, 0.5, 0.001]), np.array([-0.5, 0.866, -0.0008]),
            np.array([0.0, 0.5422, 0.8403]), np.array([-0.4695, -0.2711, 0.8403])]
    drift = np.array([0.21, -0.15, 0.12, 0.38]) * ARCSEC_RAD
    sigma = np.array([0.015, 0.008, 0.013, 0.025]) * ARCSEC_RAD
    g = np.column_stack([w @ r + d + rng.normal(0, s, n) for r, d, s in zip(resp, drift, sigma)])
    # a calibration with errors: each gyro's terms off by a draw from its covariance
    terms = []
    for k, (r, d, s) in enumerate(zip(resp, drift, sigma)):
        cov = np.diag([3e-5, 3e-5, 3e-5, 1e-9]) ** 2
        cov[2, 3] = cov[3, 2] = -0.99 * 3e-5 * 1e-9       # z response and drift degenerate
        off = rng.multivariate_normal(np.zeros(4), cov)
        terms.append(GyroCalibrationTerms(k + 1, r + off[:3], float(d + off[3]), cov, float(s)))
    usable = np.ones((n, 4), bool)
    usable[:100, 3] = False                            # gyro 4 in a burst: three gyros left
    usable[100:120, 1:] = False                        # one gyro only: no rates
    out = calibrated_rates(ticks(n), g, usable, terms)
    assert np.all(np.isnan(out.omega_rad_s[100:120])) and np.all(out.n_gyros[100:120] == 1)
    ok = np.isfinite(out.omega_rad_s[:, 0])
    cov = out.covariance()[ok]
    resid = (out.omega_rad_s - w)[ok]
    z2 = np.einsum("ni,nij,nj->n", resid, np.linalg.inv(cov), resid)
    assert 2.7 < np.mean(z2) < 3.3                      # chi^2 with 3 degrees of freedom
    for a in range(3):
        zr = resid[:, a] / np.sqrt(cov[:, a, a])
        assert 0.9 < np.sqrt(np.mean(zr ** 2)) < 1.2


def test_bad_readings_are_counted_and_left_out():
    from hipcal_ros.calibrations.gyro.inputs import SATURATION_COUNTS, clean_readings
    tk = ticks(10)
    order = np.r_[0, 1, 2, 4, 3, 5, 5, 6, 7, 8, 9]            # one back step, one repeat
    counts = np.arange(11, dtype=np.int64) + 100
    counts[8] = SATURATION_COUNTS + 1
    out = clean_readings(tk[order], counts, 1.5e-7, T)
    assert out.rejected == {"obt_backwards": 1, "obt_repeated": 1, "counts_saturated": 1}
    assert np.all(np.diff(out.obt_ticks) > 0) and len(out.obt_ticks) == 9
    assert np.allclose(out.rate_rad_s[:3], (np.arange(3) + 100) * 1.5e-7 / T)
    none = clean_readings(tk, np.zeros(10), 0.0, T)
    assert none.rejected == {"quantum_invalid": 10} and len(none.obt_ticks) == 0
    # no readings at all: nothing to reject, nothing to fit (the fit says so clearly)
    empty = clean_readings(np.zeros(0, np.int64), np.zeros(0), 1.5e-7, T)
    assert empty.rejected == {} and len(empty.rate_rad_s) == 0


def test_ramp_chi2_by_projection_equals_lstsq_of_every_gyro():
    """The de-storage ramp's residual sum of squares over the running gyros by variable
    projection (the time-free columns projected out once) is, at every pair of times and
    for many pairs at once, that of a least-squares solve of each gyro (to rounding): inside
    the span, at its edge, and for a ramp wholly before it (the ramp columns collinear with
    level and slope, which lstsq's rank cut drops); a ramp shorter than 1 s is refused."""
    rng = np.random.default_rng(3)
    n = 80
    a = np.arange(n) * T
    b = a + T
    mid = a - a[0]
    H = (np.arange(n)[:, None] >= np.array([30, 55])[None, :]).astype(float)
    r_true, q_true = ramp_regressors(a, b, 40.0, 95.0)
    ys = [1e-6 * (0.3 + 0.01 * mid + 2 * r_true + 0.05 * q_true + H @ [0.4, -0.2])
          + s * rng.standard_normal(n) for s in (2e-9, 1e-9, 3e-9)]
    ws = [1 / 2e-9, 1 / 1e-9, 1 / 3e-9]
    chi2 = RampChi2(a, b, np.column_stack([np.ones(n), mid, H]), ys, ws)

    def by_lstsq(t1, t2):
        r, q = ramp_regressors(a, b, t1, t2)
        X = np.column_stack([np.ones(n), mid, r, q, H])
        total = 0.0
        for y, w in zip(ys, ws):
            p, *_ = np.linalg.lstsq(X * w, y * w, rcond=None)
            total += float(np.sum(((y - X @ p) * w) ** 2))
        return total
    pairs = np.array([[40.0, 95.0], [41.3, 93.2], [10.0, 160.0], [-50.0, -20.0], [0.0, 3.0]])
    got = chi2(pairs[:, 0], pairs[:, 1])
    want = np.array([by_lstsq(t1, t2) for t1, t2 in pairs])
    assert np.allclose(got, want, rtol=1e-9, atol=0)
    assert 0.5 * n * 3 < got[0] < 1.5 * n * 3 < got[1]  # the true times fit, others less
    assert chi2(50.0, 50.5) == 1e30 and chi2.one(50.0, 50.5) == 1e30
    # the simplex's one-pair path: the same sums
    assert all(np.isclose(chi2.one(t1, t2), g, rtol=1e-12, atol=0)
               for (t1, t2), g in zip(pairs, got))


def test_fit_ramp_memo_returns_the_ramp_fitted_on_the_same_numbers():
    """A ramp seen again by an overlapping window (the same readings, noise levels, indices)
    is taken from the memo, not fitted again; other numbers fit anew."""
    rng = np.random.default_rng(4)
    n = 400
    t = np.arange(n) * T
    r1, _ = ramp_regressors(t, t + T, 300.3, 360.3)
    ys = [g * 5 * ARCSEC_RAD * r1 + 0.01 * ARCSEC_RAD * rng.standard_normal(n)
          for g in (1.0, -0.6, 0.4)]
    sig = [0.01 * ARCSEC_RAD] * 3
    tk = ticks(n)
    memo: dict = {}
    first = fit_ramp(tk, ys, sig, 141, 168, T, memo=memo)
    assert len(memo) == 1 and fit_ramp(tk, ys, sig, 141, 168, T, memo=memo) is first
    assert fit_ramp(tk, ys, [0.02 * ARCSEC_RAD] * 3, 141, 168, T, memo=memo) is not first
    assert len(memo) == 2
    assert abs((first.start_obt_ticks - TICK0) / OBT_TICK_HZ - 300.3) < T


def test_ramp_covariance_is_the_curvatures_and_never_a_negative_variance():
    """A de-storage ramp's times get their covariance from chi^2's curvature; where a small
    stencil sees a saddle (the simplex stops within 1e-3 s of a rough minimum) the step
    widens, and a surface with no positive curvature gives None (the caller's fallback),
    where sqrt of a negative variance had been published as a zero sigma."""
    from hipcal_ros.calibrations.gyro.destorage import ramp_covariance
    cov_true = np.array([[0.04, 0.01], [0.01, 0.09]])
    inv = np.linalg.inv(cov_true)

    def bowl(t1, t2):
        d = np.stack([np.asarray(t1) - 10.0, np.asarray(t2) - 20.0], -1)
        return np.einsum("...i,ij,...j->...", d, inv, d)     # chi^2: cov = 2 H^-1 = cov_true

    assert np.allclose(ramp_covariance(bowl, 10.0, 20.0, 1.0), cov_true)
    assert np.allclose(ramp_covariance(bowl, 10.0, 20.0, 2.0), 2 * cov_true)

    def rough(t1, t2):     # the bowl on a ripple of 0.4 s peaking at the minimum: a saddle
        return bowl(t1, t2) + np.cos(2 * np.pi * (np.asarray(t1) - 10.0) / 0.4)  # at 0.05 s
    assert ramp_covariance(rough, 10.0, 20.0, 1.0, steps_s=(0.05,)) is None
    assert np.allclose(ramp_covariance(rough, 10.0, 20.0, 1.0), cov_true)   # the 0.2-s step

    def saddle(t1, t2):
        return (np.asarray(t1) - 10.0) ** 2 - (np.asarray(t2) - 20.0) ** 2
    assert ramp_covariance(saddle, 10.0, 20.0, 1.0) is None
