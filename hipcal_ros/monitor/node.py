"""The rclpy shell of ``hipcal monitor``: a plain node (not a flow consumer: it sends no
credits, so replay neither waits for it nor counts it) subscribing the solution topics with
the contract's QoS (transient_local: a monitor started late gets each topic's history), the
raw topics as serialized bytes (counted, never deserialized), /diagnostics, every
ReplayStatus topic found in the graph and the ends of streams. It feeds a
:class:`~hipcal_ros.monitor.model.MonitorState` and draws it (``view.py``)."""
from __future__ import annotations

import signal
import struct
import sys
import time
from typing import Callable

from .. import rosenv

rosenv.localhost_discovery()  # before rclpy creates any context

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from hipcal_msgs.msg import FlowEnd, ReplayStatus  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from ..convert import message_class  # noqa: E402
from ..nodes import qos  # noqa: E402
from ..topics import FLOW_END_TOPIC, RAW_TOPICS, SOLUTION_QOS, SOLUTION_TOPICS  # noqa: E402
from .model import MonitorState  # noqa: E402
from .registry import panels  # noqa: E402

REPLAY_STATUS_TYPE = "hipcal_msgs/msg/ReplayStatus"
GRAPH_PERIOD_S = 0.25
DIAGNOSTICS_PERIOD_S = 0.5
#: --once: the solution topics must have been quiet this long (wall s) before the snapshot
SETTLE_S = 0.5
#: ... or, once everything matched, this long (a live run's solutions never go quiet)
LIVE_SETTLE_S = 2.0


def cdr_stamp_utc_s(data: bytes) -> float | None:
    """Header stamp of a serialized message whose first field is std_msgs/Header: after
    the 4-byte encapsulation, int32 sec and uint32 nanosec (byte order from the header)."""
    if len(data) < 12:
        return None
    little = data[1] & 1 == 1
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", data, 4)
    return sec + nsec * 1e-9


