"""The clock's formal errors where no tag is and across a heater shift (issue 23 items 2-3),
on synthetic arrays: the gaps of the data and the ends beyond it (:func:`gap_regions`), the
same curve on a finer knot vector (:func:`refine_knots`), the wander a gap hides, its level
estimated from the data's own rate changes across the gaps (:func:`gap_wander`), against
draws of a clock whose rate wanders in the gaps (perigee heating, seed 8.2); a heater
shift's transition estimated from the tags beside the break (:func:`transition_window`) and
a step model's error over it covered (:func:`transition_cover`)."""
import numpy as np
import pytest
from scipy.interpolate import BSpline

from helpers.clock_gaps_synth import (
    CURVATURE,
    END_S,
    FORMAT_S,
    GAPS,
    NOISE_S,
    SPACING_S,
    sigma_at,
    tags,
)
from hipcal_ros.estimators.clock_spline import (
    DEGREE,
    GapRegion,
    fit_spline,
    gap_regions,
    gap_wander,
    knot_vector,
    refine_knots,
    transition_cover,
    transition_window,
)


def smooth(x):
    """The clock's offset the spline can follow: a drift and a bend whose rate changes
    across each gap by 1e-7 to 1e-6 (seed 8.2's perigee passages), s."""
    return 0.01 + 1e-6 * x + 3e-3 * np.sin(2 * np.pi * x / 20000.0)


def smooth_slope(x):
    return 1e-6 + 3e-3 * 2 * np.pi / 20000.0 * np.cos(2 * np.pi * x / 20000.0)


def level():
    """The wander's level the rate changes across the gaps imply (integrated random walk:
    a change d over T has variance q T)."""
    return float(np.mean([(smooth_slope(b) - smooth_slope(a)) ** 2 / (b - a)
                          for a, b in GAPS]))


def wander(rng, grid, q):
    """Inside each gap an integrated random walk of level q tied in value and slope at
    both ends (what the data beside the gap cannot see), 0 elsewhere, s."""
    out = np.zeros(grid.size)
    for a, b in GAPS:
        k = np.flatnonzero((grid >= a) & (grid <= b))
        t = grid[k]
        dt = np.diff(t, prepend=t[0])
        rate = np.cumsum(rng.normal(0.0, np.sqrt(q * dt)))
        walk = np.cumsum(rate * dt)
        u = (t - a) / (b - a)
        h10, h01, h11 = u ** 3 - 2 * u ** 2 + u, -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2
        out[k] = walk - (h01 * walk[-1] + (b - a) * (h10 * 0.0 + h11 * rate[-1]))
    return out


def test_gap_regions_are_bridges_where_the_level_is_tied_on_both_sides_and_grow_from_one():
    x = np.array([0, 10, 20, 500, 510, 520, 1000, 1010, 1020.0])
    used = np.ones(x.size, bool)
    anchored = np.array([1, 1, 1, 1, 1, 1, 0, 0, 0], bool)   # the last stretch: free zero point
    regions = gap_regions(x, used, anchored, 0.0, 1500.0, [], 120.0)
    assert regions == [GapRegion("bridge", 20.0, 500.0, 500.0),
                       GapRegion("right", 520.0, 1000.0, 1500.0),
                       GapRegion("right", 1020.0, 1500.0, 1500.0)]
    # a break in a gap splits it: each side grows from its own data up to the break
    regions = gap_regions(x, used, np.ones(x.size, bool), 0.0, 1020.0, [300.0], 120.0)
    assert sorted(regions, key=lambda g: g.a) == [GapRegion("right", 20.0, 300.0, 300.0),
                       GapRegion("left", 300.0, 500.0, 300.0),
                       GapRegion("bridge", 520.0, 1000.0, 1000.0)]
    # a bridge's variance vanishes at its ends and peaks at q T^3 / 192 in its middle
    g = GapRegion("bridge", 0.0, 1000.0, 1000.0)
    assert g.unit_variance(np.array([0.0, 500.0, 1000.0])) == pytest.approx(
        [0.0, 1000.0 ** 3 / 192, 0.0])
    # from one side: u^3 / 3 in the gap, held beyond it (the shape is tied there, not the level)
    g = GapRegion("right", 0.0, 1000.0, 3000.0)
    assert g.unit_variance(np.array([-1.0, 500.0, 2000.0])) == pytest.approx(
        [0.0, 500.0 ** 3 / 3, 1000.0 ** 3 / 3])


