"""load_truth: the simulator's truth in the solution messages' names and units, checked
against the raw bag it came with (issue 9, "Truth in the estimators' terms")."""
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from hipcal_ros.mission.constants import MAS_RAD, OBT_TICK_HZ
from hipcal_ros.mission.timescales import tt_s_from_utc_s
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth import load_truth

OVERRIDES = {"clock": {"heater_anomalies": [{"day_offset": 0.3, "size_s": 0.005}]},
             "ground": {"lockin_events": [{"station": "PER", "pass": 0, "seconds": 1}]}}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("truth") / "run"
    simulate(out, 1.0, 3, overrides=OVERRIDES, progress=False)
    with AnyReader([out / "raw"]) as reader:
        msgs = {}
        for conn, _, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out, load_truth(out), msgs


def tags(msgs):
    m = msgs["/hipparcos/tm/time_tags"]
    return (np.concatenate([x.format_counter for x in m]).astype(np.int64),
            np.concatenate([x.obt_ticks for x in m]) / OBT_TICK_HZ,
            np.concatenate([x.gst_utc_s for x in m]),
            np.concatenate([x.reported_delay_s for x in m]),
            np.concatenate([x.station for x in m]))


def test_clock_truth_is_tt_minus_obt_and_explains_the_time_tags(run):
    _, truth, msgs = run
    counter, obt_s, gst, reported, _ = tags(msgs)
    tt = truth.time_tagging
    k = np.searchsorted(tt.format_counter, counter)
    assert np.array_equal(tt.format_counter[k], counter) and tt.tagged[k].all()
    utc_emit = gst - tt.light_time_s[k] - reported - tt.delay_correction_s[k] - tt.lockin_seconds[k]
    offset = tt_s_from_utc_s(utc_emit) - obt_s
    # within 5 sigma of its pass's noise level but for the tags with an outlier (issue 23.4)
    worst_level = max(float(p["tag_noise_s"]) for p in tt.passes)
    n_outliers = sum(int(p["n_outliers"]) for p in tt.passes)
    far = np.abs(offset - truth.clock.offset_at(obt_s)) >= 5 * worst_level + 1e-6
    assert far.sum() <= n_outliers
    # the break: TT - OBT drops by the shift within its minute
    (b_obt,), (b_size,) = truth.clock.break_obt_s, truth.clock.break_size_s
    assert b_size == pytest.approx(-0.005)
    off = truth.clock.offset_at
    extrapolated = off(b_obt - 60) + 2 * (off(b_obt - 60) - off(b_obt - 120))  # to b + 60 s
    jump = off(b_obt + 60) - extrapolated
    assert jump == pytest.approx(b_size, abs=5e-5)
    assert truth.clock.break_kind == ("heater_anomaly",)


def test_lockin_stretches_and_delay_segments(run):
    _, truth, msgs = run
    counter, _, _, _, station = tags(msgs)
    tt = truth.time_tagging
    (lock,) = tt.lockins
    assert lock.station == "PER" and lock.lockin_seconds == 1
    inside = (counter >= lock.first_format) & (counter <= lock.last_format)
    assert inside.any() and np.all(station[inside] == "PER")
    k = np.searchsorted(tt.format_counter, counter)
    assert np.all(tt.lockin_seconds[k][inside] == 1) and np.all(tt.lockin_seconds[k][~inside] == 0)
    # the segments partition the tagged formats
    covered = np.zeros(counter.size, bool)
    for seg in tt.segments:
        sel = (counter >= seg.first_format) & (counter <= seg.last_format)
        assert not covered[sel].any() and np.all(station[sel] == seg.station)
        assert np.allclose(tt.delay_correction_s[k][sel], seg.delay_correction_s)
        covered |= sel
    assert covered.all()
    # a non-reference station's truth is its equipment's delay alone (Goldstone: one of its
    # configuration states); a reference's is its nominal correction plus this pass's own
    # delay error (issue 23.4: tens of us, which the node cannot see)
    ground = truth.scenario["ground"]
    for seg in tt.segments:
        if seg.station == "GDS":
            assert seg.delay_correction_s in ground["goldstone_delay_states_s"]
        if seg.station in ground["reference_delay_error_s"]:
            nominal = truth.scenario["stations"][seg.station]["delay_correction_s"]
            assert abs(seg.delay_correction_s - nominal) < \
                5 * ground["reference_delay_error_s"][seg.station]
    gds = [s for s in tt.segments if s.station == "GDS"]
    if gds:
        t = gds[0].end_utc_emit_s
        per = [s for s in tt.segments if s.station == "PER" and s.start_utc_emit_s <= t][-1]
        assert per.delay_correction_s != truth.scenario["stations"]["PER"]["delay_correction_s"]
        assert tt.relative_delay_s("GDS", "PER", t) == pytest.approx(
            gds[0].delay_correction_s - per.delay_correction_s)


