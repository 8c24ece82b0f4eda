"""Monte Carlo of the clock node's formal errors: over many seeds, is the truth within 1σ about
68 % of the time, within 2σ 95 %, within 3σ 99.7 %?

Each seed is a short default-scenario run through the orbit, time tagging and clock stages (no
DDS). Formats within an orbit share most of their error, so each closed orbit gives one sample
per yardstick, each a z = error / σ:
- ``offset``: the model against the bare truth at the orbit's middle format of calibrated delay;
- ``offset_uncalibrated``: the same at its middle format of uncalibrated delay (if it has one);
- ``mean_rate``: the orbit's mean drift rate against the truth's mean over the same span.

Usage: bench_clock_mc.py [SEEDS] [DAYS]  (default 20 seeds of 2 days).
"""
import pathlib
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from helpers.clock_data import latest, run_clock, upstream  # noqa: E402
from hipcal_ros.calibrations.clock.accuracy import latest_formats, orbit_z  # noqa: E402
from hipcal_ros.estimators.clock import TAGGED_TOPIC  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.sim.truth_reader import load_truth  # noqa: E402


def main(seeds: int, days: float) -> None:
    samples: dict[str, list[float]] = {}
    t0 = time.perf_counter()
    for seed in range(1, seeds + 1):
        with tempfile.TemporaryDirectory() as tmp:
            run = pathlib.Path(tmp) / "run"
            simulate(run, days, seed, progress=False)
            blocks = upstream(run, goldstone_from_launch=False)
            truth = load_truth(run)
        _stage, out, _rejected = run_clock(blocks)
        z = orbit_z(latest(out), latest_formats([b for t, b in blocks if t == TAGGED_TOPIC]),
                    truth)
        got: dict[str, list[float]] = {"offset": [], "offset_uncalibrated": [], "mean_rate": []}
        for by_key in z.values():
            for key, value in by_key.items():
                got[key].append(value)
        for key, values in got.items():
            samples.setdefault(key, []).extend(values)
        print(f"  seed {seed}: " + ", ".join(f"{k} {len(v)}" for k, v in got.items())
              + f" ({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"{seeds} seeds of {days:g} d: fraction of |z| within 1/2/3 sigma (Gaussian: "
          "68.3/95.4/99.7 %), rms z")
    for key, values in samples.items():
        a = np.abs(np.array(values))
        if a.size:
            print(f"  {key:20s} n {a.size:4d}: {np.mean(a <= 1) * 100:5.1f} / "
                  f"{np.mean(a <= 2) * 100:5.1f} / {np.mean(a <= 3) * 100:5.1f} %, rms "
                  f"{np.sqrt(np.mean(a ** 2)):.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20,
         float(sys.argv[2]) if len(sys.argv) > 2 else 2.0)
