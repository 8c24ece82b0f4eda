"""The calibration pipeline end to end: `hipcal solve` (the stages on the bag, no DDS: the
baseline) against `hipcal reprocess` in separate processes and composed in one process, on
the same bag in the same run; each must record the same solutions.

Usage: bench_pipeline.py [BAG]   (default: a 10-day simulated bag made here)
"""
import pathlib
import subprocess
import sys
import tempfile
import time

from common import bag_from_argv

from hipcal_ros.bag import BagReader


def timed(*args) -> float:
    t0 = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "hipcal_ros.cli", *map(str, args), "--quiet"],
                            capture_output=True, text=True)
    if result.returncode:
        raise SystemExit(result.stderr[-3000:])
    return time.perf_counter() - t0


def main():
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        bag = bag_from_argv(tmp)
        reader = BagReader(bag)
        print(f"bag {bag}: {reader.message_count} blocks")
        base = timed("solve", bag, "--out", tmp / "solve")
        solutions = BagReader(tmp / "solve").topics
        print(f"  baseline, hipcal solve (no DDS): {base:6.2f} s "
              f"({', '.join(f'{t} {i.message_count}' for t, i in sorted(solutions.items()))})")
        for label, extra in (("reprocess, separate processes", []),
                             ("reprocess, single process", ["--single-process"])):
            out = tmp / label.split(", ")[1].replace(" ", "_")
            wall = timed("reprocess", bag, "--out", out, *extra)
            got = {t: i.message_count for t, i in BagReader(out).topics.items()
                   if t in solutions}
            same = got == {t: i.message_count for t, i in solutions.items()}
            print(f"  {label:<31} {wall:6.2f} s (x{wall / base:.1f} the baseline's time, "
                  f"incl. start-up and discovery; solution counts {'equal' if same else got})")


if __name__ == "__main__":
    main()
