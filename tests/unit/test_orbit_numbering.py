"""Solution orbit numbers are the mission's (issue 23 item 5): apogees counted from launch
(1989-08-08, the first apogee after it is orbit 1), from each apogee's UTC
(``mission.orbit.mission_orbit_number``), so that a user's orbit N is the mission's orbit N;
the orbit stage numbers so by default (``first_orbit: 0``)."""
import csv
import dataclasses
import pathlib

import numpy as np
import yaml

from hipcal_ros.bag import BagReader
from hipcal_ros.convert import to_block
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.orbit_events import (
    APOGEE,
    OrbitAccumulator,
    OrbitConfig,
    OrbitStage,
    next_apogee_utc_s,
)
from hipcal_ros.mission.constants import DAY_S, MISSION_DAY0_UTC_S
from hipcal_ros.mission.orbit import FIRST_APOGEE_UTC_S, LAUNCH_UTC_S, mission_orbit_number
from hipcal_ros.mission.timescales import utc_s_from_iso
from hipcal_ros.sim.orbit import TruthOrbit
from hipcal_ros.sim.scenario import load

SAMPLE = pathlib.Path(__file__).resolve().parents[2] / "bags" / "sample"


def sample_ephemeris():
    return [to_block(m) for _, m in BagReader(SAMPLE / "raw").decoded(
        ["/hipparcos/orbit/ephemeris"])]


def truth_events():
    with open(SAMPLE / "truth" / "orbit_events.csv") as f:
        return [(int(r["orbit"]), r["kind"], float(r["utc_s"])) for r in csv.DictReader(f)]


def test_the_mission_numbering_is_the_simulated_missions_at_every_apogee():
    cfg = load()["orbit"]
    assert utc_s_from_iso(str(load()["mission_start_utc"])) == LAUNCH_UTC_S
    end = MISSION_DAY0_UTC_S + 1340 * DAY_S                # past the mission's end (~day 1320)
    orbit = TruthOrbit(cfg, LAUNCH_UTC_S, end, LAUNCH_UTC_S)
    apogees = orbit.apogees(LAUNCH_UTC_S, end)
    true = orbit.orbit_number(apogees + 1.0)
    assert true[0] == 1 and abs(apogees[0] - FIRST_APOGEE_UTC_S) < 0.5
    assert np.array_equal(mission_orbit_number(apogees), true)   # all 2527 of them
    # and the stress scenario's calendar override (another elements epoch) still agrees
    stress = load(pathlib.Path(__file__).resolve().parents[2] / "hipcal_ros" / "config"
                  / "scenario_stress.yaml")
    t0 = utc_s_from_iso(str(stress["start"]))
    o = TruthOrbit(stress["orbit"], t0, t0 + 3 * DAY_S, LAUNCH_UTC_S)
    a = o.apogees(t0, t0 + 3 * DAY_S)
    assert a.size >= 6 and np.array_equal(mission_orbit_number(a), o.orbit_number(a + 1.0))


def test_the_orbit_stage_numbers_the_sample_bags_orbits_as_the_mission_does():
    stage = OrbitStage(config_from(OrbitConfig, {}))          # the default: mission numbering
    assert OrbitConfig().first_orbit == 0
    events = []
    for block in sample_ephemeris():
        events += stage.events.add(block)[0]
    events += stage.events.flush()
    truth = truth_events()
    t_true = np.array([t for _, _, t in truth])
    assert [e.kind for e in events].count(APOGEE) >= 2
    for e in events:
        k = int(np.argmin(np.abs(t_true - e.utc_s)))
        assert truth[k][1] == e.kind and abs(truth[k][2] - e.utc_s) < 10.0
        assert e.orbit == truth[k][0], (e.kind, e.utc_s, e.orbit, truth[k])
    # the sample starts in the mission's orbit 1293 (truth/constants.yaml): its first apogee
    # opens 1294 (it was orbit 1)
    first = yaml.safe_load((SAMPLE / "truth" / "constants.yaml").read_text())["first_orbit"]
    assert first == 1293 and next(e.orbit for e in events if e.kind == APOGEE) == first + 1

def test_a_stream_without_an_apogee_numbers_its_events_from_the_kepler_orbit():
    blocks = sample_ephemeris()
    truth = truth_events()
    apogee_times = [t for _, kind, t in truth if kind == APOGEE]
    # the ephemeris from 1 h after the first apogee to 1 h before the second: a perigee only
    lo, hi = apogee_times[0] + 3600.0, apogee_times[1] - 3600.0
    acc = OrbitAccumulator()
    events = []
    for b in blocks:
        keep = (b.utc_s >= lo) & (b.utc_s <= hi)
        if keep.any():
            part = dataclasses.replace(b, **{f: getattr(b, f)[keep] for f in (
                "utc_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s")})
            got, _ = acc.add(part)
            assert got == []          # held: their number waits for an apogee or the end
    events = acc.flush()
    assert events and APOGEE not in [e.kind for e in events]
    orbit_between = next(o for o, kind, t in truth if kind == APOGEE)
    assert {e.orbit for e in events} == {orbit_between}
    # the Kepler prediction of the next apogee is seconds off the truth's
    b = next(b for b in blocks if b.utc_s[0] >= lo)
    assert abs(next_apogee_utc_s(b.utc_s[0], b.position_m[0], b.velocity_m_s[0])
               - apogee_times[1]) < 60.0


def test_an_explicit_first_orbit_is_kept():
    acc = OrbitAccumulator(first_orbit=7)
    events = []
    for block in sample_ephemeris():
        events += acc.add(block)[0]
    events += acc.flush()
    assert next(e.orbit for e in events if e.kind == APOGEE) == 7
    assert min(e.orbit for e in events) >= 6


def test_a_state_off_any_ellipse_does_not_crash_the_numbering():
    """A stream without an apogee whose last state is hyperbolic (bad input): no Kepler
    apogee to number from, so its events (none here) would carry orbit 0; no exception."""
    from hipcal_ros.blocks import EphemerisBlock
    t = 6.7e8 + np.arange(3) * 60.0
    block = EphemerisBlock(stamp_utc_ns=int(t[0] * 1e9), utc_s=t, x_m=7e6 + 2e4 * (t - t[0]),
                           y_m=np.zeros(3), z_m=np.zeros(3), vx_m_s=np.full(3, 2e4),
                           vy_m_s=np.zeros(3), vz_m_s=np.zeros(3))
    assert np.isnan(next_apogee_utc_s(t[-1], np.array([7e6, 0, 0]), np.array([2e4, 0, 0])))
    acc = OrbitAccumulator()
    acc.add(block)
    assert all(e.orbit == 0 for e in acc.flush())
