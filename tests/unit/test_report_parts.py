"""The report's data functions on hand-made blocks (no bag, no figure): the latest revision
of each format wins, runs and steps are exact, local solar time and the detrended clock
follow their definitions, and a figure registered twice is refused."""
import numpy as np
import pytest

from hipcal_ros.blocks import OrbitEvent, TimeCorrectionBlock
from hipcal_ros.calibrations.clock.report import detrend, leaps_since_s
from hipcal_ros.calibrations.orbit.report import latest_events, local_solar_time_h
from hipcal_ros.calibrations.timetag.report import _runs, _steps, latest_formats
from hipcal_ros.report.registry import figure


def corrected(fc, delay_s, lockin, station, revision):
    n = len(fc)
    return TimeCorrectionBlock(
        stamp_utc_ns=0, format_counter=np.asarray(fc, np.uint64),
        obt_ticks=np.arange(n, dtype=np.uint64), utc_emit_s=np.asarray(fc, float) * 2.0,
        tt_s=np.zeros(n), light_time_s=np.zeros(n), delay_correction_s=np.asarray(delay_s, float),
        lockin_seconds=np.asarray(lockin, np.int8), station=np.asarray(station),
        flags=np.zeros(n, np.uint8), revision=revision)


def test_the_latest_revision_of_each_format_counts_whatever_the_arrival_order():
    first = corrected([10, 11, 12, 13], [0.02] * 4, [0, 0, 1, 1], ["GDS"] * 4, 0)
    revised = corrected([12, 13], [0.058, 0.058], [0, 0], ["GDS"] * 2, 1)
    later = corrected([14], [0.058], [0], ["GDS"], 0)
    for order in ([first, revised, later], [revised, later, first]):
        f = latest_formats(order)
        assert f["format_counter"].tolist() == [10, 11, 12, 13, 14]
        assert f["delay_correction_s"].tolist() == [0.02, 0.02, 0.058, 0.058, 0.058]
        assert f["lockin_seconds"].tolist() == [0, 0, 0, 0, 0]


def test_runs_break_at_a_gap_a_station_change_or_a_value_change_and_steps_are_exact():
    fc = np.array([1, 2, 3, 5, 6, 7, 8])
    st = np.array(["PER", "PER", "PER", "PER", "GDS", "GDS", "GDS"])
    v = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 2.0])
    starts = _runs(fc, st, v)
    assert starts.tolist() == [0, 3, 4, 6]
    xs, ys = _steps(fc.astype(float), v, starts)
    assert xs.reshape(-1, 3)[:, :2].tolist() == [[1, 3], [5, 5], [6, 7], [8, 8]]
    assert ys.reshape(-1, 3)[:, 0].tolist() == [0, 0, 1, 2]


def test_local_solar_time_is_noon_towards_the_sun_and_midnight_away():
    sun = np.array([[1.5e11, 0.0, 0.0]] * 4)
    sat = np.array([[7e6, 0, 0], [-7e6, 0, 0], [0, 7e6, 0], [0, -7e6, 1e6]])
    assert local_solar_time_h(sat, sun) == pytest.approx([12.0, 0.0, 18.0, 6.0])


def test_detrend_removes_the_straight_line_and_returns_its_slope():
    t = np.linspace(0, 1e5, 200)
    wiggle = 1e-4 * np.sin(t / 5e3)
    dev, slope = detrend(t, 5.0 + 1.03e-6 * t + wiggle)
    assert slope == pytest.approx(1.03e-6, rel=1e-2)
    assert np.abs(np.polyfit(t, dev, 1)).max() < 1e-12          # no line left in it
    assert np.ptp(dev) == pytest.approx(np.ptp(wiggle), rel=0.2)  # the wiggle is


def test_leap_seconds_since_count_the_1990_one():
    from hipcal_ros.mission.timescales import utc_s_from_iso
    before = utc_s_from_iso("1989-12-31T12:00:00")
    after = utc_s_from_iso("1990-01-01T12:00:00")
    assert leaps_since_s(before, np.array([before, after])).tolist() == [0.0, 1.0]


def test_a_republished_event_replaces_the_first_and_names_are_unique():
    a = OrbitEvent(stamp_utc_ns=0, orbit=3, kind="apogee", utc_s=10.0, obt_ticks=0,
                   altitude_m=7e7)
    b = OrbitEvent(stamp_utc_ns=0, orbit=3, kind="apogee", utc_s=10.5, obt_ticks=0,
                   altitude_m=7e7, period_s=38000.0)
    assert list(latest_events([a, b]).values()) == [b]
    with pytest.raises(ValueError, match="registered twice"):
        figure("lockins", topics=[], title="again")(lambda fig, data, truth: {})
