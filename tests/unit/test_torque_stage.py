"""The torque stage on one synthetic orbit (tests/helpers/torque_synth.py: rates integrated
from known torques, firings, noise) delivered as the topics deliver it: attitude blocks on
OBT, a 60 s ephemeris, apogees, a clock solution, the thruster node's firings and
calibration. Per orbit every determined
coefficient within 3 sigma of the truth; the same numbers whatever the topics' interleaving;
bad input (too little data, NaN rates, no clock solution, sun-pointing) flagged and counted,
never a crash."""
import dataclasses
import time

import numpy as np
import pytest

from hipcal_ros.blocks import (
    AttitudeBlock,
    ClockSolution,
    EphemerisBlock,
    FiringBlock,
    OperationsEvent,
    OrbitEvent,
    ThrusterCalibration,
    TorqueCalibration,
)
from hipcal_ros.calibrations.torque.fit import TERMS
from hipcal_ros.calibrations.torque.stage import TorqueStage, TorqueStageConfig
from hipcal_ros.mission.constants import DAY_S, FRAME_TICKS, MISSION_DAY0_UTC_S, OBT_TICK_HZ
from hipcal_ros.mission.timescales import tt_s_from_utc_s
from hipcal_ros.sim.orbit import TruthOrbit
from hipcal_ros.sim.scenario import load
from hipcal_ros.topics import (
    ATTITUDE,
    CLOCK_SOLUTION,
    EPHEMERIS,
    OPS_EVENTS,
    ORBIT_EVENTS,
    THRUSTER_CALIBRATION,
    THRUSTER_FIRINGS,
    TORQUE_CALIBRATION,
)
from tests.helpers.torque_synth import FRAME_S, synth_orbit

DAY = 793.0
T0 = MISSION_DAY0_UTC_S + DAY * DAY_S
OBT0_S = 2.0e6                     # OBT of T0 (a clock without drift: the coarse map is exact)
BLOCK = 1000
Q = TorqueCalibration


def ticks_of(utc_s):
    return np.round((np.asarray(utc_s) - T0 + OBT0_S) * OBT_TICK_HZ).astype(np.int64)


@pytest.fixture(scope="module")
def orbit():
    return synth_orbit(seed=1, day=DAY)


def clock_solution(orbit_no, lo_utc, hi_utc):
    """A degree-1 ClockSolution of this clock (TT - OBT at both ends)."""
    obt = np.array([lo_utc, hi_utc]) - T0 + OBT0_S
    offset = tt_s_from_utc_s(np.array([lo_utc, hi_utc])) - obt
    knots = np.array([obt[0], obt[0], obt[1], obt[1]])
    return ClockSolution(
        stamp_utc_ns=int(hi_utc * 1e9), orbit=orbit_no, obt_start_ticks=int(ticks_of(lo_utc)),
        obt_end_ticks=int(ticks_of(hi_utc)), model="bspline", degree=1, knots_obt_s=knots,
        coefficients=offset, coefficient_sigma_s=np.full(2, 1e-6), information_band=np.zeros(0),
        mean_rate=0.0, min_rate=0.0, max_rate=0.0, rms_residual_s=1e-6, n_used=100,
        n_rejected=0, revision=0, break_obt_s=np.zeros(0), break_size_s=np.zeros(0),
        covariance_s2=np.array([1e-12, 0.0, 1e-12]))


def thruster_calibration(orbit_no, gain=np.nan, zero_point=0.7, revision=0):
    """A ThrusterCalibration of one orbit's window (every thruster alike; by default
    undetermined: the synthetic firings follow no thruster model, so the firings' changes
    are the measured ones alone)."""
    six = np.ones(6)
    return ThrusterCalibration(
        stamp_utc_ns=0, first_orbit=orbit_no, last_orbit=orbit_no,
        n_firings=np.full(6, 50, np.uint32), gain_rad_s_per_unit=gain * six,
        sigma_gain_rad_s_per_unit=1e-9 * six, zero_point_units=zero_point * six,
        sigma_zero_point_units=0.05 * six, residual_rad_s=(5e-8 + 0 * gain) * six,
        torque_nm=0.02 * six,
        cross_coupling_plus_z=np.array([-0.028, 0.086]),
        cross_coupling_minus_z=np.array([-0.089, -0.019]), cov_gain_zero_point=np.zeros(6),
        sigma_cross_coupling_plus_z=np.full(2, 1e-3),
        sigma_cross_coupling_minus_z=np.full(2, 1e-3), revision=revision)


