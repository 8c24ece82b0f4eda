"""Honest errors of the gyro node over many seeds (issue 20), at node level: each seed a short
default-scenario simulation through `hipcal solve` of the orbit, time tagging and gyro stages
(what the node runs over DDS, no DDS here), every whole orbit's GyroCalibration judged by the
gyro accuracy check's comparison with the simulator's truth (response, orbit-mean drift,
effective noise and lag-1; calibrations/gyro/accuracy.py). Unlike bench_gyro_mc.py (synthetic
readings, the core alone), the inputs here are the simulator's telemetry: reconstructed rates
with their own smooth errors, bursts, de-storages and the periodic term all present.

Printed per parameter over all seeds: the fraction of |z| within 1/2/3 sigma (target 68 +- 7 %
within 1 sigma) and the scatter of the errors over the mean formal error (target <= 1.2), then
the noise-level and lag-1 errors (targets: within 5 %, within 0.03) and the calibrated rates'
z rms against the true rates (target <= 1.2).

Usage: bench_gyro_mc_stage.py [SEEDS] [DAYS]   (default 20 seeds of 1 day; 50 for the issue)
"""
import pathlib
import sys
import tempfile
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hipcal_ros.accuracy import read_solutions  # noqa: E402
from hipcal_ros.calibrations.gyro.accuracy import compare_calibrations, compare_rates  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.sim.truth_reader import load_truth  # noqa: E402
from hipcal_ros.solve import solve  # noqa: E402
from hipcal_ros.topics import GYRO_CALIBRATION, GYRO_RATES, ORBIT_EVENTS  # noqa: E402

NODES = ["orbit", "timetag", "gyro"]
PARAMETERS = ("response x", "response y", "response z", "drift")


def one_seed(seed: int, days: float) -> tuple[list[dict], tuple | None]:
    with tempfile.TemporaryDirectory() as tmp:
        run = pathlib.Path(tmp) / "run"
        simulate(run, days, seed, progress=False)
        out = pathlib.Path(tmp) / "solve"
        code = solve(run / "raw", out, nodes=NODES, progress=False, log=lambda m: None)
        if code != 0:
            raise SystemExit(f"seed {seed}: hipcal solve exited {code}")
        solutions = read_solutions(out)
        truth = load_truth(run)
        rows = compare_calibrations(solutions.get(GYRO_CALIBRATION, []), truth,
                                    solutions.get(ORBIT_EVENTS, []))
        rates = compare_rates(solutions.get(GYRO_RATES, []), truth)
    return rows, rates


def main(seeds: int, days: float) -> None:
    rows: list[dict] = []
    rate_res, rate_sig = [], []
    t0 = time.perf_counter()
    for seed in range(1, seeds + 1):
        got, rates = one_seed(seed, days)
        rows += got
        if rates is not None:
            rate_res.append(rates[0])
            rate_sig.append(rates[1])
        print(f"  seed {seed}: {len(got)} orbit calibration(s) compared "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    if not rows:
        raise SystemExit("no orbit calibration compared")
    z = np.array([np.r_[r["z_response"], r["z_drift"]] for r in rows])
    d = np.array([np.r_[r["d_response"], r["d_drift"]] for r in rows])
    sigma = np.abs(d / z)
    print(f"{seeds} seeds of {days:g} d, {len(rows)} (orbit, gyro) calibrations: |z| within "
          "1/2/3 sigma (Gaussian 68.3/95.4/99.7 %), scatter of the errors / mean formal error")
    for k, name in enumerate(PARAMETERS):
        a = np.abs(z[:, k])
        print(f"  {name:11s} {np.mean(a <= 1) * 100:5.1f} / {np.mean(a <= 2) * 100:5.1f} / "
              f"{np.mean(a <= 3) * 100:5.1f} %, rms z {np.sqrt(np.mean(a ** 2)):.2f}, "
              f"scatter/sigma {np.std(d[:, k]) / np.mean(sigma[:, k]):.2f}")
    noise = np.abs([r["noise_rel"] for r in rows])
    lag1 = np.abs([r["d_lag1"] for r in rows])
    print(f"  noise level: |error| median {100 * np.median(noise):.1f} %, max "
          f"{100 * noise.max():.1f} %, within 5 %: {100 * np.mean(noise <= 0.05):.1f} %")
    print(f"  lag-1: |error| median {np.median(lag1):.3f}, max {lag1.max():.3f}, within 0.03: "
          f"{100 * np.mean(lag1 <= 0.03):.1f} %")
    if rate_res:
        zr = np.concatenate(rate_res) / np.concatenate(rate_sig)
        print("  calibrated rates against the true rates: z rms x/y/z "
              + "/".join(f"{v:.2f}" for v in np.sqrt(np.mean(zr ** 2, axis=0)))
              + f" over {len(zr)} frames")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20,
         float(sys.argv[2]) if len(sys.argv) > 2 else 1.0)
