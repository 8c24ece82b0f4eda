"""Flow control on every edge, the rclpy side (the bookkeeping is ROS-free in
``hipcal_ros.playback.credits``).

A node subscribes its inputs with :meth:`FlowMixin.subscribe_flow` and creates its outputs
with :meth:`FlowMixin.flow_output`. It credits an input message upstream only once every
output message derived from it has been published: an output holds messages while its
consumers have ``output_window`` outstanding (or before its expected consumers are there), so
a slow node slows its upstream instead of losing messages. When every input has ended
(FlowEnd received and that many messages processed) the node's :meth:`on_inputs_ended` runs
(flush, publish the last solutions) and :meth:`end_outputs` ends each output stream with its
count once its consumers have taken everything.
"""
from __future__ import annotations

import collections
import time
from typing import Any, Callable

from hipcal_msgs.msg import FlowAck, FlowEnd

from .. import rosenv
from ..playback.credits import Credits, Gate, InputLedger
from ..topics import FLOW_END_TOPIC, FLOW_TOPIC
from . import qos

#: A consumer credits at least every this many messages of a topic (and on a timer).
ACK_EVERY = 32
ACK_PERIOD_S = 0.05
ANNOUNCE_PERIOD_S = 0.5
#: Messages an output may have outstanding per consumer by default (≤ the depth of the
#: solution QoS, so that a keep-last writer never overwrites what a reader has not taken).
OUTPUT_WINDOW = 64
#: Graph checks in a row a consumer must be missing from before it counts as gone...
VANISHED_CHECKS = 2
#: ... and for at least this long, s: a process starved of CPU on a loaded machine can miss
#: its lease and come back a moment later; until it counts as gone its credit state is kept,
#: so that if nothing was lost the run ends as if nothing had happened.
GONE_AFTER_S = 5.0


def only_credited_subscribers(publisher, credits: Credits | None, topic: str) -> bool:
    """Every subscription ``publisher`` has matched belongs to a flow consumer that credits
    ``topic`` (so that its credits, not DDS acknowledgements, say what it has)."""
    consumers = len(credits.processed.get(topic, {})) if credits is not None else 0
    return publisher.get_subscription_count() <= consumers


class FlowOutput:
    """One flow-controlled output topic of a node: a publisher and the messages waiting for
    credits."""

    def __init__(self, publisher):
        self.publisher = publisher
        self.topic: str = publisher.topic_name  # resolved (remapped): what consumers credit
        self.queue: collections.deque = collections.deque()
        self.given = 0       # messages handed to publish()
        self.published = 0   # messages that went out
        self.end_sent = False

    def matched(self) -> int:
        return self.publisher.get_subscription_count()


