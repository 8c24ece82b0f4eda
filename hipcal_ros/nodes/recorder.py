"""recorder: topics (by list, regex, or all discovered) into a rosbag2 MCAP bag.

Messages are taken serialized (no decoding) with their message info: log time = receive
time, publish time = the publisher's source time; each topic is written with the offered QoS
and type hash of its publishers. The bag is finalised on SIGINT/SIGTERM. Raw telemetry topics
are subscribed as flow-controlled consumers, so replay never outruns the recorder.
"""
from __future__ import annotations

import re
import time

from ..bag import BagWriter
from ..convert import message_class
from ..topics import BY_NAME, FLOW_TOPIC, RAW_TOPICS, QosSpec
from . import qos
from .base import HipcalNode

RAW_NAMES = {t.name for t in RAW_TOPICS}
DISCOVERY_PERIOD_S = 0.5


def _hash_text(type_hash) -> str:
    """RIHS01 text of an rclpy TypeHash ('' when unknown)."""
    value = bytes(getattr(type_hash, "value", b"") or b"")
    if not value or not any(value):
        return ""
    return f"RIHS{int(getattr(type_hash, 'version', 1)):02d}_{value.hex()}"


class RecorderNode(HipcalNode):
    # Message-info callbacks (source/receive time) need the single-threaded executor: the
    # EventsExecutor of rclpy 7.1 cannot deliver them.
    executor_kind = "single_threaded"
    finish_last = True

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        self.message_info = self.param(
            "message_info", True, "Take source/receive times from rclpy's message info "
            "(needs the single-threaded executor); false: receive time = callback time, for "
            "composing with nodes on the EventsExecutor", read_only=True)
        if not self.message_info:
            self.executor_kind = "events"
        self.output = self.param("output", "", "Bag directory (or .mcap file) to write", read_only=True)
        if not self.output:
            raise ValueError("recorder: parameter 'output' must name the bag to write")
        self.topic_list = [t for t in self.param("topics", [""], "Topics to record",
                                                 element_type=str) if t]
        regex = self.param("regex", "", "Record topics matching this regular expression")
        exclude = self.param("exclude_regex", "", "Do not record topics matching this")
        self.all_topics = self.param("all", False, "Record every topic discovered")
        self.regex = re.compile(regex) if regex else None
        self.exclude = re.compile(exclude) if exclude else None
        self.writer = BagWriter(
            self.output,
            compression=self.param("compression", "zstd", "Chunk compression",
                                   choices=("zstd", "lz4", "none")),
            split_size_bytes=self.param("max_bag_size", 0, "Split at this file size, bytes (0: no)"),
            split_duration_s=self.param("max_bag_duration", 0.0,
                                        "Split at this data duration, s (0: no)"),
            max_chunk_age_s=self.param("max_chunk_age", 2.0, "Hand a chunk to the OS at least "
                                       "this often, s (bounds what a SIGKILL loses)"))
        self.subscribed: dict[str, object] = {}
        self._last_message = time.monotonic()
        self._discover()
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.get_logger().info(f"recording into {self.output}")

    def _wanted(self, topic: str) -> bool:
        if topic == FLOW_TOPIC.name or (self.exclude and self.exclude.search(topic)):
            return False
        return (self.all_topics or topic in self.topic_list
                or bool(self.regex and self.regex.search(topic)))

    def _discover(self) -> None:
        known = dict(self.get_topic_names_and_types())
        for topic in self.topic_list:  # listed topics of the contract need no discovery
            if topic in BY_NAME and topic not in known:
                known[topic] = [BY_NAME[topic].type]
        for topic, types in known.items():
            if topic in self.subscribed or not self._wanted(topic) or not types:
                continue
            self._subscribe(topic, types[0])

    def _offered(self, topic: str):
        infos = self.get_publishers_info_by_topic(topic)
        specs = [qos.spec(i.qos_profile) for i in infos]
        digest = next((_hash_text(i.topic_type_hash) for i in infos
                       if _hash_text(i.topic_type_hash)), None)
        if not specs:
            specs = [BY_NAME[topic].qos] if topic in BY_NAME else [QosSpec()]
        return specs, digest

    def _subscribe(self, topic: str, type_name: str) -> None:
        given = topic
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            self.reject("unknown_type", f"topic {topic}: type {type_name} is not installed")
            self.subscribed[topic] = None
            return
        topic = self.resolve_topic_name(given)  # record what is on the graph (remaps applied)
        specs, digest = self._offered(topic)
        self.writer.add_topic(topic, type_name, specs, digest)
        # request what all publishers serve, as rosbag2 does (qos.adapt_request_to_offers)
        request, notes = qos.adapt_request_to_offers(specs, topic)
        for note in notes:
            self.get_logger().warning(note)
        profile = qos.profile(request)

        def on_message_info(data: bytes, info: dict, topic=topic) -> None:
            self._last_message = time.monotonic()
            self.writer.write(topic, data, info["received_timestamp"],
                              info["source_timestamp"])
            self.counters[f"recorded{topic}"] += 1

        def on_message(data: bytes, topic=topic) -> None:
            now = time.time_ns()
            on_message_info(data, {"received_timestamp": now, "source_timestamp": now}, topic)

        callback = on_message_info if self.message_info else on_message
        if topic in RAW_NAMES or given in RAW_NAMES:
            self.subscribed[given] = self.subscribe_flow(cls, given, callback, profile, raw=True,
                                                         with_info=self.message_info)
        else:
            self.subscribed[given] = self.create_subscription(cls, given, callback, profile,
                                                              raw=True)
        self.subscribed[topic] = self.subscribed[given]
        self.get_logger().info(f"recording {topic} ({type_name})")

    def diagnostic_values(self):
        return {"topics": sum(1 for s in self.subscribed.values() if s is not None),
                "output": self.output}

    def idle_for(self) -> float:
        return time.monotonic() - self._last_message

    def finish(self) -> None:
        self.writer.close()
        counts = self.writer.counts
        self.get_logger().info(f"recorded {sum(counts.values())} message(s) on "
                               f"{len(counts)} topic(s) into {self.output}")

