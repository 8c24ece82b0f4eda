"""scenario_stress.yaml holds the hard cases it documents (issue 9, "The hard cases"), read
back through load_truth as the estimators' tests will."""
from collections import defaultdict

import numpy as np
import pytest

from hipcal_ros.mission.timescales import utc_s_from_iso
from hipcal_ros.sim.truth import load_truth


@pytest.fixture(scope="module")
def truth(stress_run):
    return load_truth(stress_run)   # the stress scenario, 3 days, seed 1 (tests/conftest.py)


def test_leap_second_steps_utc_minus_obt_only(truth):
    leap = utc_s_from_iso("1990-01-01")
    assert list(truth.clock.leap_second_utc_s) == [leap]
    c = truth.clock
    i = np.searchsorted(c.utc_s, leap)
    assert c.utc_minus_obt_s[i + 1] - c.utc_minus_obt_s[i - 2] == pytest.approx(-1.0, abs=1e-3)
    assert c.tt_minus_obt_s[i + 1] - c.tt_minus_obt_s[i - 2] == pytest.approx(0.0, abs=1e-3)


def test_long_eclipses_in_one_piece_and_a_heater_break(truth):
    ev = truth.orbit_events
    entries = ev.utc_s[np.array(ev.kind) == "eclipse_entry"]
    exits = ev.utc_s[np.array(ev.kind) == "eclipse_exit"]
    n = min(len(entries), len(exits))
    durations = exits[-n:] - entries[:n] if exits[0] > entries[0] else exits[1:n + 1] - entries[:n]
    assert len(durations) >= 5 and np.all(durations > 120 * 60)
    assert truth.clock.break_kind == ("heater_anomaly",)
    assert truth.clock.break_size_s[0] == pytest.approx(-0.008)


def test_each_lockin_size_as_a_stretch_not_a_pass(truth):
    tt = truth.time_tagging
    sizes = sorted(s.lockin_seconds for s in tt.lockins)
    assert sizes == [-2, -1, 1, 2]
    durations = [s.end_utc_emit_s - s.start_utc_emit_s for s in tt.lockins]
    assert min(durations) < 30 * 60 and max(durations) > 60 * 60     # minutes to hours
    # most end (or start) inside a pass: tagged formats of the same station around them
    by_station = defaultdict(list)
    for s in tt.segments:
        by_station[s.station].append(s)
    inside = 0
    for lock in tt.lockins:
        segs = by_station[lock.station]
        k = next(i for i, s in enumerate(segs) if s.first_format == lock.first_format)
        before = k > 0 and segs[k - 1].last_format + 1 == lock.first_format
        after = k + 1 < len(segs) and segs[k + 1].first_format == lock.last_format + 1
        inside += before or after
    assert inside >= 3


def test_goldstone_changes_inside_a_pass_and_back(truth):
    gds = [s for s in truth.time_tagging.segments if s.station == "GDS"]
    values = [s.delay_correction_s for s in gds]
    changes_inside = [(a, b) for a, b in zip(gds, gds[1:])
                      if b.first_format == a.last_format + 1 and b.delay_correction_s != a.delay_correction_s]
    assert len(changes_inside) >= 2
    assert any(abs(b.delay_correction_s - a.delay_correction_s) > 0.02 for a, b in changes_inside)
    # a configuration comes back after another one
    assert any(values[i] != values[i + 1] and values[i] in values[i + 2:] for i in range(len(values) - 2))


def test_operations_cases_and_oscillator_noise(truth):
    import csv
    with open(truth.directory / "events.csv") as f:
        kinds = [r["kind"] for r in csv.DictReader(f)]
    for kind in ("gyro_destorage", "heater_anomaly", "gas_tank_change", "sun_pointing_start",
                 "sun_pointing_end", "noise_burst"):
        assert kind in kinds, kind
    # the oscillator's own noise: 10 s steps of the rate far above what the thermal law makes
    assert np.std(np.diff(truth.clock.rate)) > 1e-9
    assert truth.thrusters.zero_point_units[-1, 0] > truth.thrusters.zero_point_units[0, 0]  # tank 2


def test_out_of_margin_recovery_fires_every_frame_alternating(truth):
    import csv
    with open(truth.directory / "events.csv") as f:
        rec = [r for r in csv.DictReader(f) if r["kind"] == "recovery"]
    assert len(rec) == 1
    start, end = float(rec[0]["utc_s"]), float(rec[0]["detail"].split()[-1])
    assert 60 < end - start < 15 * 60                                  # "several minutes"
    with open(truth.directory / "firings.csv") as f:
        fired = [r for r in csv.DictReader(f) if start <= float(r["utc_s"]) <= end]
    ticks = np.array([int(r["frame_obt_ticks"]) for r in fired])
    assert np.all(np.diff(ticks) == 491_520)                           # every frame
    thrusters = [int(r["thruster"]) for r in fired]
    assert all(a != b and a // 2 == b // 2 for a, b in zip(thrusters, thrusters[1:]))  # alternating
    units = {int(r["units"]) for r in fired}
    assert min(units) == truth.scenario["thrusters"]["min_units"]
