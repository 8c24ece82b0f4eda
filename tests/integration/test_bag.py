"""rosbag2 MCAP: what we write, independent readers read with every field equal, and back."""

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from helpers.compare import assert_same
from helpers.samples import MSG_TYPES, sample
from hipcal_ros.bag import BagReader, BagReadError, BagWriter
from hipcal_ros.bag.schema import msgdef, type_hash
from hipcal_ros.topics import RAW_QOS, SOLUTION_QOS

BASE_NS = 631_152_000 * 10**9


def topic_of(type_name):
    return "/test/" + type_name.split("/")[-1]


def write_every_type(path, copies=3, **writer_args):
    written = {}
    with BagWriter(path, **writer_args) as writer:
        for type_name in MSG_TYPES:
            qos = SOLUTION_QOS if "Block" not in type_name else RAW_QOS
            writer.add_topic(topic_of(type_name), type_name, [qos])
        for k in range(copies):
            for i, type_name in enumerate(MSG_TYPES):
                # the second copy with every sequence empty: rclpy sizes those past the end
                msg = sample(type_name, seed=100 * k + i, n=0 if k == 1 else 7)
                t = BASE_NS + (k * len(MSG_TYPES) + i) * 10**9
                writer.write_message(topic_of(type_name), msg, t, publish_time_ns=t - 5)
                written.setdefault(topic_of(type_name), []).append((t, msg))
    return written


def test_rosbags_reads_every_field_of_every_type(tmp_path):
    bag = tmp_path / "all"
    written = write_every_type(bag)
    seen = {topic: 0 for topic in written}
    with AnyReader([bag]) as reader:
        assert {c.topic for c in reader.connections} == set(written)
        for conn in reader.connections:
            assert conn.msgcount == 3
            assert conn.ext.offered_qos_profiles, "rosbags found no QoS (texts disagree?)"
            assert conn.digest == type_hash(conn.msgtype)
        for conn, t, raw in reader.messages():
            expect_t, expect = written[conn.topic][seen[conn.topic]]
            seen[conn.topic] += 1
            assert t == expect_t
            assert_same(expect, reader.deserialize(raw, conn.msgtype))
    assert all(n == 3 for n in seen.values())


