"""What grows in memory in `hipcal solve` over a long span: the solve itself
(``hipcal_ros.solve._solve``, unchanged), probed every ``--every`` days of data (the log time
of the messages read): RSS, glibc's malloc in use, Python's allocated blocks, every stage's
state deep-sized per attribute path (numpy arrays by their bytes, containers with their
elements, objects through their ``__dict__``/slots), the solution writer's and the archive
reader's, the Python objects by type; at the end the paths and types that grew the most
between the first probe past ``--from-day`` and the last, per day of data.

    PYTHONPATH=$PWD nice -n 5 .venv/bin/python bench/bench_solve_memory.py /work/mission/sim/raw/raw_{0..19}.mcap \
        --every 10 --json /tmp/mem.json

The package is the one on PYTHONPATH (another checkout's: its code, this probe). ``--stop-day
D``: stop the solve at day D of data (the peak so far printed; no solution bag finished).
``--trace A B``: tracemalloc from day A to day B of data (slow: a few days only), its top
growth by line printed at B.
"""
from __future__ import annotations

import argparse
import collections
import ctypes
import gc
import json
import os
import pathlib
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # as `hipcal solve` runs

import numpy as np  # noqa: E402

from hipcal_ros import solve as solve_module  # noqa: E402
from hipcal_ros.estimators.base import Stage  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[1]
DAY_NS = 86_400 * 10**9
PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 2**20


def hwm_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def malloc_in_use_mb() -> float:
    class Mallinfo2(ctypes.Structure):
        _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks",
                    "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = Mallinfo2
        m = libc.mallinfo2()
        return (m.uordblks + m.hblkhd) / 2**20
    except (OSError, AttributeError):
        return float("nan")


def deep_size(obj, seen: set[int], depth: int = 0, max_depth: int = 12) -> tuple[int, int]:
    """(bytes, elements) of ``obj`` and what it holds, each object once (``seen``)."""
    if id(obj) in seen or depth > max_depth:
        return 0, 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        base = obj.base if isinstance(obj.base, np.ndarray) else None
        if base is not None:    # a view: its base's bytes, once
            return deep_size(base, seen, depth + 1, max_depth)
        return obj.nbytes + 112, obj.size
    if isinstance(obj, (bytes, bytearray, str, int, float, complex, bool, type(None))):
        return sys.getsizeof(obj), 1 if isinstance(obj, (bytes, bytearray, str)) else 0
    if isinstance(obj, (type, type(deep_size), type(len))) or callable(obj) and \
            not hasattr(obj, "__dict__"):
        return 0, 0
    size, n = sys.getsizeof(obj), 0
    if isinstance(obj, dict):
        n = len(obj)
        for k, v in obj.items():
            a, _ = deep_size(k, seen, depth + 1, max_depth)
            b, m = deep_size(v, seen, depth + 1, max_depth)
            size, n = size + a + b, n + m
        return size, n
    if isinstance(obj, (list, tuple, set, frozenset, collections.deque)):
        n = len(obj)
        for v in obj:
            b, m = deep_size(v, seen, depth + 1, max_depth)
            size, n = size + b, n + m
        return size, n
    d = getattr(obj, "__dict__", None)
    if isinstance(d, dict):
        b, m = deep_size(d, seen, depth + 1, max_depth)
        size, n = size + b, n + m
    for slot in getattr(type(obj), "__slots__", ()) or ():
        if hasattr(obj, slot):
            b, m = deep_size(getattr(obj, slot), seen, depth + 1, max_depth)
            size, n = size + b, n + m
    return size, n


def children(obj):
    """(name, child) of an object's attributes or a dict's entries, one level."""
    if isinstance(obj, dict):
        small = len(obj) <= 64 and all(isinstance(k, (str, int)) for k in obj)
        return [(str(k)[:40], v) for k, v in obj.items()] if small else []
    d = getattr(obj, "__dict__", None)
    out = list(d.items()) if isinstance(d, dict) else []
    for slot in getattr(type(obj), "__slots__", ()) or ():
        if hasattr(obj, slot):
            out.append((slot, getattr(obj, slot)))
    return out


