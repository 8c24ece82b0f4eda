"""Replay, recorder and reprocess between real processes over DDS."""
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from hipcal_msgs.msg import TimeTagBlock
from hipcal_msgs.srv import GetRate, IsPaused, PlayNext, Seek, SetRate
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from std_srvs.srv import Trigger

from helpers.rosproc import (
    BASE_S,
    SAMPLE,
    TAGS,
    FlowCounter,
    Spinner,
    finish,
    popen,
    replay_status,
    start_node,
    tag_bag,
    wait_until,
)
from hipcal_ros import stacks
from hipcal_ros.bag import BagReader, BagWriter, cdr
from hipcal_ros.nodes import qos
from hipcal_ros.topics import BY_NAME, RAW_TOPICS

RAW = [t.name for t in RAW_TOPICS]


def topics_arg(names):
    return f"topics:=[{','.join(names)}]"


def record(bag_out, *extra):
    return start_node("recorder", "-p", f"output:={bag_out}", "-p", topics_arg(RAW), *extra)


@pytest.fixture
def spinner():
    s = Spinner()
    yield s
    s.close()


def test_replay_to_recorder_round_trip_is_message_for_message(tmp_path):
    out = tmp_path / "copy"
    recorder = record(out)
    replay = start_node("replay", "-p", f"bag:={SAMPLE}", "-p", "expect_consumers:=[/recorder]")
    replay_log, code = finish(replay, 120)
    assert code == 0, replay_log
    assert f"replay finished: {BagReader(SAMPLE).message_count} message(s)" in replay_log
    recorder.send_signal(signal.SIGINT)
    recorder_log, code = finish(recorder)
    assert code == 0, recorder_log
    original = [(raw.topic, raw.type, msg) for raw, msg in BagReader(SAMPLE).decoded()]
    # publish_time holds the replay's source timestamps: their order is the publish order
    # (bytes may differ in the CDR payload's trailing alignment padding only: compare values)
    reader = BagReader(out)
    got = sorted(reader.decoded(), key=lambda pair: pair[0].publish_time_ns)
    assert [(raw.topic, raw.type, msg) for raw, msg in got] == original
    for info in reader.topics.values():
        assert info.qos and info.qos[0]["reliability"] == "reliable"
        assert info.type_hash.startswith("RIHS01_")
    with AnyReader([out]) as independent:
        assert sum(c.msgcount for c in independent.connections) == len(original)
        decoded = [independent.deserialize(raw, c.msgtype) for c, _, raw in independent.messages()]
    assert len(decoded) == len(original)


def test_rate_100x_within_2_percent_over_five_minutes_of_data(tmp_path, spinner):
    bag = tag_bag(tmp_path / "tags", 601, spacing_s=0.5)  # 300 s of data, 3 s at 100x
    counter = FlowCounter(spinner, TimeTagBlock, TAGS)
    replay = start_node("replay", "-p", f"bag:={bag}", "-p", "rate:=100.0",
                        "-p", "expect_consumers:=[/tester]")
    log, code = finish(replay, 60)
    assert code == 0, log
    assert len(counter.got) == 601  # replay ends only once its consumers have everything
    sent = np.array(counter.sent_ns, float) * 1e-9
    data = np.asarray(counter.stamps())
    assert data[-1] - data[0] == pytest.approx(300.0)
    # the rate is the slope of data time against the time replay wrote each block (its DDS
    # source timestamp) over all 601 blocks: one block written late moves it little, where
    # first-to-last would carry it whole; receipt times in this process measured this
    # process's own lag instead (97x at a load average of 14, CI run of dfa05b7)
    slope = np.polyfit(sent - sent[0], data - data[0], 1)[0]
    assert slope == pytest.approx(100.0, rel=0.02)