class FlowMixin:
    """Flow-controlled inputs and outputs of a :class:`~hipcal_ros.nodes.base.HipcalNode`."""

    #: done once every input has ended and every output has been taken (False: keep running)
    exit_when_inputs_end = True

    def _init_flow(self) -> None:
        self._ledger = InputLedger()
        self._inputs: dict[str, Any] = {}           # resolved topic -> subscription
        self._outputs: list[FlowOutput] = []
        self._outputs_by_topic: dict[str, FlowOutput] = {}
        self._acked: dict[str, int] = {}
        self._ack_pub = None
        self._end_pub = None
        self._out_credits: Credits | None = None
        self._out_gate: Gate | None = None
        self._inputs_ended = False
        self._ending: str = ""                      # reason outputs are being ended
        self._stop_requested = False
        self._missing_checks: dict[str, int] = collections.defaultdict(int)
        self._missing_since: dict[object, float] = {}
        self._seen_in_graph: set[str] = set()
        #: an input stream ended other than "complete" (a stop upstream): what this node
        #: flushes then comes from windows cut short
        self.inputs_stopped = False
        #: consumers that left the graph with outputs outstanding (lost for them)
        self.lost_consumers: dict[str, list[str]] = {}
        #: input topic -> flow producers seen publishing it; (topic, producer) -> misses
        self._producers_seen: dict[str, set[str]] = collections.defaultdict(set)
        self._producer_misses: dict[tuple[str, str], int] = collections.defaultdict(int)
        self.lost_producers: set[str] = set()
        #: producers whose FlowEnd (on any topic) must have come before the inputs have ended
        self.expect_producers: set[str] = set()

    # -- inputs -------------------------------------------------------------------------
    def subscribe_flow(self, msg_type, topic: str, callback: Callable, qos_profile=None,
                       raw: bool = False, with_info: bool = False):
        """Subscribe as a flow-controlled consumer of ``topic`` (see the module docstring).
        ``with_info``: the callback also gets rclpy's message info (single-threaded
        executor)."""
        subscription = None

        def after() -> None:
            name = subscription.topic_name
            self._ledger.receive(name, [o.given for o in self._outputs])
            self._settle()
            self._check_flow()

        def on_message(msg):
            try:
                callback(msg)
            finally:
                after()

        def on_message_with_info(msg, info):
            try:
                callback(msg, info)
            finally:
                after()

        subscription = self.create_subscription(
            msg_type, topic, on_message_with_info if with_info else on_message,
            qos_profile or qos.RAW, raw=raw)
        name = subscription.topic_name
        self._inputs[name] = subscription
        self._ledger.add_topic(name)
        # the first ack goes out on the ack timer, once the node is spinning: by then every
        # input subscribed in the constructor is counted in it
        self._acked.setdefault(name, -1)
        if self._ack_pub is None:
            self._ack_pub = self.create_publisher(FlowAck, FLOW_TOPIC.name, qos.FLOW)
            self.create_subscription(FlowEnd, FLOW_END_TOPIC.name, self._on_flow_end,
                                     qos.FLOW_END)
            self.create_timer(ACK_PERIOD_S, self._send_acks)
            self.create_timer(ANNOUNCE_PERIOD_S, self._announce)
        return subscription

    def _announce(self) -> None:
        for topic in self._inputs:
            self._ledger.saw_producers(topic, self.count_publishers(topic))
        self._send_acks(force=True)
        self._check_producers()
        self._check_flow()

    def _check_producers(self) -> None:
        """A flow producer (one that can end streams) seen on an input, then missing from the
        graph at consecutive checks before its end of that stream came, is gone: crashed, or
        silent for longer than the participant lease. What it had in flight is lost, and its
        end will never come: waiting for it would hold the run forever."""
        if self._inputs_ended or self._ending:
            return
        def names(topic):
            # a writer not yet named is not a producer that could leave
            return {(i.node_namespace.rstrip("/") + "/" + i.node_name)
                    for i in self.get_publishers_info_by_topic(topic)
                    if not rosenv.unnamed_endpoint(i.node_namespace, i.node_name)}
        flow_producers = names(self.resolve_topic_name(FLOW_END_TOPIC.name))
        for topic in self._inputs:
            if self._ledger.ended(topic):
                continue
            present = names(topic) & flow_producers
            for producer in present:
                self._producers_seen[topic].add(producer)
                self._producer_misses[(topic, producer)] = 0
                self._missing_since.pop((topic, producer), None)
            for producer in sorted(self._producers_seen[topic] - present):
                if producer in self._ledger.ends.get(topic, {}):
                    continue
                self._producer_misses[(topic, producer)] += 1
                if self._gone((topic, producer), self._producer_misses[(topic, producer)]):
                    self.producer_lost(producer, topic)

    def _gone(self, key, misses: int) -> bool:
        """Missing at ``misses`` checks in a row: gone once that is VANISHED_CHECKS and the
        first miss is GONE_AFTER_S old (True once only)."""
        now = time.monotonic()
        since = self._missing_since.setdefault(key, now)
        if misses >= VANISHED_CHECKS and since is not None and now - since >= GONE_AFTER_S:
            self._missing_since[key] = None   # said once
            return True
        return False

    def producer_lost(self, producer: str, topic: str) -> None:
        """``producer`` of ``topic`` is gone before its end of stream: say so, exit 1, and end
        as after a stop (what was processed flushes flagged as cut short, the outputs end
        "stopped"), so that the nodes downstream end too."""
        if self._inputs_ended or self._ending:
            return
        self.lost_producers.add(producer)
        self.get_logger().error(
            f"producer {producer} of {topic} is gone (left the DDS graph before ending its "
            "stream: crashed, or silent longer than the participant lease) after "
            f"{self._ledger.received[topic]} message(s); ending this node's streams as "
            "stopped: this node exits with status 1")
        self.exit_code = max(self.exit_code, 1)
        self.inputs_stopped = True
        if not self._outputs:      # a sink (the recorder): nothing more will come; finish
            self.done = True
            return
        self._stop_requested = True
        self.on_inputs_ended()
        self._check_flow()

    def _send_acks(self, force: bool = False, final: bool = False) -> None:
        if self._ack_pub is None:
            return
        me = self.get_fully_qualified_name()
        for topic, subscription in self._inputs.items():
            processed = self._ledger.processed[topic]
            if force or final or processed != self._acked[topic]:
                self._ack_pub.publish(FlowAck(
                    node=me, topic=topic, processed=processed, final=final,
                    matched_publishers=subscription.get_publisher_count(),
                    inputs=len(self._inputs)))
                self._acked[topic] = processed

    def _on_flow_end(self, msg: FlowEnd) -> None:
        self._ledger.producer_ended(msg.node)
        if msg.topic in self._inputs:
            if msg.reason != "complete":
                self.inputs_stopped = True
            self._ledger.end(msg.topic, msg.node, msg.published)
            self._ledger.saw_producers(msg.topic, self.count_publishers(msg.topic))
            self._check_flow()

    def input_ended(self, topic: str) -> bool:
        return self._ledger.ended(self.resolve_topic_name(topic))

    def release_flow(self) -> None:
        """Last credits (final): producers stop waiting for this node."""
        self._send_acks(final=True)

    # -- outputs ------------------------------------------------------------------------
    def declare_flow_params(self) -> None:
        """Parameters of flow-controlled outputs (a node with outputs calls this in its
        ``declare_params`` so that ``--help`` lists them)."""
        if self._out_credits is not None:
            return
        window = self.param("output_window", OUTPUT_WINDOW, "Messages a flow-controlled "
                            "consumer may have outstanding per output topic",
                            min_value=1, max_value=100000)
        expect = [n for n in self.param(
            "expect_consumers", [""], "Fully qualified names of flow-controlled consumers "
            "to wait for before publishing", element_type=str) if n]
        timeout = self.param("consumer_timeout", 60.0, "Stop waiting for expect_consumers "
                             "after this long and publish anyway, s", min_value=0.0)
        self._out_credits = Credits(window)
        self._out_gate = Gate(expect, timeout, time.monotonic)

    def flow_output(self, msg_type, topic: str, qos_profile=None) -> FlowOutput:
        """A flow-controlled output: publish with :meth:`publish_flow`."""
        if not self._outputs:
            self.declare_flow_params()
            self.create_subscription(FlowAck, FLOW_TOPIC.name, self._on_output_ack, qos.FLOW)
            self._end_pub = self.create_publisher(FlowEnd, FLOW_END_TOPIC.name, qos.FLOW_END)
            self.create_timer(ANNOUNCE_PERIOD_S, self._check_consumers)
        output = FlowOutput(self.create_publisher(msg_type, topic, qos_profile or qos.SOLUTION))
        depth = qos.keep_last_depth(output.publisher.qos_profile)
        if depth is not None and self._out_credits is not None:
            self._out_credits.limit(output.topic, depth)
        self._outputs.append(output)
        self._outputs_by_topic[output.topic] = output
        return output

    def publish_flow(self, output: FlowOutput, msg) -> None:
        output.queue.append(msg)
        output.given += 1
        self._drain()

    def _on_output_ack(self, msg: FlowAck) -> None:
        if msg.topic in self._outputs_by_topic:
            self._out_credits.ack(msg.node, msg.topic, msg.processed, msg.final,
                                  msg.matched_publishers, msg.inputs)
            self._drain()
            self._check_flow()
        else:  # a consumer's other inputs: the gate waits until it has heard of them all
            self._out_credits.hear(msg.node, msg.topic, msg.inputs)
            if not self._out_gate.open:
                self._drain()

    def _drain(self) -> None:
        if not self._outputs:
            return
        if not self._out_gate.check(self._out_credits,
                                    lambda t: self._outputs_by_topic[t].matched(),
                                    self._outputs_by_topic):
            return
        if self._out_gate.warning:
            self.get_logger().warning(self._out_gate.warning)
            self._out_gate.warning = ""
        for output in self._outputs:
            while output.queue and self._out_credits.may_publish(output.topic):
                output.publisher.publish(output.queue.popleft())
                output.published += 1
                self._out_credits.sent(output.topic)
        self._settle()
        if self._ending:
            self._send_ends()

    def _settle(self) -> None:
        if self._ledger.settle([o.published for o in self._outputs]):
            if any(self._ledger.processed[t] - self._acked[t] >= ACK_EVERY for t in self._inputs):
                self._send_acks()

    def end_outputs(self, reason: str = "complete") -> None:
        """End every output stream once its queue is out (FlowEnd with the count)."""
        if not self._ending:
            self._ending = reason
        self._drain()
        self._check_flow()

    def _send_ends(self) -> None:
        me = self.get_fully_qualified_name()
        if any(not o.end_sent and not o.queue for o in self._outputs):
            self.publish_diagnostics()  # the last status goes out before the stream ends
        for output in self._outputs:
            if not output.end_sent and not output.queue:
                self._end_pub.publish(FlowEnd(node=me, topic=output.topic,
                                              published=output.published, reason=self._ending))
                output.end_sent = True

    def outputs_taken(self) -> bool:
        """Every output ended and processed by all its consumers."""
        return all(o.end_sent for o in self._outputs) and (
            self._out_credits is None or self._out_credits.drained(self._outputs_by_topic))

    def end_publisher(self):
        """The FlowEnd publisher (None before any input or output is flow-controlled)."""
        return self._end_pub

    def quiet_publishers(self) -> list:
        """Publishers that need no acknowledgement wait at shutdown: every flow output whose
        subscribers are all flow consumers that have credited it in full (a plain
        subscriber, e.g. a recorder not told to give credits, has confirmed nothing: its
        output is waited for). Credits are waited for too: a producer that sees us leave
        before our final credit fails its run, so the final credit must reach it before the
        participant goes (a recorder that exited at once lost it now and then)."""
        quiet: list = []
        if self._outputs and self.outputs_taken():
            # (the end publisher is never quiet: credits confirm the data, not the end; a
            # consumer busy when the end went out, e.g. just resumed from a pause, had it
            # lost with our exit and failed the run, taking us for gone)
            quiet += [o.publisher for o in self._outputs
                      if only_credited_subscribers(o.publisher, self._out_credits, o.topic)]
        return quiet

    def _check_consumers(self) -> None:
        """A consumer that left the graph without its last credit (it crashed) must not hold
        the outputs forever. The graph learns of a node later than its first credit, so only a
        consumer once seen in the graph and then missing at consecutive checks counts."""
        present = {(ns.rstrip("/") + "/" + name) for name, ns in
                   self.get_node_names_and_namespaces()}
        self.drop_vanished(self._out_credits, present)
        self._drain()
        self._check_flow()

    def drop_vanished(self, credits: Credits, present: set[str]) -> None:
        for node in credits.consumers():
            if node in present:
                self._seen_in_graph.add(node)
                self._missing_checks[node] = 0
                if self._missing_since.get(node, 0.0) is not None:
                    self._missing_since.pop(node, None)
                continue
            if node not in self._seen_in_graph:
                continue
            self._missing_checks[node] += 1
            if self._gone(node, self._missing_checks[node]):
                outstanding = {t: credits.published.get(t, 0) - c[node]
                               for t, c in credits.processed.items()
                               if node in c and (node, t) not in credits.final}
                held = credits.drop(node)
                if held:
                    self.reject("consumer_vanished", f"consumer {node} of {', '.join(held)} "
                                "left without its last credit; no longer waiting for it")
                    self.consumer_lost(node, {t: outstanding.get(t, 0) for t in held})

    def consumer_lost(self, node: str, outstanding: dict[str, int]) -> None:
        """``node`` left the graph (crashed, or silent for longer than the DDS lease) before
        crediting everything: what it had not taken is lost for it, so this run cannot be
        complete. Say so and exit non-zero (the others go on, so that the run ends)."""
        self.lost_consumers[node] = sorted(outstanding)
        what = ", ".join(f"{t} ({n} not credited)" for t, n in sorted(outstanding.items()))
        self.get_logger().error(
            f"consumer {node} is gone (left the DDS graph before its last credit: crashed, or "
            f"silent longer than the participant lease) holding {what}; its outputs are "
            "incomplete: this node exits with status 1")
        self.exit_code = max(self.exit_code, 1)

    # -- end of stream ------------------------------------------------------------------
    def _check_flow(self) -> None:
        if (not self._inputs_ended and self._inputs and self.inputs_complete()
                and self._ledger.all_ended(self._inputs, self.expect_producers)):
            self._inputs_ended = True
            self.get_logger().info("every input has ended: " + ", ".join(
                f"{t} ({self._ledger.received[t]})" for t in sorted(self._inputs)))
            self.on_inputs_ended()
        if self._ending and self.outputs_taken() and (self.exit_when_inputs_end
                                                      or self._stop_requested):
            self.done = True

    def inputs_complete(self) -> bool:
        """Every input this node will have is subscribed (override when inputs are found by
        discovery)."""
        return True

    def on_inputs_ended(self) -> None:
        """Every input has ended: flush (publish the last solutions), then end the outputs.
        Override to flush; call ``super().on_inputs_ended()`` last."""
        self.end_outputs("stopped" if self._stop_requested or self.inputs_stopped
                         else "complete")

    def log_held_outputs(self, credits: Credits | None) -> None:
        """On a stop request, say which consumers still hold outputs back (why a node that
        should have ended by itself had not)."""
        held = credits.holding() if credits is not None else ""
        if held:
            self.get_logger().info(f"stop requested; consumers still holding outputs: {held}")

    def request_stop(self) -> None:
        """A signal or a stop request: publish what has been processed and end the outputs."""
        self.log_held_outputs(self._out_credits)
        self._stop_requested = True
        if not self._ending:
            self.on_inputs_ended()
        self._check_flow()