def path_sizes(root_name: str, root, levels: int = 3) -> dict[str, tuple[int, int]]:
    """Deep (bytes, elements) of every attribute path down to ``levels`` below the root
    (each path sized on its own: a child's bytes are also in its parent's)."""
    out: dict[str, tuple[int, int]] = {}

    def walk(name, obj, level):
        out[name] = deep_size(obj, set())
        if level < levels and not isinstance(obj, (np.ndarray, str, bytes)):
            for k, v in children(obj):
                if callable(v) and not hasattr(v, "__dict__"):
                    continue
                walk(f"{name}.{k}", v, level + 1)
    walk(root_name, root, 0)
    return out


class Stop(Exception):
    """The solve stopped at ``--stop-day``."""


class Probe:
    def __init__(self, every_days: float, trace: tuple[float, float] | None,
                 stop_day: float | None = None):
        self.stop_day = stop_day
        self.every_ns = int(every_days * DAY_NS)
        self.trace = trace
        self.first_ns: int | None = None
        self.next_ns = 0
        self.rows: list[dict] = []
        self.writer = None
        self.source = None
        self.t0 = time.monotonic()
        self.snap0 = None
        self.n = 0

    def stages(self) -> list[Stage]:
        return [o for o in gc.get_objects() if isinstance(o, Stage)]

    def at(self, stamp_ns: int) -> None:
        self.n += 1
        if self.first_ns is None:
            self.first_ns = stamp_ns
            self.next_ns = stamp_ns + self.every_ns
        day = (stamp_ns - self.first_ns) / DAY_NS
        if self.trace is not None:
            import tracemalloc
            if self.snap0 is None and day >= self.trace[0]:
                tracemalloc.start(8)
                self.snap0 = tracemalloc.take_snapshot()
                print(f"# tracemalloc from day {day:.2f}", flush=True)
            elif self.snap0 is not None and day >= self.trace[1] and tracemalloc.is_tracing():
                snap = tracemalloc.take_snapshot()
                tracemalloc.stop()
                print(f"# tracemalloc growth days {self.trace[0]}-{day:.2f}, top 25 by line:")
                for s in snap.compare_to(self.snap0, "lineno")[:25]:
                    print("#  ", s)
                print("# top 12 by traceback:")
                for s in snap.compare_to(self.snap0, "traceback")[:12]:
                    print(f"#   {s.size_diff / 1e3:+.0f} kB {s.count_diff:+d} blocks")
                    for line in s.traceback.format()[-8:]:
                        print("#      ", line)
                sys.stdout.flush()
        if stamp_ns >= self.next_ns:
            self.next_ns += self.every_ns
            self.record(day)
        if self.stop_day is not None and day >= self.stop_day:
            raise Stop

    def record(self, day: float) -> None:
        gc.collect()
        row: dict = {"day": round(day, 3), "msgs": self.n, "rss_mb": rss_mb(),
                     "malloc_mb": malloc_in_use_mb(), "py_blocks": sys.getallocatedblocks(),
                     "wall_s": round(time.monotonic() - self.t0, 1)}
        paths: dict[str, tuple[int, int]] = {}
        for stage in self.stages():
            paths.update(path_sizes(type(stage).__name__, stage))
        if self.writer is not None:
            paths.update(path_sizes("writer", self.writer))
        if self.source is not None:
            paths.update(path_sizes("reader", self.source, levels=2))
        row["paths"] = paths
        types = collections.Counter(type(o).__name__ for o in gc.get_objects())
        row["types"] = dict(types.most_common(40))
        self.rows.append(row)
        stage_total = sum(v[0] for k, v in paths.items() if k.count(".") == 0
                          and k not in ("writer", "reader"))
        top = sorted(((v[0], k) for k, v in paths.items() if k.count(".") == 1),
                     reverse=True)[:6]
        print(f"day {day:7.2f}  msgs {self.n:8d}  RSS {row['rss_mb']:7.1f}  malloc "
              f"{row['malloc_mb']:6.1f}  pyblocks {row['py_blocks']:8d}  stages "
              f"{stage_total / 2**20:6.2f} MB  writer {paths.get('writer', (0,))[0] / 2**20:5.2f}"
              f"  reader {paths.get('reader', (0,))[0] / 2**20:5.2f}  wall {row['wall_s']:.0f}s"
              f"  | " + ", ".join(f"{k} {b / 2**20:.1f}" for b, k in top), flush=True)


