"""`hipcal solve` with every calibration stage chained: the CPU each stage takes per day of
data, what is spent outside the stages (reading, decoding, encoding, writing the bag), and
the solve's speed in × real time; optionally a check that the solutions are those of an
earlier run, field for field and bit for bit.

Usage:
    bench_speed.py [--bag RAW | --days D --seed S] [--repeat N] [--save NPZ] [--check NPZ]

Without ``--bag`` a D-day bag (default 2 days, seed 31) is simulated into a temporary folder.
The solve runs in this process (``hipcal_ros.solve.solve``), ``--repeat`` times (the figures
of the run with the least CPU are printed; each stage's CPU is its ``on_block`` and ``on_end``
calls, which never nest: what a stage emits is routed after its call returns). ``--save``
writes every solution topic's fields (tests/helpers/reference.py's flatten) of the last run
to NPZ; ``--check`` compares the last run with such a file and exits 1 naming the first
differences. The CPU is the process's (``time.process_time``: every thread, so a BLAS
library's own threads count too); the wall time is beside it, and on a shared machine it is
the CPU that says what a stage costs.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

# as `hipcal solve` runs (hipcal_ros/cli.py): one BLAS thread, set before numpy loads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

DAY_S = 86400.0


def simulate(days: float, seed: int, out: pathlib.Path) -> pathlib.Path:
    subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "simulate", "--days", f"{days:g}",
                    "--seed", str(seed), "--out", str(out), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    return out / "raw"


def data_days(bag: pathlib.Path) -> float:
    """The span of the bag's data: first to last ephemeris sample, days."""
    from hipcal_ros.bag import BagReader
    from hipcal_ros.convert import to_block
    t = [to_block(msg).utc_s for _, msg in BagReader(bag).decoded(["/hipparcos/orbit/ephemeris"])]
    return float(max(x.max() for x in t) - min(x.min() for x in t)) / DAY_S


class StageClock:
    """CPU seconds of each stage's ``on_block`` and ``on_end`` (their classes' methods
    wrapped for the run; nothing nests, see the module docstring)."""

    def __init__(self):
        self.cpu: dict[str, float] = {}
        self._saved: list = []

    def __enter__(self):
        from hipcal_ros.solve import stage_classes
        for cls in stage_classes():
            for name in ("on_block", "on_end"):
                original = cls.__dict__.get(name)
                if original is None:
                    continue
                self._saved.append((cls, name, original))
                setattr(cls, name, self._wrap(cls.name, original))
        return self

    def _wrap(self, stage: str, fn):
        cpu = self.cpu

        def timed(*args, **kwargs):
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                cpu[stage] = cpu.get(stage, 0.0) + time.process_time() - t0
        return timed

    def __exit__(self, *exc):
        for cls, name, original in self._saved:
            setattr(cls, name, original)


def run_once(bag: pathlib.Path, out: pathlib.Path) -> tuple[dict[str, float], float, float]:
    from hipcal_ros.solve import solve
    shutil.rmtree(out, ignore_errors=True)
    with StageClock() as clock:
        c0, w0 = time.process_time(), time.perf_counter()
        status = solve(bag, out, progress=False, log=lambda m: None)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    if status:
        raise SystemExit(f"hipcal solve exited {status}")
    return clock.cpu, cpu, wall


def solutions(out: pathlib.Path):
    from hipcal_ros.bag import BagReader
    from hipcal_ros.convert import to_block
    reader = BagReader(out)
    topics = sorted(reader.topics)
    return [(m.topic, to_block(msg)) for m, msg in reader.decoded(topics)], tuple(topics)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", type=pathlib.Path, help="raw bag (default: simulate one)")
    ap.add_argument("--days", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--save", type=pathlib.Path, help="write the solutions' fields to NPZ")
    ap.add_argument("--check", type=pathlib.Path, help="compare the solutions with NPZ")
    args = ap.parse_args(argv)
    from helpers import reference
    with tempfile.TemporaryDirectory(prefix="bench_speed_") as tmp:
        tmp = pathlib.Path(tmp)
        bag = args.bag or simulate(args.days, args.seed, tmp / "sim")
        days = data_days(bag)
        best = None
        for _ in range(max(args.repeat, 1)):
            got = run_once(bag, tmp / "solved")
            if best is None or got[1] < best[1]:
                best = got
        stages, cpu, wall = best
        print(f"bag {bag}: {days:.3f} days of data; hipcal solve, every stage chained, "
              f"best of {max(args.repeat, 1)}")
        print(f"  {'stage':<10} {'CPU s':>8} {'CPU s/day':>10} {'share':>7}")
        for name, s in stages.items():
            print(f"  {name:<10} {s:8.3f} {s / days:10.3f} {s / cpu:7.1%}")
        rest = cpu - sum(stages.values())
        print(f"  {'outside':<10} {rest:8.3f} {rest / days:10.3f} {rest / cpu:7.1%}   "
              "(bag read, decode, encode, write)")
        print(f"  {'total':<10} {cpu:8.3f} {cpu / days:10.3f}   wall {wall:.3f} s")
        print(f"  speed: {days * DAY_S / cpu:,.0f}x real time on CPU, "
              f"{days * DAY_S / wall:,.0f}x on the wall clock")
        emitted, topics = solutions(tmp / "solved")
        if args.save:
            reference.save(args.save, emitted, topics)
            print(f"  solutions saved to {args.save} ({len(emitted)} messages)")
        if args.check:
            diff = reference.differences(args.check, emitted, topics)
            if diff:
                print("  DIFFERENT from " + str(args.check) + ":\n    " + "\n    ".join(diff))
                return 1
            print(f"  the same {len(emitted)} solution messages as {args.check}, field for "
                  f"field, bit for bit ({', '.join(topics)})")
    return 0


if __name__ == "__main__":
    status = main()
    if status:               # (0: no exit, so that run_all.py goes on to the next script)
        sys.exit(status)
