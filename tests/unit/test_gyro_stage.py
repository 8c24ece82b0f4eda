"""The gyro stage on synthetic blocks (tests/helpers/gyro_synth.py's noise model, orbits of 3 h):
per orbit and gyro within 3 sigma of the truth, calibrated rates from the calibration of
orbit N - 2 within their covariance, results independent of how the topics interleave, and
every bad input counted, never a crash."""
import copy
import dataclasses

import numpy as np
import pytest

from hipcal_ros.blocks import AttitudeBlock, GyroBlock, GyroCalibration, OperationsEvent, OrbitEvent
from hipcal_ros.calibrations.gyro.stage import GyroConfig, GyroStage
from hipcal_ros.mission.constants import ARCSEC_RAD, FRAME_TICKS
from hipcal_ros.topics import (
    ATTITUDE,
    GYRO_CALIBRATION,
    GYRO_RATES,
    GYRO_READINGS,
    OPS_EVENTS,
    ORBIT_EVENTS,
)
from tests.helpers.gyro_synth import QUANTUM, TICK0, T, rates, readings

ORBIT_FRAMES = 5000            # ~3 h orbits: short runs see several
N_FRAMES = 4 * ORBIT_FRAMES + 1000
BLOCK = 500
RESPONSE = {1: np.array([1.0, 2e-3, 1e-3]), 2: np.array([-1.5e-3, 0.999, -2e-3]),
            3: np.array([0.48, 0.51, 0.71])}
DRIFT = {1: 0.05 * ARCSEC_RAD, 2: -0.03 * ARCSEC_RAD, 3: 0.02 * ARCSEC_RAD}
SIGMA_A = 0.008 * ARCSEC_RAD
UTC0 = 1.0e9
CONFIG = GyroConfig(overlap_s=900.0, margin_s=120.0, drift_knot_s=0.0)