def firing_block(s, f_ticks, end_ticks, sigma=2e-9, flags=None):
    """The thruster node's FiringBlock of the firings ``f_ticks``: the change measured as
    the true rates' step across each firing frame, with ``sigma``."""
    # the true change of each firing (the synthetic orbit's), as if measured with ``sigma``
    k = np.searchsorted(ticks_of(s.firing_utc_s), f_ticks)
    dw = s.firing_dw_rad_s[np.clip(k, 0, len(s.firing_dw_rad_s) - 1)].reshape(-1, 3)
    n = f_ticks.size
    return FiringBlock(
        stamp_utc_ns=0, obt_ticks=f_ticks.astype(np.uint64), thruster=np.zeros(n, np.uint8),
        on_time_units=np.full(n, 10, np.uint16), dwx_rad_s=dw[:, 0], dwy_rad_s=dw[:, 1],
        dwz_rad_s=dw[:, 2], sigma_dw_rad_s=np.full((n, 3), sigma),
        predicted_dwx_rad_s=np.zeros(n), predicted_dwy_rad_s=np.zeros(n),
        predicted_dwz_rad_s=np.zeros(n), sigma_predicted_dw_rad_s=np.zeros((n, 3)),
        flags=np.zeros(n, np.uint8) if flags is None else flags.astype(np.uint8),
        obt_end_ticks=int(end_ticks))


def stream(s, *, frames=None, clock=True, nan_at=None, sun_pointing_h=None, sigma=2e-9):
    """(topic, block) as received: per 1000 frames the attitude, its firings and the
    ephemeris ahead of it; apogees around the orbit; the clock solution and the thruster
    calibration at the orbit's end."""
    utc = s.utc_s if frames is None else s.utc_s[:frames]
    w = s.w[:len(utc)].copy()
    if nan_at is not None:
        w[nan_at] = np.nan
    ticks = ticks_of(utc)
    lo, hi = utc[0] - FRAME_S, utc[-1] + FRAME_S
    sc = load()
    eph_t = np.arange(np.floor(lo / 60) * 60 - 600, hi + 660, 60.0)
    pos, vel = TruthOrbit(sc["orbit"], T0 - DAY_S, T0 + 2 * DAY_S,
                          MISSION_DAY0_UTC_S + 219 * DAY_S).state(eph_t)
    # frame start of the firing frame: the synthetic firing acts between two frame middles,
    # at the start of the frame after it
    fire = ticks_of(s.firing_utc_s)
    out = [(ORBIT_EVENTS, OrbitEvent(stamp_utc_ns=int(lo * 1e9), orbit=7, kind="apogee",
                                     utc_s=lo, obt_ticks=int(ticks_of(lo)), altitude_m=7e7))]
    if sun_pointing_h is not None:
        for kind, h in zip(("sun_pointing_start", "sun_pointing_end"), sun_pointing_h):
            out.append((OPS_EVENTS, OperationsEvent(stamp_utc_ns=int(T0 * 1e9), kind=kind,
                                                    utc_s=T0 + h * 3600, gyro_id=0, detail="")))
    e_done = 0
    for k in range(0, len(utc), BLOCK):
        sl = slice(k, min(k + BLOCK, len(utc)))
        e_hi = np.searchsorted(eph_t, utc[sl][-1] + 600)
        if e_hi > e_done:
            e = slice(e_done, e_hi)
            out.append((EPHEMERIS, EphemerisBlock(
                stamp_utc_ns=int(eph_t[e][0] * 1e9), utc_s=eph_t[e], x_m=pos[e, 0],
                y_m=pos[e, 1], z_m=pos[e, 2], vx_m_s=vel[e, 0], vy_m_s=vel[e, 1],
                vz_m_s=vel[e, 2])))
            e_done = e_hi
        out.append((ATTITUDE, AttitudeBlock(
            stamp_utc_ns=int(utc[sl][0] * 1e9), obt_ticks=ticks[sl].astype(np.uint64),
            qx=s.q[sl, 0], qy=s.q[sl, 1], qz=s.q[sl, 2], qw=s.q[sl, 3],
            wx_rad_s=w[sl, 0], wy_rad_s=w[sl, 1], wz_rad_s=w[sl, 2])))
        f = fire[(fire >= ticks[sl][0] - FRAME_TICKS) & (fire < ticks[sl][-1])]
        # the thruster node's blocks end at its windows' ends: the last at the apogee
        end = ticks[sl][-1] if sl.stop < len(utc) else ticks_of(hi)
        out.append((THRUSTER_FIRINGS, firing_block(s, f, end, sigma)))
    out.append((ORBIT_EVENTS, OrbitEvent(stamp_utc_ns=int(hi * 1e9), orbit=8, kind="apogee",
                                         utc_s=hi, obt_ticks=int(ticks_of(hi)), altitude_m=7e7)))
    if clock:
        out.append((CLOCK_SOLUTION, clock_solution(7, lo - 60, hi + 60)))
    out.append((THRUSTER_CALIBRATION, thruster_calibration(7)))
    return out


