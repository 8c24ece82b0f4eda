"""Base of calibration nodes: inputs subscribed with credits and converted to typed blocks,
handed to the node's accumulator, solutions published on flow-controlled outputs.

Bad input never kills a node: a message that does not convert (``BlockError``) or that the
estimator refuses (any exception from the handler) is one counted rejection with one log
line, and the node goes on with the next.
"""
from __future__ import annotations

from typing import Any, Callable

from ..blocks import Block
from ..convert import BlockError, from_block, to_block
from .base import HipcalNode
from .flow import FlowOutput


class CalibrationNode(HipcalNode):
    """A thin shell around an accumulator (see the module docstring)."""

    def add_input(self, msg_type, topic: str, handler: Callable[[Any], None],
                  qos_profile=None) -> None:
        """Subscribe ``topic`` flow-controlled; ``handler`` gets each message as its block."""
        type_name = msg_type.__name__

        def on_message(msg) -> None:
            try:
                block = to_block(msg)
            except BlockError as exc:
                self.reject(f"bad_block.{type_name}", f"{topic}: {exc}")
                return
            try:
                handler(block)
            except Exception as exc:  # the estimator refused this block: count, go on
                self.reject(f"estimator_error.{type_name}",
                            f"{topic}: {type(exc).__name__}: {exc}")
                return
            self.counters[f"received{topic}"] += 1

        self.subscribe_flow(msg_type, topic, on_message, qos_profile)

    def add_output(self, msg_type, topic: str, qos_profile=None) -> FlowOutput:
        return self.flow_output(msg_type, topic, qos_profile)

    def emit(self, output: FlowOutput, solution: Block | Any) -> None:
        """Publish a block (converted, validated) or a ready message on ``output``."""
        msg = from_block(solution) if isinstance(solution, Block) else solution
        self.publish_flow(output, msg)
        self.counters[f"published{output.topic}"] += 1
