"""For one input bag, `hipcal solve` (no DDS), `hipcal reprocess` (a process per node),
`hipcal reprocess --single-process` and `hipcal launch` of config/launch/reprocess.yaml (written
from the registry; bag and output from the environment) record the same solution messages:
the same count per topic and every field equal (header stamps are data times), in the same
order."""

import numpy as np
from rosbags.highlevel import AnyReader

from helpers.rosproc import REPO, SAMPLE, hipcal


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


def test_solve_reprocess_single_process_and_the_launch_file_record_the_same_solutions(
        tmp_path, monkeypatch):
    run("solve", SAMPLE, "--out", tmp_path / "solve")
    run("reprocess", SAMPLE, "--out", tmp_path / "processes")
    run("reprocess", SAMPLE, "--out", tmp_path / "composed", "--single-process")
    monkeypatch.setenv("HIPCAL_BAG", str(SAMPLE))
    monkeypatch.setenv("HIPCAL_OUT", str(tmp_path / "launched"))
    log, code = hipcal("launch", REPO / "hipcal_ros" / "config" / "launch" / "reprocess.yaml",
                       timeout=300)
    assert code == 0, log
    reference = solutions(tmp_path / "solve")
    assert reference and all(reference.values())
    for mode in ("processes", "composed", "launched"):
        got = solutions(tmp_path / mode)
        assert sorted(got) == sorted(reference), mode
        for topic, messages in reference.items():
            assert len(got[topic]) == len(messages), (mode, topic)
            assert got[topic] == messages, (mode, topic)
