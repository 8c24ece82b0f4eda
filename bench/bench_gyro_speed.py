"""Speed of the gyro stage alone (issue 20: one day of three gyros, ~40 500 frames each, through
the stage in <= 0.3 s on one core), against the bare least-squares solve of eq. 8.2 on the
same arrays, in the same run.

A simulated run (default scenario) is solved through the orbit, time tagging and gyro stages
once (``hipcal solve``'s chain, no DDS), recording every block the gyro stage is given; then a
fresh :class:`GyroStage` is fed those blocks ``--repeat`` times and its CPU is taken
(``time.process_time``, one BLAS thread, min and median of the runs). The baseline: per gyro
and orbit window, ``numpy.linalg.lstsq`` of the stage's own design matrix of eq. 8.2 (the
integrated reconstructed rates, w_z less the mean scan rate, the drift's hat basis) over the
readings the stage used, on the arrays the stage gave ``fit_window`` (same min/median).
Then the stage's CPU by component (each function wrapped, one run: the wrappers add a little).

Usage:
    bench_gyro_speed.py [--days D] [--seed S] [--repeat N]      (default 1 day, seed 1, 5)
"""
from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")     # as `hipcal solve` runs (cli.py)
REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from common import cpu, cpu_by_part, stage_inputs  # noqa: E402

from hipcal_ros.calibrations.gyro import fit as fit_module  # noqa: E402
from hipcal_ros.calibrations.gyro import stage as stage_module  # noqa: E402
from hipcal_ros.calibrations.gyro.fit import design_eq82, hat_basis  # noqa: E402
from hipcal_ros.estimators.base import config_from  # noqa: E402
from hipcal_ros.mission.constants import OBT_TICK_HZ  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.topics import GYRO_READINGS  # noqa: E402

DAY_S = 86400.0
GyroStage, GyroConfig = stage_module.GyroStage, stage_module.GyroConfig
#: the stage's parts timed in the breakdown: (module or class, function name)
PARTS = [(stage_module, "find_destorages"), (stage_module, "fit_window"),
         (stage_module, "integrated_rates"), (stage_module, "calibrated_rates"),
         (fit_module, "gls_solve_augmented"), (fit_module, "ma1_noise"),
         (fit_module, "find_bursts"), (fit_module, "find_periodic"),
         (GyroStage, "_emit_rates"), (GyroStage, "_rate_residuals"),
         (GyroStage, "_screen_and_hold"), (GyroStage, "_take"), (GyroStage, "_add_attitude")]


def run_stage(inputs) -> int:
    stage = GyroStage(config_from(GyroConfig, {}))
    out = []
    for topic, block in inputs:
        out += stage.on_block(topic, block)
    out += stage.on_end()
    return len(out)


def fit_inputs(inputs) -> list:
    """The arrays of every fit_window call of one stage run, with its options."""
    calls: list = []
    original = stage_module.fit_window

    def fit_window(*args, **kwargs):
        calls.append((args, kwargs))
        return original(*args, **kwargs)
    stage_module.fit_window = fit_window
    try:
        run_stage(inputs)
    finally:
        stage_module.fit_window = original
    return calls


def bare_designs(calls) -> list:
    """Per fit: the stage's design matrix of eq. 8.2 over the readings it could use, and
    those readings (as fit_window builds them, before its reweighting)."""
    out = []
    for (ticks, y, omega), kw in ((c[0][:3], c[1]) for c in calls):
        ticks, y, omega = np.asarray(ticks, np.int64), np.asarray(y), np.asarray(omega)
        base = np.isfinite(y) & np.all(np.isfinite(omega), axis=1) & ~np.asarray(kw["exclude"])
        t_s = (ticks - ticks[0]) / OBT_TICK_HZ
        knot_s = kw.get("drift_knot_s")
        if knot_s:
            m = max(1, int(round((t_s[-1] - t_s[0]) / knot_s)))
            basis = hat_basis(t_s, np.linspace(t_s[0], t_s[-1] + 1e-9, m + 1))
        else:
            basis = np.ones((len(t_s), 1))
        X = design_eq82(np.where(np.isfinite(omega), omega, 0.0),
                        float(np.mean(omega[base, 2])), basis)
        out.append((np.ascontiguousarray(X[base]), y[base]))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--days", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_gyro_speed_") as tmp:
        run = pathlib.Path(tmp) / "run"
        simulate(run, args.days, args.seed, progress=False)
        inputs = stage_inputs(GyroStage, run / "raw", pathlib.Path(tmp) / "solved",
                              ["orbit", "timetag", "gyro"])
    readings: dict[int, int] = {}
    lo, hi = np.inf, -np.inf
    for topic, block in inputs:
        if topic == GYRO_READINGS and len(block):
            readings[int(block.gyro_id)] = readings.get(int(block.gyro_id), 0) + len(block)
            t = block.obt_ticks.astype(np.int64)
            lo, hi = min(lo, float(t[0])), max(hi, float(t[-1]))
    days = (hi - lo) / OBT_TICK_HZ / DAY_S
    calls = fit_inputs(inputs)
    designs = bare_designs(calls)
    stage_s = cpu(lambda: run_stage(inputs), args.repeat)

    def bare():
        for X, y in designs:
            np.linalg.lstsq(X, y, rcond=None)
    bare_s = cpu(bare, args.repeat)
    print(f"gyro stage alone, {args.days:g} simulated day(s), seed {args.seed}: {days:.3f} days "
          f"of readings, gyros {sorted(readings)} with {', '.join(map(str, readings.values()))} "
          f"readings; {len(calls)} (orbit, gyro) fits; CPU of {args.repeat} runs, one BLAS "
          "thread")
    for name, s in (("stage", stage_s), ("bare lstsq", bare_s)):
        print(f"  {name:<11} min {min(s):.3f} s, median {np.median(s):.3f} s: "
              f"{min(s) / days:.3f} / {np.median(s) / days:.3f} s per day")
    cols = sorted({X.shape[1] for X, _ in designs})
    print(f"  stage / bare lstsq (eq. 8.2 on the stage's own {cols[0]}-{cols[-1]}-column "
          f"designs, the same readings): {min(stage_s) / min(bare_s):.0f}x (min), "
          f"{np.median(stage_s) / np.median(bare_s):.0f}x (median)")
    total, spent = cpu_by_part(PARTS, lambda: run_stage(inputs))
    print(f"  by component (one wrapped run, {total:.3f} s; nested parts are inside their "
          "callers: fit_window holds gls_solve_augmented, ma1_noise, find_bursts, "
          "find_periodic; _emit_rates and _rate_residuals hold calibrated_rates):")
    for name, s in sorted(spent.items(), key=lambda kv: -kv[1]):
        print(f"    {name:<22} {s:6.3f} s  {s / days:6.3f} s/day  {s / total:6.1%}")
    return 0


if __name__ == "__main__":
    status = main()
    if status:
        sys.exit(status)
