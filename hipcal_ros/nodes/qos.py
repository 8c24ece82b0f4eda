"""rclpy QoS profiles from the plain specs of hipcal_ros.topics (CONTRACT.md)."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..topics import (DIAGNOSTICS_QOS, FLOW_END_QOS, FLOW_QOS, RAW_QOS, REPLAY_STATUS_QOS,
                      SOLUTION_QOS, QosSpec)


def profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if spec.history == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=(ReliabilityPolicy.BEST_EFFORT if spec.reliability == "best_effort"
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


def spec(qos: QoSProfile) -> QosSpec:
    """The plain spec of an rclpy profile (what a recorder writes as offered QoS)."""
    return QosSpec(
        reliability="best_effort" if qos.reliability == ReliabilityPolicy.BEST_EFFORT else "reliable",
        durability=("transient_local" if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                    else "volatile"),
        history="keep_all" if qos.history == HistoryPolicy.KEEP_ALL else "keep_last",
        depth=int(qos.depth),
    )


RAW = profile(RAW_QOS)
SOLUTION = profile(SOLUTION_QOS)
DIAGNOSTICS = profile(DIAGNOSTICS_QOS)
FLOW = profile(FLOW_QOS)
FLOW_END = profile(FLOW_END_QOS)
REPLAY_STATUS = profile(REPLAY_STATUS_QOS)