def test_orbit_events_are_ordered_numbered_and_on_the_clock(run):
    _, truth, _ = run
    ev = truth.orbit_events
    assert np.all(np.diff(ev.utc_s) > 0) and np.all(np.diff(ev.obt_ticks) > 0)
    kinds = list(ev.kind)
    apogee = [i for i, k in enumerate(kinds) if k == "apogee"]
    assert len(apogee) >= 2
    assert np.all(np.diff(ev.orbit[apogee]) == 1)
    assert set(kinds) == {"apogee", "perigee", "eclipse_entry", "eclipse_exit"}
    # OBT of each event from the clock truth: utc -> obt
    utc = ev.utc_s
    obt = np.interp(utc, truth.clock.utc_s, truth.clock.obt_s)
    assert np.abs(obt - ev.obt_ticks / OBT_TICK_HZ).max() < 1e-3
    entries = [i for i, k in enumerate(kinds) if k == "eclipse_entry"]
    exits = [i for i, k in enumerate(kinds) if k == "eclipse_exit"]
    assert all(kinds[i + 1:].count("eclipse_exit") > 0 for i in entries[:-1])
    assert len(exits) >= len(entries) - 1


def test_gyro_truth_per_orbit_matches_the_readings(run):
    _, truth, msgs = run
    sc = truth.scenario["gyros"]
    q, integ = sc["quantum_rad"], sc["integration_s"]
    g = truth.gyros[2]
    assert g.response.shape == (len(g.orbit), 3)
    assert np.all(np.abs(g.drift_rad_s) < 0.5 * 4.85e-6)         # seed: 0.1-0.4 "/s
    assert np.all((g.lag1_correlation < -0.18) & (g.lag1_correlation > -0.55))
    # the effective noise is what the readings show about their true rates (clean stretches)
    from hipcal_ros.sim.truth import gyro_effective_noise
    noise, lag1 = gyro_effective_noise(sc["units"][2]["noise_arcsec_s"] * 4.84813681109536e-06, q, integ)
    assert g.noise_rad_s[0] == pytest.approx(noise, rel=1e-6) and g.lag1_correlation[0] == pytest.approx(lag1, abs=1e-4)


def test_thruster_and_torque_truth(run):
    out, truth, _ = run
    th = truth.thrusters
    day = float(th.mission_day[0])
    row = th.on_day(day + 0.5)
    assert row["zero_point_units"].shape == (6,)
    # each firing's true velocity change = gain (units - zero point) on its axis, plus noise
    import csv
    with open(out / "truth" / "firings.csv") as f:
        firings = list(csv.DictReader(f))
    dw = np.array([[float(r[f"dw{a}_rad_s"]) for a in "xyz"] for r in firings])
    thr = np.array([int(r["thruster"]) for r in firings])
    units = np.array([int(r["units"]) for r in firings])
    axis = thr // 2
    predicted = row["gain_rad_s_per_unit"][thr] * (units - row["zero_point_units"][thr])
    got = np.abs(dw[np.arange(len(thr)), axis])
    assert np.abs(got - predicted).max() < 6 * th.noise_rad_s[0]
    tq = truth.torques
    assert tq.inertia_ratio.shape == (6,)
    assert tq.inertia_ratio[0] == pytest.approx((495.0 - 590.0) / 534.0)
    o = int(tq.orbit[0])
    assert abs(tq.value(o, "x:sin1") / MAS_RAD - (-2.28005)) < 0.01      # Table 8.4 at ~day 793
    assert set(["x:const", "y:const", "z:const", "z:sin3"]) <= set(tq.term)
    # the constants are the orbit's mean torques over I: the constant part as simulated and
    # the running rotors' -w x h with the true rates (not the nominal spin: w_z off it and the
    # limit cycle's mean x/y rates move them by ~0.002 mas/s^2, a fraction of their sigma)
    import glob
    series = [np.load(f) for f in sorted(glob.glob(str(out / "truth" / "series" / "*.npz")))]
    t = np.concatenate([d["mid_utc_s"] for d in series])
    w = np.concatenate([d["w_true_rad_s"] for d in series])
    h = np.concatenate([d["rotor_momentum_nms"] for d in series])
    n_const = np.concatenate([d["torque_constant_nm"] for d in series])
    diag = np.array([534.0, 590.0, 495.0])
    with open(out / "truth" / "orbits.csv") as f:
        orbits = list(csv.DictReader(f))
    checked = 0
    for r in orbits:
        sel = (t >= float(r["apogee_utc_s"])) & (t < float(r["next_apogee_utc_s"]))
        if not sel.any() or int(r["orbit"]) not in list(tq.orbit):
            continue
        mean = (n_const[sel].mean(axis=0) - np.cross(w[sel], h[sel]).mean(axis=0)) / diag
        for k, a in enumerate("xyz"):
            assert abs(tq.value(int(r["orbit"]), f"{a}:const") - mean[k]) < 1e-5 * MAS_RAD, a
        checked += 1
    assert checked >= 2
