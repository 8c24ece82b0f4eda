"""Scaffolding of every hipcal node: typed, described parameters; counted rejections;
/diagnostics at a wall-clock rate; and a runner on the EventsExecutor with clean shutdown.

A node subclasses :class:`HipcalNode`, declares its parameters with :meth:`HipcalNode.param`,
and overrides :meth:`HipcalNode.finish` to drain and publish its last solutions; the runner
calls ``finish`` on SIGINT/SIGTERM or when the node sets ``done``.
"""
from __future__ import annotations

import collections
import signal
import sys
import threading
import time
from typing import Any, Callable, Sequence

from .. import rosenv

rosenv.localhost_discovery()  # before rclpy creates any context

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange,  # noqa: E402
                                ParameterDescriptor, ParameterType)
from rclpy.duration import Duration  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from hipcal_msgs.msg import FlowAck  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from ..topics import FLOW_TOPIC  # noqa: E402
from . import qos  # noqa: E402

#: A consumer acknowledges at least every this many messages of a topic (and on a timer).
ACK_EVERY = 32
ACK_PERIOD_S = 0.05
ANNOUNCE_PERIOD_S = 0.5

#: How long a finishing node waits for reliable subscribers to acknowledge, per publisher, s.
ACK_TIMEOUT_S = 5.0
#: A finish_last node drains until it has been idle this long (at most DRAIN_MAX_S), s.
DRAIN_IDLE_S = 0.5
DRAIN_MAX_S = 10.0

_PARAM_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}
_ARRAY_TYPES = {
    bool: ParameterType.PARAMETER_BOOL_ARRAY,
    int: ParameterType.PARAMETER_INTEGER_ARRAY,
    float: ParameterType.PARAMETER_DOUBLE_ARRAY,
    str: ParameterType.PARAMETER_STRING_ARRAY,
}


class HipcalNode(Node):
    """A node with the project's conventions; see the module docstring."""

    #: "events" (EventsExecutor) or "single_threaded" (needed for message-info callbacks)
    executor_kind = "events"
    #: when composed with others: this node being done ends the run (replay)
    ends_run = False
    #: finish after the others, once idle (a recorder keeps their last solutions)
    finish_last = False

    def __init__(self, node_name: str, **kwargs: Any):
        super().__init__(node_name, **kwargs)
        self._flow_processed: dict[str, int] = {}
        self._flow_acked: dict[str, int] = {}
        self._flow_pub = None
        self.done = False
        self.exit_code = 0
        self.counters: collections.Counter[str] = collections.Counter()
        self.rejections: collections.Counter[str] = collections.Counter()
        self._last_reject_log: dict[str, float] = {}
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
        period = self.param("diagnostics_period_s", 1.0,
                            "Wall-clock period of this node's /diagnostics status, s",
                            min_value=0.05, max_value=60.0, read_only=True)
        self._diag_timer = self.create_timer(period, self.publish_diagnostics)

    # -- parameters ---------------------------------------------------------------------
    def param(self, name: str, default: Any, description: str, *, element_type: type | None = None,
              read_only: bool = False, min_value: float | None = None,
              max_value: float | None = None, choices: Sequence[str] | None = None) -> Any:
        """Declare a typed, described parameter and return its value (override from
        ``--params-file`` / ``-p`` if given). Lists need ``element_type`` when empty."""
        if isinstance(default, (list, tuple)):
            etype = element_type or (type(default[0]) if default else None)
            if etype is None:
                raise TypeError(f"parameter {name}: empty list default needs element_type")
            ptype = _ARRAY_TYPES[etype]
            default = [etype(v) for v in default]
        else:
            ptype = _PARAM_TYPES[type(default)]
        text = description
        if choices:
            text += f" (one of: {', '.join(choices)})"
        descriptor = ParameterDescriptor(name=name, type=ptype, description=text,
                                         read_only=read_only)
        if min_value is not None or max_value is not None:
            lo = -sys.float_info.max if min_value is None else min_value
            hi = sys.float_info.max if max_value is None else max_value
            if ptype == ParameterType.PARAMETER_INTEGER:
                descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi),
                                                         step=0)]
            elif ptype == ParameterType.PARAMETER_DOUBLE:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(lo), to_value=float(hi), step=0.0)]
        value = self.declare_parameter(name, default, descriptor).value
        if choices and value not in choices:
            raise ValueError(f"parameter {name}={value!r}: must be one of {list(choices)}")
        return value

    def warn_unknown_overrides(self) -> None:
        """Log parameters given for this node that it does not declare (typos in YAML)."""
        unknown = sorted(set(self._parameter_overrides) - set(self._parameters)
                         - {"use_sim_time"})
        for name in unknown:
            self.get_logger().warning(f"parameter '{name}' was given but this node has no such "
                                      "parameter; ignored")

    # -- flow control -------------------------------------------------------------------
    def subscribe_flow(self, msg_type, topic: str, callback, qos_profile=None, raw: bool = False,
                       with_info: bool = False):
        """Subscribe as a flow-controlled consumer: replay in afap mode keeps at most its
        window of messages outstanding on ``topic`` until this node has processed them.
        ``with_info``: the callback also gets rclpy's message info (single-threaded executor)."""
        subscription = None

        def processed() -> None:
            name = subscription.topic_name
            self._flow_processed[name] += 1
            if self._flow_processed[name] - self._flow_acked[name] >= ACK_EVERY:
                self._send_acks()

        def on_message(msg):
            try:
                callback(msg)
            finally:
                processed()

        def on_message_with_info(msg, info):
            try:
                callback(msg, info)
            finally:
                processed()

        subscription = self.create_subscription(
            msg_type, topic, on_message_with_info if with_info else on_message,
            qos_profile or qos.RAW, raw=raw)
        self._flow_processed.setdefault(subscription.topic_name, 0)
        self._flow_acked.setdefault(subscription.topic_name, -1)
        if self._flow_pub is None:
            self._flow_pub = self.create_publisher(FlowAck, FLOW_TOPIC.name, qos.FLOW)
            self.create_timer(ACK_PERIOD_S, self._send_acks)
            self.create_timer(ANNOUNCE_PERIOD_S, lambda: self._send_acks(force=True))
        self._send_acks(force=True)
        return subscription

    def _send_acks(self, force: bool = False, final: bool = False) -> None:
        me = self.get_fully_qualified_name()
        for topic, processed in self._flow_processed.items():
            if force or final or processed != self._flow_acked[topic]:
                self._flow_pub.publish(FlowAck(node=me, topic=topic, processed=processed,
                                               final=final))
                self._flow_acked[topic] = processed

    def release_flow(self) -> None:
        """Last acks (final): replay stops waiting for this node."""
        if self._flow_pub is not None:
            self._send_acks(final=True)

    # -- bad input ----------------------------------------------------------------------
    def reject(self, reason: str, detail: str, count: int = 1) -> None:
        """Count rejected input under ``reason`` and say why (at most once a second per reason)."""
        self.rejections[reason] += count
        now = time.monotonic()
        if now - self._last_reject_log.get(reason, -1e9) >= 1.0:
            self._last_reject_log[reason] = now
            self.get_logger().error(f"rejected {count} ({reason}): {detail} "
                                    f"[total {self.rejections[reason]}]")

    # -- diagnostics --------------------------------------------------------------------
    def diagnostic_values(self) -> dict[str, Any]:
        """Extra key/values of this node's status (override)."""
        return {}

    def diagnostic_status(self) -> DiagnosticStatus:
        values = {**{f"count.{k}": v for k, v in sorted(self.counters.items())},
                  **{f"rejected.{k}": v for k, v in sorted(self.rejections.items())},
                  **self.diagnostic_values()}
        rejected = sum(self.rejections.values())
        return DiagnosticStatus(
            level=DiagnosticStatus.WARN if rejected else DiagnosticStatus.OK,
            name=self.get_fully_qualified_name(),
            message=f"{rejected} input(s) rejected" if rejected else "ok",
            hardware_id="hipcal",
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
        )

    def publish_diagnostics(self) -> None:
        array = DiagnosticArray(status=[self.diagnostic_status()])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array)

    # -- lifecycle ----------------------------------------------------------------------
    def finish(self) -> None:
        """Called once before shutdown: drain, publish last solutions, close files."""

    def idle_for(self) -> float:
        """Seconds since this node last received a message (finish_last nodes drain until
        idle)."""
        return float("inf")