class MonitorNode(Node):
    """See the module docstring. ``on_raw_bytes(topic, data, stamp_utc_s)``: an extra
    consumer of the serialized messages of every subscribed topic (the Foxglove bridge)."""

    def __init__(self, state: MonitorState, context=None,
                 on_raw_bytes: Callable[[str, str, bytes], None] | None = None,
                 forward: bool = False):
        super().__init__("hipcal_monitor", context=context,
                         start_parameter_services=False)
        self.state = state
        self.on_raw_bytes = on_raw_bytes
        self.forward = forward
        #: (topic, type, msg) of what is read typed, for the Foxglove bridge
        self.on_typed_message: Callable | None = None
        self.started_s = time.monotonic()
        self.last_solution_s = self.started_s
        self.solution_subs = {}
        for topic, panel in panels().items():
            if topic not in state.topics:
                continue
            type_name = self._type_of(topic)
            if self.forward:
                self.solution_subs[topic] = self.create_subscription(
                    message_class(type_name), topic,
                    lambda data, topic=topic, t=type_name: self._on_solution_bytes(topic, t,
                                                                                  data),
                    qos.SOLUTION, raw=True)
            else:
                self.solution_subs[topic] = self.create_subscription(
                    message_class(type_name), topic,
                    lambda msg, topic=topic: self._on_solution(topic, msg), qos.SOLUTION)
        if self.forward:   # topics without a panel still reach Foxglove
            for t in SOLUTION_TOPICS:
                if t.name not in self.solution_subs:
                    self.create_subscription(
                        message_class(t.type), t.name,
                        lambda data, t=t: self.on_raw_bytes(t.name, t.type, data),
                        qos.SOLUTION, raw=True)
        self.raw_subs = {}
        for t in RAW_TOPICS:
            self.raw_subs[t.name] = self.create_subscription(
                message_class(t.type), t.name,
                lambda data, t=t: self._on_raw(t.name, t.type, data), qos.RAW, raw=True)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                 qos.DIAGNOSTICS)
        self.create_subscription(FlowEnd, FLOW_END_TOPIC.name, self._on_flow_end, qos.FLOW_END)
        self.replay_subs: dict[str, object] = {}
        self.replay_seen: set[str] = set()
        #: producer -> when its latest FlowEnd reached us (monotonic s)
        self.end_heard_s: dict[str, float] = {}
        self.graph_signature: tuple = ()
        self.graph_changed_s = self.started_s
        self.matched_since: float | None = None
        self.create_timer(GRAPH_PERIOD_S, self._graph)
        # its own /diagnostics: how many publishers each of its subscriptions has matched, so
        # that a user (or a test) sees what the view can show before a short-lived node ends
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        values = [KeyValue(key=f"matched_publishers.{topic}",
                           value=str(sub.get_publisher_count()))   # type: ignore[attr-defined]
                  for topic, sub in sorted({**self.solution_subs, **self.raw_subs,
                                            **self.replay_subs}.items())]
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_fully_qualified_name(),
                                  message="ok", hardware_id="hipcal_monitor", values=values)
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(msg)

    @staticmethod
    def _type_of(topic: str) -> str:
        from ..topics import BY_NAME
        return BY_NAME[topic].type

    # -- callbacks ----------------------------------------------------------------------
    def _on_solution(self, topic: str, msg) -> None:
        self.last_solution_s = time.monotonic()
        self.state.on_solution(topic, msg, self.last_solution_s)

    def _on_solution_bytes(self, topic: str, type_name: str, data: bytes) -> None:
        from rclpy.serialization import deserialize_message
        if self.on_raw_bytes is not None:
            self.on_raw_bytes(topic, type_name, data)
        self._on_solution(topic, deserialize_message(data, message_class(type_name)))

    def _on_raw(self, topic: str, type_name: str, data: bytes) -> None:
        self.state.on_raw(topic, len(data), cdr_stamp_utc_s(data), time.monotonic())
        if self.on_raw_bytes is not None:
            self.on_raw_bytes(topic, type_name, data)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        if self.on_typed_message is not None:
            self.on_typed_message("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", msg)
        for status in msg.status:
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            self.state.on_diagnostics(status.name, level, status.message,
                                      {kv.key: kv.value for kv in status.values}, now)

    @staticmethod
    def _node_name(info) -> str:
        """The fully qualified name of a publisher's node, as replay statuses are keyed."""
        return info.node_namespace.rstrip("/") + "/" + info.node_name

    def _on_flow_end(self, msg: FlowEnd) -> None:
        self.end_heard_s[msg.node] = time.monotonic()
        self.state.on_flow_end(msg.topic, msg.node, msg.published)

    def _on_replay_status(self, topic: str, msg: ReplayStatus) -> None:
        self.replay_seen.add(topic)
        if self.on_typed_message is not None:
            self.on_typed_message(topic, REPLAY_STATUS_TYPE, msg)
        node = topic.rsplit("/", 1)[0] or "/"
        self.state.on_replay_status(node, msg, time.monotonic())

    def _graph(self) -> None:
        """Subscribe every ReplayStatus topic that appears; note who publishes solutions."""
        for name, types in self.get_topic_names_and_types():
            if REPLAY_STATUS_TYPE in types and name not in self.replay_subs:
                self.replay_subs[name] = self.create_subscription(
                    ReplayStatus, name, lambda m, name=name: self._on_replay_status(name, m),
                    qos.REPLAY_STATUS)
        for topic in self.solution_subs:
            infos = self.get_publishers_info_by_topic(topic)
            self.state.topics[topic].publishers = sorted(
                {(i.node_namespace.rstrip("/") + "/" + i.node_name) for i in infos})
        signature = (tuple(sorted(self.get_node_names_and_namespaces())),
                     tuple(self.count_publishers(t) for t in self._watched()))
        if signature != self.graph_signature:
            self.graph_signature = signature
            self.graph_changed_s = time.monotonic()

    def _watched(self) -> list[str]:
        return [*self.solution_subs, *self.raw_subs, *self.replay_subs, "/diagnostics"]

    # -- --once -------------------------------------------------------------------------
    def pending(self) -> list[str]:
        """What a complete snapshot still waits for (empty: ready)."""
        waiting: list[str] = []
        subs = {**self.solution_subs, **self.raw_subs}
        present = [t for t in subs if self.count_publishers(t)]
        if not present and not any(self.count_publishers(t) for t in self.replay_subs):
            return ["any hipcal publisher (replay, calibration node) in the graph"]
        if time.monotonic() - self.graph_changed_s < SETTLE_S:
            waiting.append("the graph to settle")
        for topic in present:
            # our reader has matched every writer the graph shows
            if subs[topic].get_publisher_count() < self.count_publishers(topic):
                waiting.append(f"match on {topic}")
        # a writer discovered before its participant's name shows as _NODE_NAME_UNKNOWN_; a
        # snapshot then had that name as the publisher of every panel, STALE, not "/replay
        # OK" (CI, load 8-10): wait for the names, in the graph and in the panels (_graph
        # copies them at its next tick)
        unnamed = sorted({t for t in [*present, "/diagnostics"]
                          for i in self.get_publishers_info_by_topic(t)
                          if rosenv.unnamed_endpoint(i.node_namespace, i.node_name)}
                         | {t for t in self.solution_subs
                            if any(rosenv.unnamed_endpoint("", p)
                                   for p in self.state.topics[t].publishers)})
        if unnamed:
            waiting.append(f"the node names of the publishers on {', '.join(unnamed)}")
        now = time.monotonic()
        if waiting:
            self.matched_since = None
        elif self.matched_since is None:
            self.matched_since = now
        # a finished replay has ended every stream it played: a topic it publishes whose end
        # has not reached us yet still owes its history (without this, a snapshot of a
        # replayed solutions bag could show a panel before its transient_local messages came)
        finished = {name for name, r in self.state.replays.items() if r.state == "finished"}
        for topic in [*self.solution_subs, *self.raw_subs]:
            # raw topics too: a replayed solutions bag's raw topics are ended with nothing
            # on them, and a snapshot before those ends came showed them not ended (CI)
            ended = self.state.published(topic)
            if ended is None and finished and any(
                    self._node_name(info) in finished
                    for info in self.get_publishers_info_by_topic(topic)):
                waiting.append(f"end of stream on {topic}")
            if ended is not None and topic in self.solution_subs and self.count_publishers(topic):
                # transient_local: the last `depth` messages of an ended stream are owed
                want = min(ended, SOLUTION_QOS.depth)
                if self.state.topics[topic].received < want:
                    waiting.append(f"{topic}: {self.state.topics[topic].received}/{want} "
                                   "messages of its history")
        for name in sorted(finished):
            # its ends go out in one burst, on topics it may not publish (every raw topic
            # it plays, even one its bag lacks): wait for the burst, then for it to be over
            # (a snapshot between a solutions bag's solution and raw ends showed the raw
            # topics not ended: CI)
            heard = self.end_heard_s.get(name)
            if heard is None or now - heard < SETTLE_S:
                waiting.append(f"the ends of stream of {name}")
        for name, sub in self.replay_subs.items():
            if self.count_publishers(name) and name not in self.replay_seen:
                waiting.append(f"status on {name}")
        # statuses are kept per node name: a live monitor beside this --once one has the
        # same name and one entry for the two
        diag_publishers = len({(info.node_namespace, info.node_name) for info in
                               self.get_publishers_info_by_topic("/diagnostics")})
        if len(self.state.diagnostics) < diag_publishers:
            waiting.append(f"/diagnostics of {diag_publishers} node(s) "
                           f"({len(self.state.diagnostics)} so far)")
        if now - self.last_solution_s < SETTLE_S and (
                self.matched_since is None or now - self.matched_since < LIVE_SETTLE_S):
            waiting.append("solution topics to settle")
        return waiting


