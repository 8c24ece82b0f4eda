"""The simulator follows the mission's calendar (issue 9): geometry, period and orbit numbers
depend on the date, not on the run's start; OBT counts physical time across leap seconds;
an eclipse spanning an apogee is one eclipse."""
import csv

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from hipcal_ros.mission.constants import DAY_S, MISSION_DAY0_UTC_S, OBT_TICK_HZ
from hipcal_ros.mission.timescales import (
    elapsed_s,
    leap_seconds_between,
    tt_s_from_utc_s,
    utc_from_elapsed,
    utc_s_from_iso,
)
from hipcal_ros.sim.clock import ThermalClock
from hipcal_ros.sim.orbit import TruthOrbit
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.scenario import load

LAUNCH = utc_s_from_iso("1989-08-08")


def day_utc(day):
    return MISSION_DAY0_UTC_S + day * DAY_S


def test_the_orbit_is_a_function_of_the_date_not_of_the_start():
    cfg = load()["orbit"]
    t = day_utc(801.3) + np.arange(0, 40000, 600.0)
    a = TruthOrbit(cfg, day_utc(800.0), day_utc(802.0), LAUNCH)
    b = TruthOrbit(cfg, day_utc(640.5), day_utc(802.0), LAUNCH)
    pa, va = a.state(t)
    pb, vb = b.state(t)
    assert np.abs(pa - pb).max() < 1e-3 and np.abs(va - vb).max() < 1e-6
    assert np.array_equal(a.orbit_number(t), b.orbit_number(t))


def test_perigee_lowest_near_days_441_and_1030_and_the_period_there():
    cfg = load()["orbit"]
    orbit = TruthOrbit(cfg, day_utc(300), day_utc(1240), LAUNCH)
    day = (orbit.grid - MISSION_DAY0_UTC_S) / DAY_S
    for lo, hi, seed_day in ((350, 550, 441), (950, 1150, 1030)):
        sel = (day > lo) & (day < hi)
        assert abs(day[sel][np.argmin(orbit.hp_grid[sel])] - seed_day) < 10   # seed Fig. 8.2
    assert orbit.period_s(day_utc(1030)) == pytest.approx(38327.0, abs=2.0)  # seed 8.1
    assert orbit.period_s(day_utc(310)) == pytest.approx(38340.0, abs=5.0)   # 10.650 h
    # orbit numbers count apogees since launch; 9 orbits ~ 4 days
    n = orbit.orbit_number(np.array([day_utc(400), day_utc(404)]))
    assert n[0] > 300 and n[1] - n[0] == 9


def test_leap_second_helpers():
    leap = utc_s_from_iso("1990-01-01")
    before = leap - 100.0
    assert leap_seconds_between(before, leap + 1) == 1
    assert elapsed_s(before, leap + 100.0) == 201.0
    assert utc_from_elapsed(before, np.array([99.5, 100.5, 101.0, 150.0])).tolist() == [
        leap - 0.5, leap, leap, leap + 49.0]
    assert leap_seconds_between(utc_s_from_iso("1991-06-01"), utc_s_from_iso("1992-07-02")) == 1
    # TT counts the leap second, all day long (ERFA's quasi-JD route was off by up to 1 s)
    tt = tt_s_from_utc_s(np.array([leap - 43200.0, leap - 20.0, leap + 20.0]))
    assert np.diff(tt).tolist() == pytest.approx([43180.0, 41.0], abs=1e-6)
    assert float(tt_s_from_utc_s(946727935.816)) == pytest.approx(0.0, abs=1e-6)   # J2000.0 TT