def _stream(seed=3, n=N_FRAMES, rising=1.0):
    """(topic, block) in receipt order: per 500 frames the attitude, the three gyros; the
    apogees before the data of their orbit. ``rising``: gyro 1's noise grows by this factor
    from one orbit to the next."""
    rng = np.random.default_rng(seed)
    w = rates(n, rng)
    ticks = TICK0 + np.arange(n, dtype=np.int64) * FRAME_TICKS
    counts = {}
    for g in RESPONSE:
        scale = rising ** (np.arange(n) // ORBIT_FRAMES) if g == 1 else None
        y, _ = readings(w, RESPONSE[g], DRIFT[g], SIGMA_A, rng, scale=scale)
        counts[g] = np.round(y * T / QUANTUM).astype(np.int32)
    out = []
    for k in range(0, n, BLOCK):
        sl = slice(k, min(k + BLOCK, n))
        for o in range(1, 6):
            at = o * ORBIT_FRAMES
            if k <= at < k + BLOCK:
                tk = int(ticks[0] + at * FRAME_TICKS)
                out.append((ORBIT_EVENTS, OrbitEvent(
                    stamp_utc_ns=int((UTC0 + at * T) * 1e9), orbit=o, kind="apogee",
                    utc_s=UTC0 + at * T, obt_ticks=tk, altitude_m=3.6e7)))
        mid = ticks[sl] + FRAME_TICKS // 2
        out.append((ATTITUDE, AttitudeBlock(
            stamp_utc_ns=int((UTC0 + k * T) * 1e9), obt_ticks=mid.astype(np.uint64),
            qx=np.zeros(len(mid)), qy=np.zeros(len(mid)), qz=np.zeros(len(mid)),
            qw=np.ones(len(mid)), wx_rad_s=w[sl, 0], wy_rad_s=w[sl, 1], wz_rad_s=w[sl, 2])))
        for g in RESPONSE:
            out.append((GYRO_READINGS, GyroBlock(
                stamp_utc_ns=int((UTC0 + k * T) * 1e9), gyro_id=g, quantum_rad=QUANTUM,
                integration_s=T, obt_ticks=ticks[sl].astype(np.uint64), counts=counts[g][sl])))
    # a second event so the OBT -> UTC map is a line from the start
    out.insert(0, (ORBIT_EVENTS, OrbitEvent(stamp_utc_ns=int(UTC0 * 1e9), orbit=0,
                                            kind="perigee", utc_s=UTC0, obt_ticks=int(ticks[0]),
                                            altitude_m=5e5)))
    return out, w, ticks


def _run(stream, config=CONFIG):
    stage = GyroStage(config)
    out = []
    for topic, block in stream:
        out += stage.on_block(topic, block)
    out += stage.on_end()
    return stage, out


@pytest.fixture(scope="module")
def solved():
    stream, w, ticks = _stream()
    stage, out = _run(stream)
    return dict(stream=stream, w=w, ticks=ticks, stage=stage, out=out)


def test_orbit_calibrations_within_3_sigma(solved):
    cals = [b for t, b in solved["out"] if t == GYRO_CALIBRATION]
    full = [c for c in cals if not c.quality & GyroCalibration.QUALITY_CUT_SHORT]
    assert {(c.orbit, c.gyro_id) for c in full} == {(o, g) for o in (1, 2, 3) for g in RESPONSE}
    from tests.helpers.gyro_synth import effective_noise
    sigma, lag1 = effective_noise(SIGMA_A)
    for c in full:
        err = np.sqrt(np.diag(c.covariance.reshape(4, 4)))
        assert np.all(np.abs(c.response - RESPONSE[c.gyro_id]) < 3 * err[:3]), c
        assert abs(c.drift_rad_s - DRIFT[c.gyro_id]) < 3 * err[3]
        assert abs(c.noise_rad_s / sigma - 1) < 0.05
        assert abs(c.lag1_correlation - lag1) < 0.05
        assert c.n_used > 4000 and c.quality == 0 and c.revision == 0
    assert not solved["stage"].rejected


def test_rates_use_the_calibration_of_two_orbits_before(solved):
    blocks = [b for t, b in solved["out"] if t == GYRO_RATES]
    assert blocks
    orbit_start = TICK0 + np.arange(1, 6) * ORBIT_FRAMES * FRAME_TICKS
    z = []
    for b in blocks:
        orbit = int(np.searchsorted(orbit_start, int(b.obt_ticks[0]), side="right"))
        assert b.calibration_orbit == orbit - 2      # the latest published before orbit starts
        assert np.all(b.obt_ticks[-1] < np.r_[orbit_start, np.inf][orbit])   # never spans two
        k = ((b.obt_ticks.astype(np.int64) - TICK0) // FRAME_TICKS).astype(int)
        d = np.column_stack([b.wx_rad_s, b.wy_rad_s, b.wz_rad_s]) - solved["w"][k]
        cov = b.covariance
        z.append(d / np.sqrt(cov[:, [0, 3, 5]]))
    z = np.concatenate(z)
    # frames of orbits 3, 4 (and the rest): those of orbits 0-1 have no calibration 2 before
    assert len(z) > 2 * ORBIT_FRAMES
    rms = np.sqrt(np.mean(z ** 2, axis=0))
    assert np.all(rms < 1.2) and np.all(rms > 0.5), rms
    st = solved["stage"].status()
    assert st["rate_frames_no_calibration"] > 0
    assert st["last_rate_rms_rad_s"] < 0.05 * ARCSEC_RAD
    assert 0 < st["gyro3.information_share_deg1"] < 1 and st["gyro1.failing"] == "ok"


def test_results_do_not_depend_on_topic_interleaving(solved):
    stream = solved["stream"]
    # the attitude a block late and the orbit events early: other arrival, same data
    att = [s for s in stream if s[0] == ATTITUDE]
    events = [s for s in stream if s[0] == ORBIT_EVENTS]
    gyro = [s for s in stream if s[0] == GYRO_READINGS]
    other = events + gyro[:3 * 4] + [x for i, a in enumerate(att) for x in
                                    [a] + gyro[3 * (i + 4):3 * (i + 5)]]
    _, out = _run(other)

    def key(items):
        return sorted((t, repr(dataclasses.astuple(b))) for t, b in items)
    assert key(out) == key(solved["out"])


def test_bad_inputs_counted_never_a_crash():
    stream, _, ticks = _stream(seed=5, n=2 * ORBIT_FRAMES + 1000)
    bad = []
    for t, b in stream:
        if t == GYRO_READINGS and b.gyro_id == 1 and ORBIT_FRAMES <= (
                int(b.obt_ticks[0]) - TICK0) // FRAME_TICKS < 2 * ORBIT_FRAMES:
            continue                                  # gyro 1: no readings in orbit 1
        if t == GYRO_READINGS and b.gyro_id == 2 and int(b.obt_ticks[0]) == int(ticks[1000]):
            counts = b.counts.copy()
            counts[:5] = 2**31 - 1                    # saturating
            bad.append((t, dataclasses.replace(b, counts=counts)))
            bad.append((t, b.select(slice(10, 20))))  # repeated OBT
            bad.append((t, dataclasses.replace(b.select(slice(0, 4)), gyro_id=9)))  # unknown
            bad.append((t, dataclasses.replace(b.select(slice(0, 4)), quantum_rad=0.0)))
            continue
        if t == GYRO_READINGS and b.gyro_id == 3 and int(b.obt_ticks[0]) == int(ticks[1500]):
            bad.append((t, b.select(np.arange(len(b))[::-1])))   # OBT backwards
            continue
        if t == ATTITUDE and int(b.obt_ticks[0]) // 1 >= int(ticks[6000]) and \
                int(b.obt_ticks[0]) < int(ticks[6500]):
            continue                                   # attitude missing for 500 frames
        bad.append((t, b))
    bad.append((OPS_EVENTS, OperationsEvent(stamp_utc_ns=0, kind="gyro_destorage", utc_s=UTC0,
                                            gyro_id=7, detail="no such gyro")))
    stage, out = _run(bad)
    r = stage.rejected
    for reason in ("counts_saturated", "obt_repeated", "unknown_gyro", "quantum_invalid",
                   "obt_backwards", "attitude_missing", "no_readings"):
        assert r.get(reason, 0) > 0, (reason, r)
    assert r["attitude_missing"] == 500 * 2 and r["counts_saturated"] == 5
    cals = {(b.orbit, b.gyro_id): b for t, b in out if t == GYRO_CALIBRATION}
    assert cals[(1, 1)].quality & GyroCalibration.QUALITY_NO_DATA
    assert not cals[(1, 2)].quality & GyroCalibration.QUALITY_NO_DATA


def test_a_gyro_whose_noise_rises_orbit_after_orbit_is_flagged_failing():
    stream, _, _ = _stream(seed=7, rising=1.3)
    stage, out = _run(stream)
    cals = {(b.orbit, b.gyro_id): b for t, b in out if t == GYRO_CALIBRATION}
    failing = {k for k, c in cals.items() if c.quality & GyroCalibration.QUALITY_FAILING}
    # the trend needs four orbits of noise levels: orbits 3 and 4 of gyro 1, no other
    assert failing == {(3, 1), (4, 1)}, failing
    st = stage.status()
    assert st["gyro1.failing"] == "failing" and st["failing_gyros"] == 1
    assert st["gyro2.failing"] == st["gyro3.failing"] == "ok"
    assert any("gyros flagged failing" in reason for _, reason in stage.check())


def test_rates_kept_per_bin_are_those_computed_afresh(solved):
    """The orbit's rms diagnostic takes each bin's rates kept from their publication
    (``omega_only``): the same numbers as computed afresh; a bin whose readings changed since
    is computed again."""
    stage = copy.deepcopy(solved["stage"])
    g = sorted(stage.rows)[0]
    held = stage.rows[g]["obt"]
    lo, hi = int(held[len(held) // 2]), int(held[-1])
    terms = stage._terms_for(int(stage._orbit_of(np.array([lo]))[0]))
    assert terms
    ticks, rates = stage._rates_for(lo, hi, terms)
    assert len(ticks) > 1000 and stage._bin_memo
    t2, omega = stage._rates_for(lo, hi, terms, omega_only=True)
    assert np.array_equal(t2, ticks) and np.array_equal(omega, rates.omega_rad_s, equal_nan=True)
    stage._bin_memo.clear()
    _, fresh = stage._rates_for(lo, hi, terms, omega_only=True)
    assert np.array_equal(fresh, omega, equal_nan=True)
    k = int(np.searchsorted(held, ticks[500]))
    stage.rows[g]["rate"][k] += 1.0 * ARCSEC_RAD         # a revised reading
    _, revised = stage._rates_for(lo, hi, terms, omega_only=True)
    assert np.all(np.isfinite(revised[500])) and not np.array_equal(revised[500], omega[500])
    assert np.array_equal(np.delete(revised, 500, axis=0), np.delete(omega, 500, axis=0),
                          equal_nan=True)


def test_apogees_without_obt_give_an_empty_orbit_not_one_fit_over_all_that_follows():
    """The 1 230-day solve (issue 24): after the time tags stalled, every apogee came without
    OBT, the stage held each reading that followed and tried one fit over 312 days at the end
    (667 GiB). An orbit whose readings span longer than max_orbit_s goes out empty and is
    counted; the orbits before it are solved as ever."""
    n = 6 * ORBIT_FRAMES
    stream, _, _ = _stream(seed=11, n=n)
    stream = [(t, dataclasses.replace(b, obt_ticks=0)) if t == ORBIT_EVENTS and b.orbit >= 3
              else (t, b) for t, b in stream]
    orbit_s = ORBIT_FRAMES * FRAME_TICKS / 230_400.0
    config = dataclasses.replace(CONFIG, max_orbit_s=2.5 * orbit_s)
    stage, out = _run(stream, config)
    cals = {(c.orbit, c.gyro_id): c for t, c in out if t == GYRO_CALIBRATION}
    assert {o for o, _ in cals} == {0, 1, 2}
    for g in RESPONSE:
        assert cals[(1, g)].quality == 0 and cals[(1, g)].n_used > 4000
        last = cals[(2, g)]           # apogee 2 to the end: four orbits' readings
        assert last.quality & GyroCalibration.QUALITY_NO_DATA
        assert last.n_used == 0 and last.n_rejected == n - 2 * ORBIT_FRAMES
    r = stage.rejected
    assert r["event_without_obt"] == 3
    assert r["orbit_too_long"] == 3 * (n - 2 * ORBIT_FRAMES)
    # the same data with the bound above the window: that orbit is fitted (the bound is the
    # only reason it was not)
    stage, out = _run(stream, dataclasses.replace(config, max_orbit_s=5 * orbit_s))
    cals = {(c.orbit, c.gyro_id): c for t, c in out if t == GYRO_CALIBRATION}
    assert all(cals[(2, g)].n_used > 4 * 4000 for g in RESPONSE)
    assert "orbit_too_long" not in stage.rejected
