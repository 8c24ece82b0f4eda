"""Scaffolding of every hipcal node: typed, described parameters; flow-controlled inputs and
outputs with end of stream (``nodes/flow.py``); counted rejections; /diagnostics at a
wall-clock rate; and a runner on the EventsExecutor with clean shutdown.

A node subclasses :class:`HipcalNode`, declares its parameters in :meth:`declare_params`
with :meth:`HipcalNode.param` (so that ``--help`` can list them without starting the node),
and overrides :meth:`~hipcal_ros.nodes.flow.FlowMixin.on_inputs_ended` to flush its last
solutions and :meth:`HipcalNode.finish` to close files. The runner ends a node when it is
``done``; SIGINT/SIGTERM ask every node to stop (:meth:`request_stop`), a second signal ends
at once.
"""
from __future__ import annotations

import collections
import os
import signal
import sys
import threading
import time
from typing import Any, Callable, Sequence

from .. import rosenv, stacks

rosenv.localhost_discovery(strict=False)  # before rclpy creates any context

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rcl_interfaces.msg import (  # noqa: E402
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.duration import Duration  # noqa: E402
from rclpy.exceptions import ParameterException  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from . import qos  # noqa: E402
from .flow import FlowMixin  # noqa: E402

#: How long finishing nodes wait, in all, for reliable subscribers to acknowledge, s.
ACK_TIMEOUT_S = 3.0
#: ... and for their last /diagnostics status, s (short: a stop must stay quick).
DIAGNOSTICS_ACK_TIMEOUT_S = 0.5
#: After a stop request, nodes have this long to publish what they have and end, s.
STOP_GRACE_S = 5.0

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
_TYPE_NAMES = {v: k.__name__ for k, v in _PARAM_TYPES.items()}
_TYPE_NAMES.update({v: f"{k.__name__}[]" for k, v in _ARRAY_TYPES.items()})
_TYPE_NAMES[ParameterType.PARAMETER_NOT_SET] = "any"


class StartupError(Exception):
    """A node cannot start (bad parameter, missing file): one line, exit status 2."""


class HipcalNode(FlowMixin, Node):
    """A node with the project's conventions; see the module docstring."""

    #: "events" (EventsExecutor) or "single_threaded" (needed for message-info callbacks)
    executor_kind = "events"
    #: topics this node consumes / publishes flow-controlled (what `hipcal reprocess` wires)
    flow_inputs: tuple[str, ...] = ()
    flow_outputs: tuple[str, ...] = ()

    def __init__(self, node_name: str, **kwargs: Any):
        super().__init__(node_name, **kwargs)
        self._init_flow()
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

    def declare_params(self) -> None:
        """Declare every parameter of the node (and keep their values); nothing else."""

    # -- parameters ---------------------------------------------------------------------
    def param(self, name: str, default: Any, description: str, *, element_type: type | None = None,
              read_only: bool = False, min_value: float | None = None,
              max_value: float | None = None, choices: Sequence[str] | None = None) -> Any:
        """Declare a typed, described parameter and return its value (override from
        ``--params-file`` / ``-p`` if given). Lists need ``element_type`` when empty.
        A value of the wrong type, out of range or not among ``choices`` raises
        :class:`StartupError` naming the parameter."""
        if self.has_parameter(name):
            return self.get_parameter(name).value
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
        try:
            value = self.declare_parameter(name, default, descriptor).value
        except ParameterException as exc:
            given = self._parameter_overrides.get(name)
            shown = given.value if given is not None else "?"
            raise StartupError(f"parameter {name}:={shown!r}: {_first_line(exc)} "
                               f"(expected {_TYPE_NAMES.get(ptype, '?')})") from None
        if choices and value not in choices:
            raise StartupError(f"parameter {name}:={value!r}: must be one of {list(choices)}")
        return value

    def warn_unknown_overrides(self) -> None:
        """Log parameters given for this node that it does not declare (typos in YAML)."""
        unknown = sorted(set(self._parameter_overrides) - set(self._parameters)
                         - {"use_sim_time"})
        for name in unknown:
            self.get_logger().warning(f"parameter '{name}' was given but this node has no such "
                                      "parameter; ignored")

    def describe_parameters_text(self) -> str:
        """Every declared parameter with type, default and description (``--help``)."""
        lines = []
        for name in sorted(self._parameters):
            if name == "use_sim_time":
                continue
            descriptor = self.describe_parameter(name)
            value = self.get_parameter(name).value
            kind = _TYPE_NAMES.get(descriptor.type, "any")
            lines.append(f"  {name} ({kind}, default {value!r})\n      {descriptor.description}")
        return "\n".join(lines)

    # -- bad input ----------------------------------------------------------------------
    def reject(self, reason: str, detail: str, count: int = 1) -> None:
        """Count rejected input under ``reason`` and say why (at most once a second per reason),
        at WARN: the node has handled it and goes on (a nominal demo's firings without rates
        around them logged as ERROR); what stops a node is an ERROR."""
        self.rejections[reason] += count
        now = time.monotonic()
        if now - self._last_reject_log.get(reason, -1e9) >= 1.0:
            self._last_reject_log[reason] = now
            self.get_logger().warning(f"rejected {count} ({reason}): {detail} "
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
    def publishers_to_flush(self) -> list:
        """Publishers whose last messages must be acknowledged before shutdown: all but
        status-like ones and flow outputs their consumers have credited in full."""
        quiet = {id(p) for p in self.quiet_publishers()} | {id(self._diag_pub)}
        return [p for p in self.publishers if id(p) not in quiet]

    def finish(self) -> None:
        """Called once before shutdown: close files, log a summary."""


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _finish(nodes: list[HipcalNode], wait_s: float = ACK_TIMEOUT_S) -> None:
    for node in nodes:
        node.finish()
        node.release_flow()
        node.publish_diagnostics()
    # What a subscriber has not confirmed by credits must reach it before the participant
    # goes; a dead subscriber must not hold us long, so the wait is bounded in all.
    deadline = time.monotonic() + wait_s
    # the ends of stream first (of every node): a consumer without its end waits, then takes
    # the producer for gone and fails the run
    ends = {id(node.end_publisher()) for node in nodes}
    flush = sorted((p for node in nodes for p in node.publishers_to_flush()),
                   key=lambda p: id(p) not in ends)
    for publisher in flush:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        if publisher.get_subscription_count():
            publisher.wait_for_all_acked(Duration(seconds=left))
    # the last status (final counters, what broke a threshold) must not die with the
    # participant: a live subscriber acks it within milliseconds, a dead one costs a bound
    deadline = time.monotonic() + DIAGNOSTICS_ACK_TIMEOUT_S
    for node in nodes:
        left = deadline - time.monotonic()
        if left > 0 and node._diag_pub.get_subscription_count():
            node._diag_pub.wait_for_all_acked(Duration(seconds=left))


#: A process whose node has finished its work (outputs out, bag closed) ends within this long.
TEARDOWN_TIMEOUT_S = 10.0


def _exit_if_teardown_hangs(prog: str, exit_code: list[int]) -> None:
    """Node teardown (DDS entities, the participant) once hung a finished timetag process for
    good, deaf to SIGTERM: a process about to exit ends after TEARDOWN_TIMEOUT_S regardless,
    with the status it had."""
    def fire() -> None:
        print(f"{prog}: DDS teardown still running after {TEARDOWN_TIMEOUT_S:.0f} s; exiting",
              file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(exit_code[0])
    timer = threading.Timer(TEARDOWN_TIMEOUT_S, fire)
    timer.daemon = True
    timer.start()


def _help_requested(args: list[str]) -> bool:
    before_ros = args[1:args.index("--ros-args")] if "--ros-args" in args else args[1:]
    return any(a in ("-h", "--help") for a in before_ros)


def print_help(node_class, prog: str) -> int:
    """Declare the node's parameters on a bare node (nothing started) and list them."""
    context = rclpy.Context()
    rclpy.init(args=[prog], context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = node_class.__new__(node_class)
        HipcalNode.__init__(node, getattr(node_class, "default_name", "node"), context=context)
        node.declare_params()
        doc = (node_class.__doc__ or sys.modules[node_class.__module__].__doc__ or "").strip()
        print(f"usage: {prog} [--ros-args --params-file FILE -p NAME:=VALUE ...]\n")
        if doc:
            print(doc.split("\n\n")[0] + "\n")
        print("parameters:")
        print(node.describe_parameters_text())
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return 0


def run(node_factory: Callable[[], HipcalNode | list[HipcalNode]],
        args: list[str] | None = None, prog: str | None = None,
        restore_signals: bool = True) -> int:
    """Run one node (or several composed in one process) on one executor until every node is
    ``done``; SIGINT/SIGTERM ask each node to stop (publish what it has, end its outputs;
    at most STOP_GRACE_S), a second signal ends at once. Then ``finish()`` each, send final
    credits and a last diagnostics status, and shut down. Returns the largest exit code; a
    start-up error prints one line and returns 2. ``restore_signals=False`` keeps this
    run's SIGINT/SIGTERM handlers installed after it returns (a process about to exit)."""
    args = list(sys.argv if args is None else args)
    prog = prog or (args[0].rsplit("/", 1)[-1] if args else "hipcal-node")
    stacks.enable()   # a supervisor about to kill us first asks where we are stuck
    try:
        rosenv.localhost_discovery()
    except ValueError as exc:   # e.g. HIPCAL_DDS_INTERFACES that cannot be honoured
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if isinstance(node_factory, type) and _help_requested(args):
        return print_help(node_factory, prog)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signals: list[int] = []
    wake = threading.Event()

    def on_signal(signum, _frame):
        signals.append(signum)
        wake.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    executor = None
    nodes: list[HipcalNode] = []
    exit_code = [1]
    try:
        try:
            made = node_factory()
        except (StartupError, ValueError, FileNotFoundError, NotADirectoryError,
                PermissionError, ParameterException) as exc:
            print(f"{prog}: error: {_first_line(exc)}", file=sys.stderr, flush=True)
            return 2
        nodes = list(made) if isinstance(made, (list, tuple)) else [made]
        kinds = {n.executor_kind for n in nodes}
        executor = SingleThreadedExecutor() if "single_threaded" in kinds else EventsExecutor()
        for node in nodes:
            node.warn_unknown_overrides()
            executor.add_node(node)
        stop_deadline = None
        while rclpy.ok() and not all(n.done for n in nodes):
            if signals and stop_deadline is None:
                stop_deadline = time.monotonic() + STOP_GRACE_S
                for node in nodes:
                    node.request_stop()
            if len(signals) > 1 or (stop_deadline is not None
                                    and time.monotonic() > stop_deadline):
                break
            executor.spin_once(timeout_sec=0.1)
        # a second signal means now: no waiting for acknowledgements either
        _finish(nodes, 0.0 if len(signals) > 1 else ACK_TIMEOUT_S)
        exit_code[0] = max((n.exit_code for n in nodes), default=0)
        return exit_code[0]
    finally:
        if not restore_signals:
            _exit_if_teardown_hangs(prog, exit_code)
        # our handlers stay until the end: a signal during shutdown must not kill us midway
        for node in nodes:
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
        if restore_signals:
            for s, handler in previous.items():
                signal.signal(s, handler)
