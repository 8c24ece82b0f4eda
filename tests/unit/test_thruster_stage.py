"""The thruster stage (issue 21) on synthetic rates and firings (tests/helpers/thruster_synthetic):
rolling windows stepped per orbit, bad input flagged and counted, de-storages as artificial
firings (a revised one re-solves the windows it touches), gas-tank cuts, the order of arrival
irrelevant, memory bounded."""
import dataclasses

import numpy as np
import pytest

from helpers.thruster_synthetic import GAIN, MINUS_Z, PLUS_Z, ZERO_POINT, scenario
from hipcal_ros.blocks import (
    AttitudeBlock,
    FiringBlock,
    OperationsEvent,
    OrbitEvent,
    ThrusterBlock,
    ThrusterCalibration,
)
from hipcal_ros.calibrations.thruster.stage import ThrusterConfig, ThrusterStage
from hipcal_ros.mission.constants import OBT_TICK_HZ
from hipcal_ros.topics import (
    ATTITUDE,
    GYRO_DESTORAGE,
    OPS_EVENTS,
    ORBIT_EVENTS,
    THRUSTER_CALIBRATION,
    THRUSTER_FIRINGS,
    THRUSTER_FIRINGS_RAW,
)

ORBIT_S = 38_400.0
UTC0 = 668_000_000.0


def utc_of(ticks, t0):
    return UTC0 + (np.asarray(ticks, float) - t0) / OBT_TICK_HZ


def feed(data, orbits_every_s=ORBIT_S, block_s=3600.0, extra=(), tank_change_s=None, seed=None):
    """The inputs of a scenario as stage blocks, each input in data order, topics interleaved
    by data time (or shuffled across topics with ``seed``, each topic's own order kept)."""
    ticks, rates = data["ticks"], data["rates"]
    t0 = int(ticks[0])
    items = []
    step = int(block_s * OBT_TICK_HZ)
    for lo in range(t0, int(ticks[-1]) + 1, step):
        s = (ticks >= lo) & (ticks < lo + step)
        items.append((float(ticks[s][-1]), ATTITUDE, AttitudeBlock(
            stamp_utc_ns=0, obt_ticks=ticks[s].astype(np.uint64), qx=np.zeros(s.sum()),
            qy=np.zeros(s.sum()), qz=np.zeros(s.sum()), qw=np.ones(s.sum()),
            wx_rad_s=rates[s, 0], wy_rad_s=rates[s, 1], wz_rad_s=rates[s, 2])))
        f = (data["firing_ticks"] >= lo) & (data["firing_ticks"] < lo + step)
        items.append((float(lo + step - 1), THRUSTER_FIRINGS_RAW, ThrusterBlock(
            stamp_utc_ns=0, obt_ticks=data["firing_ticks"][f].astype(np.uint64),
            thruster=data["thruster"][f].astype(np.uint8),
            on_time_units=data["units"][f].astype(np.uint16))))
    orbit = 10
    for obt in np.arange(t0 + 3000 * OBT_TICK_HZ, ticks[-1] + ORBIT_S * OBT_TICK_HZ,
                         orbits_every_s * OBT_TICK_HZ):
        items.append((float(obt), ORBIT_EVENTS, OrbitEvent(
            stamp_utc_ns=0, orbit=orbit, kind="apogee", utc_s=float(utc_of(obt, t0)),
            obt_ticks=int(obt), altitude_m=3.6e7)))
        orbit += 1
    if tank_change_s is not None:
        at = t0 + tank_change_s * OBT_TICK_HZ
        items.append((float(at), OPS_EVENTS, OperationsEvent(
            stamp_utc_ns=0, kind="gas_tank_change", utc_s=float(utc_of(at, t0)), gyro_id=0,
            detail="")))
    items.append((float(ticks[-1]), OPS_EVENTS, OperationsEvent(
        stamp_utc_ns=0, kind="sun_pointing_end", utc_s=float(utc_of(ticks[-1], t0)),
        gyro_id=0, detail="")))
    items += list(extra)
    items.sort(key=lambda x: x[0])
    if seed is not None:   # shuffle topics against each other, keep each topic's order
        rng = np.random.default_rng(seed)
        by_topic = {}
        for it in items:
            by_topic.setdefault(it[1], []).append(it)
        order = rng.permutation(np.concatenate([[k] * len(v) for k, v in enumerate(
            by_topic.values())]))
        queues = [list(v) for v in by_topic.values()]
        items = [queues[k].pop(0) for k in order]
    return [(topic, block) for _, topic, block in items]


