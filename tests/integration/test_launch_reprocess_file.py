"""config/launch/reprocess.yaml, written from the registry, is a whole reprocess run by hand:
`hipcal launch` of it, with the bag and the output from the environment, records the same
solution messages as `hipcal solve`, field for field."""
import numpy as np
from rosbags.highlevel import AnyReader

from helpers.rosproc import REPO, SAMPLE, hipcal


def solutions(out):
    def plain(value):
        if hasattr(value, "__dataclass_fields__"):
            return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__
                    if k != "__msgtype__"}
        if isinstance(value, np.ndarray):
            return value.tolist()
        if isinstance(value, list):
            return [plain(v) for v in value]
        return value
    by_topic: dict = {}
    with AnyReader([out]) as reader:
        wanted = [c for c in reader.connections if c.topic.startswith("/hipcal/")]
        for conn, _, raw in reader.messages(connections=wanted):
            by_topic.setdefault(conn.topic, []).append(plain(reader.deserialize(raw, conn.msgtype)))
    return by_topic


def test_launching_the_reprocess_file_records_what_solve_writes(tmp_path, monkeypatch):
    monkeypatch.setenv("HIPCAL_BAG", str(SAMPLE))
    monkeypatch.setenv("HIPCAL_OUT", str(tmp_path / "launched"))
    log, code = hipcal("launch", REPO / "hipcal_ros" / "config" / "launch" / "reprocess.yaml",
                       timeout=300)
    assert code == 0, log
    log, code = hipcal("solve", SAMPLE, "--out", tmp_path / "solve", "--quiet")
    assert code == 0, log
    reference = solutions(tmp_path / "solve")
    got = solutions(tmp_path / "launched")
    assert reference and sorted(got) == sorted(reference)
    for topic, messages in reference.items():
        assert got[topic] == messages, topic