def run_monitor(once: bool = False, timeout_s: float = 30.0, foxglove: bool = False,
                port: int = 8765, refresh_s: float = 0.5, width: int | None = None,
                out=None) -> int:
    """``hipcal monitor``: see the module docstring. ``once``: wait (at most ``timeout_s``)
    for what is there and print one snapshot as text; exit 0, or 1 when the wait timed out
    (the snapshot is printed anyway, with what it waited for). Live: redraw every
    ``refresh_s`` until Ctrl-C (exit 0). ``timeout_s`` 0 in live mode: no limit."""
    from .view import render, snapshot_text
    out = out or sys.stdout
    context = rclpy.Context()
    rclpy.init(args=["hipcal-monitor"], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _f: stop.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    state = MonitorState(panels(), [t.name for t in RAW_TOPICS])
    bridge = None
    node = None
    executor = EventsExecutor(context=context)
    try:
        if foxglove:
            from .foxglove import FoxgloveBridge
            bridge = FoxgloveBridge(port=port)
            print(f"hipcal monitor: Foxglove WebSocket server on ws://127.0.0.1:{bridge.port} "
                  "(open it in Foxglove: Open connection -> Foxglove WebSocket)", file=out,
                  flush=True)
        node = MonitorNode(state, context=context,
                           on_raw_bytes=bridge.forward if bridge else None,
                           forward=bridge is not None)
        if bridge is not None:
            bridge.attach(node, state)
        executor.add_node(node)
        start = time.monotonic()
        if once:
            waiting = node.pending()
            while not stop:
                executor.spin_once(timeout_sec=0.05)
                waiting = node.pending()
                if not waiting or time.monotonic() - start > timeout_s:
                    break
            text = snapshot_text(state, time.monotonic(), width=width or 120)
            print(text, file=out, end="", flush=True)
            if stop:
                return 130
            if waiting:
                print("hipcal monitor: incomplete snapshot after "
                      f"{timeout_s:g} s; still waiting for: {'; '.join(waiting)}", file=out,
                      flush=True)
                return 1
            return 0
        if bridge is not None and not sys.stdout.isatty():
            # no terminal to draw on: serve until stopped
            while not stop and (timeout_s <= 0 or time.monotonic() - start < timeout_s):
                executor.spin_once(timeout_sec=0.05)
                bridge.tick()
            return 0
        from rich.console import Console
        from rich.live import Live
        console = Console(width=width) if width else None
        with Live(render(state, time.monotonic()), refresh_per_second=4, console=console,
                  screen=False, transient=False) as live:
            last = 0.0
            while not stop and (timeout_s <= 0 or time.monotonic() - start < timeout_s):
                executor.spin_once(timeout_sec=0.05)
                if bridge is not None:
                    bridge.tick()
                now = time.monotonic()
                if now - last >= refresh_s:
                    live.update(render(state, now))
                    last = now
        return 0
    finally:
        if bridge is not None:
            bridge.close()
        if node is not None:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        for s, handler in previous.items():
            signal.signal(s, handler)
