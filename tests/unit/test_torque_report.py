"""The torque report's mission trends (Table 8.4's layout, Figures 8.11-8.16) on synthetic
TorqueCalibration messages with known values and errors: the run's weighted mean and the
day-800 line recover what was put in within their errors, the observed solar terms are the
1-AU values times 1/d², alternate orbits are drawn apart, and every figure has error bars."""
import dataclasses

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from hipcal_ros.blocks import TorqueCalibration  # noqa: E402
from hipcal_ros.calibrations.torque import report  # noqa: E402
from hipcal_ros.calibrations.torque.fit import TERMS  # noqa: E402
from hipcal_ros.mission.constants import DAY_S, MAS_RAD, MISSION_DAY0_UTC_S  # noqa: E402
from hipcal_ros.mission.geometry import sun_geocentric_m  # noqa: E402
from hipcal_ros.topics import TORQUE_CALIBRATION  # noqa: E402

SIGMA = 0.002 * MAS_RAD


def cals(n=40, slope_mas_per_year=0.05, seed=1, days_apart=3.0):
    """n orbits from mission day 700, every term 1 mas/s^2 + slope (years from day 800) +
    noise of SIGMA; orbit numbers 100.. (even and odd)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        d = 700.0 + days_apart * k
        value = (1.0 + slope_mas_per_year * (d - 800.0) / 365.25) * MAS_RAD
        v = value + rng.normal(0, SIGMA, len(TERMS))
        out.append(TorqueCalibration(
            stamp_utc_ns=int((MISSION_DAY0_UTC_S + d * DAY_S) * 1e9), orbit=100 + k,
            term=np.array(TERMS), value_rad_s2=v, sigma_rad_s2=np.full(len(TERMS), SIGMA),
            inertia_ratio=np.zeros(6), sigma_inertia_ratio=np.zeros(6),
            magnetic_moment_am2=np.array([np.nan, -2.7, 0.3]), eclipse_magnetic_moment_z_am2=-2.2,
            rms_residual_rad_s2=1e-10, n_used=15000,
            sigma_magnetic_moment_am2=np.array([np.nan, 0.003, 0.004]),
            sigma_eclipse_magnetic_moment_z_am2=0.01))
    return out


def test_the_table_of_the_run_recovers_mean_and_line_within_their_errors():
    data = {TORQUE_CALIBRATION: cals()}
    table = report.torque_trends(data, None)
    rows = {v[0]: v for v in table.values}
    assert set(report.TREND_TERMS) <= set(rows)
    years = (700.0 + 3.0 * np.arange(40) - 800.0) / 365.25
    for term, v in rows.items():
        _, mean, sigma, chi2, n, at800, s800, slope, s_slope, *_ = v
        assert n == 40
        expect_mean = 1.0 + 0.05 * years.mean()
        assert abs(mean - expect_mean) < 3 * sigma, term
        # the spread about the mean (the slope) shows in chi2 and widens sigma
        assert chi2 > 1 and sigma > 0.002 / np.sqrt(40)
        assert abs(at800 - 1.0) < 3 * s800 and abs(slope - 0.05) < 3 * s_slope, term
        assert s800 < 0.002
    assert rows["x:sin1"][9] == pytest.approx(-2.28005)     # the seed's Table 8.4 beside it


def test_weighted_mean_skips_undetermined_and_scales_by_the_scatter():
    m, s, chi2, n = report.weighted_mean([1.0, 3.0, np.nan], [1.0, 1.0, 1.0])
    assert (m, n) == (2.0, 2) and chi2 == pytest.approx(2.0) and s == pytest.approx(1.0)
    assert np.isnan(report.weighted_mean([np.nan], [1.0])[0])


def test_observed_solar_terms_are_the_1au_values_over_d_squared():
    c = cals(n=5, days_apart=60.0)
    data = {TORQUE_CALIBRATION: c}
    fig = Figure()
    counts = report.solar_observed(fig, data, None)
    assert counts == {"x:sin1": 5, "y:cos1": 5, "z:sin3": 5}
    _, d = sun_geocentric_m(np.array([m.stamp_utc_s for m in c]))
    k = list(TERMS).index("x:sin1")
    expect = np.array([m.value_rad_s2[k] for m in c]) / np.asarray(d) ** 2 / MAS_RAD
    line = fig.axes[0].lines[0]
    assert np.allclose(line.get_ydata(), expect)
    assert not np.allclose(expect, np.array([m.value_rad_s2[k] for m in c]) / MAS_RAD)
    fig_1au = Figure()
    report.solar_1au(fig_1au, data, None)
    assert np.allclose(fig_1au.axes[0].lines[0].get_ydata(),
                       np.array([m.value_rad_s2[k] for m in c]) / MAS_RAD)


def test_every_trend_figure_draws_error_bars_and_counts_its_points():
    data = {TORQUE_CALIBRATION: cals(n=9)}
    for draw, expected in ((report.magnetic_moments, {"m_y": 9, "m_z": 9, "m_z eclipse": 9}),
                           (report.remaining_z, {"z:cos1": 9, "z:sin1": 9, "x:const": 9,
                                                 "z:cos2": 9, "z:sin2": 9}),
                           (report.y_constant, {"y:const": 9}),
                           (report.y_constant_alternate, {"even orbits": 5, "odd orbits": 4})):
        fig = Figure()
        assert draw(fig, data, None) == expected, draw.__name__
        assert all(ax.containers for ax in fig.axes if ax.has_data()), draw.__name__


def test_gyro_induced_torques_per_orbit_and_their_mean():
    """Section 8.6 in the report: orbits with x:gyro4/y:gyro4 give the induced torque
    -offset x I_aa in uN m with the orbit's tensor; the seed's offsets (2.200, 3.305 mas/s^2)
    with the tensor of Table 7.1 give the seed's -5.70 and -9.45; orbits without a run are
    left out; none at all is a table without rows that says so."""
    from hipcal_ros.mission.torques import inertia_ratios
    tensor = np.array([[534.0, -5.0, 4.0], [-5.0, 590.0, 6.0], [4.0, 6.0, 495.0]])   # Table 7.1
    plain = cals(n=4)
    empty = report.gyro_induced({TORQUE_CALIBRATION: plain}, None)
    assert empty.rows == [] and empty.note.startswith("no additional gyro ran")
    runs = []
    for k, c in enumerate(plain[:3]):
        off = np.array([2.200, 3.305]) * MAS_RAD * (1 + 0.01 * k)
        runs.append(dataclasses.replace(
            c, term=np.array(list(TERMS) + ["x:gyro4", "y:gyro4"]),
            value_rad_s2=np.r_[c.value_rad_s2, off],
            sigma_rad_s2=np.r_[c.sigma_rad_s2, 0.01 * MAS_RAD, 0.02 * MAS_RAD],
            inertia_ratio=inertia_ratios(tensor)))
    table = report.gyro_induced({TORQUE_CALIBRATION: runs + plain[3:]}, None)
    rows = {v[0]: v for v in table.values}
    assert list(rows) == ["100", "101", "102", "mean of 3"]
    first = rows["100"]
    assert first[6:8] == pytest.approx((-2.200 * MAS_RAD * 534.0e6, -3.305 * MAS_RAD * 590.0e6))
    assert first[6:8] == pytest.approx((-5.70, -9.45), abs=0.01)
    assert first[8:10] == pytest.approx((0.01 * MAS_RAD * 534e6, 0.02 * MAS_RAD * 590e6))
    mean = rows["mean of 3"]
    assert mean[2:4] == pytest.approx((2.222, 3.338), abs=1e-3)
    assert mean[10:] == pytest.approx((2.200, 3.305, -5.70, -9.45))


def test_impulsive_hits_are_listed_per_orbit_with_their_jumps_and_none_is_said():
    from hipcal_ros.mission.constants import ARCSEC_RAD
    c = cals(n=3)
    jump = np.array([2.0, -1.0, 0.0, 0.0, 0.0, 0.05]) * ARCSEC_RAD   # a major and a small one
    c[1] = dataclasses.replace(c[1], hit_utc_s=np.array([c[1].stamp_utc_s, c[1].stamp_utc_s + 60]),
                               hit_jump_rad_s=jump, sigma_hit_jump_rad_s=np.full(6, 0.001 * ARCSEC_RAD))
    table = report.impulsive_hits({TORQUE_CALIBRATION: c}, None)
    assert [v[0] for v in table.values] == [101, 101] and not table.note
    assert table.values[0][-2] == pytest.approx(np.sqrt(5.0)) and table.values[1][-2] == pytest.approx(0.05)
    assert table.values[0][2:5] == pytest.approx((2.0, -1.0, 0.0))
    empty = report.impulsive_hits({TORQUE_CALIBRATION: cals(n=2)}, None)
    assert not empty.rows and "no impulsive hit" in empty.note