def run(items, config=None):
    stage = TorqueStage(config or TorqueStageConfig())
    out = []
    for topic, block in items:
        out += stage.on_block(topic, block)
    out += stage.on_end()
    return stage, [b for t, b in out if t == TORQUE_CALIBRATION]


@pytest.fixture(scope="module")
def nominal(orbit):
    t0 = time.process_time()
    stage, cals = run(stream(orbit))
    return stage, cals, time.process_time() - t0


def test_orbit_within_3_sigma_of_truth(orbit, nominal):
    stage, cals, cpu_s = nominal
    assert len(cals) == 1
    c = cals[0]
    assert c.orbit == 7 and c.revision == 0
    assert not c.quality & (Q.QUALITY_NO_DATA | Q.QUALITY_MISSING_INPUT | Q.QUALITY_NAN_RATES)
    assert c.n_used > 10000
    terms = list(c.term)
    assert terms == TERMS
    z = np.array([(c.value_rad_s2[k] - orbit.truth[t]) / c.sigma_rad_s2[k]
                  for k, t in enumerate(terms) if np.isfinite(c.value_rad_s2[k])])
    assert z.size >= len(TERMS) - 2
    assert np.all(np.abs(z) < 3), dict(zip(terms, np.round(z, 2)))
    # the moments the orbit determines, and the tensor's ratios (1 % or 3 sigma)
    assert np.abs(c.magnetic_moment_am2[1:] - orbit.moment_am2[1:]).max() < 0.1
    from hipcal_ros.mission.torques import inertia_ratios
    truth_r = inertia_ratios(orbit.tensor)
    miss = np.abs(c.inertia_ratio - truth_r)
    assert np.all((miss < 0.01 * np.abs(truth_r)) | (miss < 3 * c.sigma_inertia_ratio))
    st = stage.status()
    assert st["calibrations_published"] == 1 and st["orbits_coarse_time"] == 0
    assert st["orbits_sun_pointing"] == 0
    assert st["orbits_undetermined"] == int(bool(c.quality & Q.QUALITY_UNDETERMINED))
    assert 0 < st["last_rms_residual_rad_s2"] < stage.config.diag_max_rms_residual_rad_s2
    assert np.isfinite(st["last_condition_number"])
    assert stage.check() == []
    print(f"torque stage: {len(orbit.utc_s)} frames, {cpu_s:.2f} s CPU for the orbit "
          f"(solve {st['solve_cpu_s_per_orbit']:.2f} s)")


def test_interleaving_does_not_change_the_numbers(orbit, nominal):
    """Clock solution first, ephemeris all ahead, firings after their attitude: same message."""
    items = stream(orbit)
    clock = [i for i in items if i[0] == CLOCK_SOLUTION]
    eph = [i for i in items if i[0] == EPHEMERIS]
    att = [i for i in items if i[0] == ATTITUDE]
    fire = [i for i in items if i[0] in (THRUSTER_FIRINGS, THRUSTER_CALIBRATION)]
    ev = [i for i in items if i[0] == ORBIT_EVENTS]
    _, cals = run(clock + eph + ev[:1] + att + fire + ev[1:])
    a, b = nominal[1][0], cals[0]
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) and x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert np.all(x == y), f.name