def _finish(nodes: list[HipcalNode]) -> None:
    for node in nodes:
        node.finish()
        node.release_flow()
        node.publish_diagnostics()
    # The last solutions must reach reliable subscribers before the participant goes.
    for node in nodes:
        for publisher in node.publishers:
            if publisher is not node._flow_pub:  # credits are moot now; replay may be gone
                publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))


def run(node_factory: Callable[[], HipcalNode | list[HipcalNode]],
        args: list[str] | None = None) -> int:
    """Run one node (or several composed in one process) on one executor until SIGINT/SIGTERM
    or every node is ``done``; then ``finish()`` each, send final flow acks and a last
    diagnostics status, and shut down. Returns the largest exit code."""
    rosenv.localhost_discovery()
    rclpy.init(args=sys.argv if args is None else args,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(_signum, _frame):
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    executor = None
    nodes: list[HipcalNode] = []
    try:
        made = node_factory()
        nodes = list(made) if isinstance(made, (list, tuple)) else [made]
        kinds = {n.executor_kind for n in nodes}
        executor = SingleThreadedExecutor() if "single_threaded" in kinds else EventsExecutor()
        for node in nodes:
            node.warn_unknown_overrides()
            executor.add_node(node)

        def finished() -> bool:
            return all(n.done for n in nodes) or any(n.done and n.ends_run for n in nodes)

        while not stop.is_set() and not finished() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        early = [n for n in nodes if not n.finish_last]
        late = [n for n in nodes if n.finish_last]
        _finish(early)
        if late:  # keep taking what the others just sent, then close
            began = time.monotonic()
            while time.monotonic() - began < DRAIN_MAX_S and min(
                    min(n.idle_for(), time.monotonic() - began) for n in late) < DRAIN_IDLE_S:
                executor.spin_once(timeout_sec=0.05)
            _finish(late)
        return max((n.exit_code for n in nodes), default=0)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for node in nodes:
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
