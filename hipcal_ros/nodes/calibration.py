"""Base of calibration nodes: inputs subscribed with credits and converted to typed blocks,
handed to the node's ROS-free stage (``hipcal_ros.estimators``), what it returns published on
flow-controlled outputs.

Bad input never kills a node: a message that does not convert (``BlockError``) or that the
stage refuses (any exception from it) is one counted rejection with one log line, and the
node goes on with the next.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

from diagnostic_msgs.msg import KeyValue

from ..blocks import Block
from ..convert import BlockError, from_block, message_class, to_block
from ..estimators.base import Stage, config_from, flow_findings
from ..topics import BY_NAME
from .base import HipcalNode, StartupError
from .flow import FlowOutput


class CalibrationNode(HipcalNode):
    """A thin shell: typed inputs with credits, flow-controlled outputs.

    Its /diagnostics level is the worst of: WARN for any rejection (``rejected.<reason>``
    counters); the generic thresholds of the ``diag_*`` parameters
    (:func:`~hipcal_ros.estimators.base.flow_findings`: ERROR above
    ``diag_max_rejected_fraction`` of input messages rejected, WARN when no solution came for
    ``diag_stale_data_s`` of data time); and what :meth:`findings` adds (a StageNode: its
    stage's ``limits`` on ``status()``). The message lists every reason; the key values carry
    the counters and ``data.input_utc_s`` / ``data.solution_utc_s``.
    """

    _input_utc_s: float | None = None
    _first_input_utc_s: float | None = None
    _output_utc_s: float | None = None
    _rejected_messages = 0
    _received_messages = 0

    def declare_diag_params(self) -> None:
        self.diag_max_rejected_fraction = self.param(
            "diag_max_rejected_fraction", 0.1, "/diagnostics ERROR when more than this share "
            "of input messages is rejected (any rejection is a WARN)", min_value=0.0,
            max_value=1.0)
        self.diag_stale_data_s = self.param(
            "diag_stale_data_s", 86400.0, "/diagnostics WARN when the inputs' data time is "
            "this far past the last solution published, s (0: no check)", min_value=0.0)

    def _saw_input(self, msg) -> None:
        stamp = getattr(msg, "header", None)
        if stamp is None:
            return
        t = stamp.stamp.sec + stamp.stamp.nanosec * 1e-9
        if self._first_input_utc_s is None:
            self._first_input_utc_s = t
        self._input_utc_s = t if self._input_utc_s is None else max(self._input_utc_s, t)

    def _saw_output(self, msg) -> None:
        stamp = getattr(msg, "header", None)
        if stamp is not None:
            t = stamp.stamp.sec + stamp.stamp.nanosec * 1e-9
            self._output_utc_s = t if self._output_utc_s is None else max(self._output_utc_s, t)

    def findings(self) -> list[tuple[int, str]]:
        """Thresholds broken now, as (level, reason) (override to add a node's own)."""
        if not hasattr(self, "diag_stale_data_s"):
            return []
        since = self._output_utc_s if self._output_utc_s is not None else self._first_input_utc_s
        return flow_findings(self._received_messages, self._rejected_messages,
                             self._input_utc_s, since, self.diag_max_rejected_fraction,
                             self.diag_stale_data_s)

    def diagnostic_status(self):
        status = super().diagnostic_status()
        found = self.findings()
        if found:
            level = max(status.level[0], max(lvl for lvl, _ in found))
            status.level = bytes([level])
            status.message = "; ".join(([status.message] if status.message != "ok" else [])
                                       + [reason for _, reason in found])
        for key, value in (("data.input_utc_s", self._input_utc_s),
                           ("data.solution_utc_s", self._output_utc_s)):
            if value is not None:
                status.values.append(KeyValue(key=key, value=f"{value:.3f}"))
        return status

    def add_input(self, msg_type, topic: str, handler: Callable[[Any], None],
                  qos_profile=None) -> None:
        """Subscribe ``topic`` flow-controlled; ``handler`` gets each message as its block."""
        type_name = msg_type.__name__

        def on_message(msg) -> None:
            self._saw_input(msg)
            try:
                block = to_block(msg)
            except BlockError as exc:
                self._rejected_messages += 1
                self.reject(f"bad_block.{type_name}", f"{topic}: {exc}")
                return
            try:
                handler(block)
            except Exception as exc:  # the estimator refused this block: count, go on
                self._rejected_messages += 1
                self.reject(f"estimator_error.{type_name}",
                            f"{topic}: {type(exc).__name__}: {exc}")
                return
            self._received_messages += 1
            self.counters[f"received{topic}"] += 1

        self.subscribe_flow(msg_type, topic, on_message, qos_profile)

    def add_output(self, msg_type, topic: str, qos_profile=None) -> FlowOutput:
        return self.flow_output(msg_type, topic, qos_profile)

    def emit(self, output: FlowOutput, solution: Block | Any) -> None:
        """Publish a block (converted, validated) or a ready message on ``output``."""
        msg = from_block(solution) if isinstance(solution, Block) else solution
        self._saw_output(msg)
        self.publish_flow(output, msg)
        self.counters[f"published{output.topic}"] += 1

    def declare_config(self, config_class: type) -> Any:
        """Declare every field of a stage's config dataclass as a parameter; the config."""
        values = {}
        for f in dataclasses.fields(config_class):
            meta = f.metadata
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            values[f.name] = self.param(f.name, default, meta.get("description", ""),
                                        min_value=meta.get("min_value"),
                                        max_value=meta.get("max_value"),
                                        choices=meta.get("choices"),
                                        element_type=_element_type(default))
        try:
            return config_from(config_class, values)
        except (TypeError, ValueError) as exc:
            raise StartupError(f"parameter {exc}") from None


def _element_type(default: Any) -> type | None:
    """The parameter element type of a list option: float for a list of numbers (an
    a-priori tensor), else str (station tables, names); None for a scalar."""
    if not isinstance(default, list):
        return None
    numbers = default and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                              for v in default)
    return float if numbers else str


def mark_cut_short(solution):
    """``solution`` as a message with its type's QUALITY_CUT_SHORT bit set in ``quality``
    (a type without that bit: unchanged). What a node flushes after a stop (a signal, replay
    stopped, an input ended short) was fitted from windows the stop cut short: never nominal,
    and never what `hipcal solve` of the whole data gives."""
    msg = from_block(solution) if isinstance(solution, Block) else solution
    bit = getattr(type(msg), "QUALITY_CUT_SHORT", None)
    if bit is not None and hasattr(msg, "quality"):
        msg.quality = int(msg.quality) | int(bit)
    return msg


def topic_type(topic: str):
    """The message class of a contract topic."""
    return message_class(BY_NAME[topic].type)


class StageNode(CalibrationNode):
    """A calibration node that runs one :class:`~hipcal_ros.estimators.base.Stage`: its name,
    inputs and outputs come from the stage class, its parameters from the stage's config."""

    stage_class: type[Stage] = Stage

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.default_name = cls.stage_class.name
        cls.flow_inputs = tuple(cls.stage_class.inputs)
        cls.flow_outputs = tuple(cls.stage_class.outputs)

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.declare_params()
        self.stage = self.stage_class(self.config, report=self.reject)
        self.outputs_by_topic = {t: self.add_output(topic_type(t), t)
                                 for t in self.stage_class.outputs}
        for topic in self.absent_inputs:
            self.stage.input_absent(topic)   # type: ignore[attr-defined]
        for topic in self.stage_class.inputs:
            if topic in self.absent_inputs:
                continue
            self.add_input(topic_type(topic), topic,
                           lambda block, topic=topic: self._emit(
                               self.stage.on_block(topic, block)))

    def declare_params(self) -> None:
        self.config = self.declare_config(self.stage_class.Config)
        self.absent_inputs: tuple[str, ...] = ()
        optional = tuple(getattr(self.stage_class, "optional_inputs", ()))
        if optional:
            absent = [t for t in self.param(
                "absent_inputs", [""], "Inputs no node of the run publishes (set by hipcal "
                f"reprocess; of: {', '.join(optional)}): not subscribed, taken as ended",
                element_type=str) if t]
            unknown = sorted(set(absent) - set(optional))
            if unknown:
                raise StartupError(f"parameter absent_inputs: {', '.join(unknown)} not among "
                                   f"the optional inputs {', '.join(optional)}")
            self.absent_inputs = tuple(absent)
        self.declare_flow_params()
        self.declare_diag_params()

    def _emit(self, emitted) -> None:
        for topic, block in emitted:
            self.emit(self.outputs_by_topic[topic], block)

    def on_inputs_ended(self) -> None:
        try:
            emitted = self.stage.on_end()
            if self._stop_requested or self.inputs_stopped:
                emitted = [(topic, mark_cut_short(block)) for topic, block in emitted]
            self._emit(emitted)
        except Exception as exc:  # a flush that fails must still end the streams
            self.reject("estimator_error.flush", f"{type(exc).__name__}: {exc}")
        super().on_inputs_ended()

    def diagnostic_values(self):
        return self.stage.status()

    def findings(self) -> list[tuple[int, str]]:
        return super().findings() + self.stage.check()