def test_pause_resume_seek_set_rate_play_next_stop(tmp_path, spinner):
    bag = tag_bag(tmp_path / "tags", 600, spacing_s=1.0)
    counter = FlowCounter(spinner, TimeTagBlock, TAGS)
    status = replay_status(spinner)
    replay = start_node("replay", "-p", f"bag:={bag}", "-p", "rate:=5.0", "-p", "start_paused:=true",
                        "-p", "expect_consumers:=[/tester]")
    try:
        assert spinner.call(IsPaused, "/replay/is_paused").paused
        assert wait_until(lambda: status and status[-1].state == "paused", 30)
        got = lambda: list(counter.stamps())  # noqa: E731

        def next_status(**fields):
            """The first status published from now on with these fields (replay's own count
            of what it published: what may still be on its way is not guessed from a
            timer)."""
            k = len(status)
            assert wait_until(lambda: any(all(getattr(s, f) == v for f, v in fields.items())
                                          for s in status[k:]), 10), status[-1:]
            return next(s for s in status[k:]
                        if all(getattr(s, f) == v for f, v in fields.items()))

        next_status(state="paused", messages_published=0)
        assert got() == []
        assert spinner.call(PlayNext, "/replay/play_next").success
        assert wait_until(lambda: len(got()) == 1, 5) and got()[0] == BASE_S
        next_status(state="paused", messages_published=1)
        assert len(got()) == 1  # still paused
        assert spinner.call(Trigger, "/replay/resume").success
        assert not spinner.call(IsPaused, "/replay/is_paused").paused
        assert wait_until(lambda: len(got()) >= 4, 5)
        assert spinner.call(Trigger, "/replay/toggle_paused").success
        assert spinner.call(IsPaused, "/replay/is_paused").paused
        n = next_status(state="paused").messages_published
        assert wait_until(lambda: len(got()) == n, 10), (len(got()), n)
        next_status(state="paused", messages_published=n)   # a later status: still n
        assert len(got()) == n  # nothing while paused
        assert spinner.call(SetRate, "/replay/set_rate", SetRate.Request(rate=50.0)).success
        assert spinner.call(GetRate, "/replay/get_rate").rate == 50.0
        assert not spinner.call(SetRate, "/replay/set_rate", SetRate.Request(rate=-1.0)).success
        target = BASE_S + 400.0
        assert spinner.call(Seek, "/replay/seek", Seek.Request(utc_s=target)).success
        assert not spinner.call(Seek, "/replay/seek", Seek.Request(utc_s=BASE_S + 1e6)).success
        assert spinner.call(Trigger, "/replay/resume").success
        assert wait_until(lambda: got()[-1] >= target, 10)
        after = got()[n:]
        assert after[0] == target and np.all(np.diff(after) == 1.0)
        # 50x: 50 data seconds (messages) a wall second, the slope of the blocks' data times
        # against the times replay wrote them past the seek (no wall-clock window to race)
        assert wait_until(lambda: got()[-1] >= target + 150, 30)
        late = [(sent * 1e-9, stamp) for sent, stamp in zip(counter.sent_ns, counter.stamps())
                if stamp >= target + 10]
        wall, data = np.array(late).T
        rate = np.polyfit(wall - wall[0], data - data[0], 1)[0]
        assert 35 < rate < 65, rate
        assert spinner.call(Trigger, "/replay/stop").success
    finally:
        log, code = finish(replay, 30)
    assert code == 0, log


def run_passthrough_with_replay(tmp_path, spinner, bag, n, window=None, topics=()):
    """A deliberately slow flow-controlled consumer (2 ms a block) behind an afap replay;
    returns how many blocks it processed (read back from its last 'solution')."""
    from hipcal_msgs.msg import ReplayStatus
    out = tmp_path / f"solutions_{window}"
    status = []
    sub = spinner.node.create_subscription(ReplayStatus, "/replay/status", status.append,
                                           qos.REPLAY_STATUS)
    seen: list[int] = []   # the consumer's count of blocks seen, per status it publishes

    def on_diagnostics(msg):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name == "/passthrough" and "count.seen" in values:
                seen.append(int(values["count.seen"]))
    diag = spinner.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 50)
    recorder = start_node("recorder", "-p", f"output:={out}", "-p", "topics:=[/hipcal/test/passthrough]")
    slow = start_node("helpers.passthrough:PassThrough", "-p", "delay_s:=0.002",
                      *(("-p", f"topics:=[{','.join(topics)}]") if topics else ()))
    args = ["-p", f"bag:={bag}", "-p", "expect_consumers:=[/passthrough]"]
    if window:  # the control: credits that never hold anything back
        args += ["-p", f"window:={window}"]
    replay = start_node("replay", *args)
    if window:
        assert wait_until(lambda: status and status[-1].messages_published == n, 60)
        # the consumer has worked off what it kept (its queue holds 1000) once two of its own
        # statuses in a row count the same blocks seen (1 s apart, while a block takes 2 ms)
        assert wait_until(lambda: len(seen) >= 2 and seen[-1] == seen[-2] > 0, 60), seen[-3:]
        slow.send_signal(signal.SIGTERM)  # final credit: replay stops waiting for it
    log, code = finish(replay, 120)
    assert code == 0, log
    slow.send_signal(signal.SIGTERM)
    slow_log, code = finish(slow)
    assert code == 0, slow_log
    recorder.send_signal(signal.SIGTERM)
    finish(recorder)
    spinner.node.destroy_subscription(sub)
    spinner.node.destroy_subscription(diag)
    with AnyReader([out]) as reader:
        counts = [reader.deserialize(raw, c.msgtype).n_samples for c, _, raw in reader.messages()]
    assert len(counts) == 1
    return counts[0]