def test_utc_minus_obt_steps_at_a_leap_second_and_tt_minus_obt_does_not():
    sc = load()
    t0 = utc_s_from_iso("1991-12-31T12:00:00")
    orbit = TruthOrbit(sc["orbit"], t0, t0 + DAY_S, LAUNCH)
    clock = ThermalClock(sc, orbit, t0)
    clock.extend(t0 + DAY_S)
    leap = utc_s_from_iso("1992-01-01")   # no leap second: a control
    u = np.array([leap - 20.0, leap + 20.0])
    assert np.diff(clock.utc_minus_obt_s(u))[0] == pytest.approx(0.0, abs=1e-4)
    t0 = utc_s_from_iso("1992-06-30T12:00:00")
    orbit = TruthOrbit(sc["orbit"], t0, t0 + DAY_S, LAUNCH)
    clock = ThermalClock(sc, orbit, t0)
    clock.extend(t0 + DAY_S)
    leap = utc_s_from_iso("1992-07-01")
    u = np.array([leap - 20.0, leap + 20.0])
    assert np.diff(clock.utc_minus_obt_s(u))[0] == pytest.approx(-1.0, abs=1e-4)
    assert np.diff(clock.tt_minus_obt_s(u))[0] == pytest.approx(0.0, abs=1e-4)
    obt = clock.obt_s(np.array([leap - 3000.0, leap + 3000.0]))
    assert np.allclose(clock.utc_s(obt), [leap - 3000.0, leap + 3000.0], rtol=0, atol=1e-9)


def test_time_tags_step_by_a_second_at_the_leap_second(tmp_path):
    out = tmp_path / "leap"
    simulate(out, 0.5, 2, start="1990-12-31T18:00:00", progress=False,
             overrides={"truth_series": False})
    with AnyReader([out / "raw"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/hipparcos/tm/time_tags"]
        tags = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    gst = np.concatenate([m.gst_utc_s for m in tags])
    obt = np.concatenate([m.obt_ticks for m in tags]) / OBT_TICK_HZ
    leap = utc_s_from_iso("1991-01-01")
    diff = gst - obt
    before, after = diff[gst < leap - 5], diff[gst > leap + 5]
    assert before.size and after.size
    # light time changes by < 20 ms per hour, the clock by ~1e-6 s/s: the step is the leap
    near_b = before[-20:].mean()
    near_a = after[:20].mean()
    assert near_a - near_b == pytest.approx(-1.0, abs=0.05)


def test_an_eclipse_spanning_an_apogee_is_one_eclipse(tmp_path):
    out = tmp_path / "season"
    simulate(out, 1.0, 3, start="1990-03-25", progress=False, overrides={"truth_series": False})
    with open(out / "truth" / "orbits.csv") as f:
        apogees = [float(r["apogee_utc_s"]) for r in csv.DictReader(f)]
    with open(out / "truth" / "eclipses.csv") as f:
        eclipses = [(float(r["entry_utc_s"]), float(r["exit_utc_s"])) for r in csv.DictReader(f)]
    spanning = [(a, b) for a, b in eclipses if any(a < t < b for t in apogees)]
    assert spanning, "near day 448 the eclipses are centred on the apogee"
    for a, b in spanning:
        assert 60 * 60 < b - a < 140 * 60        # long eclipses (seed Fig. 8.3), in one piece
    starts = [a for a, _ in eclipses]
    assert len(starts) == len(set(starts))


def test_a_span_past_the_end_of_operations_is_refused(tmp_path):
    """Operations ended 1993-08-15 (the stations' validity): 1 230 days from the default start
    ran 11 months past it, telemetry no station could receive, every tag of it rejected as
    station_not_valid and the calibrations stalled on orbit events without OBT."""
    from hipcal_ros.sim.run import MissionStream
    with pytest.raises(ValueError, match=r"end of operations at 1993-08-15.*at most 894 days"):
        MissionStream(tmp_path, 1230.0, 31)
    with pytest.raises(ValueError, match="end of operations"):
        MissionStream(tmp_path, 6.0, 31, start="1993-08-10")
    MissionStream(tmp_path, 5.0, 31, start="1993-08-10")          # ends exactly at the end
    MissionStream(tmp_path, 1230.0, 31, start="1990-04-03")       # the whole mission fits


def test_no_station_receives_outside_its_validity():
    from hipcal_ros.sim.ground import GroundSegment
    scenario = load()
    end = utc_s_from_iso("1993-08-15")
    t = end + np.arange(-86400.0, 86400.0, 32.0)
    sat, _ = TruthOrbit(scenario["orbit"], t[0], t[-1] + 1, LAUNCH).state(t)
    chosen, elevation = GroundSegment(scenario, np.random.default_rng(1)).track(t, sat)
    assert (chosen[t < end] >= 0).mean() > 0.5      # tracked most of the day before
    assert (chosen[t >= end] == -1).all()           # nothing after
    assert (elevation[t >= end] == -90.0).all()
