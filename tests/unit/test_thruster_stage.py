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
    GyroDestorage,
    OperationsEvent,
    OrbitEvent,
    ThrusterBlock,
    ThrusterCalibration,
)
from hipcal_ros.calibrations.thruster.stage import ThrusterConfig, ThrusterStage
from hipcal_ros.mission.constants import FRAME_TICKS, OBT_TICK_HZ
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
    flags = np.concatenate([f.flags for f in fires])
    ok = flags == 0
    assert ok.mean() > 0.95 and np.all(np.isfinite(dw))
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


def _with_records(data, ticks, thruster, units):
    d = dict(data)
    t = np.concatenate([d["firing_ticks"], ticks])
    order = np.argsort(t, kind="stable")
    d["firing_ticks"] = t[order]
    d["thruster"] = np.concatenate([d["thruster"], thruster])[order]
    d["units"] = np.concatenate([d["units"], units])[order]
    return d


@pytest.fixture(scope="module")
def one_day():
    return scenario(days=1.0, seed=5)


def _free_frames(data, n, rng):
    """Frame starts of ``n`` frames at least 40 frames from any firing."""
    start = data["ticks"] - FRAME_TICKS // 2
    near = np.abs(start[:, None] - data["firing_ticks"][None, :]).min(axis=1)
    free = np.flatnonzero((near > 40 * FRAME_TICKS) & (np.arange(len(start)) > 100)
                          & (np.arange(len(start)) < len(start) - 100))
    return start[np.sort(rng.choice(free, n, replace=False))]