def run(blocks, config=None, absent=(GYRO_DESTORAGE,)):
    rejected = {}
    stage = ThrusterStage(config or ThrusterConfig(),
                          report=lambda r, d, n: rejected.__setitem__(r, rejected.get(r, 0) + n))
    for topic in absent:
        stage.input_absent(topic)
    out = []
    for topic, block in blocks:
        out += stage.on_block(topic, block)
    out += stage.on_end()
    cals = [b for t, b in out if t == THRUSTER_CALIBRATION]
    fires = [b for t, b in out if t == THRUSTER_FIRINGS]
    return stage, cals, fires, rejected


@pytest.fixture(scope="module")
def two_days():
    return scenario(days=2.0, seed=3)


@pytest.fixture(scope="module")
def solved(two_days):
    return run(feed(two_days), ThrusterConfig(window_orbits=3))


def test_windows_per_orbit_recover_the_model_within_their_errors(solved):
    stage, cals, fires, rejected = solved
    assert len(cals) >= 3 and all(isinstance(c, ThrusterCalibration) for c in cals)
    assert [c.last_orbit for c in cals] == sorted({c.last_orbit for c in cals})
    full = [c for c in cals if c.last_orbit - c.first_orbit + 1 == 3]
    assert full and all(c.quality == 0 for c in full)
    assert all(c.quality & ThrusterCalibration.QUALITY_CUT_SHORT for c in cals
               if c.last_orbit - c.first_orbit + 1 < 3)
    for c in full:
        dz = (c.zero_point_units - ZERO_POINT) / c.sigma_zero_point_units
        dg = (c.gain_rad_s_per_unit - GAIN) / c.sigma_gain_rad_s_per_unit
        assert np.all(np.abs(dz) < 4) and np.all(np.abs(dg) < 4), (dz, dg)
        assert np.all(np.abs(c.zero_point_units - ZERO_POINT) < 0.1)
        assert np.all(np.abs(c.gain_rad_s_per_unit / GAIN - 1) < 0.01)
        assert np.all(np.abs(c.cross_coupling_plus_z - PLUS_Z) < 0.01)
        assert np.all(np.abs(c.cross_coupling_minus_z - MINUS_Z) < 0.01)
        assert np.all(c.torque_nm > 0) and np.all(c.n_firings >= 6)
    assert not rejected, rejected


def test_firings_published_once_with_measured_and_predicted_changes(solved, two_days):
    stage, cals, fires, _ = solved
    assert all(isinstance(f, FiringBlock) for f in fires)
    ticks = np.concatenate([f.obt_ticks for f in fires]).astype(np.int64)
    assert np.all(np.diff(ticks) > 0)                       # each frame once, in order
    assert set(ticks) <= set(two_days["firing_ticks"].tolist())
    dw = np.column_stack([np.concatenate([f.dwx_rad_s for f in fires]),
                          np.concatenate([f.dwy_rad_s for f in fires]),
                          np.concatenate([f.dwz_rad_s for f in fires])])
    pred = np.column_stack([np.concatenate([f.predicted_dwx_rad_s for f in fires]),
                            np.concatenate([f.predicted_dwy_rad_s for f in fires]),
                            np.concatenate([f.predicted_dwz_rad_s for f in fires])])
    sig = np.concatenate([f.sigma_dw_rad_s for f in fires])
    k = np.searchsorted(two_days["firing_ticks"], ticks)
    true = two_days["dw"][k]
    ok = np.all(np.isfinite(dw), axis=1)
    assert ok.mean() > 0.95
    z = (dw[ok] - true[ok]) / sig[ok]
    assert 0.5 < np.sqrt(np.mean(z**2)) < 1.5
    # the prediction is the model without the firing's own noise: within the noise
    assert np.sqrt(np.nanmean((pred[ok] - dw[ok])**2)) < 2.5 * 4.85e-8
    s = stage.status()
    assert 0 < s["prediction_rms_rad_s"] < 2.5 * 4.85e-8 and 0.5 < s["prediction_z"] < 2.0
    assert not stage.check()


def test_arrival_order_does_not_matter(two_days, solved):
    _, cals, fires, _ = solved
    _, cals2, fires2, _ = run(feed(two_days, seed=7), ThrusterConfig(window_orbits=3))
    assert len(cals) == len(cals2)
    for a, b in zip(cals, cals2):
        for f in dataclasses.fields(a):
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name))
    np.testing.assert_array_equal(np.concatenate([f.dwz_rad_s for f in fires]),
                                  np.concatenate([f.dwz_rad_s for f in fires2]))
