"""The thruster, gyro and torque hard cases of issue 9, at the mission dates they belong to."""
import csv

import numpy as np
from rosbags.highlevel import AnyReader

from hipcal_ros.mission.constants import DAY_S, MISSION_DAY0_UTC_S
from hipcal_ros.sim.attitude import ThrusterModel, plan_firings
from hipcal_ros.sim.gyros import GyroSchedule
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.scenario import load

SC = load()
THR = SC["thrusters"]
MODEL = ThrusterModel(THR, np.diag(np.asarray(SC["attitude"]["inertia_kg_m2"])), THR["drift_reference_day"])
LIMIT = THR["trigger_fraction"] * THR["deadband_rad"]


def test_early_mission_fires_all_thrusters_when_one_axis_reaches_its_limit():
    error = np.array([1.05 * LIMIT, 0.3 * LIMIT, -0.2 * LIMIT])
    rate = np.array([1e-6, 0.0, 0.0])
    early = plan_firings(error, rate, MODEL, 350.0, THR)
    assert sorted(t // 2 for t, _ in early) == [0, 1, 2]
    assert all(THR["min_units"] <= u <= THR["max_units"] for _, u in early)
    mid = plan_firings(error, rate, MODEL, 800.0, THR)
    assert [t // 2 for t, _ in mid] == [0]


def test_late_z_companions_are_zero_length_and_perigee_allows_longer_firings():
    error = np.array([1.05 * LIMIT, 0.0, 0.2 * LIMIT])
    late = dict(plan_firings(error, np.array([1e-6, 0, 0]), MODEL, 1150.0, THR))
    z = [u for t, u in late.items() if t // 2 == 2]
    assert z == [0]
    assert not MODEL.delta_omega(5, 0, 1150.0, np.random.default_rng(0)).any()   # no impulse
    big = np.array([1.05 * LIMIT, 0, 0]), np.array([2e-4, 0, 0])
    far = plan_firings(*big, MODEL, 800.0, THR, altitude_m=30e6)
    near = plan_firings(*big, MODEL, 800.0, THR, altitude_m=1e6)
    assert far[0][1] == THR["max_units"] and THR["max_units"] < near[0][1] <= THR["max_units_perigee"]


def test_gyro_4_breakdown_wobbles_its_momentum_and_torques():
    t0 = MISSION_DAY0_UTC_S + 520 * DAY_S
    sched = GyroSchedule(SC["gyros"], t0, t0 + DAY_S)
    t = t0 + np.arange(0, 36000, 600.0)
    factor, rate = sched.momentum_factor(4, t)
    assert 0.03 < np.ptp(factor) / 2 <= 0.04 and np.abs(rate).max() > 0
    torque = sched.spin_torque(t)
    assert np.abs(torque[:, :2]).max() > 1e-7            # N m: ~0.1 mas/s^2 on x/y
    before = GyroSchedule(SC["gyros"], t0 - 100 * DAY_S, t0 - 99 * DAY_S)
    f0, _ = before.momentum_factor(4, t - 100 * DAY_S)
    assert np.all(f0 == 1.0)


def test_failing_gyro_1_is_emitted_with_its_noise(tmp_path):
    out = tmp_path / "failing"
    start = "1992-07-08"   # mission day 1284: gyro 1 breaking up (seed Fig. 8.8)
    simulate(out, 0.3, 4, start=start, progress=False)
    with AnyReader([out / "raw"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/hipparcos/tm/gyro"]
        ids = {reader.deserialize(raw, c.msgtype).gyro_id for c, _, raw in reader.messages(conns)}
    assert 1 in ids
    with open(out / "truth" / "gyro_orbits.csv") as f:
        g1 = [r for r in csv.DictReader(f) if r["gyro_id"] == "1"]
    assert g1 and all(float(r["nominal_noise_fraction"]) == 0.0 for r in g1)   # all failing


def test_late_mission_run_records_zero_length_z_firings(tmp_path):
    out = tmp_path / "late"
    simulate(out, 0.5, 4, start="1992-03-01", progress=False, overrides={"truth_series": False})
    with open(out / "truth" / "firings.csv") as f:
        rows = list(csv.DictReader(f))
    z = [r for r in rows if int(r["thruster"]) >= 4]
    zero = [r for r in z if int(r["units"]) == 0]
    assert len(zero) > 0.2 * len(z)
    assert all(float(r["dwz_rad_s"]) == 0.0 for r in zero)
    assert min(int(r["units"]) for r in rows if int(r["units"]) > 0) >= THR["min_units_late"]
