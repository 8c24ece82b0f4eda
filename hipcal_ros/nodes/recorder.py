"""recorder: topics (by list, regex, or all discovered) into a rosbag2 MCAP bag.

Messages are taken serialized (no decoding) with their message info: log time = receive
time, publish time = the publisher's source time; each topic is written with the offered QoS
and type hash of its publishers. The bag is finalised on SIGINT/SIGTERM, or, with
``exit_when_inputs_end``, once every listed flow-controlled topic has ended. The contract's
raw and solution topics are subscribed as a flow-controlled consumer, so no publisher
outruns the recorder.
"""
from __future__ import annotations

import re
import time

from ..bag import BagWriteError, BagWriter, cdr
from ..convert import message_class
from ..topics import BY_NAME, RAW_TOPICS, SOLUTION_TOPICS, QosSpec
from . import qos
from .base import HipcalNode, StartupError

#: Recorded as a flow-controlled consumer unless told otherwise: the contract's raw and
#: solution topics.
DEFAULT_FLOW = {t.name for t in RAW_TOPICS + SOLUTION_TOPICS}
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

    default_name = "recorder"

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.declare_params()
        if not self.message_info:
            self.executor_kind = "events"
        if not self.output:
            raise StartupError("parameter 'output' must name the bag to write "
                               "(-p output:=DIR)")
        try:
            self.writer = BagWriter(
                self.output, compression=self._compression,
                split_size_bytes=self._split_size, split_duration_s=self._split_duration,
                max_chunk_age_s=self._chunk_age)
        except (FileExistsError, OSError, ValueError) as exc:
            raise StartupError(f"output {self.output}: {exc}") from None
        self.subscribed: dict[str, object] = {}
        self._discover()
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        if self._chunk_age > 0:
            # a chunk is closed by age even when no message comes to trigger it: a SIGKILL
            # loses at most max_chunk_age (+ this period) of wall time
            self.create_timer(min(self._chunk_age / 4, 0.5), self._flush_if_due)
        self.get_logger().info(f"recording into {self.output}")

    def declare_params(self) -> None:
        self.message_info = self.param(
            "message_info", True, "Take source/receive times from rclpy's message info "
            "(needs the single-threaded executor); false: receive time = callback time, for "
            "composing with nodes on the EventsExecutor", read_only=True)
        self.output = self.param("output", "", "Bag directory (or .mcap file) to write",
                                 read_only=True)
        self.topic_list = [t for t in self.param("topics", [""], "Topics to record",
                                                 element_type=str) if t]
        regex = self.param("regex", "", "Record topics matching this regular expression")
        exclude = self.param("exclude_regex", "", "Do not record topics matching this")
        self.all_topics = self.param("all", False, "Record every topic discovered")
        self.flow_topics = set(self.param(
            "flow_topics", sorted(DEFAULT_FLOW), "Topics recorded as a flow-controlled consumer "
            "(their publishers wait for the recorder; the run can end on their FlowEnd)"))
        # a producer the graph has not shown yet counts as no producer: the stream would end
        # with the others' FlowEnd, before its own (a late node's, say)
        self.expect_producers = {n for n in self.param(
            "expect_producers", [""], "Fully qualified names of flow-controlled producers "
            "whose end of stream must have come before the inputs count as ended",
            element_type=str) if n}
        self.exit_when_inputs_end = self.param(
            "exit_when_inputs_end", False, "Finish the bag and exit once every listed "
            "flow-controlled topic has ended (FlowEnd received, every message recorded)")
        try:
            self.regex = re.compile(regex) if regex else None
            self.exclude = re.compile(exclude) if exclude else None
        except re.error as exc:
            raise StartupError(f"parameter regex/exclude_regex: {exc}") from None
        self._compression = self.param("compression", "zstd", "Chunk compression",
                                       choices=("zstd", "lz4", "none"))
        self._split_size = self.param("max_bag_size", 0, "Split at this file size, bytes (0: no)",
                                      min_value=0)
        self._split_duration = self.param("max_bag_duration", 0.0,
                                          "Split at this data duration, s (0: no)", min_value=0.0)
        self.topic_prefix = self.param(
            "topic_prefix", "", "Namespace of an isolated run's topics (hipcal reprocess "
            "sharing a domain): written into the bag without it", read_only=True).rstrip("/")
        self._chunk_age = self.param("max_chunk_age", 2.0, "Close the chunk being built and "
                                     "hand it to the OS once its first message is this old, s "
                                     "of wall time, checked on every message and on a timer "
                                     "(a SIGKILL loses at most this much; 0: every message)",
                                     min_value=0.0)

    def inputs_complete(self) -> bool:
        """Every listed flow-controlled topic is subscribed (so that all of them can end)."""
        return all(self.subscribed.get(t) is not None
                   for t in self.topic_list if t in self.flow_topics)

    def request_stop(self) -> None:
        # In a pipeline (exit_when_inputs_end) the upstream ends its streams on a stop, and
        # the bag must keep what they still publish; alone, a signal closes the bag now.
        if not self.exit_when_inputs_end:
            self.done = True

    def _wanted(self, topic: str) -> bool:
        if topic.startswith("/hipcal/flow/") or (self.exclude and self.exclude.search(topic)):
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
        written = (topic[len(self.topic_prefix):] if self.topic_prefix
                   and topic.startswith(self.topic_prefix + "/") else topic)
        self.writer.add_topic(written, type_name, specs, digest)
        # request what all publishers serve, as rosbag2 does (qos.adapt_request_to_offers)
        request, notes = qos.adapt_request_to_offers(specs, topic)
        for note in notes:
            self.get_logger().warning(note)
        profile = qos.profile(request)

        def on_message_info(data: bytes, info: dict, topic=written) -> None:
            if self.writer.closed:
                return
            # DDS leaves alignment padding uninitialised: equal runs must give equal files
            data = cdr.canonical(type_name, data)
            try:
                self.writer.write(topic, data, info["received_timestamp"],
                                  info["source_timestamp"])
            except BagWriteError as exc:
                self._write_failed(exc)
                return
            self.counters[f"recorded{topic}"] += 1

        def on_message(data: bytes, topic=written) -> None:
            now = time.time_ns()
            on_message_info(data, {"received_timestamp": now, "source_timestamp": now}, topic)

        callback = on_message_info if self.message_info else on_message
        if topic in self.flow_topics or given in self.flow_topics:
            self.subscribed[given] = self.subscribe_flow(cls, given, callback, profile, raw=True,
                                                         with_info=self.message_info)
        else:
            self.subscribed[given] = self.create_subscription(cls, given, callback, profile,
                                                              raw=True)
        self.subscribed[topic] = self.subscribed[given]
        self.get_logger().info(f"recording {topic} ({type_name})")

    def _flush_if_due(self) -> None:
        try:
            self.writer.flush_if_due()
        except BagWriteError as exc:
            self._write_failed(exc)

    def _write_failed(self, exc: BagWriteError) -> None:
        """A full disk (or a file-size limit): one line naming the file, the bag so far kept
        (readable to its last complete chunk), exit 1."""
        self.get_logger().error(f"{exc}; the bag keeps what was written before it "
                                f"(`hipcal bag recover {self.output}`)")
        self.exit_code = 1
        self.done = True

    def diagnostic_values(self):
        return {"topics": sum(1 for s in self.subscribed.values() if s is not None),
                "output": self.output}

    def finish(self) -> None:
        try:
            self.writer.close()
        except BagWriteError as exc:
            self._write_failed(exc)
            return
        if self.writer.error is not None:
            return
        counts = self.writer.counts
        self.get_logger().info(f"recorded {sum(counts.values())} message(s) on "
                               f"{len(counts)} topic(s) into {self.output}")

