"""Table 8.4 over a simulated run (issue 22: "over a simulated 30-day run the Table 8.4
coefficients recovered within 3 sigma of the scenario's values"; magnetic moments y and z
within 0.1 A m^2).

`hipcal simulate --days DAYS --seed SEED` (default 30 days, seed 1), `hipcal solve` of every
stage, then the report's own table (:func:`hipcal_ros.calibrations.torque.report.torque_trends`:
per term the run's weighted mean of the orbits' coefficients with its error, scaled by
sqrt(chi2/dof) when the orbits scatter more than their errors say, against the truth's mean
over the same orbits) and, per orbit, the y and z moments against the truth. Prints per term
mean, sigma, truth, z, chi2/dof and orbits; per group the fraction within 3 sigma; the
moments' largest error; the additional gyros' induced torques when the run has any.

Usage: bench_torque_trends.py [--days D] [--seed S] [--keep DIR] [--params FILE]
(~10 s a simulated day to simulate and solve on 2 cores).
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

from hipcal_ros.calibrations.torque import report  # noqa: E402
from hipcal_ros.calibrations.torque.fit import (  # noqa: E402
    CONSTANT_TERMS,
    EXTRA_Z_TERMS,
    SOLAR_TERMS,
)
from hipcal_ros.report.data import read_input  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.sim.truth_reader import load_truth  # noqa: E402
from hipcal_ros.solve import solve  # noqa: E402
from hipcal_ros.topics import TORQUE_CALIBRATION  # noqa: E402

GROUPS = {"Table 8.4 (solar)": SOLAR_TERMS, "constants": CONSTANT_TERMS,
          "remaining z": EXTRA_Z_TERMS}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--days", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--keep", type=pathlib.Path, default=None,
                    help="keep (and reuse) the simulation under this directory")
    ap.add_argument("--params", default=None, help="params file for `hipcal solve`")
    args = ap.parse_args()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        run = (args.keep or pathlib.Path(tmp)) / f"sim_{args.seed}_{args.days:g}d"
        if not (run / "raw").is_dir():
            simulate(run, args.days, args.seed, progress=False)
        t_sim = time.perf_counter() - t0
        out = pathlib.Path(tmp) / "solved"
        if solve(run / "raw", out, params=args.params, progress=False, log=lambda m: None):
            print("hipcal solve failed")
            return 1
        data = read_input(out).blocks
        truth = load_truth(run / "truth")
    t_all = time.perf_counter() - t0
    cals = report.calibrations(data)
    n_orbits = len({int(c.orbit) for c in data[TORQUE_CALIBRATION]})
    print(f"{args.days:g} days, seed {args.seed}: {len(cals)} of {n_orbits} orbits with "
          f"numbers; simulate {t_sim:.0f} s, in all {t_all:.0f} s")
    table = report.torque_trends(data, truth)
    rows = {v[0]: v for v in table.values}
    print(f"  {'term':9s} {'mean':>10s} {'sigma':>8s} {'truth':>10s} {'z':>6s} "
          f"{'chi2/dof':>8s} {'orbits':>6s}   (mas/s^2, solar terms at 1 AU)")
    for term in report.TREND_TERMS:
        _, mean, sigma, chi2, n, *_, t_mean, z = rows[term]
        print(f"  {term:9s} {mean:10.5f} {sigma:8.5f} {t_mean:10.5f} {z:6.2f} {chi2:8.2f} "
              f"{n:6d}")
    for name, terms in GROUPS.items():
        z = np.array([rows[t][-1] for t in terms], float)
        z = z[np.isfinite(z)]
        print(f"  {name:18s} {np.mean(np.abs(z) < 3) * 100:5.1f} % within 3 sigma, "
              f"{np.mean(np.abs(z) < 1) * 100:5.1f} % within 1, max |z| "
              f"{np.max(np.abs(z)):.2f} ({z.size} terms)")
    if truth.torques is not None:
        m = np.array([np.asarray(c.magnetic_moment_am2, float)[1:] for c in cals])
        err = m - truth.torques.magnetic_moment_am2[1:]
        ok = np.isfinite(err)
        print(f"  moments y, z: per orbit error max {np.max(np.abs(err[ok])):.4f} A m^2 "
              f"(criterion 0.1), rms {np.sqrt(np.mean(err[ok] ** 2)):.4f} over "
              f"{int(ok.sum())} values")
    gyro = report.gyro_induced(data, truth)
    print("  additional gyros (orbit, gyro, x and y offsets mas/s^2, torques uN m):"
          + ("" if gyro.rows else " none; " + gyro.note.split(";")[0]))
    for r in gyro.rows:
        print("    " + "  ".join(r[:6]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