def test_missing_clock_solution_uses_the_orbit_events_and_flags_it(orbit, nominal):
    stage, cals = run(stream(orbit, clock=False))
    c = cals[0]
    assert c.quality & Q.QUALITY_MISSING_INPUT
    assert stage.rejected["no_clock_solution"] == 1
    assert stage.status()["orbits_coarse_time"] == 1
    # this clock has no drift: the coarse map is good to the tick, the numbers the same
    ref = nominal[1][0]
    ok = np.isfinite(ref.value_rad_s2)
    assert np.allclose(c.value_rad_s2[ok], ref.value_rad_s2[ok], rtol=0,
                       atol=0.1 * np.nanmin(ref.sigma_rad_s2))


def test_rates_with_nan_are_dropped_and_flagged(orbit):
    stage, cals = run(stream(orbit, nan_at=np.arange(5000, 5040)))
    c = cals[0]
    assert c.quality & Q.QUALITY_NAN_RATES and not c.quality & Q.QUALITY_NO_DATA
    assert stage.rejected["nan_rates"] == 40
    assert np.isfinite(c.value_rad_s2).sum() >= len(TERMS) - 2


def test_orbit_with_too_little_data_publishes_no_numbers_and_says_why(orbit):
    stage, cals = run(stream(orbit, frames=1500))
    c = cals[0]
    assert c.quality & Q.QUALITY_FEW_SAMPLES and c.quality & Q.QUALITY_NO_DATA
    assert np.all(np.isnan(c.value_rad_s2)) and np.all(np.isnan(c.inertia_ratio))
    assert c.n_used == 0
    assert stage.rejected["too_little_data"] == 1
    assert stage.status()["orbits_without_numbers"] == 1


def test_sun_pointing_is_flagged(orbit):
    stage, cals = run(stream(orbit, sun_pointing_h=(2.0, 3.0)))
    assert cals[0].quality & Q.QUALITY_SUN_POINTING
    assert stage.status()["orbits_sun_pointing"] == 1


HIT_RAD_S = np.array([2.0, -1.0, 0.0]) * 4.84813681109536e-06     # 2.24"/s


@pytest.fixture(scope="module")
def hit_orbit():
    return synth_orbit(seed=1, day=DAY, hit_at_h=5.0, hit_rad_s=HIT_RAD_S)


@pytest.fixture(scope="module")
def hit_nominal(hit_orbit):
    return run(stream(hit_orbit))


def test_an_impulsive_hit_is_cut_and_reported_with_its_time_and_size(hit_orbit, hit_nominal):
    """Seed 8.6: a 2"/s hit by an external object in the orbit: found, cut from the fit
    (every determined term still within 3 sigma), counted, and its time and size on the
    stage's status (/diagnostics)."""
    from hipcal_ros.mission.constants import ARCSEC_RAD
    jump = HIT_RAD_S
    s = hit_orbit
    stage, cals = hit_nominal
    st = stage.status()
    assert st["hits_found"] == 1 and st["last_hit_orbit"] == 7
    assert abs(st["last_hit_utc_s"] - (T0 + 5.0 * 3600)) < 2 * FRAME_S
    assert abs(st["last_hit_rad_s"] - np.linalg.norm(jump)) < 3 * st["last_hit_sigma_rad_s"]
    c = cals[0]
    # and as an event in the orbit's calibration: its time, its jump per axis with errors
    assert c.hit_utc_s.shape == (1,) and abs(c.hit_utc_s[0] - (T0 + 5.0 * 3600)) < 2 * FRAME_S
    assert c.hit_jump_rad_s.shape == c.sigma_hit_jump_rad_s.shape == (3,)
    assert np.all(np.abs(c.hit_jump_rad_s - jump) < 3 * c.sigma_hit_jump_rad_s + 1e-3 * ARCSEC_RAD)
    z = np.array([(c.value_rad_s2[k] - s.truth[t]) / c.sigma_rad_s2[k]
                  for k, t in enumerate(c.term) if np.isfinite(c.value_rad_s2[k])])
    assert z.size >= len(TERMS) - 2 and np.all(np.abs(z) < 3), z


