"""`hipcal report` over a long simulated run: time to read the solutions bag, to draw each
figure, and in all, with and without the truth; the figures' point counts.

The clock node has not landed yet, so its figures are drawn from clock solutions fitted by
least squares from the run's tagged time (tests/helpers/clock_fit.py, as the report's
tests do). Usage: bench_report.py [DAYS] [SEED]  (default 30 days, seed 1; the simulation
takes ~4 s a day, `hipcal solve` ~2 s a day).
"""
import collections
import dataclasses
import pathlib
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from helpers.clock_fit import fit_solutions  # noqa: E402
from hipcal_ros.bag import BagReader, BagWriter, cdr  # noqa: E402
from hipcal_ros.convert import to_block  # noqa: E402
from hipcal_ros.report.build import build_report  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.solve import solve  # noqa: E402
from hipcal_ros.topics import BY_NAME  # noqa: E402

CLOCK = "/hipcal/clock/solution"


def with_clock(solutions: pathlib.Path, out: pathlib.Path) -> int:
    """Copy of the solutions bag plus fitted clock solutions; their count."""
    reader = BagReader(solutions)
    blocks = collections.defaultdict(list)
    for raw, msg in reader.decoded(["/hipcal/orbit/events", "/hipcal/time/tagged"]):
        blocks[raw.topic].append(to_block(msg))
    apogees = [(e.orbit, e.utc_s) for e in blocks["/hipcal/orbit/events"] if e.kind == "apogee"]
    clock = fit_solutions(blocks["/hipcal/time/tagged"], apogees)
    with BagWriter(out) as writer:
        for topic, info in reader.topics.items():
            writer.add_topic(topic, info.type, info.qos)
        writer.add_topic(CLOCK, BY_NAME[CLOCK].type, [BY_NAME[CLOCK].qos])
        for raw in reader.messages():
            writer.write(raw.topic, raw.data, raw.log_time_ns)
        for s in clock:
            fields = {f.name: getattr(s, f.name) for f in dataclasses.fields(s)
                      if f.name != "stamp_utc_ns"}
            writer.write(CLOCK, cdr.encode(BY_NAME[CLOCK].type, stamp_ns=s.stamp_utc_ns,
                                           **fields), s.stamp_utc_ns)
    return len(clock)


def main() -> None:
    days = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    with tempfile.TemporaryDirectory() as tmp:
        root = pathlib.Path(tmp)
        t = time.perf_counter()
        simulate(root / "sim", days, seed, progress=False)
        print(f"  simulated {days:g} d in {time.perf_counter() - t:.0f} s")
        t = time.perf_counter()
        notes: list[str] = []
        if solve(root / "sim" / "raw", root / "sol", progress=False, log=notes.append) != 0:
            raise SystemExit("hipcal solve failed: " + "; ".join(notes))
        n = with_clock(root / "sol", root / "bag")
        size = sum(f.stat().st_size for f in (root / "bag").iterdir())
        print(f"  solved and {n} clock solutions fitted in {time.perf_counter() - t:.0f} s; "
              f"solutions bag {size / 1e6:.1f} MB")
        for label, truth in (("without truth", None), ("with truth", root / "sim" / "truth")):
            t = time.perf_counter()
            r = build_report(root / "bag", root / label.replace(" ", "_"), truth_dir=truth,
                             raw_bag=root / "sim" / "raw")
            total = time.perf_counter() - t
            print(f"  report {label}: {total:.1f} s in all, reading {r.read_seconds:.1f} s, "
                  f"{len(r.figures)} figures, {len(r.tables)} tables, skipped {len(r.skipped)}")
            for f in r.figures.values():
                points = sum(f.plotted.values())
                print(f"    {f.name:<30} {f.seconds:5.2f} s  {points:>9} points  "
                      f"{f.path.stat().st_size / 1e3:5.0f} kB")


if __name__ == "__main__":
    main()
