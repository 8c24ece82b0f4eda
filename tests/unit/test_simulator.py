"""The mission simulator against the seed's numbers (chapter 8), read back from the bag it
wrote (rosbags) and the truth beside it."""
import csv
import glob

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from hipcal_ros.mission.constants import ARCSEC_RAD, C_LIGHT_M_S, FRAME_TICKS, MAS_RAD, OBT_TICK_HZ
from hipcal_ros.mission.geometry import quat_to_matrix, station_gcrs_m
from hipcal_ros.mission.orbit import exposure_factor
from hipcal_ros.mission.stations import STATIONS
from hipcal_ros.mission.torques import harmonic_basis
from hipcal_ros.sim.attitude import solar_coefficients
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.scenario import load

DAYS = 2.0
SEED = 7


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "run"
    overrides = {"ground": {"lockin_events": [{"station": "PER", "pass": 0, "seconds": 1}]}}
    summary = simulate(out, DAYS, SEED, overrides=overrides, progress=False)
    return out, summary


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def series(out, *names):
    files = sorted(glob.glob(str(out / "truth" / "series" / "*.npz")))
    data = [np.load(f) for f in files]
    return {n: np.concatenate([d[n] for d in data]) for n in names}


def bag_messages(out, topic):
    with AnyReader([out / "raw"]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]


