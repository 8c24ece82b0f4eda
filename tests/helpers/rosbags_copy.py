"""Bags rewritten by another tool: rosbags, from the contract's message text alone (no
field beyond CONTRACT.md), to check that results hold on a bag we did not write."""
import numpy as np
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from hipcal_ros.bag import BagReader
from hipcal_ros.convert import to_block

CONTRACT = {
    "hipcal_msgs/msg/TimeTagBlock": """std_msgs/Header header
uint64[] format_counter
uint64[] obt_ticks
float64[] gst_utc_s
float64[] reported_delay_s
string[] station
""",
    "hipcal_msgs/msg/EphemerisBlock": """std_msgs/Header header
float64[] utc_s
float64[] x_m
float64[] y_m
float64[] z_m
float64[] vx_m_s
float64[] vy_m_s
float64[] vz_m_s
""",
}
TOPICS = {"/hipparcos/tm/time_tags": "hipcal_msgs/msg/TimeTagBlock",
          "/hipparcos/orbit/ephemeris": "hipcal_msgs/msg/EphemerisBlock"}


def write_rosbags_copy(raw, bag):
    """The time tags and ephemeris of ``raw`` rewritten by rosbags from the contract's text."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for name, text in CONTRACT.items():
        store.register(get_types_from_msg(text, name))
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    with RosbagsWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {t: writer.add_connection(t, ty, typestore=store) for t, ty in TOPICS.items()}
        for item, msg in BagReader(raw).decoded(list(TOPICS)):
            block = to_block(msg)
            cls = store.types[TOPICS[item.topic]]
            fields = {n: (np.asarray(getattr(block, n)).tolist() if n == "station"
                          else np.asarray(getattr(block, n)))
                      for n in cls.__dataclass_fields__ if n not in ("header", "__msgtype__")}
            sec, nsec = divmod(block.stamp_utc_ns, 1_000_000_000)
            out = cls(header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=""), **fields)
            writer.write(conns[item.topic], item.log_time_ns,
                         store.serialize_cdr(out, conns[item.topic].msgtype))
