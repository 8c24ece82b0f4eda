"""Damaged and foreign input to the bag commands and the reader (issue 8, items 2, 3, 4, 10):
a damaged chunk is skipped and reported by topic and time range, with a non-zero end and a
summary; a file that is not MCAP is refused in one line with exit 2; a closed pipe ends
`hipcal bag info` quietly. Real bags (the sample bag, copied and damaged), read back by
rosbags."""
import shutil
import subprocess
import sys
import time

import pytest
from rosbags.highlevel import AnyReader

from helpers.rosproc import REPO, SAMPLE, popen_session
from hipcal_ros.bag import BagReader, BagReadError, NotMcapError

HIPCAL = [sys.executable, "-m", "hipcal_ros.cli"]
#: 16 bytes inside the zstd chunk of the sample bag that holds 1991-03-05 05:20–11:28 UTC
DAMAGE = slice(900000, 900016)
ATTITUDE = "/hipparcos/att/reconstructed"


def hipcal(*args, env=None):
    """Run hipcal in a session of its own, tracked: if it overstays, it is killed with every
    node it started (left running, they would share the next test's ROS domain)."""
    import os
    proc = popen_session(HIPCAL + [str(a) for a in args], cwd=REPO, environ=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        stdout, stderr = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        stdout, stderr = proc.communicate()
        raise AssertionError(f"hipcal {' '.join(map(str, args))} did not end in 120 s:\n"
                             f"{stderr[-4000:]}") from None
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def damaged_copy(tmp_path, truncate: int | None = None):
    bag = tmp_path / "raw"
    shutil.copytree(SAMPLE, bag)
    path = bag / "raw_0.mcap"
    data = bytearray(path.read_bytes())
    data[DAMAGE] = bytes(b ^ 0xFF for b in data[DAMAGE])
    if truncate:
        del data[truncate:]
    path.write_bytes(bytes(data))
    return bag


def assert_no_traceback(result):
    assert "Traceback" not in result.stderr, result.stderr
    assert "Traceback" not in result.stdout, result.stdout


def test_reader_skips_the_damaged_chunk_and_reads_the_rest(tmp_path):
    clean = [(m.topic, m.log_time_ns, m.data) for m in BagReader(SAMPLE).messages()]
    notes = []
    reader = BagReader(damaged_copy(tmp_path), on_warning=notes.append)
    got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
    assert len(reader.skipped_chunks) == 1
    chunk = reader.skipped_chunks[0]
    got_set = set(got)
    lost = [m for m in clean if m not in got_set]
    # exactly the chunk's messages are missing (chunks may overlap in log time, so count
    # what is missing), everything else is there in order, bytes equal
    assert chunk.message_count == len(lost) > 0
    assert all(chunk.start_ns <= m[1] <= chunk.end_ns for m in lost)
    assert got == [m for m in clean if m in got_set]
    assert ATTITUDE in chunk.topics and "CRC" in chunk.reason
    assert reader.damaged and notes == reader.warnings and len(notes) == 1
    import datetime as dt
    start = dt.datetime.fromtimestamp(chunk.start_ns * 1e-9, dt.timezone.utc)
    assert f"{start:%Y-%m-%dT%H:%M}" in notes[0] and ATTITUDE in notes[0]
    assert "1 damaged chunk(s) skipped" in reader.damage_summary()
    # a second pass reports the same chunk once
    list(reader.messages())
    assert len(reader.skipped_chunks) == 1 and len(reader.warnings) == 1


def test_reader_of_a_torn_file_skips_a_damaged_chunk_and_goes_on(tmp_path):
    bag = damaged_copy(tmp_path, truncate=2_000_000)
    reader = BagReader(bag / "raw_0.mcap")
    got = list(reader.messages())
    assert not reader.complete and len(reader.skipped_chunks) == 1
    after = [m for m in got if m.log_time_ns > reader.skipped_chunks[0].end_ns]
    assert after, "reading stopped at the damaged chunk"
    assert ATTITUDE in reader.skipped_chunks[0].topics


def test_bag_info_reports_a_damaged_chunk_and_ends_non_zero(tmp_path):
    result = hipcal("bag", "info", damaged_copy(tmp_path))
    assert_no_traceback(result)
    assert result.returncode == 1
    assert "damaged chunk at byte" in result.stderr and ATTITUDE in result.stderr
    # repeated in the final summary
    tail = result.stderr[result.stderr.index("warning(s) about the input"):]
    assert "damaged chunk at byte" in tail and "DAMAGED INPUT" in tail
    assert "in damaged chunks" in result.stdout


def test_bag_recover_skips_the_damaged_chunk_and_the_result_reads_clean(tmp_path):
    bag = damaged_copy(tmp_path)
    out = tmp_path / "recovered"
    result = hipcal("bag", "recover", bag, "--out", out)
    assert_no_traceback(result)
    assert result.returncode == 1, result.stderr
    assert "DAMAGED INPUT" in result.stderr
    expected = [(m.topic, m.log_time_ns, m.data) for m in BagReader(bag).messages()]
    with AnyReader([out]) as reader:
        got = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        for conn, _t, raw in reader.messages(connections=[c for c in reader.connections
                                                          if c.topic == ATTITUDE]):
            reader.deserialize(raw, conn.msgtype)  # every AttitudeBlock decodes
    assert sorted(got) == sorted(expected) and len(got) < BagReader(SAMPLE).message_count
    again = hipcal("bag", "info", out)
    assert again.returncode == 0, again.stderr


@pytest.mark.parametrize("text", ["hello\n", "some long line of text, not a bag\n" * 5000],
                         ids=["6-byte text", "long text"])
def test_a_text_file_is_not_an_mcap_file_for_every_bag_command(tmp_path, text):
    path = tmp_path / "t.mcap"
    path.write_text(text)
    with pytest.raises(NotMcapError, match="not an MCAP file"):
        BagReader(path)
    directory = tmp_path / "d"
    directory.mkdir()
    (directory / "d_0.mcap").write_text(text)
    with pytest.raises(BagReadError, match="not an MCAP file"):
        BagReader(directory)
    for args in (["bag", "info", path], ["bag", "recover", path, "--out", tmp_path / "r"],
                 ["bag", "info", directory]):
        result = hipcal(*args)
        assert_no_traceback(result)
        assert result.returncode == 2
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "not an MCAP file:" in lines[0], result.stderr
    assert not (tmp_path / "r").exists()


def test_bag_info_into_a_closed_pipe_ends_quietly():
    proc = subprocess.Popen(HIPCAL + ["bag", "info", str(SAMPLE)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO)
    proc.stdout.close()  # like `| head` that has already left
    err = proc.stderr.read()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    assert proc.returncode == 141


@pytest.mark.parametrize("days", ["-1", "0", "nan"])
def test_simulate_refuses_a_span_that_is_not_positive(tmp_path, days):
    result = hipcal("simulate", "--days", days, "--seed", "1", "--out", tmp_path / "s")
    assert_no_traceback(result)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "--days" in result.stderr
    assert not (tmp_path / "s").exists()


def test_reprocess_refuses_a_text_file_before_starting_anything(tmp_path):
    path = tmp_path / "t.mcap"
    path.write_text("some long line of text, not a bag\n" * 5000)
    start = time.monotonic()
    result = hipcal("reprocess", path, "--out", tmp_path / "x", "--record-raw", "--quiet")
    assert_no_traceback(result)
    assert result.returncode == 2
    assert result.stderr.strip() == f"hipcal reprocess: not an MCAP file: {path}"
    assert time.monotonic() - start < 30 and not (tmp_path / "x").exists()


def test_reprocess_of_a_damaged_bag_forwards_no_undecodable_block(tmp_path):
    bag = damaged_copy(tmp_path)
    out = tmp_path / "solutions"
    result = hipcal("reprocess", bag, "--out", out, "--record-raw", "--quiet",
                    "--node", "helpers.passthrough:PassThrough",
                    env={**__import__("os").environ, "PYTHONPATH": str(REPO / "tests")})
    assert_no_traceback(result)
    text = result.stdout + result.stderr
    assert "damaged chunk at byte" in text and ATTITUDE in text, text
    assert result.returncode == 1 and "DAMAGED INPUT:" in text, text   # a summary, non-zero
    # the recorder's log time is its receive time, and replay re-serializes (rclpy leaves
    # CDR padding bytes unset): compare topics and decoded field values
    from rclpy.serialization import deserialize_message

    from hipcal_ros.convert import message_class

    def fields(type_name, data):
        return repr(deserialize_message(bytes(data), message_class(type_name)))
    readable = sorted((m.topic, fields(m.type, m.data)) for m in BagReader(bag).messages())
    with AnyReader([out]) as reader:
        raw = [c for c in reader.connections if c.topic.startswith("/hipparcos/")]
        got = sorted((c.topic, fields(c.msgtype, d))
                     for c, _t, d in reader.messages(connections=raw))
        for conn, _t, data in reader.messages(connections=[c for c in raw
                                                           if c.topic == ATTITUDE]):
            reader.deserialize(data, conn.msgtype)  # every recorded AttitudeBlock decodes
    assert len(got) == len(readable) and got == readable


def test_bag_info_no_check_reads_only_the_summary(tmp_path):
    result = hipcal("bag", "info", "--no-check", damaged_copy(tmp_path))
    assert_no_traceback(result)
    assert result.returncode == 0 and "damaged" not in result.stderr
    assert f"messages:  {BagReader(SAMPLE).message_count}" in result.stdout


def test_a_truncated_file_ends_bag_info_and_bag_recover_non_zero_as_crc_damage_does(tmp_path):
    bag = tmp_path / "raw"
    shutil.copytree(SAMPLE, bag)
    path = bag / "raw_0.mcap"
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])            # a copy cut short
    info = hipcal("bag", "info", bag)
    assert_no_traceback(info)
    assert info.returncode == 1, info.stderr
    assert "DAMAGED INPUT" in info.stderr and "truncated" in info.stderr
    out = tmp_path / "recovered"
    rec = hipcal("bag", "recover", bag, "--out", out)
    assert_no_traceback(rec)
    assert rec.returncode == 1, rec.stderr
    assert "DAMAGED INPUT" in rec.stderr
    with AnyReader([out]) as reader:                   # what was readable, finished
        assert 0 < sum(c.msgcount for c in reader.connections) < BagReader(SAMPLE).message_count


def test_bag_recover_into_an_empty_file_says_it_is_a_file(tmp_path):
    out = tmp_path / "out"
    out.write_text("")
    result = hipcal("bag", "recover", SAMPLE, "--out", out)
    assert result.returncode == 2
    assert result.stderr.strip() == f"hipcal bag recover: --out {out} is a file, not a bag " \
        "directory; choose a new or empty directory"
