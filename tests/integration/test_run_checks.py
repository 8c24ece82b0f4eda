"""Start-up checks of `hipcal reprocess` and `hipcal solve` (issue 19, items 3 and 5), shared
in hipcal_ros.checks: a contract topic with the wrong type, a params file that is not YAML,
an --out that is a file, on a read-only or a full file system — one line, exit 2, nothing
started, nothing left behind; a disk that fills mid-run — one line naming the file, the bag
so far readable, exit 1. Real bags, real processes, real (tmpfs) file systems."""
import contextlib
import os
import subprocess
import sys
import time

import pytest

from helpers.rosproc import SAMPLE, TAGS, hipcal, tag_bag
from helpers.samples import sample
from hipcal_ros.bag import BagReader, BagWriter
from hipcal_ros.topics import RAW_QOS

BIN = os.path.dirname(sys.executable)
EPHEMERIS = "/hipparcos/orbit/ephemeris"


def one_line(log):
    lines = [line for line in log.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in log, log
    return lines[0]


def timed(*args, timeout=120):
    start = time.monotonic()
    log, code = hipcal(*args, timeout=timeout)
    return log, code, time.monotonic() - start


@contextlib.contextmanager
def mounted_tmpfs(where, size, read_only=False):
    """A tmpfs of ``size`` at ``where`` (root only: skipped where mount is not allowed)."""
    where.mkdir()
    options = f"size={size}" + (",ro" if read_only else "")
    result = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
                            capture_output=True, text=True)
    if result.returncode:
        pytest.skip(f"cannot mount a tmpfs here ({result.stderr.strip()}); these checks "
                    "need a real full or read-only file system")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def fill(directory):
    """Write a file into ``directory`` until its file system is full."""
    with open(directory / "filler", "wb", buffering=0) as f:
        block = b"\0" * 65536
        with contextlib.suppress(OSError):
            while True:
                f.write(block)
        with contextlib.suppress(OSError):
            while True:
                f.write(b"\0" * 512)


@pytest.fixture
def wrong_type_bag(tmp_path):
    """The sample's time tags, and GyroBlocks on the ephemeris topic (a contract topic)."""
    bag = tag_bag(tmp_path / "tags", 50)
    out = tmp_path / "wrong"
    with BagWriter(out) as writer:
        for info in BagReader(bag).topics.values():
            writer.add_topic(info.name, info.type, info.qos)
        writer.add_topic(EPHEMERIS, "hipcal_msgs/msg/GyroBlock", [RAW_QOS])
        for raw in BagReader(bag).messages():
            writer.write(raw.topic, raw.data, raw.log_time_ns)
        for k in range(5):
            writer.write_message(EPHEMERIS, sample("hipcal_msgs/msg/GyroBlock", seed=k),
                                 631_152_000 * 10**9 + k)
    return out


@pytest.mark.parametrize("command", ["reprocess", "solve"])
def test_a_contract_topic_of_the_wrong_type_is_refused_when_the_bag_is_opened(
        tmp_path, wrong_type_bag, command):
    out = tmp_path / "out"
    log, code, took = timed(command, wrong_type_bag, "--out", out, "--quiet")
    line = one_line(log)
    assert code == 2, log
    assert (f"topic {EPHEMERIS} holds hipcal_msgs/msg/GyroBlock, but the contract's type is "
            "hipcal_msgs/msg/EphemerisBlock") in line
    assert not out.exists() and took < 30, took
    print(f"{command}: exit {code} in {took:.1f} s: {line}")


BAD_YAML = "this: [is: not yaml\n"


@pytest.mark.parametrize("command", ["reprocess", "solve"])
def test_a_params_file_that_is_not_yaml_is_one_line_and_nothing_starts(tmp_path, command):
    params = tmp_path / "bad.yaml"
    params.write_text(BAD_YAML)
    out = tmp_path / "out"
    log, code, took = timed(command, SAMPLE, "--out", out, "--params", params, "--quiet")
    line = one_line(log)
    assert code == 2 and f"params file {params}: not YAML" in line, log
    assert "RCLError" not in log and "may be torn" not in log
    assert not out.exists() and took < 30, took
    print(f"{command}: exit {code} in {took:.1f} s: {line}")


