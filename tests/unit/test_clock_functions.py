"""The clock's seed functions on synthetic arrays with known answers (no stage, no simulator):
the spline fit of seed 8.2 and its formal errors, its zero points and breaks, the gap term,
the step statistic and the step's location, and the delay stretches' zero points."""
import numpy as np
import pytest
from scipy.interpolate import BSpline

from hipcal_ros.estimators.clock_bridges import delay_zero_points
from hipcal_ros.estimators.clock_spline import (
    DEGREE,
    fit_spline,
    gap_steps,
    knot_vector,
    locate_step,
    step_statistic,
)

NOISE_S = 2e-4          # the tags' noise
CURVATURE = 3e-10       # the fit's prior on the second derivative (the clock config's)


def smooth(x):
    """A clock offset: a drift and an orbit-long bend, s."""
    return 0.01 + 1e-6 * x + 1e-3 * np.sin(2 * np.pi * x / 40000.0)


def value_and_sigma(fit, x):
    """The fitted curve at x and its formal error from the fit's information."""
    basis = BSpline.design_matrix(np.atleast_1d(x), fit.knots, DEGREE).toarray()
    cov = np.linalg.inv(fit.information)
    return basis @ fit.coefficients, np.sqrt(np.einsum("ij,jk,ik->i", basis, cov, basis))


def test_the_spline_follows_a_smooth_clock_to_its_formal_errors_over_draws():
    rng = np.random.default_rng(11)
    x = np.arange(0.0, 20000.0, 30.0)
    knots = knot_vector(x[0], x[-1], np.zeros(0), 3600.0)
    used = np.ones(x.size, bool)
    probe = np.array([1000.0, 10000.0, 19000.0])
    z, rms = [], []
    for _ in range(200):
        y = smooth(x) + rng.normal(0, NOISE_S, x.size)
        fit = fit_spline(x, y, used, knots, CURVATURE, 3600.0)
        value, sigma = value_and_sigma(fit, probe)
        z.append((value - smooth(probe)) / sigma)
        rms.append(fit.rms_s)
    z = np.array(z).ravel()
    assert np.mean(rms) == pytest.approx(NOISE_S, rel=0.03)   # residuals: the noise alone
    assert np.mean(np.abs(z) <= 3) >= 0.98
    assert 0.8 < np.sqrt(np.mean(z**2)) < 1.2


def test_a_tag_left_out_gets_its_residual_but_does_not_pull_the_fit():
    rng = np.random.default_rng(12)
    x = np.arange(0.0, 20000.0, 30.0)
    y = smooth(x) + rng.normal(0, NOISE_S, x.size)
    y[300] += 0.5                                   # a whole-second-like outlier
    used = np.ones(x.size, bool)
    used[300] = False
    knots = knot_vector(x[0], x[-1], np.zeros(0), 3600.0)
    fit = fit_spline(x, y, used, knots, CURVATURE, 3600.0)
    assert fit.residuals.size == x.size
    assert fit.residuals[300] == pytest.approx(0.5, abs=5 * NOISE_S)
    assert fit.rms_s == pytest.approx(NOISE_S, rel=0.1)


def test_a_stretch_of_unknown_delay_gets_its_zero_point_and_leaves_the_curve_unbiased():
    rng = np.random.default_rng(13)
    x = np.arange(0.0, 20000.0, 30.0)
    knots = knot_vector(x[0], x[-1], np.zeros(0), 3600.0)
    used = np.ones(x.size, bool)
    zero_id = np.full(x.size, -1)
    zero_id[200:350] = 0
    z = []
    for _ in range(100):
        y = smooth(x) + rng.normal(0, NOISE_S, x.size)
        y[200:350] += 0.005                         # the stretch's delay is 5 ms off
        fit = fit_spline(x, y, used, knots, CURVATURE, 3600.0, zero_id=zero_id,
                         zero_sigma_s=0.1)
        # the residuals have the zero point removed: the noise alone, there too
        assert np.std(fit.residuals[200:350]) < 1.3 * NOISE_S
        assert abs(np.mean(fit.residuals[200:350])) < 4 * NOISE_S / np.sqrt(150)
        value, sigma = value_and_sigma(fit, np.array([x[275]]))
        z.append(float((value[0] - smooth(x[275])) / sigma[0]))
    z = np.array(z)
    assert np.mean(np.abs(z) <= 3) >= 0.97 and np.sqrt(np.mean(z**2)) < 1.3


def test_a_break_knot_lets_the_fit_take_a_step_as_sharp_as_one_tag():
    rng = np.random.default_rng(14)
    x = np.arange(0.0, 20000.0, 30.0)
    at = 10005.0
    y = smooth(x) + 0.008 * (x >= at) + rng.normal(0, NOISE_S, x.size)
    used = np.ones(x.size, bool)
    with_break = fit_spline(x, y, used, knot_vector(x[0], x[-1], np.array([at]), 3600.0),
                            CURVATURE, 3600.0)
    without = fit_spline(x, y, used, knot_vector(x[0], x[-1], np.zeros(0), 3600.0),
                         CURVATURE, 3600.0)
    assert with_break.rms_s == pytest.approx(NOISE_S, rel=0.1)
    assert without.rms_s > 3 * NOISE_S
    (before, after), (s1, s2) = value_and_sigma(with_break, np.array([at - 1e-3, at]))
    assert after - before == pytest.approx(0.008, abs=3 * np.hypot(s1, s2))


