"""Honesty of the thruster and torque calibrations' formal errors over many simulated seeds,
through the pipeline (`hipcal solve`: every stage, the torque node on the thruster node's
firings and calibrations; issues 21 and 22: 1 sigma coverage 68 +- 7 % over >= 50 seeds).

Per seed: `hipcal simulate --days DAYS` (default 3: five orbits make the first full thruster
window), `hipcal solve`, then against the truth:
- thruster: the last window of full length with every thruster determined (quality 0; one
  per seed, as the rolling windows overlap): zero points and gains of the six thrusters
  against the truth averaged over the window's days, the z thrusters' four x/y
  cross-couplings (their sigma is in ThrusterCalibration since the torque node predicts from
  it); the firings' measured - predicted change over sqrt(sigma_m^2 + sigma_p^2);
- torque: every determined term of every orbit with numbers (z = error / sigma), by group
  (Table 8.4's solar terms, the constants, the remaining z terms), the inertia ratios, the y
  and z magnetic moments.
Prints per seed one line and at the end, per quantity, the fraction of |z| within 1, 2 and
3 sigma (Gaussian: 68.3 / 95.4 / 99.7 %) and the rms z.

Usage: bench_torque.py [--seeds N] [--days D] [--first-seed S] [--keep DIR]
[--params FILE]  (default 3 seeds; 50 for the issues' figure: ~2.5 min a seed on 2 cores).
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hipcal_ros.accuracy import read_solutions  # noqa: E402
from hipcal_ros.calibrations.gyro.accuracy import latest, truth_orbits  # noqa: E402
from hipcal_ros.calibrations.thruster.accuracy import (  # noqa: E402
    ORBIT_DAYS,
    prediction_rms,
    truth_over,
)
from hipcal_ros.calibrations.thruster.report import stamp_s  # noqa: E402
from hipcal_ros.calibrations.torque.fit import (  # noqa: E402
    CONSTANT_TERMS,
    EXTRA_Z_TERMS,
    SOLAR_TERMS,
)
from hipcal_ros.mission.timescales import mission_day  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.sim.truth_reader import load_truth  # noqa: E402
from hipcal_ros.solve import solve  # noqa: E402
from hipcal_ros.topics import (  # noqa: E402
    ORBIT_EVENTS,
    THRUSTER_CALIBRATION,
    THRUSTER_FIRINGS,
    TORQUE_CALIBRATION,
)

GROUPS = {"solar (Table 8.4)": set(SOLAR_TERMS), "constants": set(CONSTANT_TERMS),
          "remaining z": set(EXTRA_Z_TERMS)}


def thruster_z(sol, truth) -> dict[str, np.ndarray]:
    """z of the last nominal window's zero points, gains and couplings (empty: none)."""
    cals = [c for c in latest(sol.get(THRUSTER_CALIBRATION, []),
                              lambda m: (m.first_orbit, m.last_orbit)).values()
            if int(c.quality) == 0]
    t = truth.thrusters
    if not cals or t is None:
        return {}
    c = max(cals, key=lambda m: m.last_orbit)
    end = float(mission_day(stamp_s(c)))
    tr = truth_over(t, end - (int(c.last_orbit) - int(c.first_orbit) + 1) * ORBIT_DAYS, end)
    coupling = np.r_[c.cross_coupling_plus_z, c.cross_coupling_minus_z]
    sigma_c = np.r_[c.sigma_cross_coupling_plus_z, c.sigma_cross_coupling_minus_z]
    true_c = np.r_[t.cross_coupling_plus_z, t.cross_coupling_minus_z]
    return {"zero points": (np.asarray(c.zero_point_units) - tr["zero_point_units"])
            / np.asarray(c.sigma_zero_point_units),
            "gains": (np.asarray(c.gain_rad_s_per_unit) - tr["gain_rad_s_per_unit"])
            / np.asarray(c.sigma_gain_rad_s_per_unit),
            "cross-couplings": (coupling - true_c) / sigma_c,
            "zp_error_units": np.asarray(c.zero_point_units) - tr["zero_point_units"],
            "gain_rel": np.asarray(c.gain_rad_s_per_unit) / tr["gain_rad_s_per_unit"] - 1,
            "coupling_error": coupling - true_c}


