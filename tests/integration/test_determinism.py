"""For one input bag, `hipcal solve` (no DDS), `hipcal reprocess` (a process per node) and
`hipcal reprocess --single-process` record the same solution messages: the same count per
topic and every field equal (header stamps are data times), in the same order."""

import numpy as np
from rosbags.highlevel import AnyReader

from helpers.rosproc import SAMPLE, hipcal


def run(*args):
    log, code = hipcal(*args, "--quiet")
    assert code == 0, log
    return log


def solutions(out):
    """topic -> list of messages as plain nested values, in log order per topic."""
    def plain(value):
        if hasattr(value, "__dataclass_fields__"):
            return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__
                    if k != "__msgtype__"}
        if isinstance(value, np.ndarray):
            return value.tolist()
        if isinstance(value, list):
            return [plain(v) for v in value]
        return value
    by_topic = {}
    with AnyReader([out]) as reader:
        wanted = [c for c in reader.connections if c.topic.startswith("/hipcal/")]
        for conn, _, raw in reader.messages(connections=wanted):
            by_topic.setdefault(conn.topic, []).append(plain(reader.deserialize(raw, conn.msgtype)))
    return by_topic


def payloads(out):
    """topic -> the serialized bytes of each solution message, in log order per topic."""
    by_topic = {}
    with AnyReader([out]) as reader:
        wanted = [c for c in reader.connections if c.topic.startswith("/hipcal/")]
        for conn, _, raw in reader.messages(connections=wanted):
            by_topic.setdefault(conn.topic, []).append(bytes(raw))
    return by_topic


def test_solve_reprocess_and_single_process_record_the_same_solutions(tmp_path):
    run("solve", SAMPLE, "--out", tmp_path / "solve")
    run("reprocess", SAMPLE, "--out", tmp_path / "processes")
    run("reprocess", SAMPLE, "--out", tmp_path / "composed", "--single-process")
    reference = solutions(tmp_path / "solve")
    assert reference and all(reference.values())
    for mode in ("processes", "composed"):
        got = solutions(tmp_path / mode)
        assert sorted(got) == sorted(reference), mode
        for topic, messages in reference.items():
            assert len(got[topic]) == len(messages), (mode, topic)
            assert got[topic] == messages, (mode, topic)
        # canonical CDR in the recorder too (DDS leaves padding bytes unset): equal values,
        # equal bytes, so that two equal runs give equal files
        assert payloads(tmp_path / mode) == payloads(tmp_path / "solve"), mode
