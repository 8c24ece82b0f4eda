"""The torque accuracy check's impulsive hits (calibrations/torque/accuracy.py): a published hit
within two frames of a true one is found (its jump error in sigma), a true hit in an orbit with
numbers and nothing near it is missed, a published hit with no true one is false; a true hit in
an orbit without numbers is not counted."""
from types import SimpleNamespace

import numpy as np

from hipcal_ros.blocks import OrbitEvent, TorqueCalibration
from hipcal_ros.calibrations.torque.accuracy import HIT_MATCH_S, compare_hits, hit_figures
from hipcal_ros.mission.constants import OBT_TICK_HZ
from hipcal_ros.sim.truth_reader import HitsTruth, OrbitEventsTruth

APOGEE_UTC = np.array([1000.0, 40000.0, 79000.0, 118000.0])
TRUE_ORBITS = np.array([7, 8, 9, 10])


def calibration(orbit, hits=(), numbers=True):
    t = np.array([h[0] for h in hits], float)
    jump = np.array([h[1] for h in hits], float).reshape(-1)
    return TorqueCalibration(
        stamp_utc_ns=0, orbit=orbit, term=np.array(["x:const"]),
        value_rad_s2=np.array([1e-9 if numbers else np.nan]), sigma_rad_s2=np.array([1e-11]),
        inertia_ratio=np.zeros(6), sigma_inertia_ratio=np.ones(6),
        magnetic_moment_am2=np.zeros(3), eclipse_magnetic_moment_z_am2=np.nan,
        rms_residual_rad_s2=1e-9, n_used=10000, hit_utc_s=t, hit_jump_rad_s=jump,
        sigma_hit_jump_rad_s=np.full(jump.size, 1e-7), revision=0, quality=0)


def setup():
    ticks = (APOGEE_UTC * OBT_TICK_HZ).astype(np.int64)
    truth = SimpleNamespace(
        orbit_events=OrbitEventsTruth(orbit=TRUE_ORBITS, kind=("apogee",) * 4, utc_s=APOGEE_UTC,
                                      obt_ticks=ticks, orbits={}),
        hits=HitsTruth(utc_s=np.array([5000.0, 20000.0, 50000.0, 90000.0]),
                       frame_obt_ticks=np.zeros(4, np.int64),
                       jump_rad_s=np.array([[1e-5, 0, 0], [0, 2e-6, 0], [0, 0, 1e-6], [1e-5, 0, 0]]),
                       kind=("major", "minor", "minor", "major")))
    # the node numbers orbits from 1: its apogees match the truth's by OBT
    events = [OrbitEvent(stamp_utc_ns=0, orbit=k + 1, kind="apogee", utc_s=float(u),
                         obt_ticks=int(t), altitude_m=7e7) for k, (u, t) in enumerate(zip(APOGEE_UTC, ticks))]
    return truth, events


def test_found_missed_false_and_uncounted():
    truth, events = setup()
    cals = [
        # orbit 7: the first hit found 2 s late with a jump 1.5 sigma off; the second missed;
        # a false one
        calibration(1, [(5002.0, [1e-5 + 1.5e-7, 0, 0]), (30000.0, [3e-6, 0, 0])]),
        # orbit 8: a hit 10 s off the true one: too far, so one missed and one false
        calibration(2, [(50010.0, [0, 0, 1e-6])]),
        # orbit 9 without numbers: its true hit is not counted
        calibration(3, numbers=False),
    ]
    h = compare_hits(cals, truth, events)
    assert h["n_true"] == 3
    assert [(i, round(dt, 6)) for i, dt, _ in h["found"]] == [(0, 2.0)]
    assert np.allclose(h["found"][0][2], [1.5, 0.0, 0.0])
    assert h["missed"] == [1, 2]
    assert h["false"] == [(1, 30000.0), (2, 50010.0)]
    fig = hit_figures(h)
    assert {k: fig[k] for k in ("hits_true", "hits_found", "hits_missed", "hits_false")} == {
        "hits_true": 3.0, "hits_found": 1.0, "hits_missed": 2.0, "hits_false": 2.0}
    assert fig["hits_max_time_error_s"] == 2.0 and abs(fig["hits_max_abs_jump_z"] - 1.5) < 1e-9
    assert 2.0 < HIT_MATCH_S < 10.0
