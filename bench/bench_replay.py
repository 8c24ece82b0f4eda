"""Throughput of replay -> recorder in afap mode, in separate processes and composed in one,
over DDS on this machine. Baseline in the same run: copying the bag with BagReader ->
BagWriter (no DDS), i.e. what the disk and (de)compression alone cost.

Usage: bench_replay.py [BAG]   (default: a 10-day simulated bag made here)
"""
import pathlib
import re
import subprocess
import sys
import tempfile
import time

from common import bag_from_argv

from hipcal_ros.bag import BagReader, BagWriter
from hipcal_ros.convert import block_length, from_msg


def samples_in(bag) -> tuple[int, int]:
    reader = BagReader(bag)
    samples = sum(block_length(from_msg(msg)) or 1 for _, msg in reader.decoded())
    return reader.message_count, samples


def copy_baseline(bag, out) -> float:
    reader = BagReader(bag)
    t0 = time.perf_counter()
    with BagWriter(out) as writer:
        for info in reader.topics.values():
            writer.add_topic(info.name, info.type, info.qos, info.type_hash)
        for m in reader.messages():
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    return time.perf_counter() - t0


def reprocess(bag, out, *extra) -> tuple[float, float]:
    t0 = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "reprocess", str(bag),
                             "--out", str(out), "--record-raw", "--quiet", *extra],
                            capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if result.returncode:
        raise SystemExit(result.stderr)
    played = float(re.search(r"replay finished: \d+ message\(s\) in ([\d.]+) s",
                             result.stderr + result.stdout).group(1))
    return played, wall


def main():
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        bag = bag_from_argv(tmp)
        messages, samples = samples_in(bag)
        print(f"bag {bag}: {messages} blocks, {samples} samples")
        base = copy_baseline(bag, tmp / "copy")
        print(f"  baseline, bag copy without DDS: {base:6.2f} s  {messages / base:8.0f} blocks/s "
              f"{samples / base / 1e6:6.2f} M samples/s")
        for label, extra in (("separate processes", []), ("single process", ["--single-process"])):
            played, wall = reprocess(bag, tmp / label.replace(" ", "_"), *extra)
            print(f"  {label:<20} replay {played:6.2f} s  {messages / played:8.0f} blocks/s "
                  f"{samples / played / 1e6:6.2f} M samples/s  (x{base / played:.2f} of the "
                  f"baseline's rate; whole run incl. start-up {wall:.1f} s)")


if __name__ == "__main__":
    main()