def test_inserted_knots_keep_the_curve_and_its_errors():
    rng = np.random.default_rng(3)
    knots = knot_vector(0.0, 10000.0, np.array([4000.0]), 1500.0)
    p = knots.size - DEGREE - 1
    c = rng.normal(0, 1e-3, p)
    a = rng.normal(0, 1e-5, (p, p))
    cov = a @ a.T
    fine, c2, cov2 = refine_knots(knots, c, cov, [100.0, 2222.0, 4100.0, 9999.0])
    x = np.linspace(0.0, 10000.0, 777)
    assert BSpline(fine, c2, DEGREE)(x) == pytest.approx(BSpline(knots, c, DEGREE)(x),
                                                        abs=1e-15)
    assert sigma_at(fine, cov2, x) == pytest.approx(sigma_at(knots, cov, x), rel=1e-9)
    assert np.sum(fine == 4000.0) == DEGREE + 1          # the break stays a break


@pytest.fixture(scope="module")
def draws():
    """z of the fitted curve at every untagged OBT (in the gaps and beyond the last tag)
    over draws of the clock (:func:`smooth` + :func:`wander`), with the fit's covariance
    alone and with the gaps' wander, its level estimated from the fit (no prior)."""
    rng = np.random.default_rng(23)
    x = tags()
    probe = np.arange(0.0, END_S + 1500.0, FORMAT_S)
    probe = probe[np.min(np.abs(probe[:, None] - x[None, :]), axis=1) > 1.0]
    knots = knot_vector(0.0, END_S + 1500.0, np.zeros(0), SPACING_S)
    used = np.ones(x.size, bool)
    q = level()
    z_without, z_with = [], []
    for _ in range(20):
        y = smooth(x) + rng.normal(0, NOISE_S, x.size)
        truth = smooth(probe) + wander(rng, probe, q)
        fit = fit_spline(x, y, used, knots, CURVATURE, SPACING_S)
        cov = np.linalg.inv(fit.information)
        err = BSpline(knots, fit.coefficients, DEGREE)(probe) - truth
        z_without.append(err / sigma_at(knots, cov, probe))
        k2, c2, cov2 = gap_wander(fit, cov, x, used, np.ones(x.size, bool), [], 120.0, 0.0)
        assert BSpline(k2, c2, DEGREE)(probe) == pytest.approx(
            BSpline(knots, fit.coefficients, DEGREE)(probe), abs=1e-12)   # the same curve
        z_with.append((BSpline(k2, c2, DEGREE)(probe) - truth) / sigma_at(k2, cov2, probe))
        # ... and the same errors at the tags
        assert sigma_at(k2, cov2, x) == pytest.approx(sigma_at(knots, cov, x), rel=1e-6)
    return np.abs(np.concatenate(z_without)), np.abs(np.concatenate(z_with))


def test_without_the_wander_the_errors_in_the_gaps_are_optimistic(draws):
    z_without, _ = draws
    within = [np.mean(z_without <= k) for k in (1, 2, 3)]
    # as the audit found at untagged OBT (43-59 / 78-89 / 92.5-95.8 %)
    assert within[0] < 0.58 and within[1] < 0.9 and within[2] < 0.97, within     # the case


def test_with_the_wander_estimated_from_the_data_the_gaps_errors_are_gaussian(draws):
    _, z = draws
    within = [np.mean(z <= k) for k in (1, 2, 3)]
    assert within[0] >= 0.63 and within[1] >= 0.93 and within[2] >= 0.99, within
    assert 0.8 < np.sqrt(np.mean(z ** 2)) < 1.2, np.sqrt(np.mean(z ** 2))


def ramp_residuals(rng, x, start_s, duration_s, size_s, break_s):
    """What a step model at ``break_s`` leaves at tags across a shift that ramps linearly
    over [start_s, start_s + duration_s] (the simulator's heater anomaly), with tag noise."""
    ramp = size_s * np.clip((x - start_s) / duration_s, 0.0, 1.0)
    return ramp - size_s * (x >= break_s) + rng.normal(0.0, NOISE_S, x.size)