def torque_z(sol, truth) -> dict[str, np.ndarray]:
    """z of every determined term by group, the ratios and the y, z moments."""
    tr = truth.torques
    out: dict[str, list] = {k: [] for k in (*GROUPS, "inertia ratios", "moments y, z")}
    if tr is None:
        return {k: np.zeros(0) for k in out}
    numbers = truth_orbits(sol.get(ORBIT_EVENTS, []), truth)
    for orbit, c in sorted(latest(sol.get(TORQUE_CALIBRATION, []), lambda m: m.orbit).items()):
        values = np.asarray(c.value_rad_s2, float)
        o = numbers.get(int(orbit))
        if not np.isfinite(values).any() or o not in list(tr.orbit):
            continue
        for t, v, s in zip(list(c.term), values, c.sigma_rad_s2):
            if t in tr.term and np.isfinite(v) and np.isfinite(tr.value(o, t)):
                for g, names in GROUPS.items():
                    if t in names:
                        out[g].append((v - tr.value(o, t)) / s)
        out["inertia ratios"] += list((np.asarray(c.inertia_ratio) - tr.inertia_ratio)
                                      / np.asarray(c.sigma_inertia_ratio))
        m = np.asarray(c.magnetic_moment_am2, float)[1:]
        sm = np.asarray(c.sigma_magnetic_moment_am2, float)[1:]
        ok = np.isfinite(m) & np.isfinite(sm)
        out["moments y, z"] += list(((m - tr.magnetic_moment_am2[1:]) / sm)[ok])
    return {k: np.array(v, float) for k, v in out.items()}


def coverage(z: np.ndarray) -> str:
    z = z[np.isfinite(z)]
    if not z.size:
        return "no values"
    a = np.abs(z)
    return (f"{np.mean(a < 1) * 100:5.1f} / {np.mean(a < 2) * 100:5.1f} / "
            f"{np.mean(a < 3) * 100:5.1f} %  rms z {np.sqrt(np.mean(z**2)):.2f}  ({z.size})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--days", type=float, default=3.0)
    ap.add_argument("--first-seed", type=int, default=200)
    ap.add_argument("--keep", type=pathlib.Path, default=None,
                    help="keep (and reuse) each seed's simulation under this directory")
    ap.add_argument("--params", default=None, help="params file for `hipcal solve`")
    args = ap.parse_args()
    pooled: dict[str, list] = {}
    prediction = []
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or pathlib.Path(tmp)
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            t0 = time.perf_counter()
            run = root / f"sim_{seed}_{args.days:g}d"
            if not (run / "raw").is_dir():
                simulate(run, args.days, seed, progress=False)
            out = pathlib.Path(tmp) / f"solve_{seed}"
            code = solve(run / "raw", out, params=args.params, progress=False,
                         log=lambda m: None)
            if code != 0:
                print(f"seed {seed}: hipcal solve exit {code}", flush=True)
                continue
            sol, truth = read_solutions(out), load_truth(run / "truth")
            th, tq = thruster_z(sol, truth), torque_z(sol, truth)
            rms, n, zp = prediction_rms(sol.get(THRUSTER_FIRINGS, []))
            prediction.append(zp)
            for k, v in {**th, **tq}.items():
                pooled.setdefault(k, []).append(np.atleast_1d(v))
            line = f"seed {seed}: {time.perf_counter() - t0:.0f} s;"
            if th:
                line += (f" thruster |dzp| max {np.nanmax(np.abs(th['zp_error_units'])):.3f} "
                         f"units, |dgain| max {np.nanmax(np.abs(th['gain_rel'])) * 100:.2f} %, "
                         f"|dc| max {np.nanmax(np.abs(th['coupling_error'])):.4f};")
            else:
                line += " no nominal thruster window;"
            allz = np.concatenate([tq[g] for g in GROUPS])
            line += (f" firings (meas-pred)/sigma rms {zp:.2f} over {n}; torque {allz.size} terms "
                     f"rms z {np.sqrt(np.mean(allz**2)) if allz.size else np.nan:.2f}")
            print(line, flush=True)
    print(f"\n{args.seeds} seed(s) x {args.days:g} days in {time.perf_counter() - t_start:.0f} s;"
          " fraction of |z| within 1 / 2 / 3 sigma (Gaussian 68.3 / 95.4 / 99.7 %)")
    for key in ("zero points", "gains", "cross-couplings", *GROUPS, "inertia ratios",
                "moments y, z"):
        z = np.concatenate(pooled.get(key, [np.zeros(0)]))
        print(f"  {key:18s} {coverage(z)}")
    for key, unit, scale in (("zp_error_units", "units", 1.0), ("gain_rel", "%", 100.0),
                             ("coupling_error", "", 1.0)):
        v = np.concatenate(pooled.get(key, [np.zeros(0)]))
        v = v[np.isfinite(v)]
        if v.size:
            print(f"  {key:18s} rms {np.sqrt(np.mean(v**2)) * scale:.4f} {unit}, max "
                  f"{np.max(np.abs(v)) * scale:.4f} {unit}")
    p = np.array(prediction, float)
    if p.size:
        print(f"  firings (measured - predicted) / sigma: rms per seed median {np.nanmedian(p):.2f}"
              f" (range {np.nanmin(p):.2f}-{np.nanmax(p):.2f})")


if __name__ == "__main__":
    main()
