"""The recorder connects to best-effort publishers and writes each topic's QoS as offered
(issue 8, items 12 and 14); every MCAP file carries the ``rosbag2`` metadata record that
rosbag2 Jazzy's MCAP storage plugin writes. A recorder process over real DDS, a publisher in
the test; the bag read back by rosbags and the mcap library."""
import signal
import time

import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from helpers.rosproc import Spinner, finish, start_node, wait_until

TOPIC = "/test/best_effort"


def test_recorder_records_a_best_effort_publisher_with_its_offered_qos(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    out = tmp_path / "rec"
    spinner = Spinner("be_publisher")
    try:
        pub = spinner.node.create_publisher(String, TOPIC, QoSProfile(
            depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.VOLATILE))
        diag = spinner.node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        recorder = start_node("recorder", "-p", f"output:={out}", "-p",
                              f"topics:=[{TOPIC},/diagnostics]")
        # the recorder finds the topic by discovery; it matches only with a compatible request
        matched = wait_until(lambda: (pub.publish(String(data="ping")) or
                                      pub.get_subscription_count() > 0), timeout=30, step=0.1)
        assert matched, "the recorder never connected to a best-effort publisher"
        recorded = []
        spinner.node.create_subscription(
            DiagnosticArray, "/diagnostics", lambda m: recorded.extend(
                int(kv.value) for st in m.status if st.name == "/recorder" for kv in st.values
                if kv.key == f"count.recorded{TOPIC}"), 10)
        # best effort: publish until the recorder's own count says some arrived (its reader
        # side of the match can lag the writer side, and what goes out before it is lost)
        k = 0
        while not (recorded and recorded[-1] > 0) and k < 3000:
            pub.publish(String(data=f"m{k}"))
            diag.publish(DiagnosticArray())
            k += 1
            time.sleep(0.02)
        assert recorded and recorded[-1] > 0, "the recorder recorded none of the messages"
        recorder.send_signal(signal.SIGINT)
        log, code = finish(recorder)
        assert code in (0, 130), log
    finally:
        spinner.close()

    with AnyReader([out]) as reader:
        assert all(c.ext.offered_qos_profiles for c in reader.connections)  # texts agree
        data = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()
                if c.topic == TOPIC]
    with open(out / "rec_0.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    qos = {c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"])
           for c in summary.channels.values()}
    be_qos, diag_qos = qos[TOPIC], qos["/diagnostics"]
    assert [d for d in data if d.startswith("m")], data
    assert be_qos and be_qos[0]["reliability"] == "best_effort"
    # discovery does not carry history/depth: rosbag2 writes "unknown", never keep_last 0
    assert be_qos[0]["history"] == "unknown"
    for q in diag_qos:
        assert not (q["history"] == "keep_last" and q["depth"] == 0), diag_qos

    # the rosbag2 metadata record of the MCAP file says what metadata.yaml says
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(out / "rec_0.mcap", "rb") as f:
        records = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 2  # at open and before close, as rosbag2 writes them
    final = yaml.safe_load(records[-1].metadata["serialized_metadata"])
    assert final == meta
    assert final["version"] == 9 and final["ros_distro"] == "jazzy"
    assert final["relative_file_paths"] == ["rec_0.mcap"]


def test_messages_with_empty_sequences_are_recorded_as_strict_readers_read_them(tmp_path):
    """ClockSolutions without breaks hold empty float64 sequences, which rclpy's
    serialize_message sizes with bytes past the message's end (rosbags refuses those); what
    DDS delivers, and so what the recorder keeps, is read by rosbags field for field."""
    import numpy as np
    from hipcal_msgs.msg import ClockSolution

    from hipcal_ros.convert import to_msg
    from hipcal_ros.nodes.qos import profile
    from hipcal_ros.topics import SOLUTION_QOS

    out = tmp_path / "rec"
    spinner = Spinner()
    sent = [to_msg("hipcal_msgs/msg/ClockSolution", stamp_utc_s=6.3e8 + k, orbit=k,
                   obt_start_ticks=k, obt_end_ticks=k + 1, model="cubic", degree=3,
                   knots_obt_s=np.r_[np.zeros(4), np.ones(4)], coefficients=np.arange(4.0) + k,
                   coefficient_sigma_s=np.ones(4), information_band=np.ones(16),
                   break_obt_s=np.full(k % 2, 0.5), break_size_s=np.full(k % 2, 1e-3))
            for k in range(6)]   # odd orbits with one break, even ones with none
    try:
        pub = spinner.node.create_publisher(ClockSolution, "/hipcal/clock/solution",
                                            profile(SOLUTION_QOS))
        for msg in sent:
            pub.publish(msg)
        recorder = start_node("recorder", "-p", f"output:={out}", "-p",
                              "topics:=[/hipcal/clock/solution]")
        assert wait_until(lambda: pub.get_subscription_count() > 0, timeout=30)
        assert pub.wait_for_all_acked(timeout=__import__("rclpy").duration.Duration(seconds=30))
        recorder.send_signal(signal.SIGINT)
        log, code = finish(recorder)
        assert code in (0, 130), log
    finally:
        spinner.close()
    with AnyReader([out]) as reader:
        got = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert [m.orbit for m in got] == list(range(6))
    for msg, m in zip(sent, got):
        assert list(m.coefficients) == list(msg.coefficients)
        assert list(m.break_size_s) == list(msg.break_size_s)
        assert m.quality == msg.quality
