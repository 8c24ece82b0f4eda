"""A writer stopped by SIGTERM/SIGINT finalises its bag; one killed by SIGKILL leaves every
complete chunk recoverable with `hipcal bag recover`."""
import pathlib
import signal
import struct
import subprocess
import sys

import zstandard
from rosbags.highlevel import AnyReader

from hipcal_ros.bag import BagReader

HERE = pathlib.Path(__file__).resolve().parents[1]  # tests/
HIPCAL = [sys.executable, "-m", "hipcal_ros.cli"]


def start_writer(bag):
    return subprocess.Popen([sys.executable, str(HERE / "helpers" / "bag_writer_proc.py"),
                             str(bag)], stdout=subprocess.PIPE, text=True)


def wait_for_count(proc, at_least):
    for line in proc.stdout:
        if int(line) >= at_least:
            return int(line)
    raise AssertionError(f"writer ended early with {proc.wait()}")


def utc_sequence(bag):
    with AnyReader([pathlib.Path(bag)]) as reader:
        return [int(reader.deserialize(raw, c.msgtype).utc_s[0])
                for c, _, raw in reader.messages()]


def complete_chunk_messages(path):
    """Count messages in the complete chunks of an .mcap file by reading its records directly
    (MCAP spec: opcode u8, length u64, body; chunk body with compressed inner records)."""
    data = pathlib.Path(path).read_bytes()
    pos, count = 8, 0
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        body = data[pos + 9: pos + 9 + length]
        if len(body) < length:
            break  # torn record
        if opcode == 0x06:
            _, _, size, _crc, clen = struct.unpack_from("<QQQIi", body, 0)
            compression = body[32:32 + clen].decode()
            (rlen,) = struct.unpack_from("<Q", body, 32 + clen)
            records = body[40 + clen: 40 + clen + rlen]
            if compression == "zstd":
                records = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
            inner = 0
            while inner < len(records):
                op, ln = struct.unpack_from("<BQ", records, inner)
                count += op == 0x05
                inner += 9 + ln
        pos += 9 + length
    return count


def test_sigterm_and_sigint_finalise_the_bag(tmp_path):
    for signum in (signal.SIGTERM, signal.SIGINT):
        bag = tmp_path / f"sig{signum}"
        proc = start_writer(bag)
        reported = wait_for_count(proc, 300)
        proc.send_signal(signum)
        assert proc.wait(timeout=30) == 128 + signum
        reader = BagReader(bag)
        assert reader.complete and not reader.warnings
        sequence = utc_sequence(bag)
        assert len(sequence) >= reported
        assert sequence == list(range(len(sequence)))


def test_sigkill_then_recover_returns_every_complete_chunk(tmp_path):
    bag = tmp_path / "killed"
    proc = start_writer(bag)
    wait_for_count(proc, 600)
    proc.kill()
    proc.wait(timeout=30)
    torn = bag / "killed_0.mcap"
    assert not (bag / "metadata.yaml").exists()
    expected = complete_chunk_messages(torn)
    assert expected >= 400
    reader = BagReader(bag)  # readable as is, with a warning
    assert not reader.complete and reader.warnings
    assert sum(1 for _ in reader.messages()) == expected
    out = tmp_path / "recovered"
    result = subprocess.run(HIPCAL + ["bag", "recover", str(torn), "--out", str(out)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1, result.stderr   # the torn last chunk is lost data
    assert f"recovered {expected} message(s)" in result.stdout
    assert "truncated" in result.stderr
    assert utc_sequence(out) == list(range(expected))