def test_afap_is_loss_free_with_a_slow_consumer(tmp_path, spinner):
    n = 2500  # more than the consumer's queue (1000) holds
    bag = tag_bag(tmp_path / "many", n, spacing_s=0.1)
    # a window past the topic's depth (1000) is held to it: beyond, the keep_last writer and
    # reader dropped blocks (before the cap, this window of 100 000 was the control that lost
    # 1 000-odd of 2 500; the window at the depth is tested on a shallower topic below)
    assert run_passthrough_with_replay(tmp_path, spinner, bag, n, window=100000) == n


def test_afap_is_loss_free_on_a_topic_shallower_than_the_window(tmp_path, spinner):
    """A solutions bag replayed afap to a slow consumer: the topic's contract depth (100) is
    below replay's window (512), and a keep_last writer and reader drop their oldest samples
    beyond it; the window is the depth there (seen: a clock node fed a solutions bag afap
    lost the corrected times of its first orbit)."""
    n = 400
    bag = tmp_path / "delays"
    topic = BY_NAME["/hipcal/time/station_delays"]
    with BagWriter(bag) as writer:
        writer.add_topic(topic.name, topic.type, [topic.qos])
        for k in range(n):
            writer.write(topic.name, cdr.encode(topic.type, station="ODW", n_samples=k),
                         int((BASE_S + k) * 1e9))
    assert run_passthrough_with_replay(tmp_path, spinner, bag, n, topics=[topic.name]) == n


def test_replay_alone_with_params_file_and_overrides(tmp_path, spinner):
    params = tmp_path / "replay.yaml"
    params.write_text(f"replay:\n  ros__parameters:\n    bag: {SAMPLE}\n    rate: 5.0\n"
                      "    start_paused: true\n")
    replay = start_node("replay", "--params-file", str(params), "-p", "rate:=42.0")
    try:
        assert spinner.call(GetRate, "/replay/get_rate").rate == 42.0
        assert spinner.call(IsPaused, "/replay/is_paused").paused
        spinner.call(Trigger, "/replay/stop")
    finally:
        log, code = finish(replay, 30)
    assert code == 0, log
    assert "rate 42.0" in log


def reprocess(tmp_path, *extra):
    out = tmp_path / "solutions"
    proc = popen([sys.executable, "-m", "hipcal_ros.cli", "reprocess", str(SAMPLE), "--out",
                  str(out), "--node", "helpers.passthrough:PassThrough", "--quiet", *extra],
                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        stdout, stderr = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        # it has overstayed (2 loaded runs in ~70, the passthrough's inputs ended): stop it
        # as a user would, with Ctrl-C; reprocess then says which node does not stop and
        # who holds its outputs, and writes that node's stacks (hipcal_ros.stacks)
        proc.send_signal(signal.SIGINT)
        try:
            stdout, stderr = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            stacks.dump_then_kill(proc.pid, group=True)
            stdout, stderr = proc.communicate(timeout=15)
        raise AssertionError(f"reprocess did not end in 300 s:\n{stderr}") from None
    return out, subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


@pytest.mark.parametrize("mode", [[], ["--single-process"]], ids=["processes", "single-process"])
def test_reprocess_sample_bag_gives_a_readable_solutions_bag(tmp_path, mode):
    out, result = reprocess(tmp_path, *mode)
    assert result.returncode == 0, result.stderr
    total = BagReader(SAMPLE).message_count
    with AnyReader([out]) as reader:
        topics = {c.topic for c in reader.connections}
        solutions = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                     if c.topic == "/hipcal/test/passthrough"]
        diagnostics = sum(1 for c, _, _ in reader.messages() if c.topic == "/diagnostics")
    assert "/diagnostics" in topics and diagnostics > 0
    assert [s.n_samples for s in solutions] == [total]
    assert not any(t.startswith("/hipparcos") for t in topics)  # raw only with --record-raw


