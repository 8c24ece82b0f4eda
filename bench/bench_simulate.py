"""Simulator speed and memory: wall time per simulated day and peak RSS for 1, 10, 100 days.

Each span runs in its own process (`hipcal simulate`), so peak RSS is that run's own. The
baseline, measured in the same run, is the 1-day run: the ratios show whether time grows
linearly and memory stays flat with the span. Usage: bench_simulate.py [DAYS ...]
"""
import pathlib
import resource
import subprocess
import sys
import tempfile
import time


def run(days: float, out: pathlib.Path) -> tuple[float, float]:
    t0 = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "simulate", "--days", str(days),
                    "--seed", "1", "--out", str(out), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return wall, max(peak, before) / 1024.0


def main(spans):
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for days in spans:
            wall, rss = run(days, pathlib.Path(tmp) / f"d{days}")
            raw = sum(f.stat().st_size for f in (pathlib.Path(tmp) / f"d{days}" / "raw").glob("*"))
            rows.append((days, wall, rss, raw))
            print(f"  {days:6.1f} d: {wall:7.1f} s wall, {wall / days:5.2f} s/day "
                  f"({days * 86400 / wall:8.0f}x real time), peak RSS {rss:6.0f} MB, "
                  f"raw bag {raw / 1e6 / days:5.2f} MB/day", flush=True)
    base = rows[0]
    for days, wall, rss, _ in rows[1:]:
        print(f"  {days:g} d vs {base[0]:g} d: time per day x{(wall / days) / (base[1] / base[0]):.2f}, "
              f"peak RSS x{rss / base[2]:.2f}")
    print(f"  full mission (1230 d) at the {rows[-1][0]:g}-day rate: "
          f"{1230 * rows[-1][1] / rows[-1][0] / 60:.0f} min")


if __name__ == "__main__":
    main([float(a) for a in sys.argv[1:]] or [1.0, 10.0, 100.0])
