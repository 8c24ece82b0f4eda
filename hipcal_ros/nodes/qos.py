"""rclpy QoS profiles from the plain specs of hipcal_ros.topics (CONTRACT.md)."""
from typing import Sequence

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from ..topics import (
    DIAGNOSTICS_QOS,
    FLOW_END_QOS,
    FLOW_QOS,
    RAW_QOS,
    REPLAY_STATUS_QOS,
    SOLUTION_QOS,
    QosSpec,
)


def profile(spec: QosSpec) -> QoSProfile:
    """The rclpy profile of a spec. A history the spec does not know ("unknown", as a
    discovered publisher reports it) becomes keep_last of the spec's depth, at least 10."""
    keep_all = spec.history == "keep_all"
    known = spec.history in ("keep_last", "keep_all")
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=int(spec.depth) if known else int(spec.depth) or 10,
        reliability=(ReliabilityPolicy.BEST_EFFORT if spec.reliability == "best_effort"
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


def keep_last_depth(profile: QoSProfile) -> int | None:
    """The depth of a keep_last profile (None for keep_all): what a flow-controlled output
    may have outstanding at most (:meth:`Credits.limit`)."""
    return int(profile.depth) if profile.history == HistoryPolicy.KEEP_LAST else None


# rmw's policy names (rmw_qos_*_policy_to_str), "unknown" where rmw has none, as rosbag2's
# qos.cpp writes them in Jazzy's text form.
_HISTORY = {HistoryPolicy.SYSTEM_DEFAULT: "system_default", HistoryPolicy.KEEP_LAST: "keep_last",
            HistoryPolicy.KEEP_ALL: "keep_all", HistoryPolicy.UNKNOWN: "unknown"}
_RELIABILITY = {ReliabilityPolicy.SYSTEM_DEFAULT: "system_default",
                ReliabilityPolicy.RELIABLE: "reliable",
                ReliabilityPolicy.BEST_EFFORT: "best_effort",
                ReliabilityPolicy.UNKNOWN: "unknown",
                ReliabilityPolicy.BEST_AVAILABLE: "best_available"}
_DURABILITY = {DurabilityPolicy.SYSTEM_DEFAULT: "system_default",
               DurabilityPolicy.TRANSIENT_LOCAL: "transient_local",
               DurabilityPolicy.VOLATILE: "volatile", DurabilityPolicy.UNKNOWN: "unknown",
               DurabilityPolicy.BEST_AVAILABLE: "best_available"}
_LIVELINESS = {LivelinessPolicy.SYSTEM_DEFAULT: "system_default",
               LivelinessPolicy.AUTOMATIC: "automatic",
               LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic",
               LivelinessPolicy.UNKNOWN: "unknown",
               LivelinessPolicy.BEST_AVAILABLE: "best_available"}


def spec(qos: QoSProfile) -> QosSpec:
    """The plain spec of an rclpy profile (what a recorder writes as offered QoS): each policy
    and duration as the publisher offered it. Discovery does not carry a publisher's history and depth, so
    a discovered profile has history "unknown" and depth 0, written as such (as rosbag2 does),
    never passed off as keep_last 0."""
    return QosSpec(
        reliability=_RELIABILITY.get(qos.reliability, "unknown"),
        durability=_DURABILITY.get(qos.durability, "unknown"),
        history=_HISTORY.get(qos.history, "unknown"),
        depth=int(qos.depth),
        liveliness=_LIVELINESS.get(qos.liveliness, "unknown"),
        deadline=_duration(qos.deadline),
        lifespan=_duration(qos.lifespan),
        liveliness_lease_duration=_duration(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


def _duration(value) -> tuple[int, int]:
    """(sec, nsec) of an rclpy Duration, as rosbag2 writes an rmw_time_t."""
    sec, nsec = divmod(int(value.nanoseconds), 10**9)
    return sec, nsec


def adapt_request_to_offers(offers: Sequence[QosSpec], topic: str = "",
                            depth: int = 1000) -> tuple[QosSpec, list[str]]:
    """The QoS a recorder requests so that it connects to every publisher of ``topic``, as
    rosbag2 does (``Rosbag2QoS::adapt_request_to_offers``, rosbag2_storage/src/rosbag2_storage/
    qos.cpp): reliable only when all publishers offer reliable, else best effort;
    transient_local only when all offer it, else volatile; a warning for each policy on which
    the offers differ. History and depth do not affect compatibility: keep_last of ``depth``
    (at least the deepest offer), so that a burst is not dropped. No offers: rosbag2's default
    request, reliable + volatile.

    Returns (requested spec, warnings).
    """
    offers = list(offers)
    depth = max([int(depth)] + [int(o.depth) for o in offers if o.history != "keep_all"])
    if not offers:
        return QosSpec(reliability="reliable", durability="volatile", depth=depth), []
    where = f' on topic "{topic}"' if topic else ""
    warnings = []
    reliable = sum(o.reliability == "reliable" for o in offers)
    if reliable == len(offers):
        reliability = "reliable"
    else:
        reliability = "best_effort"
        if reliable:
            warnings.append(
                f"Some, but not all, publishers{where} are offering reliable. Falling back to "
                "best_effort as it will connect to all publishers. Some messages from "
                "reliable publishers could be dropped.")
    durable = sum(o.durability == "transient_local" for o in offers)
    if durable == len(offers):
        durability = "transient_local"
    else:
        durability = "volatile"
        if durable:
            warnings.append(
                f"Some, but not all, publishers{where} are offering transient_local. Falling "
                "back to volatile as it will connect to all publishers. Previously-published "
                "latched messages will not be retrieved.")
    return QosSpec(reliability=reliability, durability=durability, history="keep_last",
                   depth=depth), warnings


RAW = profile(RAW_QOS)
SOLUTION = profile(SOLUTION_QOS)
DIAGNOSTICS = profile(DIAGNOSTICS_QOS)
FLOW = profile(FLOW_QOS)
FLOW_END = profile(FLOW_END_QOS)
REPLAY_STATUS = profile(REPLAY_STATUS_QOS)