def test_reprocess_refuses_an_existing_output(tmp_path):
    (tmp_path / "solutions").mkdir()
    (tmp_path / "solutions" / "x").write_text("")
    _, result = reprocess(tmp_path)
    assert result.returncode == 2 and "exists" in result.stderr


OLD_ORBIT_EVENT = """std_msgs/Header header
uint32 orbit
string kind
float64 utc_s
uint64 obt_ticks
"""


def test_an_older_schema_bag_replays_onto_the_current_types(tmp_path):
    """A bag from another writer whose OrbitEvent holds only the CONTRACT fields."""
    from hipcal_ros.bag.schema import msgdef
    header_part = msgdef("hipcal_msgs/msg/OrbitEvent").split("\n" + "=" * 80, 1)[1]
    old_def = OLD_ORBIT_EVENT + "\n" + "=" * 80 + header_part
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(old_def, "hipcal_msgs/msg/OrbitEvent"))
    Old = store.types["hipcal_msgs/msg/OrbitEvent"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    bag = tmp_path / "old"
    with RosbagsWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/hipcal/orbit/events", "hipcal_msgs/msg/OrbitEvent",
                                     msgdef=old_def, typestore=store)
        for k in range(5):
            msg = Old(header=Header(stamp=Time(sec=int(BASE_S) + k, nanosec=0), frame_id=""),
                      orbit=100 + k, kind="apogee", utc_s=BASE_S + k, obt_ticks=k * 1000)
            writer.write(conn, int((BASE_S + k) * 1e9), store.serialize_cdr(msg, conn.msgtype))
    out = tmp_path / "copy"
    recorder = start_node("recorder", "-p", f"output:={out}", "-p", "topics:=[/hipcal/orbit/events]")
    # replay waits for the recorder's match and ends once it has credited every message
    replay = start_node("replay", "-p", f"bag:={bag}", "-p", "expect_consumers:=[/recorder]")
    log, code = finish(replay, 60)
    assert code == 0, log
    assert log.count("differs from the installed one") == 1
    assert "fields filled with defaults: altitude_m, eclipse_duration_s" in log
    recorder.send_signal(signal.SIGINT)
    finish(recorder)
    from hipcal_msgs.msg import OrbitEvent
    from rclpy.serialization import deserialize_message
    got = [deserialize_message(m.data, OrbitEvent) for m in BagReader(out).messages()]
    assert [m.orbit for m in got] == [100, 101, 102, 103, 104]
    assert all(m.kind == "apogee" and m.altitude_m == 0.0 for m in got)
    assert [m.header.stamp.sec for m in got] == [int(BASE_S) + k for k in range(5)]