def test_mcap_ros2_support_decodes_every_field(tmp_path):
    bag = tmp_path / "all"
    written = write_every_type(bag, compression="lz4")
    index = {topic: 0 for topic in written}
    with open(bag / "all_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == msgdef(schema.name)
            assert "=" * 80 + "\nMSG: std_msgs/Header\n" in schema.data.decode()
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        count = 0
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            expect_t, expect = written[channel.topic][index[channel.topic]]
            index[channel.topic] += 1
            assert message.log_time == expect_t and message.publish_time == expect_t - 5
            assert_same(expect, decoded)
            count += 1
    assert count == 3 * len(MSG_TYPES)


def test_metadata_and_channel_qos_agree(tmp_path):
    bag = tmp_path / "qos"
    write_every_type(bag, copies=1)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["qos_0.mcap"]
    assert meta["message_count"] == len(MSG_TYPES)
    with open(bag / "qos_0.mcap", "rb") as f:
        channels = {c.topic: c for c in make_reader(f).get_summary().channels.values()}
    for entry in meta["topics_with_message_count"]:
        topic = entry["topic_metadata"]
        channel = channels[topic["name"]]
        assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == topic["offered_qos_profiles"]
        assert channel.metadata["topic_type_hash"] == topic["type_description_hash"]
        durability = topic["offered_qos_profiles"][0]["durability"]
        assert durability == ("volatile" if "Block" in topic["type"] else "transient_local")


def test_our_reader_reads_our_bag_and_a_bare_file(tmp_path):
    bag = tmp_path / "ours"
    written = write_every_type(bag)
    for path in (bag, bag / "ours_0.mcap"):
        reader = BagReader(path)
        assert reader.complete and reader.message_count == 3 * len(MSG_TYPES)
        got = {}
        for raw, msg in reader.decoded():
            got.setdefault(raw.topic, []).append((raw.log_time_ns, msg))
        for topic, items in written.items():
            assert [t for t, _ in got[topic]] == [t for t, _ in items]
            for (_, a), (_, b) in zip(items, got[topic]):
                assert a == b
    bare = tmp_path / "bare.mcap"
    with BagWriter(bare) as writer:
        writer.add_topic("/x", "hipcal_msgs/msg/OrbitEvent", [SOLUTION_QOS])
        writer.write_message("/x", sample("hipcal_msgs/msg/OrbitEvent"), BASE_NS)
    assert not (tmp_path / "metadata.yaml").exists()
    assert [m.topic for m in BagReader(bare).messages()] == ["/x"]


def test_bag_written_by_rosbags_is_read_by_ours(tmp_path):
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for type_name in MSG_TYPES:
        types.update(get_types_from_msg(msgdef(type_name), type_name))
    store.register(types)
    bag = tmp_path / "foreign"
    expected = {}
    with RosbagsWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for i, type_name in enumerate(MSG_TYPES):
            conn = writer.add_connection(topic_of(type_name), type_name, typestore=store)
            ours = sample(type_name, seed=i)
            theirs = store.deserialize_cdr(serialize_message(ours), type_name)
            writer.write(conn, BASE_NS + i, store.serialize_cdr(theirs, type_name))
            expected[topic_of(type_name)] = ours
    assert list(bag.glob("*.mcap")), "rosbags wrote no mcap file"
    reader = BagReader(bag)
    assert set(reader.topics) == set(expected)
    for topic in expected:
        assert reader.topics[topic].qos == []  # rosbags leaves the QoS empty
    got = {raw.topic: msg for raw, msg in reader.decoded()}
    for topic, msg in expected.items():
        assert got[topic] == msg


def test_split_by_size_and_duration(tmp_path):
    big = np.zeros(20_000)
    by_size = tmp_path / "size"
    with BagWriter(by_size, chunk_size=64 * 1024, split_size_bytes=200_000,
                   compression="none") as writer:
        writer.add_topic("/a", "hipcal_msgs/msg/EphemerisBlock", [RAW_QOS])
        from hipcal_ros.convert import to_msg
        for k in range(10):
            msg = to_msg("hipcal_msgs/msg/EphemerisBlock", utc_s=big + k, x_m=big, y_m=big,
                         z_m=big, vx_m_s=big, vy_m_s=big, vz_m_s=big)
            writer.write_message("/a", msg, BASE_NS + k)
    files = sorted(by_size.glob("*.mcap"))
    assert len(files) >= 3
    with AnyReader([by_size]) as reader:
        stamps = [t for _, t, _ in reader.messages()]
    assert stamps == [BASE_NS + k for k in range(10)]
    by_time = tmp_path / "time"
    with BagWriter(by_time, split_duration_s=10.0) as writer:
        writer.add_topic("/e", "hipcal_msgs/msg/OrbitEvent", [SOLUTION_QOS])
        for k in range(30):
            writer.write_message("/e", sample("hipcal_msgs/msg/OrbitEvent", seed=k),
                                 BASE_NS + k * 10**9)
    assert len(list(by_time.glob("*.mcap"))) == 3
    assert BagReader(by_time).message_count == 30


def test_unreadable_paths_give_clear_errors(tmp_path):
    with pytest.raises(BagReadError, match="no such bag"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagReadError, match="no metadata.yaml and no .mcap"):
        BagReader(tmp_path / "empty")
    with pytest.raises(FileExistsError):
        write_every_type(tmp_path / "twice", copies=1)
        write_every_type(tmp_path / "twice", copies=1)
    with pytest.raises(KeyError, match="add_topic first"):
        with BagWriter(tmp_path / "notopic") as writer:
            writer.write("/nope", b"", 0)


def test_canonical_cdr_decodes_like_rclpy_and_is_repeatable():
    from rclpy.serialization import deserialize_message

    from hipcal_ros.bag import cdr
    from hipcal_ros.convert import from_msg, message_class
    for i, type_name in enumerate(MSG_TYPES):
        msg = sample(type_name, seed=i)
        fields = {k: v for k, v in from_msg(msg).items() if k not in ("stamp_utc_s", "frame_id")}
        data = cdr.encode(type_name, stamp_utc_s=631_152_000.5, frame_id="sat", **fields)
        assert data == cdr.encode(type_name, stamp_utc_s=631_152_000.5, frame_id="sat", **fields)
        back = deserialize_message(data, message_class(type_name))
        msg.header.stamp.sec, msg.header.stamp.nanosec = 631_152_000, 500_000_000
        assert back == msg, type_name
