"""Thruster calibration core (issue 21) on a short simulated run read back from its bag: one
day with a ground update of the on-board attitude that puts the satellite 40' out of margin
(seed 8.4's recovery: minimum-length firings every frame for minutes). The truth judges."""
import numpy as np
import pytest

from helpers.thruster_sim import load_run, true_event_changes
from hipcal_ros.calibrations.thruster.inputs import FLAG_UNUSABLE
from hipcal_ros.calibrations.thruster.model import (
    fit_calibration,
    predict_changes,
    prediction_residuals,
)
from hipcal_ros.calibrations.thruster.window import WindowParams, solve_window
from hipcal_ros.mission.constants import ARCSEC_RAD, FRAME_TICKS, OBT_TICK_HZ
from hipcal_ros.sim.run import simulate

UPDATE = {"thrusters": {"attitude_updates": [
    {"day_offset": 0.3, "offset_arcmin": [40.0, -25.0, 10.0], "drift_hours": 3.0}]}}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("thruster") / "run"
    simulate(out, 1.0, 2, progress=False, overrides=UPDATE)
    d = load_run(out)
    res = solve_window(d["ticks"], d["rates"], d["f_ticks"], d["f_thr"], d["f_units"],
                       destorage_spins=d["spins"])
    return d, res


def truth_row(d):
    day = sorted({int(r["mission_day"]) for r in d["daily"]})[0]
    rows = {int(r["thruster"]): r for r in d["daily"] if int(r["mission_day"]) == day}
    return ({n: np.array([float(rows[k][n]) for k in range(6)])
             for n in ("gain_rad_s_per_unit", "zero_point_units", "torque_nm", "noise_rad_s")})


def test_every_out_of_margin_stretch_found_none_else(run):
    d, res = run
    truth = [(float(r["utc_s"]), float(r["detail"].split()[-1])) for r in d["events"]
             if r["kind"] == "recovery"]
    assert len(truth) == 1 and truth[0][1] - truth[0][0] > 300      # minutes long
    lo, hi = (d["obt_of_utc"](np.array(t)) for t in truth[0])
    assert len(res.unusable) == 1
    start, end = res.unusable[0]
    assert abs(start - (lo - FRAME_TICKS // 2)) <= FRAME_TICKS          # the first recovery frame
    assert 0 <= end - hi <= 3 * FRAME_TICKS
    inside = (d["f_ticks"] >= start) & (d["f_ticks"] < end)
    assert inside.sum() > 300
    assert np.all(res.firing_flags[inside] & FLAG_UNUSABLE)
    assert res.rejections["in_unusable_stretch"] == inside.sum()


def test_calibration_against_the_truth(run):
    d, res = run
    f, t = res.fit, truth_row(d)
    assert np.all(f.determined)
    assert np.all(np.abs(f.zero_point_units - t["zero_point_units"]) < 3 * f.sigma_zero_point_units)
    dg = f.gain_rad_s_per_unit / t["gain_rad_s_per_unit"] - 1
    assert np.all(np.abs(dg) < 3 * f.sigma_gain_rad_s_per_unit / t["gain_rad_s_per_unit"])
    assert np.all(np.abs(dg) < 0.01)
    cfg = d["scenario"]["thrusters"]
    for est, sig, true in ((f.cross_coupling_plus_z, f.sigma_cross_coupling_plus_z, cfg["cross_coupling_plus_z"]),
                           (f.cross_coupling_minus_z, f.sigma_cross_coupling_minus_z, cfg["cross_coupling_minus_z"])):
        assert np.all(np.abs(est - true) < np.minimum(3 * sig, 0.003))
    assert np.allclose(f.torque_nm, t["torque_nm"], rtol=0.01)
    # the scatter left: the firing noise, at least (the reconstruction adds its own)
    assert np.all(f.noise_rad_s > 0.95 * t["noise_rad_s"][0])


def test_measured_changes_and_predictions(run):
    d, res = run
    ev, ch = res.events, res.changes
    true = true_event_changes(ev, d["true_fire"])
    use = ch.measured & ~ev.artificial & ((ch.flags & FLAG_UNUSABLE) == 0)
    assert use.sum() > 250
    err = (ch.dw_rad_s - true)[use]
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.02 * ARCSEC_RAD)
    # the first half's calibration predicts the second half's changes within their sigma
    half = ev.start_ticks < np.median(ev.start_ticks[use])
    f1 = fit_calibration(ev, ch, WindowParams().fit, select=half)
    pred, sigma = predict_changes(f1, ev)
    _, z, n = prediction_residuals(ch.dw_rad_s, ch.sigma_rad_s, pred, sigma, ~half & use)
    assert np.all(n > 100) and np.all(z < 1.3)
    span_s = (d["ticks"][-1] - d["ticks"][0]) / OBT_TICK_HZ
    assert span_s > 0.9 * 86400