def test_launch_file_starts_nodes_and_reports_their_end(tmp_path):
    """Names, a namespace and the same remapping on both sides; SIGINT is forwarded."""
    launch = tmp_path / "pair.yaml"
    out = tmp_path / "rec"
    launch.write_text(f"""nodes:
  - node: recorder
    namespace: /ground
    parameters:
      - {{output: {out}, topics: [{TAGS}]}}
    remappings: {{{TAGS}: /remapped/tags}}
  - node: replay
    name: player
    parameters:
      - {{bag: {tmp_path / 'tags'}, expect_consumers: [/ground/recorder], consumer_timeout: 20.0}}
    remappings: {{{TAGS}: /remapped/tags}}
""")
    tag_bag(tmp_path / "tags", 50, spacing_s=1.0)
    proc = popen([sys.executable, "-m", "hipcal_ros.cli", "launch", str(launch)],
                 stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if "node player exited with status 0" in line:
            break
    proc.send_signal(signal.SIGINT)  # forwarded to the recorder
    out_text, rest = proc.communicate(timeout=60)
    text = "".join(lines) + rest + out_text
    assert proc.returncode == 0, text
    assert "node recorder exited with status 0" in text
    assert "playing anyway" not in text  # the credits found their way through the remapping
    reader = BagReader(out)
    assert list(reader.topics) == ["/remapped/tags"] and reader.message_count == 50


def test_shipped_launch_examples_and_params_files_are_valid():
    import yaml

    from hipcal_ros.launch import command, load_launch
    config = pathlib.Path(__file__).resolve().parents[2] / "hipcal_ros" / "config"
    for path in sorted((config / "launch").glob("*.yaml")):
        specs = load_launch(path)
        for spec in specs:
            for params in spec.parameters:
                if isinstance(params, str):
                    assert pathlib.Path(params).is_file(), f"{path}: {params}"
            assert command(spec, pathlib.Path("/tmp"))[3] == spec.node
    for name in ("replay", "recorder", "orbit"):
        doc = yaml.safe_load((config / f"{name}.yaml").read_text())
        assert set(doc) == {name}


def test_replay_from_the_simulator_on_the_fly_with_clock(tmp_path, spinner):
    from rosgraph_msgs.msg import Clock
    clocks = []
    sub = spinner.node.create_subscription(Clock, "/clock", clocks.append, 10)
    out = tmp_path / "live"
    recorder = record(out)
    # start paused and resume only once /clock is matched: no race with discovery
    replay = start_node("replay", "-p", "sim_days:=0.05", "-p", "sim_seed:=4",
                        "-p", f"sim_truth_dir:={tmp_path / 'truth'}", "-p", "clock:=20.0",
                        "-p", "rate:=2000.0", "-p", "expect_consumers:=[/recorder]",
                        "-p", "start_paused:=true")
    assert wait_until(lambda: sub.get_publisher_count() >= 1, 60), "/clock never matched"
    assert spinner.call(Trigger, "/replay/resume", timeout=60).success
    log, code = finish(replay, 120)
    assert code == 0, log
    recorder.send_signal(signal.SIGINT)
    finish(recorder)
    reader = BagReader(out)
    assert reader.message_count > 20
    assert {"/hipparcos/tm/time_tags", "/hipparcos/att/reconstructed"} <= set(reader.topics)
    assert (tmp_path / "truth" / "orbits.csv").is_file()  # the truth went beside, not on a topic
    from hipcal_ros.mission.timescales import utc_s_from_iso
    from hipcal_ros.sim.scenario import load
    start = utc_s_from_iso(load()["start"])
    assert len(clocks) > 10, "no /clock"  # 20 Hz for ~2 s of playing at 2000x
    data_times = np.array([c.clock.sec + c.clock.nanosec * 1e-9 for c in clocks])
    assert np.all((data_times >= start) & (data_times < start + 0.06 * 86400))  # data, not wall
    assert np.all(np.diff(data_times) >= 0) and np.ptp(data_times) > 1000  # advancing at 2000x


def test_a_consumer_that_dies_does_not_hold_replay_forever(tmp_path, spinner):
    bag = tag_bag(tmp_path / "many", 1500, spacing_s=0.1)
    status = replay_status(spinner)
    slow = start_node("helpers.passthrough:PassThrough", "-p", "delay_s:=0.01")
    replay = start_node("replay", "-p", f"bag:={bag}", "-p", "expect_consumers:=[/passthrough]",
                        "-p", "window:=100")
    # mid-run (its credits hold replay: 1500 messages take the consumer 15 s), not before it
    # announced itself (a kill then would leave replay waiting for its consumer_timeout)
    assert wait_until(lambda: status and status[-1].messages_published >= 200, 60), status[-1:]
    slow.kill()  # dies without its final credit
    log, code = finish(replay, 60)
    # replay ends, but loudly: what the dead consumer had not taken is lost, and it was the
    # consumer replay was told to expect, so there is no point playing on (issue 19)
    assert code == 1, log
    assert "consumer /passthrough of /hipparcos/tm/time_tags left without its last credit" in log
    assert "consumer /passthrough is gone" in log
    assert "expected consumer(s) /passthrough left the DDS graph before its last credit; " \
        "stopping replay" in log and "replay stopped:" in log