def test_bad_records_flagged_counted_and_published_unusable(one_day):
    rng = np.random.default_rng(1)
    free = _free_frames(one_day, 4, rng)
    frame = one_day["firing_ticks"][len(one_day["firing_ticks"]) // 2]
    axis_mate = {0: 1, 1: 0, 2: 3, 3: 2, 4: 5, 5: 4}[int(one_day["thruster"][
        len(one_day["firing_ticks"]) // 2])]
    data = _with_records(one_day, np.r_[free[0], free[1], frame],
                         np.r_[7, 2, axis_mate], np.r_[10, 500, 6])
    # a firing inside an attitude gap: the rates of 20 frames around free[2] missing
    data = _with_records(data, np.r_[free[2]], np.r_[0], np.r_[12])
    gap = np.abs(data["ticks"] - free[2]) < 10 * FRAME_TICKS
    data["ticks"], data["rates"] = data["ticks"][~gap], data["rates"][~gap]
    stage, cals, fires, rejected = run(feed(data), ThrusterConfig(window_orbits=2))
    assert rejected.get("unknown_thruster") == 1
    assert rejected.get("on_time_out_of_range") == 1
    assert rejected.get("two_firings_one_axis_one_frame") == 2
    assert rejected.get("no_rates_around_firing", 0) >= 1
    ticks = np.concatenate([f.obt_ticks for f in fires]).astype(np.int64)
    flags = np.concatenate([f.flags for f in fires])
    for t in (free[0], free[1], frame, free[2]):
        assert np.all(flags[ticks == t] & FiringBlock.FLAG_UNUSABLE)
    assert (flags == 0).mean() > 0.9
    assert all(np.all(np.isfinite(c.zero_point_units)) for c in cals
               if c.last_orbit - c.first_orbit == 1)


def test_a_thruster_with_too_few_firings_is_published_undetermined(one_day):
    d = dict(one_day)
    keep = (d["thruster"] != 3) | (np.cumsum(d["thruster"] == 3) <= 3)
    for k in ("firing_ticks", "thruster", "units"):
        d[k] = d[k][keep]
    _, cals, fires, _ = run(feed(d), ThrusterConfig(window_orbits=2))
    assert cals
    for c in cals:
        assert c.quality & ThrusterCalibration.QUALITY_FEW_FIRINGS
        assert np.isnan(c.gain_rad_s_per_unit[3]) and np.isnan(c.zero_point_units[3])
        assert np.isnan(c.torque_nm[3]) and c.n_firings[3] <= 3
        assert np.all(np.isfinite(np.delete(c.zero_point_units, 3)))
    thr = np.concatenate([f.thruster for f in fires])
    flags = np.concatenate([f.flags for f in fires])
    pred = np.concatenate([f.predicted_dwy_rad_s for f in fires])
    # no prediction for the undetermined thruster: 0 and flagged, never a made-up number
    assert np.all(flags[thr == 3] & FiringBlock.FLAG_UNUSABLE) and np.all(pred[thr == 3] == 0)
    assert (flags[thr != 3] == 0).mean() > 0.9


def _spin_step(data, lo, hi, step):
    """Rates with a free change ``step`` ramping across [lo, hi) (a de-storage's spin)."""
    d = dict(data)
    t = d["ticks"].astype(float)
    d["rates"] = d["rates"] + np.clip((t - lo) / (hi - lo), 0.0, 1.0)[:, None] * step
    return d


def _fire(data, frame_start, thruster, units):
    """One more firing, its change in the rates (by the model, no noise)."""
    from helpers.thruster_synthetic import true_change
    dw = true_change(np.r_[thruster], np.r_[units], 0.0, np.random.default_rng(0))[0]
    d = _with_records(data, np.r_[frame_start], np.r_[thruster], np.r_[units])
    d["rates"] = d["rates"] + np.where((d["ticks"] > frame_start)[:, None], dw, 0.0)
    return d, dw


def _destorage(up, run_s=3000.0, spin_s=60.0, revision=0, gyro=3):
    t = [up, up + spin_s * OBT_TICK_HZ, up + (spin_s + run_s) * OBT_TICK_HZ,
         up + (2 * spin_s + run_s) * OBT_TICK_HZ]
    return GyroDestorage(stamp_utc_ns=0, gyro_id=gyro, spin_up_start_obt_ticks=int(t[0]),
                         spin_up_end_obt_ticks=int(t[1]), spin_down_start_obt_ticks=int(t[2]),
                         spin_down_end_obt_ticks=int(t[3]), sigma_s=0.5, revision=revision)


def test_destorage_steps_are_artificial_firings_and_a_revision_resolves(one_day):
    rng = np.random.default_rng(2)
    up = int(_free_frames(one_day, 1, rng)[0])
    d = _destorage(up)
    firing_in_spin = up + 4 * FRAME_TICKS
    data = _spin_step(one_day, d.spin_up_start_obt_ticks, d.spin_up_end_obt_ticks,
                      np.array([3e-6, -2e-6, 1e-6]))
    data = _spin_step(data, d.spin_down_start_obt_ticks, d.spin_down_end_obt_ticks,
                      np.array([-3e-6, 2e-6, -1e-6]))
    data = _with_records(data, np.r_[firing_in_spin], np.r_[4], np.r_[10])
    after_spin = d.spin_up_end_obt_ticks // FRAME_TICKS * FRAME_TICKS + 12 * FRAME_TICKS \
        + (int(one_day["ticks"][0]) - FRAME_TICKS // 2) % FRAME_TICKS
    data, true_dw = _fire(data, after_spin, 0, 20)
    t0 = int(data["ticks"][0])
    day = np.floor(utc_of(up, t0) / 86400) * 86400
    announced = (float(up), OPS_EVENTS, OperationsEvent(
        stamp_utc_ns=0, kind="gyro_destorage", utc_s=float(day), gyro_id=3, detail=""))
    # the de-storage comes after everything else: the windows wait for it
    end = float(data["ticks"][-1]) + 2 * ORBIT_S * OBT_TICK_HZ   # after every other input
    late = (end, GYRO_DESTORAGE, d)
    revised = (end + 1, GYRO_DESTORAGE,
               dataclasses.replace(d, spin_up_end_obt_ticks=d.spin_up_end_obt_ticks
                                   + 8 * FRAME_TICKS, revision=1))
    cfg = ThrusterConfig(window_orbits=2)
    stage, cals, fires, rejected = run(feed(data, extra=[announced, late]), cfg, absent=())
    early = (float(up) - 1, GYRO_DESTORAGE, d)
    _, cals_early, _, _ = run(feed(data, extra=[announced, early]), cfg, absent=())
    assert [c.zero_point_units.tolist() for c in cals] == \
        [c.zero_point_units.tolist() for c in cals_early]
    assert rejected.get("firing_in_destorage_spin") == 1
    art = np.concatenate([f.thruster for f in fires]) == 255
    flags = np.concatenate([f.flags for f in fires])
    assert art.sum() == 2 and np.all(flags[art] & FiringBlock.FLAG_ARTIFICIAL)
    def change_after_spin(fires):
        t = np.concatenate([f.obt_ticks for f in fires]).astype(np.int64)
        k = np.flatnonzero(t == after_spin)[0]
        dw = np.concatenate([np.column_stack([f.dwx_rad_s, f.dwy_rad_s, f.dwz_rad_s])
                             for f in fires])[k]
        return dw, np.concatenate([f.sigma_dw_rad_s for f in fires])[k]
    dw, sigma = change_after_spin(fires)
    assert np.all(np.abs(dw - true_dw) < 4 * sigma), (dw - true_dw) / sigma
    # without the de-storage the spin's ramp is fitted into the next firing's change
    _, _, fires_none, _ = run(feed(data), cfg)
    dw_none, sigma_none = change_after_spin(fires_none)
    assert np.max(np.abs(dw_none - true_dw) / sigma_none) > 5
    assert np.max(np.abs(dw_none - true_dw)) > 5 * 4.85e-8     # ten times the seed noise
    # a revision of the de-storage re-solves the windows it touches (revision + 1)
    _, cals_rev, _, _ = run(feed(data, extra=[announced, late, revised]), cfg, absent=())
    assert any(c.revision == 1 for c in cals_rev) and len(cals_rev) > len(cals)
    assert {c.last_orbit for c in cals_rev if c.revision == 1} <= \
        {c.last_orbit for c in cals if c.first_orbit <= c.last_orbit}


def test_no_window_spans_a_gas_tank_change(two_days):
    cut_s = 80_000.0
    stage, cals, fires, _ = run(feed(two_days, tank_change_s=cut_s), ThrusterConfig(
        window_orbits=3))
    assert stage.status()["cut_points"] == 1
    cut = stage.cut_ticks[0]
    solved = [s.window for s in stage.windows.solved.values()]
    assert solved and not any(w.start < cut < w.end for w in solved)
    at_cut = [c for c in cals if c.quality & ThrusterCalibration.QUALITY_CUT_POINT]
    assert len(at_cut) >= 2


def test_memory_stays_bounded(two_days):
    cfg = ThrusterConfig(window_orbits=1, revision_horizon_s=3600.0)
    stage = ThrusterStage(cfg)
    stage.input_absent(GYRO_DESTORAGE)
    held = []
    for topic, block in feed(two_days):
        stage.on_block(topic, block)
        held.append(stage.rates.size)
    assert max(held) < 0.5 * len(two_days["ticks"])
    assert len(stage.fire["obt"]) < 0.5 * len(two_days["firing_ticks"])


def test_an_announced_destorage_that_never_comes_holds_the_windows_only_so_long(one_day):
    t0 = int(one_day["ticks"][0])
    announced = (float(t0), OPS_EVENTS, OperationsEvent(
        stamp_utc_ns=0, kind="gyro_destorage", utc_s=float(np.floor(utc_of(t0, t0) / 86400)
                                                           * 86400), gyro_id=3, detail=""))
    cfg = ThrusterConfig(window_orbits=1, revision_horizon_s=3600.0)
    stage = ThrusterStage(cfg)
    closed_before_end = []
    for topic, block in feed(one_day, extra=[announced]):
        closed_before_end += stage.on_block(topic, block)
    assert stage.rejected.get("destorage_not_timed") == 1
    assert any(t == THRUSTER_CALIBRATION for t, _ in closed_before_end)
    # with the de-storage input absent nothing is waited for, and the solutions are the same
    _, cals_absent, _, rejected = run(feed(one_day, extra=[announced]), cfg)
    cals = [b for t, b in closed_before_end + stage.on_end() if t == THRUSTER_CALIBRATION]
    assert "destorage_not_timed" not in rejected
    np.testing.assert_array_equal([c.zero_point_units for c in cals],
                                  [c.zero_point_units for c in cals_absent])


def test_reprocess_tells_the_node_its_destorage_input_is_absent():
    from helpers.rosproc import REPO
    from hipcal_ros.reprocess import plan
    _, calib, _ = plan(REPO / "bags" / "sample" / "raw", "/tmp/unused-out",
                       nodes=["timetag", "orbit", "thruster"])
    thruster = next(c for c in calib if c.node == "thruster")
    assert {"absent_inputs": [GYRO_DESTORAGE]}.items() <= thruster.parameters[-1].items()
    assert all("absent_inputs" not in c.parameters[-1] for c in calib if c.node != "thruster")


def test_firings_carry_the_predictions_sigma_and_how_far_they_reach(solved, two_days):
    """FiringBlock's sigma_predicted_dw_rad_s is the prediction's formal error (the previous
    window's covariance propagated, plus its firing scatter): measured - predicted over
    sqrt(sigma_m^2 + sigma_p^2) has rms ~1 on every axis; obt_end_ticks increases block by
    block, every firing of a block before it and after the previous block's end (the
    consumers' watermark), the last at the end of the data."""
    stage, cals, fires, _ = solved
    ends = np.array([f.obt_end_ticks for f in fires], np.int64)
    assert np.all(np.diff(ends) > 0)
    for prev, f in zip(np.r_[0, ends[:-1]], fires):
        t = np.asarray(f.obt_ticks, np.int64)
        assert np.all((t >= prev) & (t < f.obt_end_ticks))
    assert ends[-1] > two_days["firing_ticks"].max()
    cat = lambda name: np.concatenate([getattr(f, name) for f in fires])  # noqa: E731
    dw = np.column_stack([cat("dwx_rad_s"), cat("dwy_rad_s"), cat("dwz_rad_s")])
    pred = np.column_stack([cat("predicted_dwx_rad_s"), cat("predicted_dwy_rad_s"),
                            cat("predicted_dwz_rad_s")])
    sm, sp = cat("sigma_dw_rad_s"), cat("sigma_predicted_dw_rad_s")
    ok = (cat("flags") == 0) & (cat("on_time_units") > 0) & np.all(sp > 0, axis=1)
    assert ok.sum() > 200
    z = (dw[ok] - pred[ok]) / np.sqrt(sm[ok]**2 + sp[ok]**2)
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert np.all((rms > 0.7) & (rms < 1.4)), rms


def test_a_window_without_firings_still_says_how_far_they_reach(one_day):
    """No firing record at all: every window publishes an empty FiringBlock whose
    obt_end_ticks moves on (a consumer's watermark), never a crash."""
    data = dict(one_day)
    data["firing_ticks"] = one_day["firing_ticks"][:0]
    data["thruster"], data["units"] = one_day["thruster"][:0], one_day["units"][:0]
    _, cals, fires, _ = run(feed(data), ThrusterConfig(window_orbits=1))
    assert len(fires) == len(cals) >= 2
    assert all(len(f) == 0 for f in fires)
    ends = [f.obt_end_ticks for f in fires]
    assert ends == sorted(ends) and len(set(ends)) == len(ends)


def test_an_out_of_margin_stretch_is_found_excluded_and_reported():
    """Seed 8.4's recovery (minimum-length firings in every frame, alternating) through the
    stage: found once, to the frame, its firings published unusable, the windows over it
    flagged and still within their errors; the normal firings around it kept."""
    from unit.test_thruster_core import recovery_case

    ticks, rates, f_ticks, thr, units, (lo, hi) = recovery_case()
    data = {"ticks": ticks, "rates": rates, "firing_ticks": f_ticks, "thruster": thr,
            "units": units}
    stage, cals, fires, rejected = run(feed(data), ThrusterConfig(window_orbits=2))
    assert len(stage.unusable_found) == 1
    a, b = stage.unusable_found[0]
    assert a == lo and hi <= b <= hi + 2 * FRAME_TICKS
    assert stage.status()["unusable_stretches"] == 1
    published = np.concatenate([f.obt_ticks for f in fires]).astype(np.int64)
    flags = np.concatenate([f.flags for f in fires])
    inside = (published >= lo) & (published < hi)
    assert inside.sum() == hi // FRAME_TICKS - lo // FRAME_TICKS        # every frame of it
    assert np.all(flags[inside] & FiringBlock.FLAG_UNUSABLE)
    assert (flags[~inside] == 0).mean() > 0.9
    assert rejected.get("in_unusable_stretch", 0) == inside.sum()     # counted once
    over = [c for c in cals if c.quality == 0 and np.all(np.isfinite(c.zero_point_units))]
    assert over
    for c in over:
        z = (np.asarray(c.zero_point_units) - ZERO_POINT) / np.asarray(c.sigma_zero_point_units)
        assert np.all(np.abs(z) < 4), z
