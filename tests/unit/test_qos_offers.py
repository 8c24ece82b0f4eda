"""The recorder's request adapts to its publishers' offers as rosbag2's
``Rosbag2QoS::adapt_request_to_offers`` does (issue 8, item 12), and discovered QoS is written
as offered, ``history: unknown`` where discovery does not say (item 14). No DDS."""
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from hipcal_ros.nodes.qos import adapt_request_to_offers, profile, spec
from hipcal_ros.topics import QosSpec

RELIABLE = QosSpec(reliability="reliable", durability="volatile", depth=10)
BEST_EFFORT = QosSpec(reliability="best_effort", durability="volatile", depth=5)
LATCHED = QosSpec(reliability="reliable", durability="transient_local", depth=100)


def test_reliable_only_when_every_publisher_offers_it():
    request, warnings = adapt_request_to_offers([RELIABLE, RELIABLE], "/t")
    assert (request.reliability, request.durability, warnings) == ("reliable", "volatile", [])
    request, warnings = adapt_request_to_offers([BEST_EFFORT], "/t")
    assert request.reliability == "best_effort" and warnings == []
    request, warnings = adapt_request_to_offers([RELIABLE, BEST_EFFORT], "/t")
    assert request.reliability == "best_effort"
    assert len(warnings) == 1 and "Some, but not all" in warnings[0] and '"/t"' in warnings[0]


def test_transient_local_only_when_every_publisher_offers_it():
    request, warnings = adapt_request_to_offers([LATCHED, LATCHED])
    assert (request.reliability, request.durability, warnings) == ("reliable",
                                                                   "transient_local", [])
    request, warnings = adapt_request_to_offers([LATCHED, RELIABLE], "/s")
    assert request.durability == "volatile" and request.reliability == "reliable"
    assert len(warnings) == 1 and "transient_local" in warnings[0]
    request, warnings = adapt_request_to_offers(
        [LATCHED, QosSpec(reliability="best_effort", durability="volatile")], "/s")
    assert (request.reliability, request.durability) == ("best_effort", "volatile")
    assert len(warnings) == 2


def test_no_offers_is_rosbag2s_default_request_and_depth_covers_bursts():
    request, warnings = adapt_request_to_offers([])
    assert (request.reliability, request.durability, warnings) == ("reliable", "volatile", [])
    assert request.history == "keep_last" and request.depth == 1000
    request, _ = adapt_request_to_offers([QosSpec(depth=5000)], depth=1000)
    assert request.depth == 5000
    # a discovered offer (history unknown, depth 0) still gets a usable request
    request, _ = adapt_request_to_offers([QosSpec(history="unknown", depth=0)])
    assert profile(request).depth == 1000


def test_discovered_profile_is_written_with_unknown_history_not_keep_last_0():
    discovered = QoSProfile(history=HistoryPolicy.UNKNOWN, depth=0,
                            reliability=ReliabilityPolicy.BEST_EFFORT,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL,
                            liveliness=LivelinessPolicy.AUTOMATIC)
    got = spec(discovered)
    assert (got.history, got.depth) == ("unknown", 0)
    assert (got.reliability, got.durability, got.liveliness) == ("best_effort",
                                                                 "transient_local",
                                                                 "automatic")
    assert got.as_dict()["history"] == "unknown"
    known = spec(QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=3))
    assert known.history == "keep_all" and known.reliability == "reliable"
    # a bag's unknown history replays as a valid keep_last profile
    assert profile(got).history == HistoryPolicy.KEEP_LAST and profile(got).depth == 10


def test_offered_durations_are_written_as_offered():
    from rclpy.duration import Duration
    offered = QoSProfile(depth=1, deadline=Duration(seconds=1.5), lifespan=Duration(seconds=10),
                         liveliness_lease_duration=Duration(seconds=2, nanoseconds=5))
    d = spec(offered).as_dict()
    assert d["deadline"] == {"sec": 1, "nsec": 500_000_000}
    assert d["lifespan"] == {"sec": 10, "nsec": 0}
    assert d["liveliness_lease_duration"] == {"sec": 2, "nsec": 5}
    # our own profiles keep rmw's infinite, as before
    assert QosSpec().as_dict()["deadline"] == {"sec": 9223372036, "nsec": 854775807}
