"""Speed of the gyro core (issue 20): one day of three gyros (~40 500 readings each) through the
per-orbit fits of eq. 8.2 (rates integrated over the readings once per window, then per gyro the
banded MA(1) GLS with bursts, periodic search, reweighting and sandwich errors), against the
bare least-squares solve of the same design on the same arrays. CPU time of this process, best
of five; synthetic readings with the simulator's noise model (tests/helpers/gyro_synth.py).

    .venv/bin/python bench/bench_gyro_core.py
"""
import pathlib
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hipcal_ros.calibrations.gyro.fit import design_eq82, fit_window  # noqa: E402
from hipcal_ros.calibrations.gyro.integrate import integrated_rates  # noqa: E402
from hipcal_ros.mission.constants import ARCSEC_RAD, FRAME_TICKS  # noqa: E402
from tests.helpers.gyro_synth import QUANTUM, T, rates, readings, ticks  # noqa: E402

ORBIT_FRAMES = 17973        # 38 343 s
DAY_FRAMES = 40500
GYROS = [(np.array([0.8660, 0.5000, 0.0010]), 0.21, 0.012),
         (np.array([-0.5000, 0.8660, -0.0008]), -0.15, 0.004),
         (np.array([0.0, 0.5422, 0.8403]), 0.12, 0.010)]


def main():
    rng = np.random.default_rng(1)
    w = rates(DAY_FRAMES, rng)
    tk = ticks(DAY_FRAMES)
    ys = [readings(w, r, d * ARCSEC_RAD, s * ARCSEC_RAD, rng)[0] for r, d, s in GYROS]
    att_ticks = tk + FRAME_TICKS // 2
    edges = list(range(0, DAY_FRAMES, ORBIT_FRAMES)) + [DAY_FRAMES]

    def stage():
        for lo, hi in zip(edges[:-1], edges[1:]):
            omega, valid = integrated_rates(att_ticks[lo:hi], w[lo:hi], tk[lo:hi], T)
            for y in ys:
                fit_window(tk[lo:hi], y[lo:hi], omega, integration_s=T, quantum_rad=QUANTUM,
                           exclude=~valid, drift_knot_s=3600.0)

    def bare():
        for lo, hi in zip(edges[:-1], edges[1:]):
            X = design_eq82(w[lo:hi], float(np.mean(w[lo:hi, 2])), np.ones((hi - lo, 1)))
            for y in ys:
                np.linalg.lstsq(X, y[lo:hi], rcond=None)

    for name, fn in (("stage core", stage), ("bare lstsq", bare)):
        best = np.inf
        for _ in range(5):
            t0 = time.process_time()
            fn()
            best = min(best, time.process_time() - t0)
        print(f"{name}: {best:.3f} s CPU for {len(ys)} gyros x {DAY_FRAMES} readings "
              f"({len(edges) - 1} windows)")


if __name__ == "__main__":
    main()
