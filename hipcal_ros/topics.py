"""Topic names, types and QoS classes of CONTRACT.md: the one table nodes and bags share."""
from __future__ import annotations

from dataclasses import dataclass

#: Nanoseconds-and-seconds of rmw's "infinite" duration, as rosbag2 writes it.
INFINITE_DURATION = (9223372036, 854775807)


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile in rosbag2's terms (Jazzy text form); converted to rclpy in nodes/qos.py."""

    reliability: str = "reliable"        # reliable | best_effort
    durability: str = "volatile"         # volatile | transient_local
    history: str = "keep_last"           # keep_last | keep_all
    depth: int = 10
    liveliness: str = "automatic"
    # durations as (sec, nsec), rmw's infinite by default (what discovery reports for them)
    deadline: tuple[int, int] = INFINITE_DURATION
    lifespan: tuple[int, int] = INFINITE_DURATION
    liveliness_lease_duration: tuple[int, int] = INFINITE_DURATION
    avoid_ros_namespace_conventions: bool = False

    def as_dict(self) -> dict:
        def duration(value):
            return {"sec": int(value[0]), "nsec": int(value[1])}
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": duration(self.deadline),
            "lifespan": duration(self.lifespan),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": duration(self.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


#: Raw telemetry: reliable, deep keep-last so that a burst of blocks is never dropped.
RAW_QOS = QosSpec(reliability="reliable", durability="volatile", depth=1000)
#: Solutions: reliable + transient_local, late joiners get the latest (CONTRACT.md).
SOLUTION_QOS = QosSpec(reliability="reliable", durability="transient_local", depth=100)
#: /diagnostics as ROS tools publish it.
DIAGNOSTICS_QOS = QosSpec(reliability="reliable", durability="volatile", depth=10)


# -- topic names (CONTRACT.md "Topics"): the one place they are written --------------------
TIME_TAGS = "/hipparcos/tm/time_tags"
EPHEMERIS = "/hipparcos/orbit/ephemeris"
ATTITUDE = "/hipparcos/att/reconstructed"
GYRO_READINGS = "/hipparcos/tm/gyro"
THRUSTER_FIRINGS_RAW = "/hipparcos/tm/thrusters"
OPS_EVENTS = "/hipparcos/ops/events"
ORBIT_EVENTS = "/hipcal/orbit/events"
TAGGED_TIME = "/hipcal/time/tagged"
CORRECTED_TIME = "/hipcal/time/corrected"
STATION_DELAYS = "/hipcal/time/station_delays"
CLOCK_SOLUTION = "/hipcal/clock/solution"
CLOCK_STATION_DELAYS = "/hipcal/clock/station_delays"
GYRO_CALIBRATION = "/hipcal/gyro/calibration"
GYRO_DESTORAGE = "/hipcal/gyro/destorage"
GYRO_RATES = "/hipcal/gyro/rates"
THRUSTER_FIRINGS = "/hipcal/thruster/firings"
THRUSTER_CALIBRATION = "/hipcal/thruster/calibration"
TORQUE_CALIBRATION = "/hipcal/torque/calibration"


@dataclass(frozen=True)
class Topic:
    name: str
    type: str
    qos: QosSpec


RAW_TOPICS = (
    Topic(TIME_TAGS, "hipcal_msgs/msg/TimeTagBlock", RAW_QOS),
    Topic(EPHEMERIS, "hipcal_msgs/msg/EphemerisBlock", RAW_QOS),
    Topic(ATTITUDE, "hipcal_msgs/msg/AttitudeBlock", RAW_QOS),
    Topic(GYRO_READINGS, "hipcal_msgs/msg/GyroBlock", RAW_QOS),
    Topic(THRUSTER_FIRINGS_RAW, "hipcal_msgs/msg/ThrusterBlock", RAW_QOS),
    Topic(OPS_EVENTS, "hipcal_msgs/msg/OperationsEvent", RAW_QOS),
)

SOLUTION_TOPICS = (
    Topic(ORBIT_EVENTS, "hipcal_msgs/msg/OrbitEvent", SOLUTION_QOS),
    Topic(TAGGED_TIME, "hipcal_msgs/msg/TimeCorrectionBlock", SOLUTION_QOS),
    Topic(CORRECTED_TIME, "hipcal_msgs/msg/TimeCorrectionBlock", SOLUTION_QOS),
    Topic(STATION_DELAYS, "hipcal_msgs/msg/StationDelayCalibration", SOLUTION_QOS),
    Topic(CLOCK_SOLUTION, "hipcal_msgs/msg/ClockSolution", SOLUTION_QOS),
    Topic(CLOCK_STATION_DELAYS, "hipcal_msgs/msg/StationDelayCalibration", SOLUTION_QOS),
    Topic(GYRO_CALIBRATION, "hipcal_msgs/msg/GyroCalibration", SOLUTION_QOS),
    Topic(GYRO_DESTORAGE, "hipcal_msgs/msg/GyroDestorage", SOLUTION_QOS),
    Topic(GYRO_RATES, "hipcal_msgs/msg/RateBlock", SOLUTION_QOS),
    Topic(THRUSTER_FIRINGS, "hipcal_msgs/msg/FiringBlock", SOLUTION_QOS),
    Topic(THRUSTER_CALIBRATION, "hipcal_msgs/msg/ThrusterCalibration", SOLUTION_QOS),
    Topic(TORQUE_CALIBRATION, "hipcal_msgs/msg/TorqueCalibration", SOLUTION_QOS),
)

#: Credits of flow-controlled consumers, which replay paces itself on.
FLOW_QOS = QosSpec(reliability="reliable", durability="volatile", depth=200)
FLOW_TOPIC = Topic("/hipcal/flow/ack", "hipcal_msgs/msg/FlowAck", FLOW_QOS)
#: Ends of flow-controlled streams; transient_local so that a consumer that subscribes late
#: still learns that a stream has ended.
FLOW_END_QOS = QosSpec(reliability="reliable", durability="transient_local", depth=100)
FLOW_END_TOPIC = Topic("/hipcal/flow/end", "hipcal_msgs/msg/FlowEnd", FLOW_END_QOS)
REPLAY_STATUS_QOS = QosSpec(reliability="reliable", durability="transient_local", depth=1)

DIAGNOSTICS_TOPIC = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", DIAGNOSTICS_QOS)

BY_NAME = {t.name: t for t in RAW_TOPICS + SOLUTION_TOPICS + (DIAGNOSTICS_TOPIC,)}