def test_a_node_alone_with_a_params_file_that_is_not_yaml_says_so_in_one_line(tmp_path):
    params = tmp_path / "bad.yaml"
    params.write_text(BAD_YAML)
    start = time.monotonic()
    result = subprocess.run([os.path.join(BIN, "hipcal-orbit"), "--ros-args",
                             "--params-file", str(params)], capture_output=True, text=True,
                            timeout=60)
    took = time.monotonic() - start
    line = one_line(result.stderr + result.stdout)
    assert result.returncode == 2 and "error: params file" in line and "not YAML" in line
    print(f"hipcal-orbit: exit {result.returncode} in {took:.1f} s: {line}")


@pytest.mark.parametrize("command", ["reprocess", "solve"])
def test_an_out_that_is_an_empty_file_is_named_a_file(tmp_path, command):
    out = tmp_path / "out"
    out.write_text("")
    log, code, _ = timed(command, SAMPLE, "--out", out, "--quiet")
    assert code == 2 and f"--out {out} is a file" in one_line(log), log
    assert out.read_text() == ""


@pytest.mark.parametrize("command", ["reprocess", "solve"])
@pytest.mark.parametrize("fs", ["read-only", "full"])
def test_an_out_that_cannot_be_written_is_refused_before_anything_starts(
        tmp_path, command, fs):
    with mounted_tmpfs(tmp_path / "mnt", "1m", read_only=fs == "read-only") as mnt:
        if fs == "full":
            fill(mnt)
        before = sorted(p.name for p in mnt.iterdir())
        out = mnt / "solutions"
        log, code, took = timed(command, SAMPLE, "--out", out, "--quiet")
        line = one_line(log)
        assert code == 2, log
        says = "Read-only file system" if fs == "read-only" else "No space left on device"
        assert f"--out {out}" in line and says in line, line
        assert sorted(p.name for p in mnt.iterdir()) == before   # nothing left behind
        assert took < 30, took
        print(f"{command}, {fs}: exit {code} in {took:.1f} s: {line}")


def test_solve_on_a_disk_that_fills_mid_run_names_the_file_and_keeps_the_bag_so_far(
        tmp_path):
    # the output is about 200 kB in chunks of 64 kB; the disk has room for its first chunks
    with mounted_tmpfs(tmp_path / "mnt", "1m") as mnt:
        with open(mnt / "filler", "wb") as f:
            f.write(b"\0" * (os.statvfs(mnt).f_bavail * os.statvfs(mnt).f_frsize - (128 << 10)))
        out = mnt / "solutions"
        log, code, took = timed("solve", SAMPLE, "--out", out, "--quiet")
        assert code == 1, log
        assert "Traceback" not in log
        assert (f"cannot write {out / 'solutions_0.mcap'}: No space left on device") in log
        reader = BagReader(out)   # the torn file reads to its last complete chunk
        got = sum(1 for _ in reader.messages())
        assert got > 0 and not reader.complete and reader.torn_files, log
        assert not (out / "metadata.yaml").exists()
        print(f"solve, disk full mid-run: exit {code} in {took:.1f} s, {got} message(s) "
              "readable")


def test_reprocess_on_a_disk_that_fills_mid_run_names_the_file_and_keeps_the_bag_so_far(
        tmp_path):
    with mounted_tmpfs(tmp_path / "mnt", "1200k") as mnt:
        out = mnt / "solutions"
        log, code, took = timed("reprocess", SAMPLE, "--out", out, "--quiet", "--record-raw",
                                "--node", "timetag", "--node", "orbit", timeout=180)
        assert code == 1, log
        assert f"cannot write {out / 'solutions_0.mcap'}: No space left on device" in log, log
        assert "node recorder exited with status 1" in log, log
        reader = BagReader(out)
        got = sum(1 for _ in reader.messages())
        assert got > 0 and reader.torn_files, log
        print(f"reprocess, disk full mid-run: exit {code} in {took:.1f} s, {got} message(s) "
              "readable")


def test_a_run_of_a_bag_with_every_type_right_still_starts(tmp_path):
    bag = tag_bag(tmp_path / "tags", 20)
    out = tmp_path / "out"
    log, code, _ = timed("solve", bag, "--out", out, "--quiet", "--node", "timetag")
    assert code == 0, log
    assert TAGS in BagReader(bag).topics
