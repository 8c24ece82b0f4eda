"""How reprocess wires a run from what each node class declares (no DDS)."""
import pytest

from hipcal_ros.bag import BagWriter, cdr
from hipcal_ros.reprocess import PlanError, plan
from hipcal_ros.topics import BY_NAME


def params_of(spec):
    merged = {}
    for p in spec.parameters:
        if isinstance(p, dict):
            merged.update(p)
    return merged


def test_every_producer_waits_for_exactly_the_consumers_of_its_outputs(tmp_path):
    recorder, calib, replay = plan("bag", tmp_path / "out", nodes=[
        "helpers.chain:ChainA", "helpers.chain:ChainB"])
    a, b = calib
    assert (a.name, b.name) == ("cal0_chaina", "cal1_chainb")
    assert params_of(replay)["expect_consumers"] == ["/cal0_chaina"]
    assert params_of(a)["expect_consumers"] == ["/cal1_chainb", "/recorder"]
    assert params_of(b)["expect_consumers"] == ["/recorder"]
    rec = params_of(recorder)
    assert rec["flow_topics"] == ["/test/a", "/test/b"] and rec["exit_when_inputs_end"]
    assert set(rec["topics"]) == {"/diagnostics", "/test/a", "/test/b"}


def test_record_raw_makes_the_recorder_a_consumer_of_replay(tmp_path):
    recorder, _, replay = plan("bag", tmp_path / "out", record_raw=True,
                               nodes=["timetag", "orbit"])
    assert params_of(replay)["expect_consumers"] == ["/timetag", "/orbit", "/recorder"]
    assert "/hipparcos/tm/time_tags" in params_of(recorder)["flow_topics"]


def test_a_node_whose_input_nobody_publishes_is_refused(tmp_path):
    with pytest.raises(PlanError, match="cal0_chainb needs /test/a"):
        plan("bag", tmp_path / "out", nodes=["helpers.chain:ChainB"])
    with pytest.raises(ValueError, match="unknown node 'bogus'"):
        plan("bag", tmp_path / "out", nodes=["bogus"])


def test_replay_of_a_solutions_bag_waits_for_the_recorder(tmp_path):
    """A solutions bag replays its solution topics, which the recorder records: replay must
    wait for the recorder as for any consumer (seen: a 239-message bag played in 0.01 s before
    the recorder had subscribed, and the run waited for them forever)."""
    solutions = tmp_path / "solutions.mcap"
    topic = "/hipcal/time/station_delays"
    with BagWriter(solutions) as writer:
        writer.add_topic(topic, BY_NAME[topic].type, [BY_NAME[topic].qos])
        writer.write(topic, cdr.encode(BY_NAME[topic].type), int(1e18))
    _, _, replay = plan(solutions, tmp_path / "out", nodes=["timetag"])
    assert params_of(replay)["expect_consumers"] == ["/timetag", "/recorder"]
    # a raw bag: the recorder records no topic of it, and replay does not wait for it
    _, _, replay = plan(tmp_path / "missing", tmp_path / "out", nodes=["timetag"])
    assert params_of(replay)["expect_consumers"] == ["/timetag"]
