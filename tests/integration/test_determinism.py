"""For one input bag, `hipcal solve` (no DDS), `hipcal reprocess` (a process per node),
`hipcal reprocess --single-process` and `hipcal launch` of config/launch/reprocess.yaml (written
from the registry; bag and output from the environment) record the same solution messages:
the same count per topic and every field equal (header stamps are data times), in the same
order; and so does `hipcal reprocess --rate R` (replay paced at a real-time factor instead of
as fast as the nodes take it)."""

import re

import pytest
from rosbags.highlevel import AnyReader

from helpers.compare import solutions
from helpers.rosproc import REPO, SAMPLE, hipcal
from helpers.rosproc import hipcal_ok as run


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The solutions of `hipcal solve` on the sample bag (the reference of every run here)."""
    out = tmp_path_factory.mktemp("solve") / "solve"
    run("solve", SAMPLE, "--out", out)
    by_topic = solutions(out)
    assert by_topic and all(by_topic.values())
    # the clock's bridged station delays (issue 26) are among them, and the same in every run
    assert by_topic["/hipcal/clock/station_delays"]
    return by_topic, payloads(out)


def payloads(out):
    """topic -> the serialized bytes of each solution message, in log order per topic."""
    by_topic = {}
    with AnyReader([out]) as reader:
        wanted = [c for c in reader.connections if c.topic.startswith("/hipcal/")]
        for conn, _, raw in reader.messages(connections=wanted):
            by_topic.setdefault(conn.topic, []).append(bytes(raw))
    return by_topic


def assert_same(out, reference, mode):
    """The run in ``out`` recorded the reference's solutions: field for field, and byte for
    byte (canonical CDR in the recorder too: DDS leaves padding bytes unset, so equal values
    must still give equal bytes for two equal runs to give equal files)."""
    messages_ref, payloads_ref = reference
    got = solutions(out)
    assert sorted(got) == sorted(messages_ref), mode
    for topic, messages in messages_ref.items():
        assert len(got[topic]) == len(messages), (mode, topic)
        assert got[topic] == messages, (mode, topic)
    assert payloads(out) == payloads_ref, mode


def test_solve_reprocess_single_process_and_the_launch_file_record_the_same_solutions(
        tmp_path, monkeypatch, reference):
    run("reprocess", SAMPLE, "--out", tmp_path / "processes")
    run("reprocess", SAMPLE, "--out", tmp_path / "composed", "--single-process")
    monkeypatch.setenv("HIPCAL_BAG", str(SAMPLE))
    monkeypatch.setenv("HIPCAL_OUT", str(tmp_path / "launched"))
    log, code = hipcal("launch", REPO / "hipcal_ros" / "config" / "launch" / "reprocess.yaml",
                       timeout=300)
    assert code == 0, log
    for mode in ("processes", "composed", "launched"):
        assert_same(tmp_path / mode, reference, mode)


#: The sample bag holds ~0.9 days; at rate 100 its playback would take ~13 min. At 10 000 it
#: takes ~8 s (afap: ~26 000x idle), and replay is still paced: each message waits for its data time (scaled)
#: instead of for the nodes' credits only, so the nodes get the data in a trickle of small
#: batches in wall time rather than in full windows; that must not change a solution.
PACED_RATE = 10000


def test_replay_at_a_real_time_factor_records_the_same_solutions(tmp_path, reference):
    log = run("reprocess", SAMPLE, "--out", tmp_path / "paced", "--rate", PACED_RATE)
    assert_same(tmp_path / "paced", reference, f"rate {PACED_RATE}")
    # the run was paced: the whole playback no faster than asked (afap: ~26 000x, 2.9 s)
    achieved = re.search(rf"replayed in [0-9.]+ s, ([0-9,.]+)x real time \(rate {PACED_RATE}\)",
                         log)
    assert achieved, log
    assert float(achieved.group(1).replace(",", "")) <= PACED_RATE * 1.01, log
