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

from . import qos  # noqa: E402

#: How long a finishing node waits for reliable subscribers to acknowledge, per publisher, s.
ACK_TIMEOUT_S = 5.0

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

    def __init__(self, node_name: str, **kwargs: Any):
        super().__init__(node_name, **kwargs)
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


def run(node_factory: Callable[[], HipcalNode], args: list[str] | None = None) -> int:
    """Run one node on an EventsExecutor until SIGINT/SIGTERM or ``node.done``; then call
    ``node.finish()``, publish a last diagnostics status and shut down. Returns the exit code."""
    rosenv.localhost_discovery()
    rclpy.init(args=sys.argv if args is None else args,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    received: list[int] = []

    def on_signal(signum, _frame):
        received.append(signum)
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    executor = EventsExecutor()
    node = None
    try:
        node = node_factory()
        node.warn_unknown_overrides()
        executor.add_node(node)
        while not stop.is_set() and not node.done and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        node.finish()
        node.publish_diagnostics()
        # The last solutions must reach reliable subscribers before the participant goes.
        for publisher in node.publishers:
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        return node.exit_code
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if node is not None:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
