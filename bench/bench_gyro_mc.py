"""Honest errors of the gyro core over many seeds (issue 20): per orbit-long window (17 973
readings) of synthetic readings with the simulator's noise model, each term's truth inside
1 sigma (target 68 +- 7 %) and the scatter of the estimates over the formal error (target
<= 1.2), for gyros like the scenario's 1, 2 and 5; also noise and lag-1 against the realised
values.

    .venv/bin/python bench/bench_gyro_mc.py [SEEDS]
"""
import pathlib
import sys

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hipcal_ros.calibrations.gyro.fit import fit_window  # noqa: E402
from hipcal_ros.mission.constants import ARCSEC_RAD, MAS_RAD  # noqa: E402
from tests.helpers.gyro_synth import (  # noqa: E402
    QUANTUM,
    T,
    effective_noise,
    rates,
    readings,
    ticks,
)

N = 17973
GYROS = {1: (1.0002 * np.array([0.8660, 0.5000, 0.0010]), 0.21, 0.012),
         2: (0.99985 * np.array([-0.5000, 0.8660, -0.0008]), -0.15, 0.004),
         5: (1.0001 * np.array([0.0, 0.5422, 0.8403]) / np.linalg.norm([0.0, 0.5422, 0.8403]), 0.12, 0.010)}


def main():
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    tk = ticks(N)
    for gid, (resp, drift, sigma) in GYROS.items():
        z, dn, dl, dp = [], [], [], []
        for seed in range(seeds):
            rng = np.random.default_rng(1000 + seed)
            w = rates(N, rng)
            y, _ = readings(w, resp, drift * ARCSEC_RAD, sigma * ARCSEC_RAD, rng)
            f = fit_window(tk, y, w, integration_s=T, quantum_rad=QUANTUM, drift_knot_s=3600.0)
            pred = resp[2] * f.mean_scan_rate_rad_s + drift * ARCSEC_RAD
            z.append(np.r_[f.response - resp, f.drift_rad_s - drift * ARCSEC_RAD,
                           f.predicted_rate_rad_s - pred]
                     / np.r_[f.errors, f.predicted_rate_err_rad_s])
            dp.append((f.predicted_rate_rad_s - pred) / MAS_RAD)
            s_true, r_true = effective_noise(sigma * ARCSEC_RAD)
            dn.append(f.noise.sigma_rad_s / s_true - 1)
            dl.append(f.noise.lag1 - r_true)
        z = np.array(z)
        inside = np.mean(np.abs(z) < 1, axis=0) * 100
        scatter = np.std(z, axis=0)
        print(f"gyro {gid}: inside 1 sigma % (rx ry rz drift pred) {np.round(inside, 0)}; "
              f"scatter/formal {np.round(scatter, 2)}; pred max |d| {np.max(np.abs(dp)):.3f} mas/s; "
              f"noise max |d| {100 * np.max(np.abs(dn)):.1f} %; lag-1 max |d| {np.max(np.abs(dl)):.3f}")


if __name__ == "__main__":
    main()