def test_bag_reads_with_rosbags_and_holds_every_raw_topic(run):
    out, summary = run
    with AnyReader([out / "raw"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == summary["messages"]
    assert all(counts[t] > 0 for t in counts if t != "/hipparcos/ops/events")


def test_orbit_period_heights_and_eclipses(run):
    out, _ = run
    orbits = rows(out / "truth" / "orbits.csv")
    periods = np.array([float(o["period_s"]) for o in orbits])
    # seed: 10.650 h (38340 s) at the start, 38327 s near day 1030; the run is at day ~793
    assert np.all((periods > 38327.0) & (periods < 38343.0))
    assert abs(9 * periods.mean() / 86400 - 4.0) < 0.01        # seed: 9 orbits ~ 4 days
    numbers = [int(o["orbit"]) for o in orbits]
    assert numbers == list(range(numbers[0], numbers[0] + len(numbers)))
    eph = bag_messages(out, "/hipparcos/orbit/ephemeris")
    r = np.concatenate([np.stack([m.x_m, m.y_m, m.z_m], 1) for m in eph])
    heights_km = (np.linalg.norm(r, axis=1) - 6378137.0) / 1e3
    assert 440 < heights_km.min() < 620 and 35_600 < heights_km.max() < 36_200  # design: 526 / 35 900 km
    for o in orbits:  # eq. 8.1 and eclipse lengths (seed: up to ~100 min)
        eclipse = float(o["eclipse_s"])
        assert 0 <= eclipse <= 6000
        assert float(o["exposure_factor"]) == pytest.approx(
            exposure_factor(float(o["period_s"]), eclipse, float(o["sun_distance_au"])), rel=1e-5)
    eclipses = rows(out / "truth" / "eclipses.csv")
    assert eclipses and all(600 < float(e["duration_s"]) < 6000 for e in eclipses)


def test_clock_drift_per_orbit_as_the_seed_reports(run):
    out, _ = run
    s = series(out, "clock_utc_s", "clock_rate", "clock_utc_minus_obt_s")
    for o in rows(out / "truth" / "orbits.csv"):
        a, b = float(o["apogee_utc_s"]), float(o["next_apogee_utc_s"])
        sel = (s["clock_utc_s"] >= a) & (s["clock_utc_s"] < b)
        if s["clock_utc_s"][sel].size < 0.98 * (b - a) / 10:
            continue  # orbit not fully inside the run
        rate = s["clock_rate"][sel]
        assert 2e-7 <= rate.max() - rate.min() <= 5e-7        # seed: 2-5e-7 over one orbit
        drift = s["clock_utc_minus_obt_s"][sel]
        assert abs(drift[-1] - drift[0]) <= 0.07              # seed: at most ~0.07 s per orbit
    # faster when cold: the rate in eclipse exceeds the rate just before it
    for e in rows(out / "truth" / "eclipses.csv"):
        entry, exit_ = float(e["entry_utc_s"]), float(e["exit_utc_s"])
        before = s["clock_rate"][(s["clock_utc_s"] > entry - 600) & (s["clock_utc_s"] < entry)]
        late = s["clock_rate"][(s["clock_utc_s"] > exit_ - 300) & (s["clock_utc_s"] < exit_)]
        if before.size and late.size:
            assert late.mean() > before.mean() + 5e-8


def test_gyro_noise_and_lag1_correlation_as_configured(run):
    out, _ = run
    sc = load()
    q, integ = sc["gyros"]["quantum_rad"], sc["gyros"]["integration_s"]
    for gyro_id in (1, 2):
        msgs = [m for m in bag_messages(out, "/hipparcos/tm/gyro") if m.gyro_id == gyro_id]
        ticks = np.concatenate([m.obt_ticks for m in msgs])
        rate = np.concatenate([m.counts for m in msgs]) * q / integ
        s = series(out, "frame_obt_ticks", f"gyro{gyro_id}_true_rate_rad_s",
                   f"gyro{gyro_id}_noise_scale")
        index = np.searchsorted(s["frame_obt_ticks"], ticks)
        assert np.all(s["frame_obt_ticks"][index] == ticks)
        residual = rate - s[f"gyro{gyro_id}_true_rate_rad_s"][index]
        clean = s[f"gyro{gyro_id}_noise_scale"][index] == 1
        consecutive = np.diff(ticks) == FRAME_TICKS
        r = residual[clean]
        sigma_a = sc["gyros"]["units"][gyro_id]["noise_arcsec_s"] * ARCSEC_RAD
        quant = (q / integ) ** 2
        var = sigma_a**2 * (1 + 2 / 3) + quant / 6
        expected_lag1 = (-sigma_a**2 / 3 - quant / 12) / var
        assert np.std(r) == pytest.approx(np.sqrt(var), rel=0.03)
        pairs = consecutive & clean[:-1] & clean[1:]
        lag1 = np.corrcoef(residual[:-1][pairs], residual[1:][pairs])[0, 1]
        assert lag1 == pytest.approx(expected_lag1, abs=0.03)
        assert -0.55 < lag1 < -0.18                          # seed: about -0.2, up to -0.5


def test_firings_within_limits_and_pointing_within_10_arcmin(run):
    out, summary = run
    units = np.concatenate([m.on_time_units for m in bag_messages(out, "/hipparcos/tm/thrusters")])
    assert units.size > 300 and units.min() >= 4 and units.max() <= 84   # seed: 4..42 units,
    ticks_all = np.concatenate([m.obt_ticks for m in bag_messages(out, "/hipparcos/tm/thrusters")])
    long_ticks = ticks_all[units > 42]                                    # longer near perigee
    s = series(out, "frame_obt_ticks", "mid_utc_s")
    long_utc = np.interp(long_ticks, s["frame_obt_ticks"], s["mid_utc_s"])
    perigees = np.array([float(o["perigee_utc_s"]) for o in rows(out / "truth" / "orbits.csv")
                         if o["perigee_utc_s"]])
    assert all(np.abs(perigees - t).min() < 3600 for t in long_utc)
    ticks = np.concatenate([m.obt_ticks for m in bag_messages(out, "/hipparcos/tm/thrusters")])
    assert np.all(ticks % FRAME_TICKS == 0)                 # firings at frame starts
    err = series(out, "error_rad")["error_rad"]
    assert np.abs(err).max() < 10 / 60 * np.pi / 180        # seed: within 10 arcmin
    assert summary["firings"] >= units.size


def test_accelerations_hold_the_table_8_4_harmonics(run):
    """Differentiate the true rates between firings, remove every other torque with eq. 8.3,
    and fit the solar harmonics: Table 8.4's amplitudes come back."""
    out, _ = run
    sc = load()
    inertia = np.asarray(sc["attitude"]["inertia_kg_m2"])
    names = ["mid_utc_s", "w_true_rad_s", "rotor_momentum_nms", "spin_phase_rad", "sunlit",
             "sun_distance_au", "frame_obt_ticks"] + [f"torque_{p}_nm" for p in (
                 "gravity_gradient", "other_harmonics", "constant", "magnetic", "gyro_spin_up_down")]
    s = series(out, *names)
    fired = {int(r["frame_obt_ticks"]) for r in rows(out / "truth" / "firings.csv")}
    t, w = s["mid_utc_s"], s["w_true_rad_s"]
    dt = np.diff(t)
    smooth = np.array([int(k) + FRAME_TICKS not in fired for k in s["frame_obt_ticks"][:-1]])
    smooth &= np.abs(dt - FRAME_TICKS / OBT_TICK_HZ) < 1e-4
    accel = np.diff(w, axis=0) / dt[:, None]
    mid = lambda a: 0.5 * (a[1:] + a[:-1])
    wm, h = mid(w), mid(s["rotor_momentum_nms"].astype(float))
    other = sum(mid(s[f"torque_{p}_nm"].astype(float)) for p in (
        "gravity_gradient", "other_harmonics", "constant", "magnetic", "gyro_spin_up_down"))
    solar_torque = accel @ inertia.T + np.cross(wm, wm @ inertia.T + h) - other
    solar_accel = solar_torque / np.diag(inertia)
    sel = smooth & (s["sunlit"][1:] & s["sunlit"][:-1])
    phase = np.unwrap(s["spin_phase_rad"])
    omega = mid(phase)[sel]
    d2 = mid(s["sun_distance_au"])[sel] ** 2
    day = (t[0] - 599_616_000.0) / 86400
    coeffs = solar_coefficients(sc["torques"], day)
    for axis, terms in (("x", ["x:sin1", "x:sin2", "x:sin4", "x:sin5"]),
                        ("y", ["y:cos1", "y:cos2", "y:cos4", "y:cos5"]),
                        ("z", ["z:sin3", "z:sin6"])):
        k = "xyz".index(axis)
        design = np.stack([harmonic_basis(term, omega)[1] / d2 for term in terms]
                          + [np.ones_like(omega)], axis=1)
        fit, *_ = np.linalg.lstsq(design, solar_accel[sel, k], rcond=None)
        for term, value in zip(terms, fit):
            assert value / MAS_RAD == pytest.approx(coeffs[term], abs=0.01), term


def test_torque_free_spin_conserves_angular_momentum(tmp_path):
    from hipcal_ros.mission.timescales import utc_s_from_iso
    from hipcal_ros.sim.clock import ThermalClock
    from hipcal_ros.sim.dynamics import AttitudeSim
    from hipcal_ros.sim.gyros import GyroSchedule
    from hipcal_ros.sim.orbit import TruthOrbit
    sc = load(overrides={"torques": {"gravity_gradient": False, "solar": False, "magnetic": False,
                                     "gyro_induced": False, "other_harmonics": {},
                                     "constants_mas_s2": {"x": 0.0, "y": 0.0, "z": 0.0}},
                         "thrusters": {"enabled": False}, "gyros": {"destorage": False}})
    sc["torques"]["other_harmonics"] = {}
    sc["torques"]["constant_y_modulation"] = None
    sc["torques"]["perigee_windmill"] = None
    t0 = utc_s_from_iso(sc["start"])
    orbit = TruthOrbit(sc["orbit"], t0, t0 + 86400, t0 - 1e7)
    clock = ThermalClock(sc, orbit, t0)
    clock.extend(t0 + 30000)
    sim = AttitudeSim(sc, orbit, clock, GyroSchedule(sc["gyros"], t0, t0 + 86400), t0,
                      np.random.default_rng(0))
    sim.w = np.array([1.5e-5, -1.0e-5, 8.18e-4])  # a nutating free body
    chunk = sim.run(10**12 // FRAME_TICKS * FRAME_TICKS + FRAME_TICKS * 10, 12000)  # 7 h
    inertia = np.asarray(sc["attitude"]["inertia_kg_m2"])
    body_h = chunk.w_mid @ inertia.T
    inertial_h = np.einsum("nji,nj->ni", quat_to_matrix(chunk.q_mid), body_h)
    drift = np.linalg.norm(inertial_h - inertial_h[0], axis=1).max() / np.linalg.norm(inertial_h[0])
    assert drift < 1e-8
    energy = 0.5 * np.sum(chunk.w_mid * body_h, axis=1)
    assert np.ptp(energy) / energy[0] < 1e-9
    assert np.ptp(chunk.w_mid[:, 0]) > 1e-6  # it did nutate


def test_time_tags_light_time_and_lockin(run):
    out, _ = run
    sc = load()
    tags = bag_messages(out, "/hipparcos/tm/time_tags")
    gst = np.concatenate([m.gst_utc_s for m in tags])
    station = np.concatenate([m.station for m in tags])
    reported = np.concatenate([m.reported_delay_s for m in tags])
    counter = np.concatenate([m.format_counter for m in tags])
    s = series(out, "format_counter", "format_utc_emit_s", "format_tagged", "tag_light_time_s",
               "tag_delay_correction_s", "tag_lockin_s", "tag_outlier_s")
    tagged = s["format_tagged"]
    assert np.array_equal(s["format_counter"][tagged], counter)
    emit = s["format_utc_emit_s"][tagged]
    lt = s["tag_light_time_s"]
    assert 0.0 < lt.min() and lt.max() < 0.14                 # seed: 0.01-0.1 s (design 0.02-0.13)
    # light time again from the bag's ephemeris (Hermite would do better; 60 s linear is enough
    # at 1e-5 s away from perigee) and the station table
    eph = bag_messages(out, "/hipparcos/orbit/ephemeris")
    et = np.concatenate([m.utc_s for m in eph])
    ex = np.stack([np.concatenate([getattr(m, a) for m in eph]) for a in ("x_m", "y_m", "z_m")], 1)
    for code in ("ODW", "PER"):
        sel = np.flatnonzero(station == code)[::50]
        sat = np.stack([np.interp(emit[sel], et, ex[:, k]) for k in range(3)], 1)
        ant = station_gcrs_m(STATIONS[code].itrs_m, emit[sel] + lt[sel])
        assert np.allclose(np.linalg.norm(sat - ant, axis=1) / C_LIGHT_M_S, lt[sel], atol=2e-4)
    residual = gst - emit - lt - reported - s["tag_delay_correction_s"]
    lockin = s["tag_lockin_s"]
    passes = rows(out / "truth" / "passes.csv")
    # each pass has its own noise level, and a few tags an outlier error (issue 23.4)
    worst_level = max(float(p["tag_noise_s"]) for p in passes)
    outlier = s["tag_outlier_s"]
    assert np.all(np.abs(residual - lockin - outlier) < 5 * worst_level)
    assert np.count_nonzero(outlier) == sum(int(p["n_outliers"]) for p in passes)
    assert np.all(np.abs(outlier[outlier != 0]) >= sc["ground"]["tag_outlier_size_s"][0])
    first_per = next(p for p in passes if p["station"] == "PER")
    assert int(first_per["lockin_s"]) == 1                   # forced by the scenario
    assert set(np.unique(lockin)) <= {-2, -1, 0, 1, 2}
    per = station == "PER"
    assert np.any(lockin[per] == 1) and np.all(lockin[~per] == 0)
    starts = np.array([float(p["start_utc_s"]) for p in passes[1:]])
    ends = np.array([float(p["end_utc_s"]) for p in passes[:-1]])
    handovers = (starts - ends) < 120
    assert handovers.any() and np.all((starts - ends)[handovers] < 60)   # seed: gaps < 1 min
    coverage = series(out, "covered")["covered"].mean()
    assert coverage > 0.6                                      # seed: contact > 60 %


def test_goldstone_only_from_mid_march_1990(tmp_path):
    simulate(tmp_path / "early", 0.5, 3, start="1990-02-20", progress=False)
    stations = {r["station"] for r in rows(tmp_path / "early" / "truth" / "passes.csv")}
    assert "GDS" not in stations and stations


def test_same_seed_same_bytes(tmp_path):
    for name in ("a", "b"):
        simulate(tmp_path / name, 0.3, 11, progress=False)
    simulate(tmp_path / "c", 0.3, 12, progress=False)
    a = (tmp_path / "a" / "raw" / "raw_0.mcap").read_bytes()
    assert a == (tmp_path / "b" / "raw" / "raw_0.mcap").read_bytes()
    assert a != (tmp_path / "c" / "raw" / "raw_0.mcap").read_bytes()
    for name in ("metadata.yaml",):
        assert (tmp_path / "a" / "raw" / name).read_text() == (tmp_path / "b" / "raw" / name).read_text()
    assert (tmp_path / "a" / "truth" / "firings.csv").read_text() == (
        tmp_path / "b" / "truth" / "firings.csv").read_text()


def test_heater_anomaly_goldstone_jump_and_destorage_reports(tmp_path):
    overrides = {"clock": {"heater_anomalies": [{"day_offset": 0.25, "size_s": 0.004}]},
                 "ground": {"goldstone_jumps": [{"pass": 0, "correction_s": 0.047}]},
                 "gyros": {"destorage_first_day_offset": 0.1}}
    out = tmp_path / "events"
    simulate(out, 1.0, 5, overrides=overrides, progress=False)
    s = series(out, "clock_utc_s", "clock_utc_minus_obt_s")
    from hipcal_ros.mission.timescales import utc_s_from_iso
    t0 = utc_s_from_iso(yaml.safe_load((out / "truth" / "scenario.yaml").read_text())["start"])
    t_anomaly = t0 + 0.25 * 86400
    offset = lambda t: np.interp(t, s["clock_utc_s"], s["clock_utc_minus_obt_s"])  # noqa: E731
    jump = offset(t_anomaly + 80) - offset(t_anomaly - 20)
    drift = offset(t_anomaly - 20) - offset(t_anomaly - 120)
    # OBT jumps ahead by 4 ms within one minute (UTC - OBT drops), on top of the drift
    assert jump - drift == pytest.approx(-0.004, abs=2e-5)
    events = bag_messages(out, "/hipparcos/ops/events")
    kinds = {e.kind: e for e in events}
    assert kinds["heater_anomaly"].utc_s == pytest.approx(t_anomaly, abs=1e-3)
    destorages = [e for e in events if e.kind == "gyro_destorage"]
    assert destorages and all(e.utc_s % 86400 == 0 and e.gyro_id in (3, 4) for e in destorages)
    true_times = [float(r["utc_s"]) for r in rows(out / "truth" / "events.csv")
                  if r["kind"] == "gyro_destorage"]
    assert all(0 < t - e.utc_s < 86400 for t, e in zip(true_times, destorages))  # only the day
    gds = [p for p in rows(out / "truth" / "passes.csv") if p["station"] == "GDS"]
    assert gds and float(gds[0]["delay_correction_s"]) == 0.047
