"""Thruster calibration core (issue 21) on a simulated run: per-firing velocity changes against
the truth's, one window's Table 8.3 / Fig. 8.10 figures against the truth, the predicted
changes against the next window's measured ones, and the time of measurement + fit for one
day of arrays (reading the bag excluded).

Usage: bench_thruster.py [RUN_DIR] [DAYS] [SEED]  (RUN_DIR: a simulated run with raw/ and
truth/; without it DAYS (default 2) are simulated with SEED (default 1)). The de-storage spin
intervals, which the gyro node finds in the pipeline, are taken from the truth's events here
(an input of the calibration, not an estimate of it).
"""
from __future__ import annotations

import pathlib
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from helpers.thruster_sim import load_run, true_event_changes  # noqa: E402
from hipcal_ros.calibrations.thruster.inputs import THRUSTER_NAMES  # noqa: E402
from hipcal_ros.calibrations.thruster.model import (  # noqa: E402
    fit_calibration,
    predict_changes,
    prediction_residuals,
)
from hipcal_ros.calibrations.thruster.window import (  # noqa: E402
    WindowParams,
    prepare_events,
    solve_window,
)
from hipcal_ros.mission.constants import ARCSEC_RAD  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402


def main():
    args = sys.argv[1:]
    with tempfile.TemporaryDirectory() as tmp:
        if args and pathlib.Path(args[0]).is_dir():
            run = pathlib.Path(args[0])
        else:
            days = float(args[0]) if args else 2.0
            seed = int(args[1]) if len(args) > 1 else 1
            run = pathlib.Path(tmp) / "run"
            simulate(run, days, seed, progress=False)
        d = load_run(run)
    params = WindowParams()
    t0 = time.perf_counter()
    res = solve_window(d["ticks"], d["rates"], d["f_ticks"], d["f_thr"], d["f_units"],
                       destorage_spins=d["spins"], params=params)
    elapsed = time.perf_counter() - t0
    ev, ch, f = res.events, res.changes, res.fit
    span_days = (d["ticks"][-1] - d["ticks"][0]) / 230400 / 86400
    print(f"run: {span_days:.2f} d, {len(d['ticks'])} attitude samples, {len(d['f_ticks'])} firing "
          f"records, {len(ev)} events ({int(ev.artificial.sum())} artificial), solve {elapsed:.3f} s")
    print(f"rejections: {res.rejections}; unusable stretches: {len(res.unusable)}")
    # measured vs true per event
    true = true_event_changes(ev, d["true_fire"])
    use = ch.measured & ~ev.artificial
    err = (ch.dw_rad_s - true)[use]
    z = err / ch.sigma_rad_s[use]
    print("measured - true change, per axis (arcsec/s): rms", np.round(np.sqrt(np.mean(err**2, 0))
          / ARCSEC_RAD, 4), " median |err|", np.round(np.median(np.abs(err), 0) / ARCSEC_RAD, 4))
    print("  formal sigma median (arcsec/s)", np.round(np.median(ch.sigma_rad_s[use], 0) / ARCSEC_RAD, 5),
          " rms(err/sigma)", np.round(np.sqrt(np.mean(z**2, 0)), 1))
    # the truth's calibration at the window's middle day
    days = np.array([int(r["mission_day"]) for r in d["daily"]])
    mid_day = days[len(days) // 2]
    row = {int(r["thruster"]): r for r in d["daily"] if int(r["mission_day"]) == mid_day}
    g_true = np.array([float(row[k]["gain_rad_s_per_unit"]) for k in range(6)])
    zp_true = np.array([float(row[k]["zero_point_units"]) for k in range(6)])
    tq_true = np.array([float(row[k]["torque_nm"]) for k in range(6)])
    noise_true = float(row[0]["noise_rad_s"])
    thr_cfg = d["scenario"]["thrusters"]
    cp, cm = np.array(thr_cfg["cross_coupling_plus_z"]), np.array(thr_cfg["cross_coupling_minus_z"])
    recon = d["scenario"]["attitude"]["reconstruction_firing_rate_error_arcsec_s"] * ARCSEC_RAD
    print(f"window quality {f.quality}, chi2/dof {f.chi2_per_dof:.2f}, events used {f.n_events_used}")
    print(" thr  n   zp (sigma)      true   dzp/sig  gain/true-1 (sigma)   resid/noise  torque mNm (true)")
    for k in range(6):
        print(f" {THRUSTER_NAMES[k]:>3} {f.n_firings[k]:3d}  {f.zero_point_units[k]:.3f} "
              f"({f.sigma_zero_point_units[k]:.3f})  {zp_true[k]:.3f}  "
              f"{(f.zero_point_units[k] - zp_true[k]) / f.sigma_zero_point_units[k]:+5.1f}   "
              f"{f.gain_rad_s_per_unit[k] / g_true[k] - 1:+.4f} ({f.sigma_gain_rad_s_per_unit[k] / g_true[k]:.4f})"
              f"   {f.residual_rad_s[k] / noise_true:5.2f}      {1e3 * f.torque_nm[k]:.2f} ({1e3 * tq_true[k]:.2f})")
    print(f" coupling +z {np.round(f.cross_coupling_plus_z, 4)} +- {np.round(f.sigma_cross_coupling_plus_z, 4)}"
          f" (true {cp}); -z {np.round(f.cross_coupling_minus_z, 4)} +- "
          f"{np.round(f.sigma_cross_coupling_minus_z, 4)} (true {cm})")
    print(f" noise per axis / firing noise {np.round(f.noise_rad_s / noise_true, 2)}; expected with the "
          f"reconstruction's firing-rate error in quadrature: "
          f"{np.sqrt(noise_true**2 + recon**2) / noise_true:.2f}")
    # prediction: first half's calibration against the second half's measured changes
    half = ev.start_ticks < np.median(ev.start_ticks)
    f1 = fit_calibration(ev, ch, params.fit, select=half)
    pred, sp = predict_changes(f1, ev)
    mask = ~half & use
    rms, zz, n = prediction_residuals(ch.dw_rad_s, ch.sigma_rad_s, pred, sp, mask)
    print(f"prediction of the 2nd half by the 1st: rms {np.round(rms / ARCSEC_RAD, 4)} arcsec/s, "
          f"normalised {np.round(zz, 2)} (n {n})")
    # speed: one day of arrays, measurement + fit
    one = d["ticks"] < d["ticks"][0] + 86400 * 230400
    fone = d["f_ticks"] < d["ticks"][0] + 86400 * 230400
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        ev1, ch1, *_ = prepare_events(d["ticks"][one], d["rates"][one], d["f_ticks"][fone],
                                      d["f_thr"][fone], d["f_units"][fone], d["spins"], params=params)
        fit_calibration(ev1, ch1, params.fit)
        times.append(time.perf_counter() - t0)
    print(f"one day ({one.sum()} frames, {fone.sum()} firing records): measurement + fit "
          f"best {min(times):.3f} s, median {np.median(times):.3f} s")


if __name__ == "__main__":
    main()