def test_the_hit_search_settings_are_the_stages_options(hit_orbit, hit_nominal):
    """The HitScan the stage uses comes from its options (ROS parameters, params file), not
    the dataclass's defaults: search off, no hit (the zone's frames back in the fit); a
    floor above the hit's 2.24"/s rejects it; the rest reach the search as given."""
    from hipcal_ros.calibrations.torque.hits import HitScan
    from hipcal_ros.calibrations.torque.stage import hit_scan_of
    from hipcal_ros.estimators.base import config_from
    assert hit_scan_of(TorqueStageConfig()) == HitScan()       # the defaults the same
    given = config_from(TorqueStageConfig, {"hit_knot_s": 30.0, "hit_min_sigma": 9.0,
                                            "hit_false_alarms": 0.1, "hit_quiet_margin_s": 240.0,
                                            "hit_zone_frames": 56})
    scan = TorqueStage(given).hit_scan
    assert (scan.knot_s, scan.min_sigma, scan.false_alarms, scan.quiet_margin_s,
            scan.zone_frames) == (30.0, 9.0, 0.1, 240.0, 56)
    _, (found,) = hit_nominal
    assert found.hit_utc_s.size == 1
    for options in ({"hit_search": False}, {"hit_min_jump_rad_s": 3.0 * 4.84813681109536e-06}):
        stage, (cal,) = run(stream(hit_orbit), config_from(TorqueStageConfig, options))
        assert stage.status()["hits_found"] == 0 and cal.hit_utc_s.size == 0, options
        assert cal.hit_jump_rad_s.size == 0 and np.isfinite(cal.value_rad_s2).any()
        assert cal.n_used > found.n_used            # the hit's zone is not cut
    with pytest.raises(ValueError, match="hit_knot_s"):
        config_from(TorqueStageConfig, {"hit_knot_s": 0.0})


def test_firings_alone_without_attitude_or_garbage_never_crash():
    stage = TorqueStage(TorqueStageConfig())
    out = stage.on_block(ORBIT_EVENTS, OrbitEvent(stamp_utc_ns=0, orbit=3, kind="apogee",
                                                  utc_s=1e9, obt_ticks=0, altitude_m=7e7))
    out += stage.on_block(THRUSTER_FIRINGS, FiringBlock(
        stamp_utc_ns=0, obt_ticks=np.array([5, 5, 9], np.uint64),
        thruster=np.array([0, 0, 255], np.uint8), on_time_units=np.ones(3, np.uint16),
        dwx_rad_s=np.zeros(3), dwy_rad_s=np.zeros(3), dwz_rad_s=np.zeros(3),
        sigma_dw_rad_s=np.zeros((3, 3)), predicted_dwx_rad_s=np.zeros(3),
        predicted_dwy_rad_s=np.zeros(3), predicted_dwz_rad_s=np.zeros(3),
        sigma_predicted_dw_rad_s=np.zeros((3, 3)), flags=np.zeros(3, np.uint8),
        obt_end_ticks=10))
    out += stage.on_block(THRUSTER_CALIBRATION, thruster_calibration(3))
    out += stage.on_end()
    assert out == [] and stage.rejected["event_without_obt"] == 1


def test_a_destorage_run_gives_the_gyro_offsets_and_the_orbit_mean_constants():
    """Section 8.6 through the stage: a GyroDestorage (instant spins here) whose gyro runs
    1 h of the orbit: its x and y offsets (x:gyro4, y:gyro4) within 3 sigma of the rotor's
    -w x h / I, the published constants the orbit's mean (nominal + share x offset)."""
    from hipcal_ros.blocks import GyroDestorage
    from hipcal_ros.topics import GYRO_DESTORAGE
    s = synth_orbit(seed=2, day=DAY, gyro_interval_h=(2.0, 3.0))
    on, off = ticks_of(T0 + 2.0 * 3600), ticks_of(T0 + 3.0 * 3600)
    items = stream(s)
    items.insert(1, (GYRO_DESTORAGE, GyroDestorage(
        stamp_utc_ns=int(T0 * 1e9), gyro_id=4, spin_up_start_obt_ticks=int(on),
        spin_up_end_obt_ticks=int(on), spin_down_start_obt_ticks=int(off),
        spin_down_end_obt_ticks=int(off), sigma_s=0.1)))
    _, cals = run(items)
    c = cals[0]
    terms = list(c.term)
    assert terms[-2:] == ["x:gyro4", "y:gyro4"] and c.quality & Q.QUALITY_NO_DATA == 0
    # -w x h / I with the true mean w_z while it runs (the helper's uses the nominal spin)
    inside = (s.utc_s >= T0 + 2.0 * 3600) & (s.utc_s <= T0 + 3.0 * 3600)
    wz = s.w_true[inside, 2].mean()
    h = (-0.011540, 0.006966)                    # synth_orbit's default rotor momentum
    expect = np.array([wz * h[1] / s.tensor[0, 0], -wz * h[0] / s.tensor[1, 1]])
    span = s.utc_s[-1] - s.utc_s[0]
    for k, axis in enumerate("xy"):
        j = terms.index(f"{axis}:gyro4")
        assert abs(c.value_rad_s2[j] - expect[k]) < 3 * c.sigma_rad_s2[j], axis
        j = terms.index(f"{axis}:const")
        mean = s.truth[f"{axis}:const"] + 3600.0 / span * expect[k]
        assert abs(c.value_rad_s2[j] - mean) < 3 * c.sigma_rad_s2[j], axis