def test_the_gap_term_is_the_slope_change_times_the_gap_over_root_12():
    rng = np.random.default_rng(15)
    x = np.arange(0.0, 40000.0, 30.0)
    a, b = 14000.0, 28400.0                          # a 4-h gap
    kink = (a + b) / 2
    r1, r2 = 1e-6, 3e-7                              # the rate changed somewhere in the gap
    truth = np.where(x < kink, r1 * x, r1 * kink + r2 * (x - kink))
    keep = (x <= a) | (x >= b)
    x, y = x[keep], truth[keep] + rng.normal(0, NOISE_S, keep.sum())
    # another short gap (below min_gap_s) and a long one with a break in it: no term
    keep = (x < 3000.0) | (x > 3300.0)
    x, y = x[keep], y[keep]
    used = np.ones(x.size, bool)
    knots = knot_vector(0.0, 40000.0, np.zeros(0), 3600.0)
    fit = fit_spline(x, y, used, knots, CURVATURE, 3600.0)
    rows, sigmas = gap_steps(x, used, fit, np.zeros(0), min_gap_s=1800.0)
    assert rows.shape == (1, x.size) and sigmas.shape == (1,)
    np.testing.assert_array_equal(rows[0], (x >= b).astype(float))
    # the fit's own slopes at the gap's ends (the tags either side of it)
    a_tag, b_tag = x[x <= a][-1], x[x >= b][0]
    rate = BSpline(fit.knots, fit.coefficients, DEGREE).derivative()
    d = float(rate(b_tag) - rate(a_tag))
    assert sigmas[0] == pytest.approx(abs(d) * (b_tag - a_tag) / np.sqrt(12.0), rel=1e-9)
    # which are the true rates, as far as the spline's smoothing over the gap lets them be
    assert d == pytest.approx(r2 - r1, rel=0.25)
    rows, sigmas = gap_steps(x, used, fit, np.array([20000.0]), min_gap_s=1800.0)
    assert rows.shape == (0, x.size) and sigmas.size == 0


def test_the_step_statistic_peaks_at_the_step_with_honest_significance():
    rng = np.random.default_rng(16)
    n, w, k = 400, 20, 173
    peaks, quiet = [], []
    for _ in range(200):
        r = rng.normal(0, NOISE_S, n)
        step, z = step_statistic(r, w)
        assert np.all(np.isnan(z[:w])) and np.all(np.isnan(z[n - w + 1:]))
        assert np.all(np.isfinite(z[w:n - w + 1]))
        quiet.append(z[200])
        r[k:] += 10 * NOISE_S
        step, z = step_statistic(r, w)
        peaks.append((int(np.nanargmax(np.abs(z))), step[k], z[k]))
    quiet = np.array(quiet)
    # the median of w normal values: sigma 1.2533 s / sqrt(w); so z is a unit normal
    assert 0.8 < np.std(quiet) < 1.2
    # medians of w: the statistic finds the step to within half a window (locate_step then
    # puts it on the tag); its scatter is taken from all residuals, which a step this large
    # (10 sigma over 57 % of them) inflates 3.5-fold, so z is ~7 there, still beyond any
    # quiet split's (a unit normal: below 4 in 200 x 361 splits but for 1 in ~16 000)
    assert all(abs(i - k) < w // 2 for i, _, _ in peaks)
    assert min(zk for _, _, zk in peaks) > 5
    sizes = np.array([s for _, s, _ in peaks])
    assert np.mean(sizes) == pytest.approx(10 * NOISE_S, abs=3 * NOISE_S / np.sqrt(200))
    step, z = step_statistic(np.zeros(2 * w), w)
    assert np.all(np.isnan(step)) and np.all(np.isnan(z))   # too short for one split


def test_a_step_is_located_to_the_tag_on_a_sloping_residual_and_sized_without_bias():
    rng = np.random.default_rng(17)
    x = np.arange(0.0, 300 * 10.67, 10.67)
    k, size = 151, 10 * NOISE_S
    errors = []
    for _ in range(200):
        r = 3e-8 * (x - x[k]) + size * (np.arange(x.size) >= k) + rng.normal(0, NOISE_S, x.size)
        found, found_size = locate_step(x, r, guess=k + 4, window=8)
        assert found == k
        errors.append(found_size - size)
    errors = np.array(errors)
    assert abs(np.mean(errors)) < 3 * np.std(errors) / np.sqrt(errors.size)
    assert np.std(errors) < 0.5 * NOISE_S      # many tags on each side of it


def test_delay_zero_points_one_per_stretch_of_uncertain_delay():
    fc = np.array([10, 11, 12, 13, 14, 15, 16, 100, 101, 102, 103, 104])
    station = np.array(["ODW", "ODW", "KRU", "KRU", "KRU", "GDS", "GDS",
                        "GDS", "GDS", "KRU", "KRU", "KRU"])
    uncal = np.array([0, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0], bool)
    sigma = np.array([0, 0, 0, 0, 0, 4e-5, 4e-5, 4e-5, 4e-5, 0, 2e-5, 2e-5])
    ids, priors = delay_zero_points(fc, station, uncal, sigma, 0.03, max_gap_formats=60)
    # ODW exact; KRU not calibrated; GDS calibrated (split by the 84-format gap); KRU exact
    # (a reference-like 0) then calibrated to 20 us
    np.testing.assert_array_equal(ids, [-1, -1, 0, 0, 0, 1, 1, 2, 2, -1, 3, 3])
    np.testing.assert_allclose(priors, [0.03, 4e-5, 4e-5, 2e-5])
    ids, priors = delay_zero_points(fc, station, np.zeros(fc.size, bool), np.zeros(fc.size),
                                    0.03)
    assert np.all(ids == -1) and priors.size == 0