def test_a_heater_shifts_transition_is_estimated_from_the_tags_beside_the_break():
    rng = np.random.default_rng(8)
    x = np.arange(0.0, 2000.0, FORMAT_S) + 3.0
    for start, duration, off in ((1000.0, 60.0, 4.9), (1000.0, 60.0, -12.0),
                                 (990.0, 90.0, 20.0), (1000.0, 0.5, 0.0)):
        b = start + 0.5 * duration + off           # where a line-plus-step fit put the step
        b = 0.5 * (x[np.searchsorted(x, b) - 1] + x[np.searchsorted(x, b)])
        r = ramp_residuals(rng, x, start, duration, -0.008, b)
        t0, t1 = transition_window(x, r, b, -0.008, 90.0)
        # each end to within a tag of the truth's (a sharp step: the two tags beside it)
        assert t0 <= b <= t1
        assert abs(t0 - start) <= FORMAT_S and abs(t1 - (start + duration)) <= FORMAT_S, (
            start, duration, t0, t1)
        inside = (x > t0) & (x < t1)
        # the tags it leaves in the fit are at most a noise sigma or two off the step
        outside = ~inside & (np.abs(x - b) < 200.0)
        shifted = -0.008 * np.clip((x - start) / duration, 0.0, 1.0)
        assert np.all(np.abs((shifted + 0.008 * (x >= b))[outside]) < 3 * NOISE_S)


def test_a_step_models_error_over_the_transition_is_covered_and_nowhere_else():
    knots = knot_vector(0.0, 4000.0, np.array([2000.0]), 900.0)
    p = knots.size - DEGREE - 1
    rng = np.random.default_rng(4)
    c = rng.normal(0.0, 1e-3, p)
    a = rng.normal(0.0, 3e-6, (p, p))
    cov = a @ a.T
    b, t0, t1, size = 2000.0, 1965.0, 2030.0, -0.008
    k2, c2, cov2, cover = transition_cover(knots, c, cov, [(b, t0, t1, size)])
    x = np.linspace(0.0, 4000.0, 4001)
    assert BSpline(k2, c2, DEGREE)(x) == pytest.approx(BSpline(knots, c, DEGREE)(x),
                                                      abs=1e-15)
    assert np.sum(k2 == b) == DEGREE + 1                      # still a break
    before = sigma_at(k2, cov2, x)
    after = sigma_at(k2, cov2 + cover, x)
    span = t1 - t0
    out = (x < t0 - 0.25 * span) | (x > t1 + 0.25 * span)
    assert after[out] == pytest.approx(before[out], rel=1e-9)
    # inside: the step's distance from a linear ramp over the window is within the errors
    ramp = size * np.clip((x - t0) / (t1 - t0), 0.0, 1.0) - size * (x >= b)
    inside = (x >= t0) & (x <= t1)
    assert np.all(np.abs(ramp[inside]) <= after[inside]), np.max(np.abs(ramp) - after)
    assert np.max(after[inside]) > 0.4 * abs(size)
    # the break's size keeps the step's own error (cov2 carries no cover)
    from hipcal_ros.clock_model import jump_rows
    [j] = jump_rows(k2, DEGREE, [b])
    [jc] = jump_rows(knots, DEGREE, [b])
    assert j @ cov2 @ j == pytest.approx(jc @ cov @ jc, rel=1e-9)


def test_the_accuracy_check_counts_every_untagged_obt_of_the_spans():
    import types

    from helpers.clock_solutions import OBT0_TICKS, fit
    from hipcal_ros.calibrations.clock.accuracy import untagged, untagged_counters
    from hipcal_ros.clock_model import ClockModel
    from hipcal_ros.mission.constants import FORMAT_TICKS, OBT_TICK_HZ
    counters = OBT0_TICKS // FORMAT_TICKS + np.arange(3000, dtype=np.int64)
    tagged = counters[(np.arange(3000) < 1000) | (np.arange(3000) >= 1200)]   # a 200-format gap
    ticks = tagged * FORMAT_TICKS
    x = ticks / OBT_TICK_HZ
    rng = np.random.default_rng(1)
    offset = 1e-6 * (x - x[0]) + rng.normal(0.0, 1e-5, x.size)
    model = ClockModel([fit(1, ticks, offset, 1e-5)])
    gap = untagged_counters(model, tagged)
    assert np.array_equal(gap, counters[1000:1200])      # every format counter of the gap
    grid = np.linspace(x[0] - 100.0, x[-1] + 100.0, 20000)
    clock = types.SimpleNamespace(obt_s=grid,
                                  offset_at=lambda o: np.interp(o, grid, 1e-6 * (grid - x[0])))
    fig = untagged(model, tagged, clock)
    assert fig["untagged_n"] == 200
    assert fig["untagged_within_1_sigma"] <= fig["untagged_within_2_sigma"] <= \
        fig["untagged_within_3_sigma"] <= 1.0
    assert fig["untagged_rms_s"] > 0 and fig["untagged_max_abs_z"] >= fig["untagged_rms_z"]