@pytest.mark.parametrize("hours", [(2.0, 3.0), (7.0, 30.0)])
def test_a_gyro_switched_on_by_the_operations_reports_gives_its_offsets(hours):
    """Section 8.6 from the operations reports: gyro 4 switched on (``gyro_on``) and off
    (``gyro_off``) inside the orbit, or switched on and still running at its end: the run
    (clipped to the orbit) gets the x and y offsets (x:gyro4, y:gyro4) within 3 sigma of
    the rotor's -w x h / I, the constants the orbit's mean; without the reports the step of
    the constants is not modelled and no offset is published."""
    s = synth_orbit(seed=2, day=DAY, gyro_interval_h=hours)
    items = stream(s)
    for kind, h in zip(("gyro_on", "gyro_off"), hours):
        items.insert(1, (OPS_EVENTS, OperationsEvent(stamp_utc_ns=int(T0 * 1e9), kind=kind,
                                                     utc_s=T0 + h * 3600, gyro_id=4,
                                                     detail="")))
    c = run(items)[1][0]
    terms = list(c.term)
    assert terms[-2:] == ["x:gyro4", "y:gyro4"] and c.quality & Q.QUALITY_NO_DATA == 0
    end = min(T0 + hours[1] * 3600, s.utc_s[-1])
    inside = (s.utc_s >= T0 + hours[0] * 3600) & (s.utc_s <= end)
    wz = s.w_true[inside, 2].mean()
    h = (-0.011540, 0.006966)                    # synth_orbit's default rotor momentum
    expect = np.array([wz * h[1] / s.tensor[0, 0], -wz * h[0] / s.tensor[1, 1]])
    share = (end - (T0 + hours[0] * 3600)) / (s.utc_s[-1] - s.utc_s[0])
    for k, axis in enumerate("xy"):
        j = terms.index(f"{axis}:gyro4")
        assert abs(c.value_rad_s2[j] - expect[k]) < 3 * c.sigma_rad_s2[j], axis
        j = terms.index(f"{axis}:const")
        mean = s.truth[f"{axis}:const"] + share * expect[k]
        assert abs(c.value_rad_s2[j] - mean) < 3 * c.sigma_rad_s2[j], axis
    plain = run(stream(s))[1][0]
    assert list(plain.term) == TERMS


def test_switched_runs_clip_to_the_orbit_and_join_a_replacement():
    stage = TorqueStage(TorqueStageConfig())
    for utc, gid, kind in ((100.0, 4, "gyro_on"), (300.0, 4, "gyro_off"), (10.0, 3, "gyro_on"),
                           (500.0, 3, "gyro_off"), (500.0, 5, "gyro_on"), (50.0, 2, "gyro_on")):
        stage.on_block(OPS_EVENTS, OperationsEvent(stamp_utc_ns=0, kind=kind, utc_s=utc,
                                                   gyro_id=gid, detail=""))
    # gyro 2 on through the orbit: in the constants; gyro 3 replaced by gyro 5 at 500 s:
    # gyro 5's run alone (the two would sum to the constant)
    assert stage.switched_runs(80.0, 900.0) == [(4, 100.0, 300.0), (5, 500.0, 900.0)]
    assert stage.switched_runs(200.0, 400.0) == [(4, 200.0, 300.0)]
    assert stage.switched_runs(600.0, 900.0) == []


