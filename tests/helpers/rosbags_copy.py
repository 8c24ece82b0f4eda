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
#: what the gyro node reads besides (``write_rosbags_copy(..., gyro=True)``)
GYRO_CONTRACT = {
    "hipcal_msgs/msg/AttitudeBlock": """std_msgs/Header header
uint64[] obt_ticks
float64[] qx
float64[] qy
float64[] qz
float64[] qw
float64[] wx_rad_s
float64[] wy_rad_s
float64[] wz_rad_s
""",
    "hipcal_msgs/msg/GyroBlock": """std_msgs/Header header
uint8 gyro_id
float64 quantum_rad
float64 integration_s
uint64[] obt_ticks
int32[] counts
""",
    "hipcal_msgs/msg/OperationsEvent": """std_msgs/Header header
string kind
float64 utc_s
uint8 gyro_id
string detail
""",
}
GYRO_TOPICS = {"/hipparcos/att/reconstructed": "hipcal_msgs/msg/AttitudeBlock",
               "/hipparcos/tm/gyro": "hipcal_msgs/msg/GyroBlock",
               "/hipparcos/ops/events": "hipcal_msgs/msg/OperationsEvent"}
#: what the torque node reads besides (``write_rosbags_copy(..., gyro=True, thrusters=True)``)
THRUSTER_CONTRACT = {
    "hipcal_msgs/msg/ThrusterBlock": """std_msgs/Header header
uint64[] obt_ticks
uint8[] thruster
uint16[] on_time_units
""",
}
THRUSTER_TOPICS = {"/hipparcos/tm/thrusters": "hipcal_msgs/msg/ThrusterBlock"}


def _field(block, name):
    value = getattr(block, name)
    if name == "station":
        return np.asarray(value).tolist()
    if isinstance(value, np.ndarray):
        return value
    return value.item() if isinstance(value, np.generic) else value


def write_rosbags_copy(raw, bag, gyro=False, thrusters=False):
    """The time tags and ephemeris of ``raw`` (``gyro``: and the attitude, gyro readings and
    operations events; ``thrusters``: and the raw firings) rewritten by rosbags from the
    contract's text."""
    store = get_typestore(Stores.ROS2_JAZZY)
    contract = {**CONTRACT, **(GYRO_CONTRACT if gyro else {}),
                **(THRUSTER_CONTRACT if thrusters else {})}
    topics = {**TOPICS, **(GYRO_TOPICS if gyro else {}), **(THRUSTER_TOPICS if thrusters else {})}
    for name, text in contract.items():
        store.register(get_types_from_msg(text, name))
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    with RosbagsWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {t: writer.add_connection(t, ty, typestore=store) for t, ty in topics.items()}
        for item, msg in BagReader(raw).decoded(list(topics)):
            block = to_block(msg)
            cls = store.types[topics[item.topic]]
            fields = {n: _field(block, n)
                      for n in cls.__dataclass_fields__ if n not in ("header", "__msgtype__")}
            sec, nsec = divmod(block.stamp_utc_ns, 1_000_000_000)
            out = cls(header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=""), **fields)
            writer.write(conns[item.topic], item.log_time_ns,
                         store.serialize_cdr(out, conns[item.topic].msgtype))
