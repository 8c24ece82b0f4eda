"""Per-solution latency of `hipcal reprocess` (issue 24 item 4): how long after the end of a
solution's data has been published by replay the solution itself is published, afap and at
a real-time factor, per solution topic.

    .venv/bin/python bench/bench_latency.py [--days D] [--rate R ...] [--bag RAW]
    (default: a 0.3-day bag, seed 31; rates afap and 100)

Nothing in the pipeline measures this (no latency figure in the monitor, replay's status or
the diagnostics), so it is measured from the bag `reprocess --record-raw` writes: the
recorder writes each message with its DDS source timestamp (the publisher's wall clock) as
the MCAP publish time. A solution's header stamp is the UTC at which its data ends
(CONTRACT.md); a raw block's is its ground receipt time. The end of a solution's data is
taken as the last raw message stamped at or before the solution's stamp: its latency is the
solution's publish time less that raw message's publish time. It includes what a node must
wait for by design (the clock's bridge to the next orbit, the thruster's window, the next
block that closes an orbit): at a real-time factor that waiting is data time / R, afap it
is only the nodes' work. "at end": solutions published after replay's last raw message (the
stream's end flushes them; a short bag has many). A revision (a second message of one topic and stamp) is counted
from the same end of data, so it shows how late the revision comes.
"""
from __future__ import annotations

import argparse
import bisect
import os
import pathlib
import struct
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

RAW_PREFIX = "/hipparcos/"
NOT_SOLUTIONS = ("/diagnostics", "/rosout", "/parameter_events")


def header_stamp_ns(data: bytes) -> int:
    """std_msgs/Header.stamp, the first field of every raw block and solution, from the CDR
    bytes (4-byte encapsulation header, then int32 sec, uint32 nanosec)."""
    little = data[1] in (0x01, 0x03)
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


def latencies(bag: pathlib.Path) -> tuple[dict[str, list[float]], dict[str, int]]:
    """Per solution topic, the latency of each solution, s, and how many of them were
    published after replay's last raw message (flushed at the end of the stream)."""
    from hipcal_ros.bag import BagReader
    raw: list[tuple[int, int]] = []
    sols: list[tuple[str, int, int]] = []
    for m in BagReader(bag).messages():
        stamp = header_stamp_ns(bytes(m.data))
        if m.topic.startswith(RAW_PREFIX):
            raw.append((stamp, m.publish_time_ns))
        elif m.topic not in NOT_SOLUTIONS and not m.topic.startswith("/hipcal/replay"):
            sols.append((m.topic, stamp, m.publish_time_ns))
    raw.sort()
    # the latest publish time among raw messages stamped <= t (replay publishes in stamp
    # order, but take the running max so that an out-of-order pair cannot shorten it)
    stamps = [s for s, _ in raw]
    published, latest = [], 0
    for _, p in raw:
        latest = max(latest, p)
        published.append(latest)
    out: dict[str, list[float]] = {}
    at_end: dict[str, int] = {}
    for topic, stamp, pub in sols:
        i = bisect.bisect_right(stamps, stamp) - 1
        if i < 0:
            continue
        out.setdefault(topic, []).append((pub - published[i]) / 1e9)
        at_end[topic] = at_end.get(topic, 0) + (pub > published[-1])
    return out, at_end


def quantile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * (len(xs) - 1) + 0.5))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", type=pathlib.Path, help="raw bag (default: simulate one)")
    ap.add_argument("--days", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--rate", action="append", help="afap or a factor (repeatable)")
    args = ap.parse_args(argv)
    rates = args.rate or ["afap", "100"]
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="bench_latency_") as tmp:
        tmp = pathlib.Path(tmp)
        bag = args.bag
        if bag is None:
            subprocess.run([py, "-m", "hipcal_ros.cli", "simulate", "--days", f"{args.days:g}",
                            "--seed", str(args.seed), "--out", str(tmp / "sim"), "--quiet"],
                           check=True, stdout=subprocess.DEVNULL)
            bag = tmp / "sim" / "raw"
        print(f"bench_latency: {bag} ({args.days:g} d, seed {args.seed} unless --bag), "
              f"load {os.getloadavg()[0]:.1f}", flush=True)
        for rate in rates:
            out = tmp / f"rep_{rate}"
            t0 = time.monotonic()
            done = subprocess.run([py, "-m", "hipcal_ros.cli", "reprocess", str(bag), "--out",
                                   str(out), "--record-raw", "--rate", rate, "--quiet"],
                                  capture_output=True, text=True)
            wall = time.monotonic() - t0
            if done.returncode:
                print(done.stdout[-2000:], done.stderr[-2000:])
                print(f"  reprocess --rate {rate} exited {done.returncode}")
                return 1
            lat, at_end = latencies(out)
            print(f"  --rate {rate}: reprocess {wall:.0f} s wall, load "
                  f"{os.getloadavg()[0]:.1f}; latency s (end of data published -> solution "
                  "published):")
            print(f"    {'topic':<34} {'n':>6} {'min':>8} {'median':>8} {'p90':>8} {'max':>8} {'at end':>6}")
            for topic in sorted(lat):
                xs = lat[topic]
                print(f"    {topic:<34} {len(xs):6d} {min(xs):8.3f} {quantile(xs, 0.5):8.3f} "
                      f"{quantile(xs, 0.9):8.3f} {max(xs):8.3f} {at_end[topic]:6d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