def test_a_revised_clock_solution_re_solves_the_orbit(orbit, nominal):
    """A clock solution revised by 20 ms moves the frames' UTC (the spin phase by ~0.1 mas):
    the orbit is re-solved and published as revision 1 only if its numbers changed; the same
    revision again changes nothing (counted stale)."""
    items = stream(orbit)
    stage, cals = run(items)
    old = [b for t, b in items if t == CLOCK_SOLUTION][0]
    revised = dataclasses.replace(old, revision=1, coefficients=old.coefficients + 0.02)
    out = stage.on_block(CLOCK_SOLUTION, revised)
    cal = [b for t, b in out if t == TORQUE_CALIBRATION]
    assert len(cal) == 1 and cal[0].orbit == 7 and cal[0].revision == 1
    assert not np.array_equal(cal[0].value_rad_s2, cals[0].value_rad_s2)
    assert stage.on_block(CLOCK_SOLUTION, revised) == [] and stage.join.stale == 1
    assert stage.status()["revisions"] == 1


def test_firing_steps_weigh_measured_and_predicted():
    from hipcal_ros.calibrations.torque.stage import firing_steps
    m = np.array([[1.0, 2.0, 3.0], [1.0, 0.0, 0.0]])
    sm = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])          # second: not measured
    p = np.array([[3.0, 2.0, np.nan], [5.0, 6.0, 7.0]])
    sp = np.array([[1.0, 2.0, 1.0], [2.0, 2.0, 2.0]])
    step, sigma = firing_steps(m, sm, p, sp)
    assert np.allclose(step[0], [2.0, 2.0, 3.0]) and np.allclose(step[1], [5.0, 6.0, 7.0])
    assert np.allclose(sigma[0], [np.sqrt(0.5), np.sqrt(0.8), 1.0]) and np.allclose(sigma[1], 2)
    step, sigma = firing_steps(m[1:], sm[1:], np.full((1, 3), np.nan), sp[1:])
    assert np.all(np.isnan(step)) and np.all(np.isnan(sigma))


@pytest.fixture(scope="module")
def joined(orbit):
    """The orbit with every firing modelled by its change (join_sigma_rad_s above the
    measured changes' 2e-9 rad/s)."""
    config = TorqueStageConfig(join_sigma_rad_s=1e-8)
    return run(stream(orbit), config)


def test_firings_modelled_by_their_changes_keep_the_frames_beside_them(orbit, nominal, joined):
    """With the thruster node's per-firing changes the derivative runs on across a firing
    (seed 8.4: "attitude modelling across thruster firings"): ~30 more frames per firing
    are used, every determined term still within 3 sigma, the errors no larger."""
    ref, c = nominal[1][0], joined[1][0]
    n_firings = orbit.firing_utc_s.size
    assert c.n_used > ref.n_used + 15 * n_firings, (c.n_used, ref.n_used, n_firings)
    z = np.array([(c.value_rad_s2[k] - orbit.truth[t]) / c.sigma_rad_s2[k]
                  for k, t in enumerate(c.term) if np.isfinite(c.value_rad_s2[k])])
    assert z.size >= len(TERMS) - 2 and np.all(np.abs(z) < 3), z
    both = np.isfinite(c.sigma_rad_s2) & np.isfinite(ref.sigma_rad_s2)
    assert np.median(c.sigma_rad_s2[both] / ref.sigma_rad_s2[both]) < 1.0


def test_frames_flagged_unusable_are_cut_even_when_their_change_is_known(orbit, joined):
    items = stream(orbit)
    flagged = []
    for topic, block in items:
        if topic == THRUSTER_FIRINGS:
            block = dataclasses.replace(block, flags=np.full(len(block), FiringBlock.FLAG_UNUSABLE,
                                                               np.uint8))
        flagged.append((topic, block))
    _, cals = run(flagged, TorqueStageConfig(join_sigma_rad_s=1e-8))
    ref = run(stream(orbit))[1][0]
    assert cals[0].n_used == ref.n_used < joined[1][0].n_used


