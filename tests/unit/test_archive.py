"""An archive of many bags reads as the one bag it was cut from: `hipcal bag split` parts in
log-time order, the same messages, and a log-time range reads only its part."""
import subprocess
import sys

from rosbags.highlevel import AnyReader

from helpers.rosproc import SAMPLE
from hipcal_ros.archive import ArchiveSource, archive_bags
from hipcal_ros.playback import Selection
from hipcal_ros.playback.sources import BagSource


def stream(source):
    return [(i.topic, i.stamp_ns, i.data) for i in source.items()]


def test_split_parts_read_as_one_archive_give_the_bag_stream(tmp_path):
    out = tmp_path / "parts"
    result = subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "bag", "split", str(SAMPLE),
                             "--out", str(out), "--days", "0.25"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    parts = archive_bags([out])
    assert [p.name for p in parts] == ["part_000", "part_001", "part_002", "part_003"]
    every = Selection()
    whole = stream(BagSource(SAMPLE, every))
    assert stream(ArchiveSource(parts, every)) == whole
    # rosbags reads each part: together they hold every message once
    counts = 0
    for part in parts:
        with AnyReader([part]) as reader:
            counts += sum(c.msgcount for c in reader.connections)
    assert counts == len(whole)
    # a range reads its own messages only, from the parts it overlaps
    lo, hi = whole[len(whole) // 3][1], whole[2 * len(whole) // 3][1]
    ranged = ArchiveSource(parts, every, start_ns=lo, end_ns=hi)
    assert stream(ranged) == [m for m in whole if lo <= m[1] < hi]
    assert len(ranged._used) < len(parts)


def test_state_reports_are_read_from_the_archive_start(tmp_path):
    """A range that starts after the operations reports still gets them (first, in their
    order), and nothing else from before it."""
    parts = archive_bags([SAMPLE])
    every = Selection()
    whole = stream(BagSource(SAMPLE, every))
    ops = [m for m in whole if m[0] == "/hipparcos/ops/events"]
    assert ops and ops[-1][1] < whole[len(whole) // 2][1]
    lo = whole[len(whole) // 2][1]
    ranged = ArchiveSource(parts, every, start_ns=lo, from_start=["/hipparcos/ops/events"])
    assert stream(ranged) == ops + [m for m in whole if m[1] >= lo]