def install(probe: Probe) -> None:
    """Hooks around the solve, which runs as is: the source's items pass through the probe,
    the writer and source are kept for sizing."""
    base_source, base_writer = solve_module.ArchiveSource, solve_module.BagWriter

    class ProbedSource(base_source):  # type: ignore[misc, valid-type]
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            probe.source = self

        def items(self):
            for item in super().items():
                probe.at(item.stamp_ns)
                yield item

    class ProbedWriter(base_writer):  # type: ignore[misc, valid-type]
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            probe.writer = self

    # each stage's flush at the end: the peak it sets (VmHWM before and after)
    for cls in solve_module.stage_classes():
        def on_end(self, _base=cls.on_end, _name=cls.name):
            before = hwm_mb()
            out = _base(self)
            print(f"# on_end {_name}: VmHWM {before:.1f} -> {hwm_mb():.1f} MB, RSS after "
                  f"{rss_mb():.1f}, {len(out)} message(s)", flush=True)
            return out
        cls.on_end = on_end  # type: ignore[method-assign]
    solve_module.ArchiveSource = ProbedSource  # type: ignore[misc]
    solve_module.BagWriter = ProbedWriter  # type: ignore[misc]


def growth(rows: list[dict], from_day: float) -> None:
    late = [r for r in rows if r["day"] >= from_day]
    if len(late) < 2:
        print("# too few probes past --from-day for a growth table")
        return
    a, b = late[0], late[-1]
    days = b["day"] - a["day"]
    print(f"# growth from day {a['day']} to {b['day']} ({days:.1f} days): RSS "
          f"{(b['rss_mb'] - a['rss_mb']) / days * 1024:+.0f} kB/day, malloc "
          f"{(b['malloc_mb'] - a['malloc_mb']) / days * 1024:+.0f} kB/day, Python blocks "
          f"{(b['py_blocks'] - a['py_blocks']) / days:+.0f}/day")
    grow = []
    for k, (nb, ne) in b["paths"].items():
        na, ea = a["paths"].get(k, (0, 0))
        grow.append(((nb - na) / days, (ne - ea) / days, k, nb))
    grow.sort(reverse=True)
    print("# paths by growth (bytes/day, elements/day, size at end):")
    for g, e, k, nb in grow[:40]:
        print(f"#   {g:+10.0f} B/day  {e:+8.1f} el/day  {nb / 2**20:8.3f} MB  {k}")
    print("# object types by growth (count/day):")
    tg = [((b["types"].get(t, 0) - a["types"].get(t, 0)) / days, t, b["types"].get(t, 0))
          for t in set(a["types"]) | set(b["types"])]
    for g, t, n in sorted(tg, reverse=True)[:15]:
        print(f"#   {g:+9.1f}/day  {n:9d}  {t}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bags", nargs="*", default=[str(REPO / "bags" / "sample")],
                    help="bags of the archive, in order (default: the sample bag)")
    ap.add_argument("--every", type=float, default=10.0, help="days of data between probes")
    ap.add_argument("--from-day", type=float, default=20.0,
                    help="the growth table from the first probe past this day")
    ap.add_argument("--trace", type=float, nargs=2, metavar=("A", "B"))
    ap.add_argument("--stop-day", type=float, help="stop the solve at this day of data")
    ap.add_argument("--out", type=pathlib.Path, help="solution bag (default: a temporary)")
    ap.add_argument("--json", type=pathlib.Path, help="every probe, to this file")
    args = ap.parse_args(argv)
    probe = Probe(args.every, tuple(args.trace) if args.trace else None, args.stop_day)
    install(probe)
    with tempfile.TemporaryDirectory(prefix="solve_mem_") as tmp:
        out = args.out or pathlib.Path(tmp) / "out"
        try:
            rc = solve_module.solve(list(args.bags), out, progress=False,
                                    log=lambda m: print(f"# solve: {m}", flush=True))
        except Stop:
            rc = 0
            print(f"# stopped at day {args.stop_day}")
    import resource
    print(f"# exit {rc}; peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.1f}"
          f" MB; {probe.n} messages in {time.monotonic() - probe.t0:.0f} s")
    growth(probe.rows, args.from_day)
    if args.json:
        args.json.write_text(json.dumps(probe.rows))
    return rc


if __name__ == "__main__":
    status = main()
    if status:               # (0: no exit, so that run_all.py goes on to the next script)
        sys.exit(status)
