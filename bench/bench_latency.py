"""Per-solution latency of `hipcal reprocess` (issue 24 item 4): how long after the end of a
solution's data has been published by replay the solution itself is published, afap and at
a real-time factor, per solution topic.

    .venv/bin/python bench/bench_latency.py [--days D] [--rate R ...] [--bag RAW]
    (default: a 1-day bag, seed 31: 2 whole orbits; rates afap and 100, ~15 min)

Nothing in the pipeline measures this (no latency figure in the monitor, replay's status or
the diagnostics), so it is measured from the bag `reprocess --record-raw` writes: the
recorder writes each message with its DDS source timestamp (the publisher's wall clock) as
the MCAP publish time. Orbit n ends at the apogee event of orbit n + 1 (/hipcal/orbit/events,
data time); the end of its data has been published when replay has published the first raw
message stamped (ground receipt time) at or after that apogee. The latency of a topic for
orbit n is the publish time of its first solution with orbit n (a thruster window's
last_orbit) less that instant. It includes what a stage waits for by design (the clock's
bridge into the next orbit, the orbit node's look-ahead to see the apogee): at a real-time
factor that waiting is data time / R, afap only the nodes' work. "at end": orbits whose
first solution came after replay's last raw message (flushed at the end of the stream; an
orbit not ended within the bag is measured from that last message). Per-block topics
(/hipcal/time/tagged, /hipcal/time/corrected) have no orbit of their own and are not measured.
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
    """Per solution topic with an orbit field (``orbit``, a thruster window's
    ``last_orbit``): the latency of the first solution of each orbit, s, and how many orbits'
    first solutions were published after replay's last raw message (flushed at the end of the
    stream: their orbit did not end within the bag)."""
    from hipcal_ros.bag import BagReader
    reader = BagReader(bag)
    raw: list[tuple[int, int]] = []
    for m in reader.messages([t for t in reader.topics if t.startswith(RAW_PREFIX)]):
        raw.append((header_stamp_ns(bytes(m.data)), m.publish_time_ns))
    raw.sort()
    stamps = [s for s, _ in raw]
    # replay delivered data past t: the earliest publish time of a raw message stamped >= t
    first_after = [0] * len(raw)
    earliest = 2**63
    for i in range(len(raw) - 1, -1, -1):
        earliest = min(earliest, raw[i][1])
        first_after[i] = earliest
    last_raw_pub = max(p for _, p in raw)
    orbit_end: dict[int, int] = {}     # orbit n ends at the apogee that starts orbit n + 1
    first_pub: dict[tuple[str, int], int] = {}
    topics = [t for t in reader.topics if not t.startswith(RAW_PREFIX)
              and t not in NOT_SOLUTIONS]
    for m, msg in reader.decoded(topics):
        if m.topic == "/hipcal/orbit/events" and msg.kind == "apogee":
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            orbit_end[int(msg.orbit) - 1] = stamp
        orbit = getattr(msg, "orbit", getattr(msg, "last_orbit", None))
        if orbit is None or m.topic == "/hipcal/orbit/events":
            continue
        key = (m.topic, int(orbit))
        first_pub[key] = min(first_pub.get(key, 2**63), m.publish_time_ns)
    out: dict[str, list[float]] = {}
    at_end: dict[str, int] = {}
    for (topic, orbit), pub in first_pub.items():
        if orbit in orbit_end:
            i = bisect.bisect_left(stamps, orbit_end[orbit])
            ref = first_after[i] if i < len(raw) else last_raw_pub
        else:
            ref = last_raw_pub
        out.setdefault(topic, []).append((pub - ref) / 1e9)
        at_end[topic] = at_end.get(topic, 0) + (pub > last_raw_pub)
    return out, at_end


def quantile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * (len(xs) - 1) + 0.5))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", type=pathlib.Path, help="raw bag (default: simulate one)")
    ap.add_argument("--days", type=float, default=1.0)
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
    status = main()
    if status:               # (0: no exit, so that run_all.py goes on to the next script)
        sys.exit(status)