def test_a_revised_thruster_calibration_re_solves_the_orbits_that_used_it(orbit):
    """Firings measured badly (sigma 1e-7) are modelled mostly by the orbit's thruster
    calibration: its revision (another zero point) re-solves the orbit (revision 1); a
    revision of a calibration no orbit took is not; the same revision again is stale."""
    items = stream(orbit, sigma=1e-7)
    items = [(t, thruster_calibration(7, gain=1e-6)) if t == THRUSTER_CALIBRATION else (t, b)
             for t, b in items]
    stage, cals = run(items, TorqueStageConfig(join_sigma_rad_s=1e-6))
    assert len(cals) == 1
    other = stage.on_block(THRUSTER_CALIBRATION, thruster_calibration(9))
    other += stage.on_block(THRUSTER_CALIBRATION, thruster_calibration(9, revision=1))
    assert [b for t, b in other if t == TORQUE_CALIBRATION] == []
    revised = thruster_calibration(7, gain=1e-6, zero_point=0.9, revision=1)
    out = [b for t, b in stage.on_block(THRUSTER_CALIBRATION, revised) if t == TORQUE_CALIBRATION]
    assert len(out) == 1 and out[0].orbit == 7 and out[0].revision == 1
    assert not np.array_equal(out[0].value_rad_s2, cals[0].value_rad_s2, equal_nan=True)
    assert stage.on_block(THRUSTER_CALIBRATION, revised) == []


def test_an_orbit_waits_for_the_thruster_node():
    """The thruster node's inputs hold an orbit until they have passed it: the firings by
    their blocks' ``obt_end_ticks`` (the attitude far ahead is no reason: the thruster node
    publishes an orbit's firings only once its window closes), the calibrations once the
    window ending with the next orbit has come (a gas-tank change may end two windows in
    one orbit)."""
    s = synth_orbit(seed=1, day=DAY, hours=6.0)
    items = stream(s)
    thr = [i for i in items if i[0] in (THRUSTER_FIRINGS, THRUSTER_CALIBRATION)]
    rest = [i for i in items if i[0] not in (THRUSTER_FIRINGS, THRUSTER_CALIBRATION)]
    stage = TorqueStage(TorqueStageConfig())
    out = []
    for topic, block in rest:
        out += stage.on_block(topic, block)
    far = ticks_of(s.utc_s[-1]) + int(40000 * OBT_TICK_HZ)
    out += stage.on_block(ATTITUDE, AttitudeBlock(
        stamp_utc_ns=0, obt_ticks=np.array([far], np.uint64), qx=np.zeros(1), qy=np.zeros(1),
        qz=np.zeros(1), qw=np.ones(1), wx_rad_s=np.zeros(1), wy_rad_s=np.zeros(1),
        wz_rad_s=np.zeros(1)))
    wm = stage.watermarks
    assert wm["thrusters"] == -np.inf and wm["thruster_cal"] == -np.inf
    end = stage.apogees[8] + stage.config.margin_s * OBT_TICK_HZ
    for topic, block in thr:
        out += stage.on_block(topic, block)
    assert wm["thrusters"] >= end and wm["thruster_cal"] < end
    out += stage.on_block(THRUSTER_CALIBRATION, thruster_calibration(8))
    assert wm["thruster_cal"] >= end
    assert [b for t, b in out if t == TORQUE_CALIBRATION] == []     # the clock, gyro hold it
    # (orbit 8: the one frame far on, no numbers)
    assert [b.orbit for t, b in stage.on_end() if t == TORQUE_CALIBRATION][:1] == [7]


def test_an_orbit_whose_frames_outrun_max_orbit_s_goes_out_empty(orbit):
    """Apogees without OBT (the time tags stalled, the 1 230-day solve of issue 24) leave one
    window holding all that follows; past max_orbit_s it is neither timed nor fitted, and its
    frames are counted."""
    items = [(t, dataclasses.replace(b, obt_ticks=0)) if t == ORBIT_EVENTS and b.orbit == 8
             else (t, b) for t, b in stream(orbit)]
    stage, cals = run(items, TorqueStageConfig(max_orbit_s=0.5 * (orbit.utc_s[-1] - orbit.utc_s[0])))
    c, = cals
    assert c.orbit == 7 and c.n_used == 0 and c.quality & Q.QUALITY_NO_DATA
    assert np.all(np.isnan(c.value_rad_s2))
    assert stage.rejected["orbit_too_long"] == len(orbit.utc_s)
    assert stage.rejected["event_without_obt"] == 1 and "too_little_data" not in stage.rejected
    assert stage.status()["orbits_without_numbers"] == 1
