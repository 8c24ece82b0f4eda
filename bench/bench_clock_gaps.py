"""The clock's formal errors at every OBT, tagged or not, on issue 23's four audit cases: the
fractions within 1/2/3 sigma (a Gaussian's: 68.3 / 95.4 / 99.7 %), rms z and max |z| per case
and pooled, over every corrected format (``offset_*`` of the clock accuracy check) and over
every untagged OBT of the solutions' spans (``untagged_*``: each format counter in a gap,
between passes and at hand-overs). The issue asks >= 63 / 93 / 99 % over the four cases.

The cases (the audit's): default 10 days from 1990-06-01 (seed 21); the stress scenario, 3
days over the 1990-01-01 leap second (seed 22); default 3 days from 1990-12-30 (seed 23, over
the 1991-01-01 leap second); 6 days from 1990-03-10 in the eclipse season with 30x the lock-in
rate and heater anomalies at 120 a year (seed 24). Each is simulated, run through the orbit and
time tagging stages as `hipcal solve` chains them (no DDS) and then the clock stage.

Usage: bench_clock_gaps.py [KEEP_DIR] [CASE ...]  (KEEP_DIR keeps each case's simulation and
its upstream blocks, reused by a later call; CASE: 21, 22, 23, 24, default all four).
"""
import pathlib
import pickle
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from helpers.clock_data import run_clock, upstream  # noqa: E402
from hipcal_ros.calibrations.clock.accuracy import clock_accuracy  # noqa: E402
from hipcal_ros.estimators.clock import TAGGED_TOPIC  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.sim.truth_reader import load_truth  # noqa: E402

CONFIG = pathlib.Path(__file__).resolve().parents[1] / "hipcal_ros" / "config"
#: the default per-(re)lock lock-in probabilities (scenario_default.yaml) times 30
LOCKINS_X30 = {"ODW": 0.0, "PER": 30 * 0.00028, "KRU": 30 * 0.0019, "GDS": 30 * 0.0032}
#: seed -> (label, days, start, scenario file, overrides, Goldstone from launch)
CASES = {
    21: ("default 10 d from 1990-06-01", 10.0, "1990-06-01", None, None, False),
    22: ("stress 3 d (1990-01-01 leap second)", 3.0, None, CONFIG / "scenario_stress.yaml",
         None, True),
    23: ("default 3 d from 1990-12-30", 3.0, "1990-12-30", None, None, False),
    24: ("6 d from 1990-03-10, lock-ins x30, heater 120/yr", 6.0, "1990-03-10", None,
         {"ground": {"lockin_probability_per_lock": LOCKINS_X30},
          "clock": {"heater_anomaly_rate_per_year": 120.0}}, False),
}
KEYS = (("offset", "every format"), ("untagged", "untagged OBT"))


def case_inputs(keep: pathlib.Path, seed: int):
    """(upstream blocks, truth) of one case, simulated and run through orbit + timetag once
    and kept in keep/seed<seed>."""
    label, days, start, scenario, overrides, gds = CASES[seed]
    run = keep / f"seed{seed}"
    cache = run / "upstream.pkl"
    if not (run / "raw").exists():
        t0 = time.perf_counter()
        simulate(run, days, seed, start=start, scenario_path=scenario, overrides=overrides,
                 progress=False)
        print(f"  seed {seed}: simulated {days:g} d in {time.perf_counter() - t0:.0f} s",
              flush=True)
    if cache.exists():
        blocks = pickle.loads(cache.read_bytes())
    else:
        blocks = upstream(run, goldstone_from_launch=gds)
        cache.write_bytes(pickle.dumps(blocks))
    return blocks, load_truth(run)


def line(fig: dict, key: str) -> str:
    return (f"{fig[f'{key}_n']:6.0f}: {fig[f'{key}_within_1_sigma'] * 100:5.1f} / "
            f"{fig[f'{key}_within_2_sigma'] * 100:5.1f} / "
            f"{fig[f'{key}_within_3_sigma'] * 100:5.1f} %, rms z {fig[f'{key}_rms_z']:.2f}, "
            f"max |z| {fig[f'{key}_max_abs_z']:.1f}")


def pooled(figs: list[dict], key: str) -> dict:
    """The fractions, rms z and max |z| over the cases' points together."""
    have = [f for f in figs if f"{key}_n" in f]
    n = np.array([f[f"{key}_n"] for f in have])
    out = {f"{key}_n": float(n.sum())}
    for k in (1, 2, 3):
        out[f"{key}_within_{k}_sigma"] = float(
            sum(f[f"{key}_within_{k}_sigma"] * m for f, m in zip(have, n)) / n.sum())
    out[f"{key}_rms_z"] = float(np.sqrt(sum(f[f"{key}_rms_z"] ** 2 * m
                                            for f, m in zip(have, n)) / n.sum()))
    out[f"{key}_max_abs_z"] = float(max(f[f"{key}_max_abs_z"] for f in have))
    return out


def main(keep: pathlib.Path, seeds: list[int]) -> None:
    figs = []
    for seed in seeds:
        blocks, truth = case_inputs(keep, seed)
        t0 = time.perf_counter()
        _stage, out, _rejected = run_clock(blocks)
        wall = time.perf_counter() - t0
        fig = clock_accuracy(out, [b for t, b in blocks if t == TAGGED_TOPIC], truth)
        figs.append(fig)
        print(f"seed {seed}, {CASES[seed][0]} (clock stage {wall:.0f} s):")
        for key, what in KEYS:
            if f"{key}_n" in fig:
                print(f"  {what:14s} {line(fig, key)}")
        print(f"  untagged OBT vs truth rms {fig.get('untagged_rms_s', np.nan) * 1e6:.0f} us "
              f"(sigma median {fig.get('untagged_sigma_median_s', np.nan) * 1e6:.0f} us); "
              f"calibrated formats rms {fig.get('offset_calibrated_rms_s', np.nan) * 1e6:.0f} us, "
              f"chi2 {fig.get('offset_calibrated_chi2', np.nan):.2f}; uncalibrated rms "
              f"{fig.get('offset_uncalibrated_rms_s', np.nan) * 1e6:.0f} us, chi2 "
              f"{fig.get('offset_uncalibrated_chi2', np.nan):.2f}", flush=True)
    if len(figs) > 1:
        print(f"pooled over seeds {seeds} (Gaussian 68.3 / 95.4 / 99.7 %; the issue asks "
              f">= 63 / 93 / 99 %):")
        for key, what in KEYS:
            print(f"  {what:14s} {line(pooled(figs, key), key)}")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(pathlib.Path(sys.argv[1]), [int(a) for a in sys.argv[2:]] or list(CASES))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(pathlib.Path(tmp), list(CASES))
